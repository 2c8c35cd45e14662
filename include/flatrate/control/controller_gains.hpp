// flatrate — the one source of the tuned default gains of every outer loop (issue 9, part 3).
//
// Every controller is described by a translational bandwidth and an inner-loop
// (attitude/rate) bandwidth, mapped onto its own gains; docs/flight.md says how each set
// was chosen (the same grid search on the FireFly for every controller). The core's
// PositionGains::defaults(), the Autopilot, the C ABI's option defaults and the flight
// runner all take their numbers from this struct, nowhere else.
#pragma once

#include <cstring>

#include "flatrate/control/math.hpp"
#include "flatrate/status.hpp"

namespace flatrate {

/// Gains of the four outer loops (inversion, SE(3), cascade, INDI) and of the rate loop, by name.
/// Plain doubles: they are design parameters, turned into each controller's Scalar gains by
/// the Autopilot (autopilot/outer_loop.hpp).
struct ControllerGains {
  // --- inversion (eq 11): pole placement per channel (control/gain_design.hpp) -------------
  double jerk_omega = 4.0;   ///< jerk channel: (s^2 + 2 zeta w s + w^2)(s + alpha w) [rad/s]
  double jerk_zeta = 0.8;    ///< jerk channel damping
  double jerk_alpha = 2.0;   ///< jerk channel real pole / omega
  double accel_omega = 4.0;  ///< acceleration channel s^2 + 2 zeta w s + w^2 [rad/s]
  double accel_zeta = 0.8;   ///< acceleration channel damping
  double k_a_a = 0.0;        ///< u_a on the acceleration error [1]
  double accel_k_i = 16.0;   ///< u_a,z on the integral of the height error [1/s^3] (docs/flight.md)
  double yaw_p = 2.0;        ///< yaw P gain [1/s]
  double rate_kp_xy = 20.0;  ///< rate loop roll/pitch [1/s]
  double rate_kp_z = 10.0;   ///< rate loop yaw [1/s]
  // --- SE(3), Lee et al. 2010 (baselines/se3_controller.hpp) --------------------------------
  double se3_k_x = 16.0;   ///< position [1/s^2]
  double se3_k_v = 6.4;    ///< velocity [1/s]
  double se3_k_R = 400.0;  ///< attitude [1/s^2]
  double se3_k_W = 32.0;   ///< angular velocity [1/s]
  double se3_k_i = 0.0;    ///< integral of the position error [1/s^3] (0: Lee et al. as published)
  // --- cascade (baselines/cascaded_controller.hpp) ------------------------------------------
  double cas_k_p = 2.5;     ///< position P [1/s]
  double cas_k_vp = 6.4;    ///< velocity P [1/s]
  double cas_k_vi = 1.0;    ///< velocity I [1/s^2]
  double cas_k_vd = 0.0;    ///< velocity D (on the acceleration error) [1]
  double cas_k_att = 15.0;  ///< attitude P [1/s]
  double cas_k_wp = 30.0;   ///< rate P [1/s]
  double cas_k_wi = 2.0;    ///< rate I [1/s^2]
  double cas_k_wd = 0.0;    ///< rate D [1]
  // --- INDI, Tal & Karaman 2018/2021 (baselines/indi_controller.hpp) -------------------------
  // The same design as SE(3)'s: position s^2 + 2 zeta w s + w^2 at w = 4 rad/s, zeta = 0.8;
  // roll/pitch attitude k_rate (k_att theta + theta_dot) at w = 20 rad/s, zeta = 0.8
  // (k_rate = 2 zeta w, k_att = w^2 / k_rate), yaw at half of it.
  double indi_k_p = 16.0;       ///< position [1/s^2]
  double indi_k_v = 6.4;        ///< velocity [1/s]
  double indi_k_att = 12.5;     ///< attitude, roll and pitch [1/s]
  double indi_k_att_z = 6.25;   ///< attitude, yaw [1/s]
  double indi_k_rate = 32.0;    ///< body rate, roll and pitch [1/s]
  double indi_k_rate_z = 16.0;  ///< body rate, yaw [1/s]
  double indi_filter_hz = 30.0; ///< cutoff of the low-pass on both sides of the increments [Hz]

  /// Set one gain by its field name ("jerk_omega", "se3_k_R", ...); kInvalidArgument for an
  /// unknown name or a non-finite value (nothing changes then).
  Error set(const char* name, double value) {
    double* field = find(name);
    if (field == nullptr) return make_error(Status::kInvalidArgument, "unknown gain '%s'", name ? name : "(null)");
    if (!math::finite(value)) return make_error(Status::kInvalidArgument, "gain %s must be finite", name);
    *field = value;
    return ok_error();
  }

  /// The value of a gain by name; false for an unknown name.
  bool get(const char* name, double* value) const {
    const double* field = const_cast<ControllerGains*>(this)->find(name);
    if (field == nullptr) return false;
    *value = *field;
    return true;
  }

  /// Number of named gains, and the name of the i-th (for listings; nullptr past the end).
  static constexpr int kCount = 30;
  static const char* name(int i) {
    static const char* const names[kCount] = {
        "jerk_omega", "jerk_zeta", "jerk_alpha", "accel_omega", "accel_zeta", "k_a_a",    "yaw_p",
        "rate_kp_xy", "rate_kp_z", "se3_k_x",    "se3_k_v",     "se3_k_R",    "se3_k_W",  "cas_k_p",
        "cas_k_vp",   "cas_k_vi",  "cas_k_vd",   "cas_k_att",   "cas_k_wp",   "cas_k_wi", "cas_k_wd", "accel_k_i", "se3_k_i",
        "indi_k_p",   "indi_k_v",  "indi_k_att", "indi_k_att_z", "indi_k_rate", "indi_k_rate_z", "indi_filter_hz"};
    return i >= 0 && i < kCount ? names[i] : nullptr;
  }

 private:
  double* find(const char* n) {
    if (n == nullptr) return nullptr;
    double* const fields[kCount] = {&jerk_omega, &jerk_zeta, &jerk_alpha, &accel_omega, &accel_zeta, &k_a_a,
                                    &yaw_p,      &rate_kp_xy, &rate_kp_z, &se3_k_x,     &se3_k_v,    &se3_k_R,
                                    &se3_k_W,    &cas_k_p,    &cas_k_vp,  &cas_k_vi,    &cas_k_vd,   &cas_k_att,
                                    &cas_k_wp,   &cas_k_wi,   &cas_k_wd,   &accel_k_i, &se3_k_i,
                                    &indi_k_p,   &indi_k_v,   &indi_k_att, &indi_k_att_z, &indi_k_rate,
                                    &indi_k_rate_z, &indi_filter_hz};
    for (int i = 0; i < kCount; ++i)
      if (std::strcmp(n, name(i)) == 0) return fields[i];
    return nullptr;
  }
};

}  // namespace flatrate
