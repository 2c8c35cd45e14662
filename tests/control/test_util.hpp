// Helpers shared by the control tests: a smooth analytic reference with exact derivatives,
// its attitude from differential flatness, and the randomized case count.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdlib>

#include "flatrate/control/types.hpp"

namespace flatrate {
namespace testing_util {

/// Randomized case count from FLATRATE_TEST_CASES (default `fallback`).
inline int test_cases(int fallback) {
  const char* s = std::getenv("FLATRATE_TEST_CASES");
  if (s == nullptr) return fallback;
  const int n = std::atoi(s);
  return n > 0 ? n : fallback;
}

/// A smooth 3D reference: p_k(t) = A_k sin(w_k t + phi_k) + c_k, yaw(t) = y0 + y1 sin(wy t).
struct SineReference {
  Eigen::Vector3d A{1.2, 0.8, 0.5}, w{1.3, 1.7, 2.1}, phi{0.2, 1.1, -0.4}, c{0, 0, 1};
  double y0 = 0.3, y1 = 0.6, wy = 0.9;
  bool planar_xz = false;  // y = 0 and yaw = 0: motion in the x-z plane only

  FlatReference<double> at(double t) const {
    FlatReference<double> r;
    for (int k = 0; k < 3; ++k) {
      const double a = (planar_xz && k == 1) ? 0.0 : A(k);
      const double s = std::sin(w(k) * t + phi(k)), co = std::cos(w(k) * t + phi(k));
      const double w1 = w(k), w2 = w1 * w1, w3 = w2 * w1, w4 = w2 * w2;
      r.p(k) = a * s + c(k);
      r.v(k) = a * w1 * co;
      r.a(k) = -a * w2 * s;
      r.j(k) = -a * w3 * co;
      r.snap(k) = a * w4 * s;
    }
    const double yy = planar_xz ? 0.0 : y1;
    r.yaw = y0 * (planar_xz ? 0.0 : 1.0) + yy * std::sin(wy * t);
    r.yaw_rate = yy * wy * std::cos(wy * t);
    r.yaw_acceleration = -yy * wy * wy * std::sin(wy * t);
    return r;
  }
};

/// Attitude from flatness: z_B along a + g e_z, x_B in the plane of z_B and the heading
/// [cos yaw, sin yaw, 0] (Mellinger & Kumar 2011).
inline Eigen::Matrix3d flat_attitude(const FlatReference<double>& r) {
  const Eigen::Vector3d z = (r.a + kGravity * Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d x_c(std::cos(r.yaw), std::sin(r.yaw), 0.0);
  const Eigen::Vector3d y = z.cross(x_c).normalized();
  Eigen::Matrix3d R;
  R << y.cross(z), y, z;
  return R;
}

/// Attitude from flatness with the position controller's heading: z_B along a + g e_z and
/// the projection of x_B on the horizontal plane along [cos yaw, sin yaw, 0], so that
/// atan2(R_10, R_00) = yaw. Built here from its definition, independently of
/// control/heading.hpp: x_B is the unit vector normal to z_B in the vertical plane through
/// the heading, e_z x heading being that plane's normal.
inline Eigen::Matrix3d flat_attitude_heading(const FlatReference<double>& r) {
  const Eigen::Vector3d z = (r.a + kGravity * Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d n = Eigen::Vector3d::UnitZ().cross(Eigen::Vector3d(std::cos(r.yaw), std::sin(r.yaw), 0.0));
  const Eigen::Vector3d x = n.cross(z).normalized();
  Eigen::Matrix3d R;
  R << x, z.cross(x), z;
  return R;
}

/// Body rates of an attitude path by central differences: vee(R(t)' (R(t+h) - R(t-h)) / 2h).
template <class AttitudeAt>
Eigen::Vector3d body_rates_fd(const AttitudeAt& R_at, double t, double h) {
  const Eigen::Matrix3d W = R_at(t).transpose() * (R_at(t + h) - R_at(t - h)) / (2 * h);
  return Eigen::Vector3d(0.5 * (W(2, 1) - W(1, 2)), 0.5 * (W(0, 2) - W(2, 0)), 0.5 * (W(1, 0) - W(0, 1)));
}

/// The state that sits exactly on the reference (measured acceleration = reference).
template <class Scalar>
VehicleState<Scalar> state_on(const FlatReference<double>& r, const Eigen::Matrix3d& R) {
  VehicleState<Scalar> s;
  s.p_W = r.p.cast<Scalar>();
  s.v_W = r.v.cast<Scalar>();
  s.a_W = r.a.cast<Scalar>();
  s.q_WB = Eigen::Quaterniond(R).cast<Scalar>();
  return s;
}

template <class Scalar>
FlatReference<Scalar> cast_reference(const FlatReference<double>& r) {
  FlatReference<Scalar> o;
  o.p = r.p.cast<Scalar>();
  o.v = r.v.cast<Scalar>();
  o.a = r.a.cast<Scalar>();
  o.j = r.j.cast<Scalar>();
  o.snap = r.snap.cast<Scalar>();
  o.yaw = Scalar(r.yaw);
  o.yaw_rate = Scalar(r.yaw_rate);
  o.yaw_acceleration = Scalar(r.yaw_acceleration);
  return o;
}

template <class Scalar>
bool finite_command(const RateThrustCommand<Scalar>& c) {
  return c.w_B.allFinite() && c.w_dot_B_ff.allFinite() && std::isfinite(c.thrust);
}

/// Tolerance by scalar type: relative accuracy expected of an O(1) computation.
template <class Scalar>
double tol() {
  return sizeof(Scalar) == sizeof(float) ? 2e-4 : 1e-9;
}

}  // namespace testing_util
}  // namespace flatrate
