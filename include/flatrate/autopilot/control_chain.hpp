// flatrate — the one control chain (issue 23, part 3): outer loop -> rate loop -> allocation,
// configured from a VehicleModel, the same object in every entry point (the Autopilot, the C
// ABI's flatrate_controller_*, Python's Controller, a firmware with its own estimator):
//
//   reference, state ─► OuterLoop (inversion eq 9-14 + rate loop Sec. III-C | SE(3) | cascade | INDI)
//                    ─► u_i = [w_dot; T] ─► Allocator (eq 15-17: effectiveness | method | policy)
//                    ─► rotor speeds n, achieved u_i, saturated and dropped axes, one status
//
// The vehicle's quantities come from the model (thrust limits, the roll/pitch rate bound), so a
// C++ user with their own estimator gets the Autopilot's behaviour with this alone. When the
// allocation has given yaw up (a rotor failure, the policy's hover-margin rule), the outer loop
// follows the current heading (FlatReference::follow_heading) instead of fighting for a yaw it
// cannot have. step() allocates no heap memory and calls one transcendental function (the
// inversion's atan2).
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "flatrate/allocation/allocator.hpp"
#include "flatrate/allocation/vehicle_model.hpp"
#include "flatrate/autopilot/outer_loop.hpp"
#include "flatrate/control/controller_gains.hpp"
#include "flatrate/control/math.hpp"
#include "flatrate/control/rotor_drag.hpp"
#include "flatrate/control/types.hpp"
#include "flatrate/status.hpp"

namespace flatrate {

/// "<who>: failure mask 0x.. names rotors beyond the N of the vehicle", built without the
/// printf family (set_failure_mask is reachable in flight, docs/embedded.md).
inline Error failure_mask_beyond(const char* who, std::uint32_t mask, int num) {
  Error e;
  e.status = Status::kInvalidArgument;
  e.message.append(who).append(": failure mask ").append_hex(mask).append(" names rotors beyond the ");
  e.message.append_int(num).append(" of the vehicle");
  return e;
}

/// What the chain flies with besides the vehicle model. validate() says what is wrong.
template <class Scalar = double>
struct ControlChainOptions {
  OuterLoopType outer_loop = OuterLoopType::kInversion;  ///< inversion (default), SE(3), cascade or INDI
  ControllerGains gains;                                  ///< tuned defaults of docs/flight.md
  OuterLoopSettings<Scalar> settings;                     ///< optional limits and extra gains

  /// The rate loop's lag [s]: 1 / the smaller of its roll and pitch gains, at most 1 s. The
  /// vehicle model's braking rule allows for it (VehicleModelOptions::rate_brake_delay): the
  /// Autopilot and the C controller build their model with it.
  Scalar rate_loop_delay() const {
    const Scalar kx = Scalar(gains.rate_kp_xy);
    const Scalar ky = settings.rate_kp_y >= Scalar(0) ? settings.rate_kp_y : kx;
    const Scalar k = kx < ky ? kx : ky;
    return k > Scalar(1) ? Scalar(1) / k : Scalar(1);  // also a NaN gain (refused by validate())
  }

