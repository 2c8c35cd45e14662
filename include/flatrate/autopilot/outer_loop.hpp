// flatrate — the outer loops behind one interface (issue 9): reference and state estimate in,
// the allocation's virtual input u_i = [w_dot; T] out.
//
//   kInversion (default): the paper's inversion controller (eq 9-14) and the P rate loop
//                         (Sec. III-C) -> u_i;
//   kSe3:                 geometric tracking on SE(3) (Lee, Leok, McClamroch 2010) -> u_i;
//   kCascade:             cascaded position -> attitude -> rate PID -> u_i;
//   kIndi:                flatness-based reference with incremental nonlinear dynamic inversion
//                         on the specific force and the angular acceleration (Tal & Karaman
//                         2018/2021) -> u_i, fed back what the rotors make (observe_applied,
//                         observe_rotor_output).
//
// All four are held by value (no heap, no virtual call); the type is chosen at configure()
// time and update() dispatches in this one place. Gains come from ControllerGains, the one
// source of the tuned defaults (control/controller_gains.hpp).
//
// FLATRATE_BASELINES (default 1): 0 builds the inversion controller alone, for firmware that
// flies only it (docs/embedded.md): SE(3), the cascade and INDI are then neither compiled nor held,
// and configure() refuses them with kNotAvailable.
#pragma once

#ifndef FLATRATE_BASELINES
#define FLATRATE_BASELINES 1
#endif

#include <Eigen/Core>
#include <cstdint>

#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/allocation/vehicle_model.hpp"
#if FLATRATE_BASELINES
#include "flatrate/baselines/cascaded_controller.hpp"
#include "flatrate/baselines/indi_controller.hpp"
#include "flatrate/baselines/se3_controller.hpp"
#endif
#include "flatrate/control/controller_gains.hpp"
#include "flatrate/control/low_pass.hpp"
#include "flatrate/control/position_controller.hpp"
#include "flatrate/control/rate_controller.hpp"
#include "flatrate/control/types.hpp"
#include "flatrate/status.hpp"

