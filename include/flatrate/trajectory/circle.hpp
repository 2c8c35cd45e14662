// flatrate — a closed-form horizontal circle as a reference source (issue 11 part 5: the
// `circle` scenario; docs/flight.md).
//
// p(t) = c + r [cos theta(t), sin theta(t), 0] with the phase rate theta_dot = Omega sigma(t),
// Omega = speed / radius: sigma rises from 0 to 1 over ramp_time with the septic smoothstep
// s(tau) = 35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7 (its first three derivatives vanish at
// both ends, so snap is continuous), stays 1 for cruise_time, and falls back the same way.
// With e = exp(i theta) in the plane (x + i y), the derivatives are
//   v = r e (i theta')
//   a = r e (i theta'' - theta'^2)
//   j = r e (i (theta''' - theta'^3) - 3 theta' theta'')
//   s = r e (i (theta'''' - 6 theta'^2 theta'') + theta'^4 - 4 theta' theta''' - 3 theta''^2)
// (repeated product rule; tests/trajectory/circle_test.cpp checks them by finite differences).
// The heading is constant (yaw). Sampling costs one sin and one cos.
#pragma once

#include <Eigen/Core>
#include <cmath>

#include "flatrate/status.hpp"
#include "flatrate/trajectory/trajectory.hpp"

namespace flatrate {
namespace trajectory {

/// A horizontal circle flown at constant speed between two smooth speed ramps, constant yaw.
template <class Scalar = double>
struct Circle {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  Vector3 center = Vector3(Scalar(0), Scalar(0), Scalar(1));  ///< [m]
  Scalar radius = Scalar(1.5);       ///< [m], > 0
  Scalar speed = Scalar(4.3);        ///< cruise speed [m/s], > 0
  Scalar ramp_time = Scalar(3);      ///< speed-up and slow-down time each [s], > 0
  Scalar cruise_time = Scalar(8);    ///< time at full speed [s], >= 0
  Scalar yaw = Scalar(0);            ///< constant heading [rad]

  /// Total time [s]: two ramps and the cruise.
  Scalar duration() const { return Scalar(2) * ramp_time + cruise_time; }

  /// The start (and where the phase is 0): center + radius e_x.
  Vector3 start() const { return center + Vector3(radius, Scalar(0), Scalar(0)); }

  /// kInvalidArgument with the field's name for a non-finite or out-of-range field.
  Error validate() const {
    using std::isfinite;
    if (!(isfinite(center.x()) && isfinite(center.y()) && isfinite(center.z())))
      return make_error(Status::kInvalidArgument, "circle: center must be finite");
    if (!(isfinite(radius) && radius > Scalar(0))) return make_error(Status::kInvalidArgument, "circle: radius must be > 0");
    if (!(isfinite(speed) && speed > Scalar(0))) return make_error(Status::kInvalidArgument, "circle: speed must be > 0");
    if (!(isfinite(ramp_time) && ramp_time > Scalar(0)))
      return make_error(Status::kInvalidArgument, "circle: ramp_time must be > 0");
    if (!(isfinite(cruise_time) && cruise_time >= Scalar(0)))
      return make_error(Status::kInvalidArgument, "circle: cruise_time must be >= 0");
    if (!isfinite(yaw)) return make_error(Status::kInvalidArgument, "circle: yaw must be finite");
    return ok_error();
  }

  /// The reference at t [s], clamped to [0, duration()].
  Sample<Scalar> sample(Scalar t) const {
    using std::cos;
    using std::sin;
    const Scalar Om = speed / radius, Tr = ramp_time, Tc = cruise_time;
    if (!(t > Scalar(0))) t = Scalar(0);
    if (t > duration()) t = duration();
    // phase and its derivatives: th[0] = theta, th[k] = k-th derivative
    Scalar th[5];
    if (t < Tr) {
      const Scalar u = t / Tr;
      phase_ramp(u, Tr, Om, th);
    } else if (t <= Tr + Tc) {
      th[0] = Om * (Scalar(0.5) * Tr + (t - Tr));
      th[1] = Om;
      th[2] = th[3] = th[4] = Scalar(0);
    } else {  // mirror of the ramp: sigma = 1 - s(u)
      const Scalar u = (t - Tr - Tc) / Tr;
      Scalar up[5];
      phase_ramp(u, Tr, Om, up);
      th[0] = Om * (Scalar(0.5) * Tr + Tc + Tr * u) - up[0];
      th[1] = Om - up[1];
      th[2] = -up[2];
      th[3] = -up[3];
      th[4] = -up[4];
    }
    const Scalar c = cos(th[0]), s = sin(th[0]);
    const Scalar w1 = th[1], w2 = th[2], w3 = th[3], w4 = th[4];
    // components (real, imaginary) of each derivative before the rotation by e
    const Scalar vr = Scalar(0), vi = w1;
    const Scalar ar = -w1 * w1, ai = w2;
    const Scalar jr = Scalar(-3) * w1 * w2, ji = w3 - w1 * w1 * w1;
    const Scalar sr = w1 * w1 * w1 * w1 - Scalar(4) * w1 * w3 - Scalar(3) * w2 * w2, si = w4 - Scalar(6) * w1 * w1 * w2;
    auto rot = [&](Scalar re, Scalar im) { return Vector3(radius * (c * re - s * im), radius * (s * re + c * im), Scalar(0)); };
    Sample<Scalar> out;
    out.p = center + rot(Scalar(1), Scalar(0));
    out.v = rot(vr, vi);
    out.a = rot(ar, ai);
    out.j = rot(jr, ji);
    out.snap = rot(sr, si);
    out.yaw = yaw;
    out.yaw_rate = Scalar(0);
    return out;
  }

  /// For Autopilot::follow(Sampler, context, ...): context is a const Circle*.
  static Sample<Scalar> sample_thunk(const void* context, Scalar t) {
    return static_cast<const Circle*>(context)->sample(t);
  }

 private:
  // theta and its derivatives on the speed-up ramp at u = t / Tr in [0, 1]:
  // theta_dot = Om s(u), theta = Om Tr S(u) with S = int s = 7u^5 - 14u^6 + 10u^7 - 2.5u^8.
  static void phase_ramp(Scalar u, Scalar Tr, Scalar Om, Scalar* th) {
    const Scalar u2 = u * u, u3 = u2 * u, u4 = u3 * u, u5 = u4 * u, u6 = u5 * u, u7 = u6 * u, u8 = u7 * u;
    th[0] = Om * Tr * (Scalar(7) * u5 - Scalar(14) * u6 + Scalar(10) * u7 - Scalar(2.5) * u8);
    th[1] = Om * (Scalar(35) * u4 - Scalar(84) * u5 + Scalar(70) * u6 - Scalar(20) * u7);
    th[2] = Om / Tr * (Scalar(140) * u3 - Scalar(420) * u4 + Scalar(420) * u5 - Scalar(140) * u6);
    th[3] = Om / (Tr * Tr) * (Scalar(420) * u2 - Scalar(1680) * u3 + Scalar(2100) * u4 - Scalar(840) * u5);
    th[4] = Om / (Tr * Tr * Tr) * (Scalar(840) * u - Scalar(5040) * u2 + Scalar(8400) * u3 - Scalar(4200) * u4);
  }
};

}  // namespace trajectory
}  // namespace flatrate