  FLATRATE_COLD Error validate() const {
    for (int i = 0; i < ControllerGains::kCount; ++i) {
      double d = 0;
      gains.get(ControllerGains::name(i), &d);
      // checked as the controllers use it, in Scalar (a float build then needs no software
      // double comparison): a gain beyond float's range is refused as infinite there
      const Scalar v = static_cast<Scalar>(d);
      if (!(math::finite(v) && v >= Scalar(0)))
        return make_error(Status::kInvalidArgument, "control chain: gain %s must be finite and >= 0",
                          ControllerGains::name(i));
    }
    const Scalar s[3] = {settings.thrust_min, settings.thrust_max, settings.yaw_integral_gain};
    for (Scalar v : s)
      if (!(math::finite(v) && v >= Scalar(0)))
        return make_error(Status::kInvalidArgument,
                          "control chain: thrust_min, thrust_max and yaw_integral_gain must be finite and >= 0");
    if (!math::finite(settings.rate_kp_y))
      return make_error(Status::kInvalidArgument, "control chain: rate_kp_y must be finite");
    if (!(math::finite(settings.accel_filter_hz) && settings.accel_filter_hz >= Scalar(0) &&
          settings.accel_filter_hz <= Scalar(1000)))
      return make_error(Status::kInvalidArgument, "control chain: accel_filter_hz must be in [0, 1000] Hz (0: off)");
    return check_rotor_drag(settings.rotor_drag, "control chain");
  }
};

/// What one step produces. Always finite; every rotor command in [0, n_max].
template <class Scalar = double, int Rotors = Eigen::Dynamic>
struct ControlChainOutput {
  static constexpr int kCapacity = Rotors == Eigen::Dynamic ? kMaxRotors : Rotors;
  using Speeds = Eigen::Matrix<Scalar, Rotors, 1, Eigen::ColMajor, kCapacity, 1>;
  Speeds n;                               ///< rotor speed commands [rad/s] (failed rotors 0)
  RateThrustCommand<Scalar> rate_thrust;  ///< body rates and thrust (eq 13-14; baselines: 0 rates)
  VirtualInput<Scalar> u_i = VirtualInput<Scalar>::Zero();       ///< asked of the allocation
  VirtualInput<Scalar> achieved = VirtualInput<Scalar>::Zero();  ///< what the speeds produce (model)
  std::uint32_t flags = kFlagNone;        ///< ControlFlag bits of the outer and rate loops
  std::uint32_t saturated = 0;            ///< AxisBit: axes reduced by the allocation
  std::uint32_t dropped = 0;              ///< AxisBit: axes given up (failures)
  /// The one rule: kInfeasible when no rotor set can make thrust (all commands 0) or the
  /// rotors left cannot hover (the commands are their best); else the
  /// loops' error (kInvalidArgument: a safe command from a non-finite or invalid input); else
  /// the allocation's error; else kLimited when a loop or the allocation hit a limit
  /// (thrust, rate, saturation, dropped axes); else kOk. kNotAvailable when not configured.
  Status status = Status::kNotAvailable;
};

/// The control chain. Scalar float or double; Rotors the rotor count when fixed at compile
/// time, or Eigen::Dynamic (default) for up to kMaxRotors.
template <class Scalar = double, int Rotors = Eigen::Dynamic>
class ControlChain {
 public:
  using Vector4 = Eigen::Matrix<Scalar, 4, 1>;
  using Model = VehicleModel<Scalar, Rotors>;
  using Options = ControlChainOptions<Scalar>;
  using Output = ControlChainOutput<Scalar, Rotors>;

  ControlChain() = default;

  /// Configure for a built model (copied) with options: the outer loop from the gains, the
  /// model's thrust limit and rate bound, the allocation from the model's effectiveness, its
  /// allocator options and lumped parameters, no failure. Clears the loops' memory. On error
  /// nothing changes.
  FLATRATE_COLD Error configure(const Model& model, const Options& options = Options()) {
    if (!model.built()) return make_error(Status::kInvalidArgument, "control chain: the vehicle model is not built");
    Error e = options.validate();
    if (!e.ok()) return e;
    OuterLoop<Scalar> outer;
    e = outer.configure(options.outer_loop, model, options.gains, options.settings);
    if (!e.ok()) return e;
    Allocator<Scalar, Rotors> allocator;
    e = allocator.configure(model.nominal(), model.options().allocation);
    if (!usable(e.status)) return e;
    if (model.options().uses_lumped()) {
      e = allocator.set_lumped_parameters(model.options().lumped_k);
      if (!usable(e.status)) return e;
    }
    model_ = model;
    options_ = options;
    outer_ = outer;
    allocator_ = allocator;
    configured_ = true;
    return ok_error();
  }

  bool configured() const { return configured_; }
  const Model& model() const { return model_; }
  const Options& options() const { return options_; }
  const OuterLoop<Scalar>& outer_loop() const { return outer_; }
  const Allocator<Scalar, Rotors>& allocator() const { return allocator_; }
  /// The roll/pitch rate bound of the inversion loop in use [rad/s]: the model's, or after a
  /// rotor failure the braking rule's for the rotors left (the model's for another outer loop).
  Scalar rate_limit_xy() const {
    return outer_.type() == OuterLoopType::kInversion ? outer_.rate_max_xy() : model_.rate_max_xy();
  }
  /// The inversion loop's bandwidth scale in use: 1, or after a rotor failure
  /// sqrt(alpha_left / alpha) (at least 1/4) of the roll/pitch authorities (1 for another loop).
  Scalar bandwidth_scale() const { return outer_.bandwidth_scale(); }
  /// The smallest roll/pitch angular acceleration the allocation achieves at hover [rad/s^2].
  Scalar roll_pitch_authority() const { return model_.roll_pitch_authority(); }

  /// Clear the loops' memory (integrators); the failure mask and parameters stay.
  void reset() { outer_.reset(); }

