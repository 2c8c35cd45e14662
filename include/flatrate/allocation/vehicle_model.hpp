// flatrate — the vehicle model, built once (issue 23, part 1; Pinocchio's Model/Data split):
// everything the onboard stack needs to know about a vehicle, derived from its validated
// RotorGeometry in one place, and read by the outer loop, the rate loop, the allocation, the
// Autopilot, the C ABI and the world (none of them re-derives a vehicle quantity):
//
//   the nominal effectiveness  A (eq 15), B = diag(J^-1, 1/m) W, k (eq 18), the n^2 box
//                              (effectiveness.hpp; the pseudo-inverse per failure mask is
//                              computed on demand by the Allocator, the model's workspace);
//   the thrust limit           T_max = sum_i k_n,i n_max,i^2 / m  [m/s^2] (all rotors at n_max);
//                              T_min the same at n_min (0 for rotors that can stop);
//   the hover speeds           n at u_i = [0, 0, 0, g] on the geometry's own parameters (eq 17);
//   the authority              alpha_rp = the smallest of the angular accelerations the
//                              allocation achieves on +-roll and +-pitch when asked for far
//                              more at hover thrust (roll/pitch come first, eq 17 prioritized),
//                              alpha_yaw the same on +-yaw [rad/s^2], with the k in use;
//   the roll/pitch rate bound  w_max = min(w, rate_cap) with w tau + w^2 / (2 alpha_rp) =
//                              rate_brake_angle: the rate from which the vehicle can brake to
//                              rest within rate_brake_angle when its braking starts
//                              tau = rate_brake_delay late [rad/s].
//
// Building costs a few SVDs and LPs (configuration time, no heap); reading it costs nothing.
#pragma once

#include <Eigen/Core>
#include <cmath>

#include "flatrate/allocation/allocator.hpp"
#include "flatrate/allocation/effectiveness.hpp"
#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/control/math.hpp"
#include "flatrate/control/types.hpp"
#include "flatrate/status.hpp"

namespace flatrate {

/// Mass-normalized thrust with every rotor at n_max [m/s^2] (a validated geometry).
template <class Scalar>
Scalar max_thrust(const RotorGeometry<Scalar>& g) {
  Scalar thrust_max = Scalar(0);
  for (int i = 0; i < g.num_rotors; ++i) thrust_max += g.rotor(i).k_n * g.rotor(i).n_max * g.rotor(i).n_max;
  return thrust_max / g.mass;
}

/// Mass-normalized thrust with every rotor at n_min [m/s^2] (a validated geometry; 0 for
/// rotors that can stop).
template <class Scalar>
Scalar min_thrust(const RotorGeometry<Scalar>& g) {
  Scalar thrust_min = Scalar(0);
  for (int i = 0; i < g.num_rotors; ++i) thrust_min += g.rotor(i).k_n * g.rotor(i).n_min * g.rotor(i).n_min;
  return thrust_min / g.mass;
}

/// What a VehicleModel is built with besides the geometry. validate() says what is wrong.
template <class Scalar = double>
struct VehicleModelOptions {
  using Vector4 = Eigen::Matrix<Scalar, 4, 1>;
  AllocatorOptions<Scalar> allocation;  ///< the allocator's options (policy and method)
  /// Lumped parameters k = [k_wx, k_wy, k_wz, k_T] of eq (18) the allocation runs on, e.g.
  /// identified in flight (docs/identification.md); all zero (default): the geometry's own.
  /// Each > 0 when set.
  Vector4 lumped_k = Vector4::Zero();
  /// The roll/pitch rate bound w_max: the rate from which the vehicle brakes to rest within
  /// this angle at its roll/pitch authority alpha, braking rate_brake_delay late:
  /// w tau + w^2 / (2 alpha) = rate_brake_angle. A rate the rotors cannot stop in time
  /// overshoots the attitude: in 20-30 m/s gusty wind the FireFly (alpha 48 rad/s^2, 10 rad/s
  /// take 60 deg to stop) limit-cycled into the ground (docs/control.md) [rad], in (0, 2].
  Scalar rate_brake_angle = Scalar(0.25);
  /// How late the braking starts [s], in [0, 1]: the rate loop's time constant, 1 / its
  /// proportional gain (the Autopilot and the C controller set it from ControllerGains::
  /// rate_kp_xy; the default is the default gain's, 1 / 20). A rate command that reverses
  /// reaches the rotors through that lag; without it (0: the bound of w^2 = 2 alpha angle alone)
  /// the tilted hexacopter's inversion loop pitched past 80 deg in the onset of a 20-25 m/s wind
  /// and 17 of 80 such flights crashed (bench/README.md, "The rate bound's braking delay").
  Scalar rate_brake_delay = Scalar(0.05);
  /// Upper end of the rate bound [rad/s] (PositionLimits::rate_max_xy's default).
  Scalar rate_cap = Scalar(10);