namespace flatrate {

/// Which outer loop flies the vehicle.
enum class OuterLoopType : int {
  kInversion = 0,  ///< the paper's inversion-based direct rate controller (eq 9-14) + P rate loop
  kSe3 = 1,        ///< geometric tracking on SE(3), Lee, Leok, McClamroch, CDC 2010
  kCascade = 2,    ///< cascaded position -> attitude -> rate PID (the usual alternative)
  kIndi = 3,       ///< flatness-based INDI, Tal & Karaman 2018/2021 (baselines/indi_controller.hpp)
};

/// "inversion", "se3", "cascade" or "indi" (static storage; "unknown" otherwise).
inline const char* outer_loop_name(OuterLoopType t) {
  switch (t) {
    case OuterLoopType::kInversion: return "inversion";
    case OuterLoopType::kSe3: return "se3";
    case OuterLoopType::kCascade: return "cascade";
    case OuterLoopType::kIndi: return "indi";
  }
  return "unknown";
}

/// Parse "inversion", "se3", "cascade" or "indi"; false for anything else (*t unchanged).
inline bool parse_outer_loop(const char* name, OuterLoopType* t) {
  if (name == nullptr) return false;
  for (OuterLoopType c :
       {OuterLoopType::kInversion, OuterLoopType::kSe3, OuterLoopType::kCascade, OuterLoopType::kIndi})
    if (std::strcmp(name, outer_loop_name(c)) == 0) {
      *t = c;
      return true;
    }
  return false;
}

/// What one outer-loop step produces.
template <class Scalar = double>
struct OuterLoopOutput {
  /// Body-rate and thrust command (eq 13-14) for the inversion; the baselines end in u_i
  /// directly and report zero rates and their thrust row here.
  RateThrustCommand<Scalar> rate_thrust;
  VirtualCommand<Scalar> virtual_input;  ///< u_i = [w_dot; T] for the allocation (eq 15)
};

/// Optional settings of the outer loops beyond ControllerGains (the C ABI's controller options
/// map onto them; the Autopilot leaves them at their defaults).
template <class Scalar = double>
struct OuterLoopSettings {
  Scalar thrust_min = Scalar(0);  ///< lowest thrust command [m/s^2]; 0: each controller's default (0.5)
  Scalar thrust_max = Scalar(0);  ///< highest thrust command [m/s^2]; 0: the vehicle's (all rotors at n_max)
  Scalar yaw_integral_gain = Scalar(0);  ///< inversion: yaw I gain [1/s^2] (PositionGains::k_yaw_i)
  /// inversion: the rate loop's pitch gain [1/s]; negative: ControllerGains::rate_kp_xy (roll and
  /// pitch the same)
  Scalar rate_kp_y = Scalar(-1);
  /// INDI: its rotors' side corrected towards measured rotor speeds where the vehicle reports
  /// them (ControlChain::observe_rotor_speeds). false (default): the motor model of the achieved
  /// command alone; quantized readings (the FireFly's 5.3 rad/s steps, eq 19) in the thrust
  /// increment limit-cycle the height (bench/README.md, "INDI").
  bool indi_measured_rotors = false;
  /// inversion: the measured acceleration it feeds back (eq 11's e_a) through a second-order
  /// Butterworth low-pass at this cutoff [Hz], in (0, 1000]; 0: unfiltered. Rotor vibration on
  /// the accelerometer (issue 26 part 3) otherwise reaches the jerk channel's body-rate commands.
  Scalar accel_filter_hz = Scalar(0);
  /// Every outer loop: the linear rotor drag D = diag(d_x, d_y, d_z) [1/s] fed forward
  /// (Faessler et al. 2018, control/rotor_drag.hpp; flatrate-identify's `drag`), each in
  /// [0, 100]; 0 (default): none, the step bit for bit the one without it.
  Eigen::Matrix<Scalar, 3, 1> rotor_drag = Eigen::Matrix<Scalar, 3, 1>::Zero();
};

/// The four outer loops behind one interface.
template <class Scalar = double>
class OuterLoop {
 public:
  using Reference = FlatReference<Scalar>;
  using State = VehicleState<Scalar>;
  using Output = OuterLoopOutput<Scalar>;

  /// Configure for a vehicle model: the gains of `type` from `gains`, thrust limited to what all
  /// rotors at n_max give (VehicleModel::thrust_max), the inversion loop's roll/pitch rates to
  /// the model's braking bound (VehicleModel::rate_max_xy): the Autopilot's behaviour for a
  /// caller with their own estimator. kInvalidArgument for an unbuilt model or bad gains
  /// (nothing changes).
  template <int Rotors>
  FLATRATE_COLD Error configure(OuterLoopType type, const VehicleModel<Scalar, Rotors>& model, const ControllerGains& gains,
                  const OuterLoopSettings<Scalar>& settings = OuterLoopSettings<Scalar>()) {
    if (!model.built()) return make_error(Status::kInvalidArgument, "outer loop: the vehicle model is not built");
    return configure_parts(type, model.geometry().inertia, model.thrust_max(), model.rate_max_xy(),
                           motor_time_constant(model.geometry()), gains, settings);
  }

  /// Configure for a geometry (validated here) without a model: as above, but the roll/pitch
  /// rates bounded by rate_max_xy [rad/s] as given (default PositionLimits::rate_max_xy, not
  /// the braking bound; prefer the model overload). kInvalidArgument for a bad geometry, gains
  /// or rate bound (nothing changes).
  FLATRATE_COLD Error configure(OuterLoopType type, const RotorGeometry<Scalar>& geometry, const ControllerGains& gains,
                  Scalar rate_max_xy = PositionLimits<Scalar>().rate_max_xy) {
    Error e = validate(geometry);
    if (!e.ok()) return e;
    return configure_parts(type, geometry.inertia, max_thrust(geometry), rate_max_xy, motor_time_constant(geometry),
                           gains, OuterLoopSettings<Scalar>());
  }

