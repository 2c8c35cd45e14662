// flatrate — what the SE(3) and INDI comparison controllers share: the attitude that points the
// thrust along a desired force per unit mass with the reference heading, the body rates of the
// flat map from the reference jerk through it (the paper's eq 5-6 with that attitude, the exact
// heading rate of control/heading.hpp for w_z), and the attitude error on SO(3) of Lee, Leok,
// McClamroch (2010, eq 10). No heap; the reference heading's cos and sin are the only
// transcendental calls.
#pragma once

#include <Eigen/Core>

#include "flatrate/control/heading.hpp"
#include "flatrate/control/math.hpp"
#include "flatrate/control/types.hpp"

namespace flatrate {
namespace baselines {

/// The attitude asked for and its flat-map body rates.
template <class Scalar>
struct FlatAttitude {
  Eigen::Matrix<Scalar, 3, 3> R_d;  ///< thrust axis along F, x axis at the heading (heading.hpp)
  Eigen::Matrix<Scalar, 3, 1> W_d;  ///< body rates of the reference jerk through R_d [rad/s]
  Scalar F_norm;                    ///< |F| [m/s^2]
  Scalar inv_F;                     ///< 1 / max(|F|, thrust_min)
  Scalar yaw_rate;                  ///< the reference's (0 with follow_heading) [rad/s]
};

/// F the desired force per unit mass (gravity included) [m/s^2], R the current attitude (its
/// heading with ref.follow_heading, its x axis where the heading is degenerate), thrust_min the
/// smallest |F| the rates divide by, j the thrust vector's jerk feed-forward (ref.j, plus the
/// rotor drag's derivative where the controller feeds the drag forward) [m/s^3].
template <class Scalar>
inline FlatAttitude<Scalar> flat_attitude(const Eigen::Matrix<Scalar, 3, 1>& F, const FlatReference<Scalar>& ref,
                                          const Eigen::Matrix<Scalar, 3, 3>& R, Scalar thrust_min,
                                          const Eigen::Matrix<Scalar, 3, 1>& j) {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using std::sqrt;
  FlatAttitude<Scalar> a;
  a.F_norm = sqrt(F.squaredNorm());
  const Vector3 b3d = a.F_norm > Scalar(1e-6) ? Vector3(F / a.F_norm) : Vector3(Vector3::UnitZ());
  // The desired heading: the reference yaw, or the current heading (ref.follow_heading).
  const Vector3 b1d = ref.follow_heading ? detail::heading_direction(R)
                                         : Vector3(math::cos(ref.yaw), math::sin(ref.yaw), Scalar(0));
  a.yaw_rate = ref.follow_heading ? Scalar(0) : ref.yaw_rate;
  // degenerate (b3d normal to the heading plane): x_B kept from the current attitude
  heading_attitude<Scalar>(b3d, b1d, Vector3(R.col(0)), &a.R_d);
  a.inv_F = Scalar(1) / (a.F_norm > thrust_min ? a.F_norm : thrust_min);
  const Scalar W_dy = a.R_d.col(0).dot(j) * a.inv_F;
  a.W_d = Vector3(-a.R_d.col(1).dot(j) * a.inv_F, W_dy, heading_body_rate<Scalar>(a.R_d, a.yaw_rate, W_dy));
  return a;
}

/// e_R = 1/2 vee(R_d' R - R' R_d) (Lee et al. eq 10); *X = R_d' R.
template <class Scalar>
inline Eigen::Matrix<Scalar, 3, 1> attitude_error(const Eigen::Matrix<Scalar, 3, 3>& R_d,
                                                  const Eigen::Matrix<Scalar, 3, 3>& R, Eigen::Matrix<Scalar, 3, 3>* X) {
  *X = R_d.transpose() * R;
  const Eigen::Matrix<Scalar, 3, 3>& x = *X;
  return Scalar(0.5) * Eigen::Matrix<Scalar, 3, 1>(x(2, 1) - x(1, 2), x(0, 2) - x(2, 0), x(1, 0) - x(0, 1));
}

}  // namespace baselines
}  // namespace flatrate
