// flatrate — the heading of a tilted body and its exact rate (issue 11 part 5; docs/control.md).
//
// The heading is the direction of the body x axis projected on the horizontal plane,
//   psi = atan2(R_10, R_00)                      (the yaw the position controller measures).
// With R_dot = R [w]x the first column moves as d/dt x_B = w_z y_B - w_y z_B, so
//   psi_dot (R_00^2 + R_10^2) = R_00 R_10_dot - R_10 R_00_dot = w_z R_22 + w_y R_21,
// using R_00 R_11 - R_10 R_01 = (x_B x y_B).z = R_22 and R_00 R_12 - R_10 R_02 = -R_21, and
// R_00^2 + R_10^2 = 1 - R_20^2.
// Solved for the body yaw rate:
//   w_z = (psi_dot (1 - R_20^2) - w_y R_21) / R_22                        (exact)
// The paper's eq (8), w_z = psi_dot z_W.z_B = psi_dot R_22, is the special case R_20 = R_21
// = 0 (level) up to first order: it drops the coupling of the pitch rate w_y into the
// heading (the term w_y R_21 / R_22) and the factor (1 - R_20^2) / R_22^2. At 50 deg of tilt on
// a circle the dropped term is of the order of the body rates themselves (docs/control.md).
// No transcendental call: one division. R_22 -> 0 (90 deg of tilt) is the heading's own
// singularity; the divisor is kept at least kMinCosTilt in magnitude there.
#pragma once

#include <Eigen/Core>

#include "flatrate/control/math.hpp"

namespace flatrate {

/// Smallest |z_B . e_z| the heading-rate maps divide by (about 84 deg of tilt).
template <class Scalar>
constexpr Scalar kHeadingMinCosTilt = Scalar(0.1);

namespace detail {

/// R_22 kept away from zero with its sign (>= kHeadingMinCosTilt in magnitude).
template <class Scalar>
inline Scalar guarded_cos_tilt(Scalar r22) {
  const Scalar m = kHeadingMinCosTilt<Scalar>;
  if (r22 >= Scalar(0)) return r22 > m ? r22 : m;
  return r22 < -m ? r22 : -m;
}

}  // namespace detail

/// The exact body yaw rate w_z [rad/s] that turns the heading atan2(R_10, R_00) of the
/// attitude R_WB at psi_dot [rad/s] while the body rotates about its y axis at w_y [rad/s]
/// (the roll rate w_x does not move x_B): w_z = (psi_dot (1 - R_20^2) - w_y R_21) / R_22.
/// Replaces the paper's approximation eq (8), w_z = psi_dot R_22. Finite for finite input.
template <class Scalar>
inline Scalar heading_body_rate(const Eigen::Matrix<Scalar, 3, 3>& R_WB, Scalar psi_dot, Scalar w_y) {
  const Scalar h = R_WB(0, 0) * R_WB(0, 0) + R_WB(1, 0) * R_WB(1, 0);  // 1 - R_20^2
  return (psi_dot * h - w_y * R_WB(2, 1)) / detail::guarded_cos_tilt(R_WB(2, 2));
}

/// The time derivative of heading_body_rate(): w_dot_z [rad/s^2] given the body rates w_B
/// (with w_z the result of heading_body_rate), the heading's acceleration psi_ddot and
/// the pitch acceleration w_dot_y. From R_22 w_z = psi_dot h - w_y R_21 with h = 1 - R_20^2:
///   R_22 w_dot_z = psi_ddot h + psi_dot h_dot - w_dot_y R_21 - w_y R_21_dot - w_z R_22_dot,
/// R_20_dot = R_21 w_z - R_22 w_y, R_21_dot = R_22 w_x - R_20 w_z, R_22_dot = R_20 w_y - R_21 w_x,
/// h_dot = -2 R_20 R_20_dot.
template <class Scalar>
inline Scalar heading_body_acceleration(const Eigen::Matrix<Scalar, 3, 3>& R_WB, const Eigen::Matrix<Scalar, 3, 1>& w_B,
                                        Scalar psi_dot, Scalar psi_ddot, Scalar w_dot_y) {
  const Scalar r20 = R_WB(2, 0), r21 = R_WB(2, 1), r22 = R_WB(2, 2);
  const Scalar wx = w_B.x(), wy = w_B.y(), wz = w_B.z();
  const Scalar h = R_WB(0, 0) * R_WB(0, 0) + R_WB(1, 0) * R_WB(1, 0);
  const Scalar r20_dot = r21 * wz - r22 * wy;
  const Scalar r21_dot = r22 * wx - r20 * wz;
  const Scalar r22_dot = r20 * wy - r21 * wx;
  const Scalar h_dot = Scalar(-2) * r20 * r20_dot;
  return (psi_ddot * h + psi_dot * h_dot - w_dot_y * r21 - wy * r21_dot - wz * r22_dot) /
         detail::guarded_cos_tilt(r22);
}

/// The attitude with thrust axis z_B (unit) and heading direction c = (cos psi, sin psi, 0)
/// in the sense above: x_B = normalized(y_c x z_B) with y_c = e_z x c lies in the vertical
/// plane through c with x_B . c >= 0, so atan2(R_10, R_00) = psi exactly. (Mellinger & Kumar's
/// construction, y_B = normalized(z_B x c), keeps y_B normal to c instead: its x_B heading
/// differs from psi when the body is tilted sideways.) Degenerate when z_B is along y_c (90 deg
/// of roll): x_B is then `x_fallback` projected on the plane normal to z_B, or any normal to
/// z_B, and the result is false.
template <class Scalar>
inline bool heading_attitude(const Eigen::Matrix<Scalar, 3, 1>& z_B, const Eigen::Matrix<Scalar, 3, 1>& c,
                             const Eigen::Matrix<Scalar, 3, 1>& x_fallback, Eigen::Matrix<Scalar, 3, 3>* R_WB) {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using std::sqrt;
  const Vector3 y_c(-c.y(), c.x(), Scalar(0));
  Vector3 x = y_c.cross(z_B);
  Scalar n2 = x.squaredNorm();
  bool ok = true;
  if (!(n2 > Scalar(1e-12))) {
    x = x_fallback - x_fallback.dot(z_B) * z_B;
    n2 = x.squaredNorm();
    ok = false;
    if (!(n2 > Scalar(1e-12))) {
      const Vector3 e = z_B.x() * z_B.x() < Scalar(0.5) ? Vector3(Vector3::UnitX()) : Vector3(Vector3::UnitY());
      x = e - e.dot(z_B) * z_B;
      n2 = x.squaredNorm();
    }
  }
  x /= sqrt(n2);
  R_WB->col(0) = x;
  R_WB->col(1) = z_B.cross(x);
  R_WB->col(2) = z_B;
  return ok;
}

}  // namespace flatrate