  /// Rotors known to have failed (bit i: rotor i+1); 0 clears. kInvalidArgument (nothing
  /// changes) for bits beyond the vehicle's rotors; kLimited when axes were given up (the
  /// message says why); kInfeasible when no rotor set is left that can make thrust, or the
  /// rotors left cannot hover (the mask is in use all the same).
  Error set_failure_mask(std::uint32_t mask) {
    if (!configured_) return error_text(Status::kNotAvailable, "control chain: configure() first");
    const int num = model_.num_rotors();
    const std::uint32_t valid = num >= 32 ? ~0u : ((1u << num) - 1u);
    if ((mask & ~valid) != 0u)
      return failure_mask_beyond("control chain", mask, num);
    set_failure_mask_status(mask);
    return allocator_.configuration_status();
  }
  /// set_failure_mask() for a mask known to name only the vehicle's rotors, with its status
  /// only (the message in allocator().configuration_status()): no error object on the stack,
  /// for a failure found in flight (Autopilot::on_rotor_speeds).
  Status set_failure_mask_status(std::uint32_t mask) {
    if (!configured_) return Status::kNotAvailable;
    const Status st = allocator_.set_failure_mask_status(mask);
    fit_outer_loop_to_rotors(model_, allocator_, &outer_);
    return st;
  }

  /// Run on lumped parameters k = [k_wx, k_wy, k_wz, k_T] (eq 18, each > 0), e.g. identified
  /// in flight: the model re-derives its authority and rate bound for them (the outer loop
  /// takes the new bound, keeping its memory), the allocation runs on B = diag(k) A. The
  /// failure mask stays. On error nothing changes.
  Error set_lumped_parameters(const Vector4& k) {
    if (!configured_) return make_error(Status::kNotAvailable, "control chain: configure() first");
    if (!detail::all_finite(k) || (k.array() <= Scalar(0)).any())
      return make_error(Status::kInvalidArgument, "control chain: lumped parameters must be positive and finite");
    return change_parameters(k);
  }

  /// Back to the geometry's own parameters (as set_lumped_parameters otherwise).
  Error use_geometry_parameters() {
    if (!configured_) return make_error(Status::kNotAvailable, "control chain: configure() first");
    return change_parameters(Vector4::Zero());
  }

  /// Measured rotor speeds n [rad/s] (num of them, the vehicle's count): with the INDI outer
  /// loop (and OuterLoopSettings::indi_measured_rotors) the virtual input they make,
  /// effectiveness() n^2, is its rotors' side at the next step instead of its motor model.
  /// Ignored by the other outer loops, and for a wrong count or a non-finite or negative speed.
  void observe_rotor_speeds(const Scalar* n, int num) {
#if FLATRATE_BASELINES
    if (!configured_ || n == nullptr || num != model_.num_rotors() || !outer_.wants_rotor_output()) return;
    Eigen::Matrix<Scalar, Rotors, 1, Eigen::ColMajor, Output::kCapacity, 1> n2(num);
    for (int i = 0; i < num; ++i) {
      if (!(math::finite(n[i]) && n[i] >= Scalar(0))) return;
      n2(i) = n[i] * n[i];
    }
    outer_.observe_rotor_output(allocator_.effectiveness() * n2);
#else
    (void)n;
    (void)num;
#endif
  }

  /// One step: reference and state estimate to rotor speeds. dt [s] since the last step (the
  /// integrators; <= 0 or >= 1 freezes them). No heap, one transcendental call (inversion).
  Output step(const FlatReference<Scalar>& reference, const VehicleState<Scalar>& state, Scalar dt) {
    if (!configured_) {
      Output out;
      out.n.setZero(Rotors == Eigen::Dynamic ? 0 : Output::kCapacity);
      out.flags = kFlagNotConfigured;
      out.rate_thrust.status = Status::kNotAvailable;
      out.rate_thrust.flags = kFlagNotConfigured;
      return out;
    }
    // Yaw given up by the allocation: follow the current heading (no yaw error to fight for).
    const OuterLoopOutput<Scalar> c = (allocator_.dropped_axes() & kAxisYaw) != 0u && !reference.follow_heading
                                          ? update_following_heading(reference, state, dt)
                                          : outer_.update(reference, state, dt);
    const AllocationResult<Scalar, Rotors> a = allocator_.allocate(c.virtual_input.u_i);
    outer_.observe_applied(a.achieved);  // INDI's motor model (the other loops ignore it)
    // The one rule for the status (ControlChainOutput::status).
    Status st = c.virtual_input.status;
    if (a.status == Status::kInfeasible) {
      st = Status::kInfeasible;
    } else if (usable(st)) {
      st = !usable(a.status) ? a.status
                             : (st == Status::kLimited || a.status == Status::kLimited ? Status::kLimited : Status::kOk);
    }
    Output out{a.n,       c.rate_thrust, c.virtual_input.u_i, a.achieved, c.virtual_input.flags | c.rate_thrust.flags,
               a.saturated, a.dropped,   st};
    // kInfeasible: no thrust left (the allocation's n is 0) or no hover left (its n is the best
    // the rotors left can do, a fall as controlled as they allow: not cut)
    return out;
  }