  /// True when lumped_k is set (not all zero).
  bool uses_lumped() const { return lumped_k(0) > Scalar(0); }

  FLATRATE_COLD Error validate() const {
    Error e = allocation.validate();
    if (!e.ok()) return e;
    bool zero = true, positive = true;
    for (int i = 0; i < 4; ++i) {
      zero = zero && lumped_k(i) == Scalar(0);
      positive = positive && math::finite(lumped_k(i)) && lumped_k(i) > Scalar(0);
    }
    if (!zero && !positive)
      return make_error(Status::kInvalidArgument,
                        "vehicle model: lumped_k must be all zero (the geometry's) or all positive and finite");
    if (!(math::finite(rate_brake_angle) && rate_brake_angle > Scalar(0) && rate_brake_angle <= Scalar(2)))
      return make_error(Status::kInvalidArgument, "vehicle model: rate_brake_angle must be in (0, 2] rad");
    if (!(math::finite(rate_brake_delay) && rate_brake_delay >= Scalar(0) && rate_brake_delay <= Scalar(1)))
      return make_error(Status::kInvalidArgument, "vehicle model: rate_brake_delay must be in [0, 1] s");
    if (!(math::finite(rate_cap) && rate_cap > Scalar(0)))
      return make_error(Status::kInvalidArgument, "vehicle model: rate_cap must be positive and finite");
    return ok_error();
  }
};

/// A vehicle, derived once (see the file comment). Rotors: the rotor count when fixed at
/// compile time, or Eigen::Dynamic (default) for up to kMaxRotors. Copyable, no heap.
template <class Scalar = double, int Rotors = Eigen::Dynamic>
class VehicleModel {
 public:
  using Nominal = NominalEffectiveness<Scalar, Rotors>;
  static constexpr int kCapacity = Nominal::kCapacity;
  using Vector4 = Eigen::Matrix<Scalar, 4, 1>;
  using Speeds = typename Nominal::Speeds;
  using Options = VehicleModelOptions<Scalar>;

  VehicleModel() = default;

  /// Build from a geometry (validated here, the one place) and options. kInvalidArgument for
  /// a bad geometry, bad options or a rotor count that differs from a fixed Rotors;
  /// kInfeasible when no rotor set can even control thrust (a vehicle that cannot hover is
  /// built: hover_status()). On error nothing changes.
  FLATRATE_COLD Error build(const RotorGeometry<Scalar>& geometry, const Options& options = Options()) {
    Error e = options.validate();
    if (!e.ok()) return e;
    e = validate(geometry);
    if (!e.ok()) return e;
    Nominal nominal;
    e = make_nominal_effectiveness(geometry, &nominal);
    if (!e.ok()) return e;
    VehicleModel m;
    m.geometry_ = geometry;
    m.nominal_ = nominal;
    e = m.derive(options);
    if (!usable(e.status)) return e;
    *this = m;
    return ok_error();
  }

