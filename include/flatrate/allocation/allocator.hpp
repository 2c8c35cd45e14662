// flatrate — control allocation: rotor speeds from u_i = [w_dot; T] (paper eq 17,
// DESIGN.md 4.3; derivation and saturation strategy in docs/allocation.md).
//
//   n^2 = A^+ K^-1 I u_i   (eq 17)  ==  B^+ u_i with B = diag(k) A, the effectiveness
//
// The Allocator composes the three parts of the allocation (as PX4's control_allocation):
//   effectiveness.hpp      the effectiveness B, a pure function of the vehicle, the lumped
//                          parameters and the failure mask;
//   allocation_method.hpp  the method: the pseudo-inverse by SVD with a rank and condition
//                          check, and the desaturation by small LPs with a least-squares
//                          tie-break (detail/lp.hpp, detail/box_least_squares.hpp);
//   allocation_policy.hpp  the policy: which axes to give up after a failure (rank,
//                          condition, the hover margin rule) and in which order at
//                          saturation (roll/pitch, then thrust, then yaw).
// The pseudo-inverse is computed once per configuration (geometry, lumped parameters,
// failure mask); allocate() is a matrix-vector product and a square root per rotor when it
// fits, the method's desaturation (at most seven tiny LPs on the stack) when it does not.
// No heap, no transcendental call on either path. Every n^2 stays in [n_min^2, n_max^2]
// (never negative); the achieved u_i and the saturated and dropped axes are reported.
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "flatrate/allocation/allocation_method.hpp"
#include "flatrate/allocation/allocation_policy.hpp"
#include "flatrate/allocation/effectiveness.hpp"
#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/control/math.hpp"
#include "flatrate/control/types.hpp"
#include "flatrate/status.hpp"

namespace flatrate {

/// Result of one allocation. `n` has one entry per rotor of the geometry [rad/s]; failed
/// rotors get 0.
template <class Scalar = double, int Rotors = Eigen::Dynamic>
struct AllocationResult {
  static constexpr int kCapacity = Rotors == Eigen::Dynamic ? kMaxRotors : Rotors;
  using Speeds = Eigen::Matrix<Scalar, Rotors, 1, Eigen::ColMajor, kCapacity, 1>;
  Speeds n;                                   ///< rotor speed commands [rad/s]
  VirtualInput<Scalar> achieved = VirtualInput<Scalar>::Zero();  ///< u_i the speeds produce (model)
  std::uint32_t saturated = 0;                ///< AxisBit: axes reduced by saturation
  std::uint32_t dropped = 0;                  ///< AxisBit: axes given up (failures: rank, condition, hover margin)
  /// Saturated path only: true when the least-squares tie-break converged (the speeds are
  /// the point closest to B^+ u_i); false when it did not (or is switched off): the LP
  /// vertex, which produces the same u_i. False on the fast path (B^+ u_i fits the box);
  /// the slow path can end with nothing saturated (the null space sufficed).
  bool tie_break = false;
  Status status = Status::kOk;  ///< kOk; kLimited (saturated/dropped); kInvalidArgument (non-finite
                                ///< u_i, treated as 0); kNotAvailable (not configured); kInfeasible
                                ///< (no thrust: n = 0; or hover impossible: n as well as it can)
};

/// The allocator of eq (17). Rotors is the number of rotors when fixed at compile time
/// (faster), or Eigen::Dynamic (default) for up to kMaxRotors at run time.
template <class Scalar = double, int Rotors = Eigen::Dynamic>
class Allocator {
 public:
  static constexpr int kCapacity = Rotors == Eigen::Dynamic ? kMaxRotors : Rotors;
  using Vector4 = Eigen::Matrix<Scalar, 4, 1>;
  using Matrix = Eigen::Matrix<Scalar, 4, Rotors, Eigen::ColMajor, 4, kCapacity>;
  using Inverse = Eigen::Matrix<Scalar, Rotors, 4, Eigen::ColMajor, kCapacity, 4>;
  using Result = AllocationResult<Scalar, Rotors>;
  using Options = AllocatorOptions<Scalar>;

  Allocator() = default;

  /// Configure from a geometry (validated here), running on the geometry's own parameters
  /// (B = diag(J^-1, 1/m) W, exact for any inertia). kInfeasible when no rotor set of
  /// the geometry can even control thrust, or the rotors cannot hover (hover_margin() < 0:
  /// the configuration stays, allocate() does its best and says kInfeasible); kInvalidArgument for a bad geometry or a
  /// rotor count that differs from a fixed Rotors.
  FLATRATE_COLD Error set_geometry(const RotorGeometry<Scalar>& g, const Options& options = Options()) {
    Error e = validate(g);
    if (!e.ok()) return e;
    NominalEffectiveness<Scalar, Rotors> nominal;
    e = make_nominal_effectiveness(g, &nominal);
    if (!e.ok()) return e;
    return configure(nominal, options);
  }