  /// The mean of the rotors' spin-up and spin-down time constants [s] (INDI's motor model).
  static Scalar motor_time_constant(const RotorGeometry<Scalar>& geometry) {
    Scalar sum(0);
    for (int i = 0; i < geometry.num_rotors; ++i) sum += geometry.rotor(i).tau_up + geometry.rotor(i).tau_down;
    return geometry.num_rotors > 0 ? sum / Scalar(2 * geometry.num_rotors) : Scalar(0);
  }

  /// What the allocation achieved with the last command, u = [w_dot; T] (INDI's motor model;
  /// the other outer loops ignore it).
  void observe_applied(const VirtualInput<Scalar>& u) {
#if FLATRATE_BASELINES
    if (type_ == OuterLoopType::kIndi) indi_.observe_applied(u);
#else
    (void)u;
#endif
  }
  /// The virtual input of measured rotor speeds (INDI with indi_measured_rotors; the other
  /// outer loops ignore it).
  void observe_rotor_output(const VirtualInput<Scalar>& u) {
#if FLATRATE_BASELINES
    if (type_ == OuterLoopType::kIndi && measured_rotors_) indi_.observe_rotor_output(u);
#else
    (void)u;
#endif
  }
  /// True when the outer loop reads measured rotor speeds (INDI with indi_measured_rotors).
  bool wants_rotor_output() const {
#if FLATRATE_BASELINES
    return configured_ && type_ == OuterLoopType::kIndi && measured_rotors_;
#else
    return false;
#endif
  }
#if FLATRATE_BASELINES
  /// The INDI controller (its filters and what it estimated); meaningful with kIndi.
  const baselines::IndiController<Scalar>& indi() const { return indi_; }
#endif

  /// After a rotor failure (the control chain): the inversion loop's roll/pitch rate bound
  /// [rad/s], and its acceleration and jerk channel bandwidths (ControllerGains::accel_omega,
  /// jerk_omega) scaled by `scale` in (0, 1] (1: the configured gains again), keeping its
  /// memory. With pole placement each gain is a power of omega (gain_design.hpp): k_p_a, k_v_a
  /// scale by s^2, s; k_p_j, k_v_j, k_a_j by s^3, s^2, s; k_a_a, the integral and yaw gains
  /// stay. A bound not positive and finite or a scale outside (0, 1] leaves that one as it is.
  /// INDI by the same rule on its loops (attitude and rate gains by s, k_p by s^2, k_v by s,
  /// its rate bound); SE(3) and the cascade are left alone. Float arithmetic, no message formatted: callable in
  /// flight (on_rotor_speeds).
  void adapt_inversion(Scalar rate_max_xy, Scalar scale) {
#if FLATRATE_BASELINES
    if (configured_ && type_ == OuterLoopType::kIndi) {  // INDI: the same rule on its own loops
      if (scale > Scalar(0) && scale <= Scalar(1)) {
        baselines::IndiGains<Scalar> g = indi_gains0_;
        g.k_p *= scale * scale;
        g.k_v *= scale;
        g.k_att *= scale;
        g.k_att_z *= scale;
        g.k_rate *= scale;
        g.k_rate_z *= scale;
        if (rate_max_xy > Scalar(0) && math::finite(rate_max_xy)) g.rate_max_xy = rate_max_xy;
        indi_.set_gains_checked(g);  // scaled copies of the checked gains
        bandwidth_scale_ = scale;
      }
      return;
    }
#endif
    if (!configured_ || type_ != OuterLoopType::kInversion) return;
    if (rate_max_xy > Scalar(0) && math::finite(rate_max_xy)) inversion_.set_rate_max_xy_checked(rate_max_xy);
    if (scale > Scalar(0) && scale <= Scalar(1)) {
      inversion_.set_gains_checked(scaled_gains(scale));  // scaled copies of the checked gains
      bandwidth_scale_ = scale;
    }
  }
  /// The inversion loop's bandwidth scale in use (1 as configured).
  Scalar bandwidth_scale() const { return bandwidth_scale_; }
  /// The inversion loop's roll/pitch rate bound in use [rad/s].
  Scalar rate_max_xy() const { return inversion_.limits().rate_max_xy; }

