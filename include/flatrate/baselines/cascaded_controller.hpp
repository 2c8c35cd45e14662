// flatrate — COMPARISON CONTROLLER, not the library's controller: the cascaded structure of
// common open-source autopilots (P position -> PID velocity -> attitude from the thrust
// vector -> P attitude -> PID body rate), written from the textbook description for the
// benchmarks (bench/) and the flight examples. Same rules as the library's controller
// (finite, bounded output for any input; no heap) and the same output u_i = [w_dot; T],
// so the same Allocator runs after it.
//
//   v_sp  = v_ref + K_p (p_ref - p)                        (clamped to v_max)
//   a_sp  = a_ref + K_vp e_v + K_vi int e_v + K_vd (a_ref - a)   e_v = v_sp - v
//   F     = a_sp + g e_z (tilt limited), z_d = F / |F|, T = F . z_B
//   R_d   = the attitude with thrust axis z_d whose x axis has the heading psi
//           (control/heading.hpp; the common y_d = z_d x [cos psi, sin psi, 0] / |.| leaves the
//           heading psi when the body tilts sideways)
//   q_e   = q^-1 q_d,  w_sp = 2 K_att sign(q_e.w) vec(q_e) + psi_dot_ref z_W in B
//   w_dot = K_wp (w_sp - w) + K_wi int (w_sp - w) - K_wd d w / dt
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "flatrate/control/heading.hpp"
#include "flatrate/control/math.hpp"
#include "flatrate/control/rotor_drag.hpp"
#include "flatrate/control/types.hpp"
#include "flatrate/status.hpp"

namespace flatrate {
namespace baselines {

/// Gains and limits of the cascaded controller.
template <class Scalar = double>
struct CascadedGains {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  Vector3 k_p = Vector3(Scalar(1.5), Scalar(1.5), Scalar(2));    ///< position P [1/s]
  Vector3 k_vp = Vector3(Scalar(4), Scalar(4), Scalar(5));       ///< velocity P [1/s]
  Vector3 k_vi = Vector3(Scalar(0.5), Scalar(0.5), Scalar(1));   ///< velocity I [1/s^2]
  Vector3 k_vd = Vector3(Scalar(0.1), Scalar(0.1), Scalar(0.1)); ///< velocity D [1]
  Vector3 k_att = Vector3(Scalar(8), Scalar(8), Scalar(3));      ///< attitude P [1/s]
  Vector3 k_wp = Vector3(Scalar(20), Scalar(20), Scalar(10));    ///< rate P [1/s]
  Vector3 k_wi = Vector3(Scalar(2), Scalar(2), Scalar(1));       ///< rate I [1/s^2]
  Vector3 k_wd = Vector3(Scalar(0.2), Scalar(0.2), Scalar(0));   ///< rate D [1]
  Scalar v_max = Scalar(5);                 ///< |v_sp - v_ref| bound [m/s]
  Scalar integral_max = Scalar(3);          ///< bound of each integrator state
  Scalar tilt_cos_min = Scalar(0.5);        ///< z_d . e_z >= this (60 deg tilt)
  Scalar rate_max = Scalar(10);             ///< |w_sp| bound [rad/s]
  Scalar w_dot_max = Scalar(200);           ///< |w_dot| bound [rad/s^2]
  Scalar thrust_min = Scalar(0.5);          ///< [m/s^2]
  Scalar thrust_max = Scalar(4 * kGravity); ///< [m/s^2]
  Scalar gravity = Scalar(kGravity);
};

/// The cascaded P / PID / attitude / rate-PID controller.
template <class Scalar = double>
class CascadedController {
 public:
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Quaternion = Eigen::Quaternion<Scalar>;
  using Gains = CascadedGains<Scalar>;

  /// The linear rotor drag D = diag(d) [1/s] fed forward (control/rotor_drag.hpp: the
  /// acceleration set-point gets R D R' v_ref); 0 (default): none.
  Error set_rotor_drag(const Vector3& d) { return drag_.set(d, "cascaded"); }