 private:
  // The outer loop on the reference with follow_heading set (yaw given up by the allocation).
  OuterLoopOutput<Scalar> update_following_heading(const FlatReference<Scalar>& reference,
                                                   const VehicleState<Scalar>& state, Scalar dt) {
    FlatReference<Scalar> followed = reference;
    followed.follow_heading = true;
    return outer_.update(followed, state, dt);
  }

  // The inversion loop for the rotors in use: with all of them, the model's rate bound and the
  // configured bandwidths; after a failure, the braking rule's rate bound at the roll/pitch
  // authority the rotors left have, and the acceleration and jerk channels' bandwidths scaled
  // by sqrt(alpha_left / alpha) (at least 1/4): attitude demands the rotors left can follow,
  // with room for yaw where it is kept (the tilted hexacopter), and no saturation into a crash
  // in strong wind where the vehicle spins with yaw given up (the FireFly). INDI's loops follow
  // the same rule (squared where yaw is kept): with its configured gains it crashed 193 of 205
  // random rotor losses on the tilted hexacopter in issue 27's campaign (docs/comparison.md).
  // With the intact vehicle's bandwidth the tilted hexacopter minus a rotor (its yaw authority
  // 0.76 of 14.3 rad/s^2 at hover) saturated into a yaw spin and crashed in 27 % of random
  // losses (bench/README.md, "A rotor lost at a random time").
  static void fit_outer_loop_to_rotors(const Model& model, const Allocator<Scalar, Rotors>& allocator,
                                       OuterLoop<Scalar>* outer) {
    if (outer->type() != OuterLoopType::kInversion && outer->type() != OuterLoopType::kIndi) return;
    if (allocator.failure_mask() == 0u) {
      outer->adapt_inversion(model.rate_max_xy(), Scalar(1));
      return;
    }
    using std::sqrt;
    const Scalar alpha = model.roll_pitch_authority(allocator.failure_mask()), alpha0 = model.roll_pitch_authority();
    const Scalar ratio = alpha > Scalar(0) && alpha0 > Scalar(0) ? alpha / alpha0 : Scalar(0);
    const Scalar scale = ratio >= Scalar(1) ? Scalar(1) : (ratio > Scalar(1) / Scalar(16) ? sqrt(ratio) : Scalar(0.25));
    // INDI where yaw is kept (the tilted hexacopter): by the square of it (the ratio itself, at
    // least 1/16). In 15-25 m/s its loops at sqrt(ratio) crashed 37 of 105 rotor losses on the
    // tilted hexacopter, 9 at the ratio (bench/README.md, "INDI after a rotor loss in strong
    // wind"); where yaw is given up (the FireFly) sqrt(ratio) lost none of 218 in 0-25 m/s.
    const bool square = outer->type() == OuterLoopType::kIndi && (allocator.dropped_axes() & kAxisYaw) == 0u;
    outer->adapt_inversion(model.rate_bound(alpha), square ? scale * scale : scale);
  }

  Error change_parameters(const Vector4& k) {
    Model model = model_;
    Error e = model.set_lumped_parameters(k);
    if (!e.ok()) return e;
    Allocator<Scalar, Rotors> allocator = allocator_;
    e = model.options().uses_lumped() ? allocator.set_lumped_parameters(k) : allocator.use_geometry_parameters();
    if (!usable(e.status)) return e;
    OuterLoop<Scalar> outer = outer_;
    fit_outer_loop_to_rotors(model, allocator, &outer);
    model_ = model;
    allocator_ = allocator;
    outer_ = outer;
    return e;
  }

  Model model_;
  Options options_;
  OuterLoop<Scalar> outer_;
  Allocator<Scalar, Rotors> allocator_;
  bool configured_ = false;
};

using ControlChainD = ControlChain<double>;
using ControlChainF = ControlChain<float>;

}  // namespace flatrate