  /// Configure from the nominal effectiveness of a validated geometry (what a VehicleModel
  /// holds: the geometry is not validated again), on the geometry's own parameters.
  /// kInvalidArgument for bad options; kInfeasible as set_geometry.
  FLATRATE_COLD Error configure(const NominalEffectiveness<Scalar, Rotors>& nominal, const Options& options = Options()) {
    Error e = options.validate();
    if (!e.ok()) return e;
    options_ = options;
    num_ = nominal.num;
    nominal_ = nominal;
    use_lumped_ = false;
    k_ = nominal.k_geometry;
    failed_ = 0;
    configured_ = true;
    recompute();
    return configuration_;
  }

  /// Run on lumped parameters k = [k_wx, k_wy, k_wz, k_T] (eq 18), e.g. estimated in
  /// flight: B = diag(k) A, inertia taken as diagonal as in the paper. Each k > 0.
  Error set_lumped_parameters(const Vector4& k) {
    if (!configured_) return make_error(Status::kNotAvailable, "allocator: set a geometry first");
    if (!detail::all_finite(k) || (k.array() <= Scalar(0)).any())
      return make_error(Status::kInvalidArgument, "allocator: lumped parameters must be positive and finite");
    k_ = k;
    use_lumped_ = true;
    recompute();
    return configuration_;
  }

  /// Back to the geometry's own parameters.
  Error use_geometry_parameters() {
    if (!configured_) return make_error(Status::kNotAvailable, "allocator: set a geometry first");
    use_lumped_ = false;
    k_ = nominal_.k_geometry;
    recompute();
    return configuration_;
  }

  /// Mark rotors as failed: bit i set = rotor i+1 removed (any subset). Recomputes the
  /// effectiveness, the pseudo-inverse, the dropped axes and the hover margin (the policy:
  /// yaw is dropped when it leaves less than AllocatorOptions::min_hover_margin, see there).
  /// kLimited when axes had to be dropped (the message says why), kInfeasible when not even
  /// thrust is left or the rotors left cannot hover (the mask is in use all the same, and
  /// allocate() does its best). No heap; an SVD per candidate axis set and up to three small LPs (~90k
  /// instructions for the FireFly), so callable in flight when a failure is detected.
  Error set_failure_mask(std::uint32_t failed) {
    if (!configured_) return error_text(Status::kNotAvailable, "allocator: set a geometry first");
    set_failure_mask_status(failed);
    return configuration_;
  }
  /// set_failure_mask() with its status only (the message stays in configuration_status()):
  /// no error object on the caller's stack, for a failure found in flight.
  Status set_failure_mask_status(std::uint32_t failed) {
    if (!configured_) return Status::kNotAvailable;
    failed_ = failed & ((num_ >= 32 ? 0u : (1u << num_)) - 1u);
    recompute();
    return configuration_.status;
  }

  bool configured() const { return configured_; }
  int num_rotors() const { return num_; }
  std::uint32_t failure_mask() const { return failed_; }
  std::uint32_t dropped_axes() const { return dropped_; }
  /// The lumped parameters in use (eq 18).
  const Vector4& lumped() const { return k_; }
  /// The effectiveness in use: u_i = effectiveness() n^2 (failed rotors' columns zero).
  const Matrix& effectiveness() const { return eff_.B; }
  /// The whole effectiveness in use (B, An, the box, the LP scales; effectiveness.hpp).
  const Effectiveness<Scalar, Rotors>& effectiveness_in_use() const { return eff_; }
  /// The pseudo-inverse in use: n^2 = pseudo_inverse() u_i before saturation.
  const Inverse& pseudo_inverse() const { return P_; }
  /// Condition number of the dimensionless matrix of the axes kept.
  Scalar condition() const { return condition_; }
  /// Hover margin (AllocatorOptions::min_hover_margin) of the axes kept, in [-1, 0.5]:
  /// the best any allocation of hover with those axes can do; -1 also when even one full
  /// range beyond the limits is not enough (or the rows cannot give the hover thrust).
  Scalar hover_margin() const { return hover_margin_; }
  /// True when the axes kept cannot hold hover within the rotors' range (hover_margin() < 0):
  /// the configuration calls said kInfeasible, and allocate() does its best and says so too.
  bool cannot_hover() const { return cannot_hover_; }
  /// Hover margin with zero yaw moment held (all four axes), computed whatever is kept.
  Scalar hover_margin_zero_yaw() const { return hover_margin_yaw_; }
  /// True when yaw was given up for the hover margin (not for rank or condition).
  bool yaw_dropped_for_hover() const { return yaw_dropped_for_hover_; }
  /// The outcome of the last configuration call (set_geometry, set_failure_mask, ...),
  /// with its message: why axes were dropped.
  const Error& configuration_status() const { return configuration_; }