  /// A new roll/pitch rate bound for the inversion loop [rad/s] (> 0), keeping its memory.
  Error set_rate_max_xy(Scalar rate_max_xy) {
    if (!configured_) return make_error(Status::kNotAvailable, "outer loop: configure() first");
    PositionLimits<Scalar> pl = inversion_.limits();
    pl.rate_max_xy = rate_max_xy;
    return inversion_.set_limits(pl);
  }

 private:
  // The configured inversion gains with both channels' bandwidths scaled by s in (0, 1].
  PositionGains<Scalar> scaled_gains(Scalar s) const {
    PositionGains<Scalar> g = gains0_;
    const Scalar s2 = s * s;
    g.k_p_a *= s2;
    g.k_v_a *= s;
    g.k_p_j *= s2 * s;
    g.k_v_j *= s2;
    g.k_a_j *= s;
    return g;
  }

  FLATRATE_COLD Error configure_parts(OuterLoopType type, const Eigen::Matrix<Scalar, 3, 3>& inertia, Scalar thrust_max,
                        Scalar rate_max_xy, Scalar motor_tau, const ControllerGains& gains,
                        const OuterLoopSettings<Scalar>& settings) {
    Error e;
    // The thrust range of each controller: its default thrust_min (or the setting), thrust_max
    // the vehicle's (at least twice thrust_min) or the setting.
    auto range = [&](Scalar* t_min, Scalar* t_max) {
      if (settings.thrust_min > Scalar(0)) *t_min = settings.thrust_min;
      *t_max = settings.thrust_max > Scalar(0) ? settings.thrust_max
                                               : (thrust_max > Scalar(2) * *t_min ? thrust_max : Scalar(2) * *t_min);
    };
    switch (type) {
      case OuterLoopType::kInversion: {
        PositionController<Scalar> pc;
        PositionGains<Scalar> pg = PositionGains<Scalar>::from(gains);
        pg.k_yaw_i = settings.yaw_integral_gain;
        e = pc.set_gains(pg);
        if (!e.ok()) return e;
        PositionLimits<Scalar> pl;
        range(&pl.thrust_min, &pl.thrust_max);
        pl.rate_max_xy = rate_max_xy;
        e = pc.set_limits(pl);
        if (!e.ok()) return e;
        e = pc.set_rotor_drag(settings.rotor_drag);
        if (!e.ok()) return e;
        RateController<Scalar> rc;
        RateGains<Scalar> rg;
        const Scalar kp_y = settings.rate_kp_y >= Scalar(0) ? settings.rate_kp_y : Scalar(gains.rate_kp_xy);
        rg.k_w = Eigen::Matrix<Scalar, 3, 1>(Scalar(gains.rate_kp_xy), kp_y, Scalar(gains.rate_kp_z));
        e = rc.set_gains(rg);
        if (!e.ok()) return e;
        inversion_ = pc;
        rate_ = rc;
        gains0_ = pg;
        accel_filter_w_ = Scalar(2 * 3.14159265358979323846) * settings.accel_filter_hz;
        accel_started_ = false;
        break;
      }
#if FLATRATE_BASELINES
      case OuterLoopType::kSe3: {
        baselines::Se3Controller<Scalar> c;
        e = c.set_inertia(inertia);
        if (!e.ok()) return e;
        baselines::Se3Gains<Scalar> g;
        g.k_x = Scalar(gains.se3_k_x);
        g.k_v = Scalar(gains.se3_k_v);
        g.k_R = Scalar(gains.se3_k_R);
        g.k_W = Scalar(gains.se3_k_W);
        g.k_i = Scalar(gains.se3_k_i);
        range(&g.thrust_min, &g.thrust_max);
        e = c.set_gains(g);
        if (!e.ok()) return e;
        e = c.set_rotor_drag(settings.rotor_drag);
        if (!e.ok()) return e;
        se3_ = c;
        break;
      }
      case OuterLoopType::kCascade: {
        using V3 = Eigen::Matrix<Scalar, 3, 1>;
        baselines::CascadedController<Scalar> c;
        baselines::CascadedGains<Scalar> g;
        g.k_p.setConstant(Scalar(gains.cas_k_p));
        g.k_vp.setConstant(Scalar(gains.cas_k_vp));
        g.k_vi.setConstant(Scalar(gains.cas_k_vi));
        g.k_vd.setConstant(Scalar(gains.cas_k_vd));
        const Scalar half(0.5);
        g.k_att = V3(Scalar(gains.cas_k_att), Scalar(gains.cas_k_att), half * Scalar(gains.cas_k_att));
        g.k_wp = V3(Scalar(gains.cas_k_wp), Scalar(gains.cas_k_wp), half * Scalar(gains.cas_k_wp));
        g.k_wi = V3(Scalar(gains.cas_k_wi), Scalar(gains.cas_k_wi), half * Scalar(gains.cas_k_wi));
        g.k_wd = V3(Scalar(gains.cas_k_wd), Scalar(gains.cas_k_wd), Scalar(0));
        range(&g.thrust_min, &g.thrust_max);
        e = c.set_gains(g);
        if (!e.ok()) return e;
        e = c.set_rotor_drag(settings.rotor_drag);
        if (!e.ok()) return e;
        cascade_ = c;
        break;
      }
      case OuterLoopType::kIndi: {
        baselines::IndiController<Scalar> c;
        baselines::IndiGains<Scalar> g;
        g.k_p = Scalar(gains.indi_k_p);
        g.k_v = Scalar(gains.indi_k_v);
        g.k_att = Scalar(gains.indi_k_att);
        g.k_att_z = Scalar(gains.indi_k_att_z);
        g.k_rate = Scalar(gains.indi_k_rate);
        g.k_rate_z = Scalar(gains.indi_k_rate_z);
        g.filter_hz = Scalar(gains.indi_filter_hz);
        g.motor_tau = motor_tau;
        g.rate_max_xy = rate_max_xy;
        range(&g.thrust_min, &g.thrust_max);
        e = c.set_gains(g);
        if (!e.ok()) return e;
        e = c.set_rotor_drag(settings.rotor_drag);
        if (!e.ok()) return e;
        indi_ = c;
        indi_gains0_ = g;
        measured_rotors_ = settings.indi_measured_rotors;
        break;
      }
#else
      case OuterLoopType::kSe3:
      case OuterLoopType::kCascade:
      case OuterLoopType::kIndi:
        (void)inertia;
        (void)motor_tau;
        return make_error(Status::kNotAvailable, "outer loop: %s is not built in (FLATRATE_BASELINES=0)",
                          outer_loop_name(type));
#endif
      default:
        return make_error(Status::kInvalidArgument, "outer loop: unknown type %d", static_cast<int>(type));
    }
    type_ = type;
    bandwidth_scale_ = Scalar(1);
    configured_ = true;
    return ok_error();
  }

