// flatrate — COMPARISON CONTROLLER, not the library's controller: the geometric tracking
// controller on SE(3) of T. Lee, M. Leok, N. H. McClamroch, "Geometric Tracking Control of a
// Quadrotor UAV on SE(3)", CDC 2010, written from the paper for the benchmarks (bench/) and
// the flight examples. It is held to the same rules as the library's controller (finite,
// bounded output for any input; no heap) and ends in the same u_i = [w_dot; T] as the rate
// loop, so that the same Allocator runs after it.
//
// In this library's z-up world (Lee et al. use z down) with the paper's symbols:
//   F_d  = -k_x e_x - k_v e_v - k_i int e_x + g e_z + a_d  (desired force per unit mass; the
//          integral term, 0 by default, is the usual addition for model error and wind)
//   b3d  = F_d / |F_d|, b1d = [cos psi_d, sin psi_d, 0]
//   R_d  = the attitude with thrust axis b3d whose x axis has the heading psi_d
//          (control/heading.hpp: b1 = normalize((e_z x b1d) x b3d), the heading the library
//          measures and scores; Lee et al. take b2d = normalize(b3d x b1d) instead, whose
//          x axis leaves psi_d when the body tilts sideways: 0.4 rad at 51 deg of tilt)
//   f    = F_d . R e3                                   (Lee eq 15, per unit mass)
//   e_R  = 1/2 vee(R_d' R - R' R_d), e_W = W - R' R_d W_d (Lee eq 10-11)
//   M    = -k_R e_R - k_W e_W + W x J W - J (W^ R' R_d W_d - R' R_d W_d_dot)   (Lee eq 16)
// The attitude gains are taken per unit inertia (M = J(-k_R e_R - k_W e_W) + ...), and the
// output is w_dot = J^-1 M so that the allocator, which realizes the torque J w_dot, applies
// M. W_d comes from the reference jerk through the flat map (the same as eq 5-6 with R_d, and
// the exact heading rate for its z component), W_d_dot is taken as zero: the comparison is of
// the control laws as usually flown.
#pragma once

#include <Eigen/Core>
#include <Eigen/LU>

#include "flatrate/baselines/flat_attitude.hpp"
#include "flatrate/control/heading.hpp"
#include "flatrate/control/math.hpp"
#include "flatrate/control/rotor_drag.hpp"
#include "flatrate/control/types.hpp"
#include "flatrate/status.hpp"

namespace flatrate {
namespace baselines {

/// Gains of the SE(3) controller (Lee et al. 2010), per unit mass / unit inertia.
template <class Scalar = double>
struct Se3Gains {
  Scalar k_x = Scalar(6);      ///< position [1/s^2]
  Scalar k_v = Scalar(4.5);    ///< velocity [1/s]
  Scalar k_R = Scalar(60);     ///< attitude [1/s^2]
  Scalar k_W = Scalar(14);     ///< angular velocity [1/s]
  Scalar k_i = Scalar(0);      ///< integral of the position error [1/s^3], >= 0 (0: none)
  Scalar integral_max = Scalar(0.5 * kGravity);  ///< bound per axis on k_i int e_x [m/s^2]
  Scalar thrust_min = Scalar(0.5);           ///< [m/s^2]
  Scalar thrust_max = Scalar(4 * kGravity);  ///< [m/s^2]
  Scalar w_dot_max = Scalar(200);            ///< per axis [rad/s^2]
  Scalar gravity = Scalar(kGravity);
};

/// The geometric SE(3) tracking controller of Lee, Leok, McClamroch (2010).
template <class Scalar = double>
class Se3Controller {
 public:
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Gains = Se3Gains<Scalar>;

  Se3Controller() { set_inertia(Matrix3::Identity()); }

  /// The vehicle's inertia about its CoM [kg m^2] (symmetric positive definite).
  Error set_inertia(const Matrix3& J) {
    if (!J.allFinite() || !(J.determinant() > Scalar(0)))
      return make_error(Status::kInvalidArgument, "se3: inertia must be finite and positive definite");
    J_ = J;
    J_inv_ = J.inverse();
    return ok_error();
  }

  /// The linear rotor drag D = diag(d) [1/s] fed forward (control/rotor_drag.hpp: the desired
  /// force gets R D R' v_ref, the flat map's jerk its derivative); 0 (default): none.
  Error set_rotor_drag(const Vector3& d) { return drag_.set(d, "se3"); }

  /// Check and take gains (finite, positive, thrust range ordered).
  Error set_gains(const Gains& g) {
    const Scalar v[8] = {g.k_x, g.k_v, g.k_R, g.k_W, g.thrust_min, g.thrust_max, g.w_dot_max, g.gravity};
    for (Scalar x : v)
      if (!(math::finite(x) && x > Scalar(0))) return make_error(Status::kInvalidArgument, "se3: gains must be positive");
    if (!(math::finite(g.k_i) && g.k_i >= Scalar(0) && math::finite(g.integral_max) && g.integral_max > Scalar(0)))
      return make_error(Status::kInvalidArgument, "se3: k_i must be finite and >= 0, integral_max positive");
    if (!(g.thrust_max > g.thrust_min)) return make_error(Status::kInvalidArgument, "se3: thrust range empty");
    gains_ = g;
    return ok_error();
  }
  const Gains& gains() const { return gains_; }