  /// Check and take gains: finite, >= 0, positive limits.
  Error set_gains(const Gains& g) {
    const Vector3* v[8] = {&g.k_p, &g.k_vp, &g.k_vi, &g.k_vd, &g.k_att, &g.k_wp, &g.k_wi, &g.k_wd};
    for (const Vector3* x : v)
      if (!detail::all_finite(*x) || (x->array() < Scalar(0)).any())
        return make_error(Status::kInvalidArgument, "cascaded: gains must be finite and >= 0");
    const Scalar l[7] = {g.v_max, g.integral_max, g.tilt_cos_min, g.rate_max, g.w_dot_max, g.thrust_min, g.gravity};
    for (Scalar x : l)
      if (!(math::finite(x) && x > Scalar(0))) return make_error(Status::kInvalidArgument, "cascaded: limits must be > 0");
    if (!(g.thrust_max > g.thrust_min && g.tilt_cos_min < Scalar(1)))
      return make_error(Status::kInvalidArgument, "cascaded: bad thrust or tilt limits");
    gains_ = g;
    return ok_error();
  }
  const Gains& gains() const { return gains_; }

  /// Clear integrators and the rate derivative memory.
  void reset() {
    v_int_.setZero();
    w_int_.setZero();
    w_prev_.setZero();
    have_prev_ = false;
  }