 public:
  bool configured() const { return configured_; }
  OuterLoopType type() const { return type_; }

  /// Clear the controllers' memory (yaw integrator, PID integrators).
  void reset() {
    inversion_.reset();
    accel_started_ = false;
#if FLATRATE_BASELINES
    se3_.reset();
    cascade_.reset();
    indi_.reset();
#endif
  }

  /// One step at the control rate; dt [s] since the last step (integrators; <= 0 freezes
  /// them). Always finite (each controller guards its inputs); not configured: hover
  /// thrust and zero angular acceleration with kFlagNotConfigured.
  Output update(const Reference& ref, const State& state, Scalar dt) {
    if (configured_ && type_ == OuterLoopType::kInversion) {
      // One call site, no copy unless the filter is on (the filtered state is a member).
      const State& in = accel_filter_w_ > Scalar(0) ? filtered_acceleration(state, dt) : state;
      const RateThrustCommand<Scalar> rt = inversion_.update(ref, in, dt);
      // A usable command comes from inputs the outer loop checked (state.w_B among them) and
      // passed its output guard: the rate loop need not check them again.
      return Output{rt, usable(rt.status) ? rate_.update_checked(rt, state.w_B) : rate_.update(rt, state.w_B)};
    }
    Output out;
    if (!configured_) {
      out.rate_thrust.status = Status::kNotAvailable;
      out.rate_thrust.flags = kFlagNotConfigured;
      out.virtual_input.status = Status::kNotAvailable;
      out.virtual_input.flags = kFlagNotConfigured;
      return out;
    }
    switch (type_) {
      case OuterLoopType::kInversion:  // above
        break;
#if FLATRATE_BASELINES
      case OuterLoopType::kSe3:
        out.virtual_input = se3_.update(ref, state, dt);
        finish_baseline(&out);
        break;
      case OuterLoopType::kCascade:
        out.virtual_input = cascade_.update(ref, state, dt);
        finish_baseline(&out);
        break;
      case OuterLoopType::kIndi:
        out.virtual_input = indi_.update(ref, state, dt);
        finish_baseline(&out);
        break;
#else
      default:  // refused by configure()
        break;
#endif
    }
    return out;
  }