  /// Clear the position integrator.
  void reset() { integral_.setZero(); }

  /// One step: u_i = [w_dot; T] for the allocator. dt [s] advances the position integrator
  /// (k_i > 0; a non-finite, negative or >= 1 s dt freezes it).
  VirtualCommand<Scalar> update(const FlatReference<Scalar>& ref, const VehicleState<Scalar>& state, Scalar dt) {
    VirtualCommand<Scalar> out;
    const Scalar g = gains_.gravity;
    out.u_i = VirtualInput<Scalar>(Scalar(0), Scalar(0), Scalar(0), g);
    Matrix3 R;
    const bool ref_ok = detail::all_finite(ref.p) && detail::all_finite(ref.v) && detail::all_finite(ref.a) &&
                        detail::all_finite(ref.j) && math::finite(ref.yaw) && math::finite(ref.yaw_rate);
    const bool state_ok = detail::all_finite(state.p_W) && detail::all_finite(state.v_W) && detail::all_finite(state.w_B);
    const bool att_ok = detail::rotation_from_quaternion(state.q_WB, &R);
    if (!(ref_ok && state_ok && att_ok)) {
      out.status = Status::kInvalidArgument;
      out.flags = (ref_ok ? 0u : kFlagNonFiniteReference) | (state_ok ? 0u : kFlagNonFiniteState) |
                  (att_ok ? 0u : kFlagInvalidAttitude);
      return out;
    }
    std::uint32_t flags = kFlagNone;
    const Vector3 e_x = state.p_W - ref.p;
    const Vector3 e_v = state.v_W - ref.v;
    if (gains_.k_i > Scalar(0) && dt > Scalar(0) && dt < Scalar(1)) {
      const Scalar m = gains_.integral_max;
      integral_ = (integral_ + gains_.k_i * dt * e_x).cwiseMax(-m).cwiseMin(m);
    }
    Vector3 F = -gains_.k_x * e_x - gains_.k_v * e_v - integral_ + g * Vector3::UnitZ() + ref.a;
    Vector3 j = ref.j;
    if (drag_.on()) {  // Faessler et al. 2018: the thrust also makes the drag's R D R' v_ref
      const DragFeedForward<Scalar> ff = drag_.feedforward(R, state.w_B, ref.v, ref.a);
      F += ff.a;
      j += ff.j;
    }
    // R_d and the desired angular velocity from the reference jerk through the flat map (eq 5-6,
    // 8 with R_d): flat_attitude.hpp, shared with INDI.
    const FlatAttitude<Scalar> fa = flat_attitude<Scalar>(F, ref, R, gains_.thrust_min, j);
    const Matrix3& R_d = fa.R_d;
    const Vector3& W_d = fa.W_d;
    // Thrust: F projected on the current b3 (Lee eq 15).
    Scalar T = F.dot(R.col(2));
    if (!(T >= gains_.thrust_min)) {
      T = gains_.thrust_min;
      flags |= kFlagThrustLimited;
    } else if (T > gains_.thrust_max) {
      T = gains_.thrust_max;
      flags |= kFlagThrustLimited;
    }
    // Lee eq 10-11, 16.
    Matrix3 X;  // R_d' R
    const Vector3 e_R = attitude_error<Scalar>(R_d, R, &X);
    const Vector3 W_d_B = X.transpose() * W_d;  // R' R_d W_d
    const Vector3& W = state.w_B;
    const Vector3 e_W = W - W_d_B;
    Vector3 w_dot = -gains_.k_R * e_R - gains_.k_W * e_W + J_inv_ * W.cross(J_ * W) - W.cross(W_d_B);
    const Scalar m = gains_.w_dot_max;
    for (int i = 0; i < 3; ++i)
      if (!(w_dot(i) <= m && w_dot(i) >= -m)) {
        w_dot(i) = math::clamp(w_dot(i), -m, m);
        flags |= kFlagRateLimited;
      }
    out.u_i = VirtualInput<Scalar>(w_dot(0), w_dot(1), w_dot(2), T);
    if (!detail::all_finite(out.u_i)) {
      out.u_i = VirtualInput<Scalar>(Scalar(0), Scalar(0), Scalar(0), g);
      out.status = Status::kInvalidArgument;
      out.flags = flags | kFlagNonFiniteOutput;
      return out;
    }
    out.flags = flags;
    out.status = flags == kFlagNone ? Status::kOk : Status::kLimited;
    return out;
  }

 private:
  Gains gains_;
  Matrix3 J_ = Matrix3::Identity();
  Matrix3 J_inv_ = Matrix3::Identity();
  Vector3 integral_ = Vector3::Zero();  // k_i int e_x [m/s^2]
  RotorDrag<Scalar> drag_;              // D fed forward (0: none)
};

using Se3ControllerD = Se3Controller<double>;
using Se3ControllerF = Se3Controller<float>;

}  // namespace baselines
}  // namespace flatrate