  /// Rotor speeds for u_i = [w_dot [rad/s^2]; T [m/s^2]]. No heap, no transcendental call.
  Result allocate(const Vector4& u_in) const {
    Result res;
    const int n = Rotors == Eigen::Dynamic ? num_ : Rotors;  // a constant when fixed
    if (!configured_) {
      res.n.setZero(n);
      res.status = Status::kNotAvailable;
      res.dropped = kAxesAll;
      return res;
    }
    res.n.resize(n);
    Vector4 u = u_in;
    bool bad_input = false;
    if (FLATRATE_UNLIKELY(!detail::all_finite_of<Scalar>(u))) {
      for (int a = 0; a < 4; ++a)
        if (!math::finite(u(a))) u(a) = Scalar(0);
      bad_input = true;
    }
    // n^2 = B^+ u_i (eq 17): Eigen's lazy product runs down P's columns in packets, each entry
    // summed left to right as P(i, 0) u_0 + ... + P(i, 3) u_3.
    Eigen::Matrix<Scalar, Rotors, 1, Eigen::ColMajor, kCapacity, 1> n2v;
    n2v.noalias() = P_.lazyProduct(u);
    Scalar* const n2 = n2v.data();
    bool fits = true;
    for_each_rotor(n, [&](int i) { fits &= (n2[i] >= eff_.lo(i)) & (n2[i] <= eff_.hi(i)); });
    std::uint32_t saturated = 0;
    if (!fits && !infeasible_)  // the method's slow path, in the policy's order
      saturated = allocation::Desaturation<Scalar, Rotors>::run(eff_, P_, kAxesAll & ~dropped_, kSaturationPriority,
                                                                 options_.least_squares_tie_break, u, n2,
                                                                 &res.tie_break);
    if (!fits && infeasible_)
      for (int i = 0; i < n; ++i) n2[i] = Scalar(0);
    for_each_rotor(n, [&](int i) { res.n(i) = math::safe_sqrt(n2[i]); });
    // achieved u_i = B n^2 (eq 18 with the parameters in use). Unsaturated with all four
    // axes kept, B B^+ = I (full row rank), so it is u_i itself up to round-off.
    if (fits && dropped_ == 0u) {
      res.achieved = u;
    } else {
      Vector4 achieved = Vector4::Zero();
      for (int i = 0; i < n; ++i) achieved += eff_.B.col(i) * n2[i];
      res.achieved = achieved;
    }
    res.saturated = saturated;
    res.dropped = dropped_;
    if (bad_input)
      res.status = Status::kInvalidArgument;
    else if (infeasible_ || cannot_hover_)  // no thrust, or not enough to hover: best effort
      res.status = Status::kInfeasible;
    else
      res.status = (saturated | dropped_) != 0u ? Status::kLimited : Status::kOk;
    return res;
  }

  // The hot loops over the rotors: unrolled for a fixed count (the loop overhead was a tenth
  // of the control step); a run-time count stays a loop (unrolled to 16 trips, allocate() was
  // 3.2 KB of code on a Cortex-M4F, 0.8 KB as a loop; docs/embedded.md).
  template <class F>
  static void for_each_rotor(int n, F&& f) {
    if constexpr (Rotors != Eigen::Dynamic) {
      (void)n;
      FLATRATE_UNROLL
      for (int i = 0; i < Rotors; ++i) f(i);
    } else {
      for (int i = 0; i < n; ++i) f(i);
    }
  }

  // The effectiveness for the current k and mask, then the policy's axis choice.
  FLATRATE_COLD void recompute() {
    eff_ = make_effectiveness(nominal_, k_, use_lumped_, failed_);
    const AxisChoice<Scalar, Rotors> c = choose_axes(eff_, options_);
    P_ = c.P;
    dropped_ = c.dropped;
    infeasible_ = c.infeasible;
    cannot_hover_ = c.cannot_hover;
    condition_ = c.condition;
    hover_margin_ = c.hover_margin;
    hover_margin_yaw_ = c.hover_margin_zero_yaw;
    yaw_dropped_for_hover_ = c.yaw_dropped_for_hover;
    configuration_ = c.status;
  }

  Options options_;
  int num_ = 0;
  bool configured_ = false;
  bool use_lumped_ = false;
  bool infeasible_ = false;
  bool cannot_hover_ = false;  // the axes kept cannot hold hover within the rotors' range
  std::uint32_t failed_ = 0;
  std::uint32_t dropped_ = kAxesAll;
  NominalEffectiveness<Scalar, Rotors> nominal_;
  Effectiveness<Scalar, Rotors> eff_;  // in use (failed columns zero)
  Inverse P_;                          // B^+ of the kept axes, dropped axes' columns zero
  Vector4 k_ = Vector4::Ones();
  Scalar condition_ = Scalar(0);
  Scalar hover_margin_ = Scalar(-1);      // of the axes kept
  Scalar hover_margin_yaw_ = Scalar(-1);  // with zero yaw moment held
  bool yaw_dropped_for_hover_ = false;
  Error configuration_ = make_error(Status::kNotAvailable, "allocator: no geometry");
};


using AllocatorD = Allocator<double>;
using AllocatorF = Allocator<float>;

}  // namespace flatrate