  /// One step: u_i = [w_dot; T]. dt [s] is the step (integrators and the D term; a
  /// non-finite or non-positive dt freezes them).
  VirtualCommand<Scalar> update(const FlatReference<Scalar>& ref, const VehicleState<Scalar>& state, Scalar dt) {
    VirtualCommand<Scalar> out;
    const Scalar g = gains_.gravity;
    out.u_i = VirtualInput<Scalar>(Scalar(0), Scalar(0), Scalar(0), g);
    Matrix3 R;
    const bool ref_ok = detail::all_finite(ref.p) && detail::all_finite(ref.v) && detail::all_finite(ref.a) &&
                        math::finite(ref.yaw) && math::finite(ref.yaw_rate);
    const bool state_ok = detail::all_finite(state.p_W) && detail::all_finite(state.v_W) &&
                          detail::all_finite(state.a_W) && detail::all_finite(state.w_B);
    const bool att_ok = detail::rotation_from_quaternion(state.q_WB, &R);
    if (!(ref_ok && state_ok && att_ok)) {
      out.status = Status::kInvalidArgument;
      out.flags = (ref_ok ? 0u : kFlagNonFiniteReference) | (state_ok ? 0u : kFlagNonFiniteState) |
                  (att_ok ? 0u : kFlagInvalidAttitude);
      return out;
    }
    const bool step = dt > Scalar(0) && dt < Scalar(1);
    std::uint32_t flags = kFlagNone;
    using std::sqrt;
    // P position -> velocity set-point.
    Vector3 dv = gains_.k_p.cwiseProduct(ref.p - state.p_W);
    const Scalar dv_n2 = dv.squaredNorm();
    if (dv_n2 > gains_.v_max * gains_.v_max) dv *= gains_.v_max / sqrt(dv_n2);
    const Vector3 e_v = ref.v + dv - state.v_W;
    // PID velocity -> acceleration set-point.
    if (step) {
      v_int_ += e_v * dt;
      v_int_ = v_int_.cwiseMax(-gains_.integral_max).cwiseMin(gains_.integral_max);
    }
    Vector3 a_sp = ref.a + gains_.k_vp.cwiseProduct(e_v) + gains_.k_vi.cwiseProduct(v_int_) +
                   gains_.k_vd.cwiseProduct(ref.a - state.a_W);
    if (drag_.on()) a_sp += drag_.feedforward(R, state.w_B, ref.v, ref.a).a;  // Faessler et al. 2018
    // Attitude from the thrust vector, tilt limited.
    Vector3 F = a_sp + g * Vector3::UnitZ();
    if (!(F.z() > Scalar(0.1) * g)) F.z() = Scalar(0.1) * g;
    Scalar F_n = sqrt(F.squaredNorm());
    if (F.z() < gains_.tilt_cos_min * F_n) {  // scale the horizontal part down to the tilt limit
      const Scalar h = sqrt(F.x() * F.x() + F.y() * F.y());
      const Scalar h_max = F.z() * sqrt(Scalar(1) - gains_.tilt_cos_min * gains_.tilt_cos_min) / gains_.tilt_cos_min;
      F.x() *= h_max / h;
      F.y() *= h_max / h;
      F_n = sqrt(F.squaredNorm());
    }
    const Vector3 z_d = F / F_n;
    Scalar T = F.dot(R.col(2));
    if (!(T >= gains_.thrust_min)) {
      T = gains_.thrust_min;
      flags |= kFlagThrustLimited;
    } else if (T > gains_.thrust_max) {
      T = gains_.thrust_max;
      flags |= kFlagThrustLimited;
    }
    const Vector3 x_c = ref.follow_heading ? detail::heading_direction(R)
                                           : Vector3(math::cos(ref.yaw), math::sin(ref.yaw), Scalar(0));
    const Scalar yaw_rate_ref = ref.follow_heading ? Scalar(0) : ref.yaw_rate;
    // The attitude whose x axis has the heading of x_c (control/heading.hpp), the heading the
    // library measures; degenerate (z_d normal to the heading plane): x_B from the current one.
    Matrix3 R_d;
    heading_attitude<Scalar>(z_d, x_c, Vector3(R.col(0)), &R_d);
    // Quaternion attitude error, P control -> rate set-point.
    const Quaternion q_d(R_d);
    Quaternion q = state.q_WB;
    q.coeffs() /= sqrt(q.coeffs().squaredNorm());
    const Quaternion q_e = q.conjugate() * q_d;
    const Scalar sgn = q_e.w() >= Scalar(0) ? Scalar(2) : Scalar(-2);
    Vector3 w_sp = sgn * gains_.k_att.cwiseProduct(q_e.vec()) + yaw_rate_ref * R.row(2).transpose();
    for (int i = 0; i < 3; ++i)
      if (!(w_sp(i) <= gains_.rate_max && w_sp(i) >= -gains_.rate_max)) {
        w_sp(i) = math::clamp(w_sp(i), -gains_.rate_max, gains_.rate_max);
        flags |= kFlagRateLimited;
      }
    // PID rate -> angular acceleration.
    const Vector3 e_w = w_sp - state.w_B;
    Vector3 d_w = Vector3::Zero();
    if (step) {
      w_int_ += e_w * dt;
      w_int_ = w_int_.cwiseMax(-gains_.integral_max).cwiseMin(gains_.integral_max);
      if (have_prev_) d_w = (state.w_B - w_prev_) / dt;
      w_prev_ = state.w_B;
      have_prev_ = true;
    }
    Vector3 w_dot = gains_.k_wp.cwiseProduct(e_w) + gains_.k_wi.cwiseProduct(w_int_) - gains_.k_wd.cwiseProduct(d_w);
    for (int i = 0; i < 3; ++i)
      if (!(w_dot(i) <= gains_.w_dot_max && w_dot(i) >= -gains_.w_dot_max)) {
        w_dot(i) = math::clamp(w_dot(i), -gains_.w_dot_max, gains_.w_dot_max);
        flags |= kFlagRateLimited;
      }
    out.u_i = VirtualInput<Scalar>(w_dot(0), w_dot(1), w_dot(2), T);
    if (!detail::all_finite(out.u_i)) {
      out.u_i = VirtualInput<Scalar>(Scalar(0), Scalar(0), Scalar(0), g);
      reset();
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
  Vector3 v_int_ = Vector3::Zero();
  Vector3 w_int_ = Vector3::Zero();
  Vector3 w_prev_ = Vector3::Zero();
  bool have_prev_ = false;
  RotorDrag<Scalar> drag_;  // D fed forward (0: none)
};

using CascadedControllerD = CascadedController<double>;
using CascadedControllerF = CascadedController<float>;

}  // namespace baselines
}  // namespace flatrate