 private:
  // The state with its acceleration through the inversion's low-pass (accel_filter_hz): a step
  // outside (0, 0.1) s, or the first, starts the filter on the sample; a non-finite sample is
  // passed on unfiltered (the controller reports it) and restarts the filter.
  const State& filtered_acceleration(const State& state, Scalar dt) {
    State& f = accel_state_;
    f = state;
    if (!detail::all_finite(state.a_W)) {
      accel_started_ = false;
      return f;
    }
    if (accel_started_ && dt > Scalar(0) && dt < Scalar(0.1)) {
      accel_lpf_.step(state.a_W, accel_filter_w_, Scalar(0.70710678118654752), dt);
    } else {
      accel_lpf_.reset(state.a_W);
      accel_started_ = true;
    }
    f.a_W = accel_lpf_.y;
    return f;
  }

  // The baselines end in u_i: the rate/thrust record gets zero rates and the thrust row.
  static void finish_baseline(Output* out) {
    out->rate_thrust.w_B.setZero();
    out->rate_thrust.thrust = out->virtual_input.u_i(3);
    out->rate_thrust.status = out->virtual_input.status;
    out->rate_thrust.flags = out->virtual_input.flags;
  }

  OuterLoopType type_ = OuterLoopType::kInversion;
  bool configured_ = false;
  PositionGains<Scalar> gains0_;        // the inversion's, as configured (adapt_inversion scales them)
  Scalar bandwidth_scale_ = Scalar(1);
  PositionController<Scalar> inversion_;
  RateController<Scalar> rate_;
  Scalar accel_filter_w_ = Scalar(0);  // the inversion's accelerometer low-pass [rad/s]; 0: off
  bool accel_started_ = false;
  SecondOrderLowPass<Scalar, 3> accel_lpf_;
  State accel_state_;  // the state with the filtered acceleration (filtered_acceleration)
#if FLATRATE_BASELINES
  baselines::Se3Controller<Scalar> se3_;
  baselines::CascadedController<Scalar> cascade_;
  baselines::IndiController<Scalar> indi_;
  baselines::IndiGains<Scalar> indi_gains0_;  // as configured (adapt_inversion scales them)
  bool measured_rotors_ = false;  // INDI: read measured rotor speeds (indi_measured_rotors)
#endif
};

}  // namespace flatrate