  /// The same geometry with other options (lumped parameters, rate_brake_angle, allocator
  /// options): re-derives everything that depends on them, not the geometry (not validated
  /// again). kNotAvailable before build(); kInvalidArgument for bad options (nothing changes).
  FLATRATE_COLD Error set_options(const Options& options) {
    if (!built_) return make_error(Status::kNotAvailable, "vehicle model: build() first");
    Error e = options.validate();
    if (!e.ok()) return e;
    VehicleModel m = *this;
    e = m.derive(options);
    if (!usable(e.status)) return e;
    *this = m;
    return ok_error();
  }

  /// set_options() with other lumped parameters k (eq 18; all zero: the geometry's own).
  Error set_lumped_parameters(const Vector4& k) {
    Options o = options_;
    o.lumped_k = k;
    return set_options(o);
  }

  bool built() const { return built_; }
  int num_rotors() const { return nominal_.num; }
  /// The validated geometry it was built from.
  const RotorGeometry<Scalar>& geometry() const { return geometry_; }
  const Options& options() const { return options_; }
  /// The nominal effectiveness (A, B, k of the geometry, the n^2 box).
  const Nominal& nominal() const { return nominal_; }
  /// Thrust with every rotor at n_max [m/s^2] (the outer loops' thrust limit).
  Scalar thrust_max() const { return thrust_max_; }
  /// Thrust with every rotor at n_min [m/s^2] (the least the rotors give; 0 when they can stop).
  Scalar thrust_min() const { return thrust_min_; }
  /// Rotor speeds at hover, geometry's parameters, no failure [rad/s].
  const Speeds& hover_speeds() const { return hover_speeds_; }
  /// kOk, kLimited when hover saturates the rotors (hover_saturated() says which axes), or
  /// kInfeasible when the rotors cannot hover at all (hover_speeds() is then their best).
  Status hover_status() const { return hover_status_; }
  std::uint32_t hover_saturated() const { return hover_saturated_; }
  /// The smallest roll/pitch angular acceleration the allocation achieves at hover [rad/s^2].
  Scalar roll_pitch_authority() const { return roll_pitch_authority_; }
  /// The smallest yaw angular acceleration the allocation achieves at hover [rad/s^2].
  Scalar yaw_authority() const { return yaw_authority_; }
  /// The roll/pitch rate bound w_max (VehicleModelOptions::rate_brake_angle) [rad/s].
  Scalar rate_max_xy() const { return rate_max_xy_; }

  /// The roll/pitch authority with the rotors of `failed` lost (bit i: rotor i+1) [rad/s^2]:
  /// for one rotor, found at build() as roll_pitch_authority() is (the allocation with that
  /// rotor failed asked for +-1e4 rad/s^2 on roll and pitch at hover thrust); for several, the
  /// smallest of theirs (an upper bound: losing more leaves less); 0: roll_pitch_authority().
  /// A table lookup: callable in flight (the control chain's failure handling).
  Scalar roll_pitch_authority(std::uint32_t failed) const {
    if (failed == 0u) return roll_pitch_authority_;
    Scalar alpha = roll_pitch_authority_;
    for (int i = 0; i < nominal_.num; ++i)
      if (((failed >> i) & 1u) != 0u && single_failure_authority_[i] < alpha) alpha = single_failure_authority_[i];
    return alpha;
  }
  /// The rate bound's rule at authority alpha [rad/s^2]: the rate the rotors can brake from
  /// within rate_brake_angle, starting rate_brake_delay late, at most rate_cap [rad/s].
  Scalar rate_bound(Scalar alpha) const { return brake_rate(alpha, options_); }

 private:
  // Everything after the geometry and its nominal effectiveness, for options o (validated).
  FLATRATE_COLD Error derive(const Options& o) {
    Allocator<Scalar, Rotors> allocator;
    Error e = allocator.configure(nominal_, o.allocation);
    // A vehicle that cannot hover (heavier than its rotors lift) is still a vehicle: the
    // plant flies it (and falls), hover_status() says kInfeasible; the control chain refuses it.
    if (!usable(e.status) && !allocator.cannot_hover()) return e;
    // Hover on the geometry's own parameters (what the plant flies), eq (17).
    const AllocationResult<Scalar, Rotors> hover =
        allocator.allocate(Vector4(Scalar(0), Scalar(0), Scalar(0), Scalar(kGravity)));
    if (o.uses_lumped()) {  // identified k (eq 18) instead of the geometry's
      e = allocator.set_lumped_parameters(o.lumped_k);
      if (!usable(e.status) && !allocator.cannot_hover()) return e;
    }
    // Authority: what the allocation achieves when asked for far more on one axis at hover
    // thrust (+-1e4 rad/s^2; the priority LPs scale the axis down to what the box allows).
    const Scalar alpha = authority(allocator, 0, 2);
    const Scalar alpha_yaw = authority(allocator, 2, 3);
    // Each rotor lost alone, on the same allocator (no copy: a mask's recompute derives all its
    // state from the nominal effectiveness, k and the mask).
    for (int i = 0; i < nominal_.num; ++i) {
      allocator.set_failure_mask(1u << i);
      single_failure_authority_[i] = authority(allocator, 0, 2);
    }
    options_ = o;
    thrust_max_ = max_thrust(geometry_);
    thrust_min_ = min_thrust(geometry_);
    hover_speeds_ = hover.n;
    hover_status_ = hover.status;
    hover_saturated_ = hover.saturated;
    roll_pitch_authority_ = alpha;
    yaw_authority_ = alpha_yaw;
    rate_max_xy_ = brake_rate(alpha, o);
    built_ = true;
    return ok_error();
  }

  // Rate bound: the rate the vehicle can brake from within rate_brake_angle at authority alpha
  // when braking starts tau late, the positive root of w tau + w^2 / (2 alpha) = angle:
  // w = 2 angle / (tau + sqrt(tau^2 + 2 angle / alpha)) (no cancellation; tau = 0 gives
  // sqrt(2 alpha angle)); at most rate_cap (also when nothing is left to brake with).
  FLATRATE_NOINLINE static Scalar brake_rate(Scalar alpha, const Options& o) {
    using std::sqrt;
    const Scalar tau = o.rate_brake_delay, angle = o.rate_brake_angle;
    const Scalar w = alpha > Scalar(0) ? Scalar(2) * angle / (tau + sqrt(tau * tau + Scalar(2) * angle / alpha))
                                       : o.rate_cap;
    return w < o.rate_cap ? w : o.rate_cap;
  }

  // The smallest |achieved| on +-axis for axes in [first, last), asked for 1e4 at hover thrust.
  static Scalar authority(const Allocator<Scalar, Rotors>& allocator, int first, int last) {
    Scalar alpha = Scalar(-1);
    for (int axis = first; axis < last; ++axis) {
      for (int sign = -1; sign <= 1; sign += 2) {
        Vector4 u(Scalar(0), Scalar(0), Scalar(0), Scalar(kGravity));
        u(axis) = Scalar(sign) * Scalar(1e4);
        const Scalar got = Scalar(sign) * allocator.allocate(u).achieved(axis);
        if (alpha < Scalar(0) || got < alpha) alpha = got;
      }
    }
    return alpha;
  }

  RotorGeometry<Scalar> geometry_;
  Options options_;
  Nominal nominal_;
  Scalar thrust_max_ = Scalar(0);
  Scalar thrust_min_ = Scalar(0);
  Speeds hover_speeds_ = Speeds::Zero(kCapacity);
  Status hover_status_ = Status::kNotAvailable;
  std::uint32_t hover_saturated_ = 0;
  Scalar roll_pitch_authority_ = Scalar(0);
  Scalar single_failure_authority_[kCapacity] = {};  // roll/pitch with rotor i lost
  Scalar yaw_authority_ = Scalar(0);
  Scalar rate_max_xy_ = Scalar(0);
  bool built_ = false;
};

using VehicleModelD = VehicleModel<double>;
using VehicleModelF = VehicleModel<float>;

}  // namespace flatrate
