// flatrate — the outer loop: direct rate control by dynamic inversion (paper Sec. III-A,
// III-B, eq 5-14; DESIGN.md 4.2).
//
// Per world axis a state feedback on the errors of [p, v, a] gives the pseudo commands u_a
// (acceleration) and u_j (jerk) (eq 9-11), plus the feed-forward a_ref, j_ref (eq 12). The
// inversion turns them into the vehicle commands
//   T   = z_B . (u_a + g e_z)                  (eq 13, as DESIGN.md writes it)
//   w_x = -y_B . u_j / T,  w_y = x_B . u_j / T (eq 14)
//   w_z = (psi_dot (1 - R_20^2) - w_y R_21) / R_22  (exact; the paper's eq 8, w_z = psi_dot
//                                                z_W . z_B, is its level-flight approximation)
// with psi_dot from a P(I) yaw controller plus the reference yaw rate (control/heading.hpp). The yaw error is the
// one transcendental call of the whole control step (an atan2). Every input and every
// division is guarded: the command is finite and bounded for any input.
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "flatrate/control/controller_gains.hpp"
#include "flatrate/control/gain_design.hpp"
#include "flatrate/control/heading.hpp"
#include "flatrate/control/math.hpp"
#include "flatrate/control/rotor_drag.hpp"
#include "flatrate/control/types.hpp"
#include "flatrate/status.hpp"

namespace flatrate {

/// Gains of the outer loop: per world axis (x, y, z) on the errors of [p, v, a] for each
/// pseudo command (eq 11), and the yaw P(I) controller.
template <class Scalar = double>
struct PositionGains {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  Vector3 k_p_a = Vector3::Zero();  ///< u_a on position error [1/s^2]
  Vector3 k_v_a = Vector3::Zero();  ///< u_a on velocity error [1/s]
  Vector3 k_a_a = Vector3::Zero();  ///< u_a on acceleration error [1]; keep |k| < 1 (one-step loop)
  Vector3 k_p_j = Vector3::Zero();  ///< u_j on position error [1/s^3]
  Vector3 k_v_j = Vector3::Zero();  ///< u_j on velocity error [1/s^2]
  Vector3 k_a_j = Vector3::Zero();  ///< u_j on acceleration error [1/s]
  /// u_a on the integral of the position error [1/s^3] (integral action against a wrong
  /// mass or thrust constant and a steady wind; 0: none). docs/control.md.
  Vector3 k_i_a = Vector3::Zero();
  Scalar k_yaw = Scalar(0);         ///< yaw P gain [1/s]
  Scalar k_yaw_i = Scalar(0);       ///< yaw I gain [1/s^2]

  /// The same gains on all three axes from one design per channel (gain_design.hpp).
  static PositionGains from_channels(const ChannelGains<Scalar>& acceleration, const ChannelGains<Scalar>& jerk,
                                     Scalar k_yaw, Scalar k_yaw_i = Scalar(0)) {
    PositionGains g;
    g.k_p_a.setConstant(acceleration.k_p);
    g.k_v_a.setConstant(acceleration.k_v);
    g.k_a_a.setConstant(acceleration.k_a);
    g.k_p_j.setConstant(jerk.k_p);
    g.k_v_j.setConstant(jerk.k_v);
    g.k_a_j.setConstant(jerk.k_a);
    g.k_yaw = k_yaw;
    g.k_yaw_i = k_yaw_i;
    return g;
  }

  /// The gains of a ControllerGains set (pole placement per channel, yaw P; k_a_a as given;
  /// the integral gain accel_k_i on the height axis only: horizontally the jerk channel already
  /// has no steady error, eq 11 with zero e_v, e_a).
  static PositionGains from(const ControllerGains& k) {
    PositionGains g = from_channels(
        place_acceleration_channel<Scalar>(Scalar(k.accel_omega), Scalar(k.accel_zeta)).gains,
        place_jerk_channel<Scalar>(Scalar(k.jerk_omega), Scalar(k.jerk_zeta), Scalar(k.jerk_alpha)).gains,
        Scalar(k.yaw_p));
    g.k_a_a.setConstant(Scalar(k.k_a_a));
    g.k_i_a = Vector3(Scalar(0), Scalar(0), Scalar(k.accel_k_i));
    return g;
  }

  /// The tuned defaults of docs/flight.md (control/controller_gains.hpp, the one source):
  /// jerk channel omega = 4 rad/s, zeta = 0.8, real pole at 2 omega; acceleration channel
  /// omega = 4 rad/s, zeta = 0.8; yaw P = 2/s, I = 0.
  static PositionGains defaults() { return from(ControllerGains()); }
};

/// Limits of the outer loop. The thrust range also bounds the divisions of eq (14).
template <class Scalar = double>
struct PositionLimits {
  Scalar thrust_min = Scalar(0.5);              ///< lowest thrust command [m/s^2], > 0
  Scalar thrust_max = Scalar(4 * kGravity);     ///< highest thrust command [m/s^2]
  Scalar rate_max_xy = Scalar(10);              ///< |w_x|, |w_y| bound [rad/s]
  Scalar rate_max_z = Scalar(4);                ///< |w_z| bound [rad/s]
  Scalar yaw_integral_max = Scalar(1);          ///< |integral of yaw error| bound [rad s]
  /// Bound on each axis of the integral term k_i_a * int e_p [m/s^2] (anti-windup; 0.5 g
  /// covers a thrust shortfall of a third: 20 % mass and 15 % k_T error together).
  Scalar position_integral_max = Scalar(0.5 * kGravity);
  Scalar angular_acceleration_ff_max = Scalar(100);  ///< |w_dot_ff| bound per axis [rad/s^2]
  Scalar gravity = Scalar(kGravity);            ///< [m/s^2]
  bool angular_acceleration_feedforward = true;  ///< emit w_dot_B_ff from snap and yaw accel.
};

/// The inversion-based position controller (outer loop). Construct, set gains (checked),
/// then call update() at the control rate. update() never allocates, never throws and
/// calls exactly one transcendental function.
template <class Scalar = double>
class PositionController {
 public:
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Gains = PositionGains<Scalar>;
  using Limits = PositionLimits<Scalar>;
  using Command = RateThrustCommand<Scalar>;

  /// Default gains and limits (PositionGains::defaults()).
  PositionController() : gains_(Gains::defaults()) {}

  /// Check and take gains: every gain finite and >= 0, else kInvalidArgument and the
  /// previous gains stay.
  Error set_gains(const Gains& g) {
    const Vector3* v[7] = {&g.k_p_a, &g.k_v_a, &g.k_a_a, &g.k_p_j, &g.k_v_j, &g.k_a_j, &g.k_i_a};
    const char* names[7] = {"k_p_a", "k_v_a", "k_a_a", "k_p_j", "k_v_j", "k_a_j", "k_i_a"};
    for (int i = 0; i < 7; ++i)
      if (!detail::all_finite(*v[i]) || (v[i]->array() < Scalar(0)).any())
        return make_error(Status::kInvalidArgument, "position gains: %s must be finite and >= 0", names[i]);
    if (!(math::finite(g.k_yaw) && g.k_yaw >= 0 && math::finite(g.k_yaw_i) && g.k_yaw_i >= 0))
      return make_error(Status::kInvalidArgument, "position gains: yaw gains must be finite and >= 0");
    gains_ = g;
    return ok_error();
  }

  /// Check and take limits: 0 < thrust_min < thrust_max, positive finite bounds.
  Error set_limits(const Limits& l) {
    if (!(math::finite(l.thrust_min) && math::finite(l.thrust_max) && l.thrust_min > Scalar(1e-3) &&
          l.thrust_max > l.thrust_min))
      return make_error(Status::kInvalidArgument, "position limits: need 1e-3 < thrust_min < thrust_max");
    if (!(detail::positive_finite(l.rate_max_xy) && detail::positive_finite(l.rate_max_z) &&
          detail::positive_finite(l.yaw_integral_max) && detail::positive_finite(l.position_integral_max) &&
          detail::positive_finite(l.angular_acceleration_ff_max) &&
          detail::positive_finite(l.gravity)))
      return make_error(Status::kInvalidArgument, "position limits: bounds and gravity must be positive and finite");
    limits_ = l;
    return ok_error();
  }

  /// The linear rotor drag D = diag(d) [1/s] fed forward (control/rotor_drag.hpp: u_a gets
  /// R D R' v_ref, u_j its derivative); 0 (default): none. Each d_i finite in [0, 100], else
  /// kInvalidArgument and the previous value stays.
  Error set_rotor_drag(const Vector3& d) { return drag_.set(d, "position controller"); }
  const Vector3& rotor_drag() const { return drag_.d(); }

  /// set_gains() for gains known to pass its checks (scaled copies of checked ones: the
  /// control chain after a rotor failure): no check, no message formatted (callable in flight).
  void set_gains_checked(const Gains& g) { gains_ = g; }
  /// The roll/pitch rate bound, known positive and finite [rad/s] (as set_gains_checked).
  void set_rate_max_xy_checked(Scalar rate_max_xy) { limits_.rate_max_xy = rate_max_xy; }

  const Gains& gains() const { return gains_; }
  const Limits& limits() const { return limits_; }

  /// Clear the integrators (yaw, position).
  void reset() {
    yaw_integral_ = Scalar(0);
    position_integral_.setZero();
  }

  /// The integral term k_i_a * int e_p currently added to u_a [m/s^2].
  Vector3 position_integral_term() const { return position_integral_; }

  /// One outer-loop step. dt [s] is the time since the last call (for the integrators; a
  /// non-finite, negative or >= 1 s dt freezes them). Always returns a finite, bounded command:
  /// with a non-finite reference or state, or a zero quaternion, a safe command (zero
  /// rates, thrust g, status kInvalidArgument) with flags saying why.
  Command update(const FlatReference<Scalar>& ref, const VehicleState<Scalar>& state, Scalar dt) {
    Command cmd;
    const Scalar g = limits_.gravity;
    cmd.thrust = g;
    Matrix3 R_WB;
    const bool att_ok = detail::rotation_from_quaternion(state.q_WB, &R_WB);  // checks q
    const auto x_B = R_WB.col(0);
    const auto y_B = R_WB.col(1);
    const auto z_B = R_WB.col(2);

    // --- eq (11)-(12): per-axis state feedback plus feed-forward ------------------------
    const Vector3 e_p = ref.p - state.p_W;
    const Vector3 e_v = ref.v - state.v_W;
    const Vector3 e_a = ref.a - state.a_W;
    // per axis, summed left to right: u_a = a_ref + k_p_a e_p + k_v_a e_v + k_a_a e_a + integral
    Vector3 u_a, u_j;
    FLATRATE_UNROLL
    for (int k = 0; k < 3; ++k) {
      u_a(k) = ref.a(k) + gains_.k_p_a(k) * e_p(k) + gains_.k_v_a(k) * e_v(k) + gains_.k_a_a(k) * e_a(k) +
               position_integral_(k);
      u_j(k) = ref.j(k) + gains_.k_p_j(k) * e_p(k) + gains_.k_v_j(k) * e_v(k) + gains_.k_a_j(k) * e_a(k);
    }
    // Rotor drag (Faessler et al. 2018, control/rotor_drag.hpp): the thrust vector also makes
    // R D R' v_ref, and its rotation the derivative of that. e_a compares with the measured
    // acceleration, which the drag is part of, so only the pseudo commands get the terms.
    if (FLATRATE_UNLIKELY(drag_.on())) add_drag(R_WB, state.w_B, ref, &u_a, &u_j);

    // --- guard the inputs ---------------------------------------------------------------
    // One branch for the common case. u_a and u_j are finite iff p, v, a, j of the reference
    // and p_W, v_W, a_W of the state all are (or a product overflowed): a NaN or an infinity
    // reaches every sum it enters, also through a zero gain (0 * inf is NaN), and no flag
    // short of -ffinite-math-only (refused, flatrate/finite.hpp) may fold that away. So 14
    // probes stand for 29 inputs; only when one fails are the culprits sorted out.
    const Scalar probe = detail::nan_probe(u_a) + detail::nan_probe(u_j) + detail::nan_probe(ref.snap) +
                         detail::nan_probe_scalar(ref.yaw_rate) + detail::nan_probe_scalar(ref.yaw_acceleration) +
                         detail::nan_probe(state.w_B);
    bool ref_ok = ref.yaw < Scalar(1e6) && ref.yaw > Scalar(-1e6);
    bool state_ok = true;
    if (FLATRATE_UNLIKELY(!(probe == Scalar(0)))) {  // a non-finite input, or finite ones that overflowed
      ref_ok = ref_ok && detail::all_finite(ref.p) && detail::all_finite(ref.v) && detail::all_finite(ref.a) &&
               detail::all_finite(ref.j) && detail::all_finite(ref.snap) && math::finite(ref.yaw_rate) &&
               math::finite(ref.yaw_acceleration);
      state_ok = detail::all_finite(state.p_W) && detail::all_finite(state.v_W) && detail::all_finite(state.a_W) &&
                 detail::all_finite(state.w_B);
    }
    if (!(ref_ok && state_ok && att_ok)) {
      cmd.status = Status::kInvalidArgument;
      cmd.flags = (ref_ok ? 0u : kFlagNonFiniteReference) | (state_ok ? 0u : kFlagNonFiniteState) |
                  (att_ok ? 0u : kFlagInvalidAttitude);
      return cmd;
    }
    // From here every input is finite. A value can still overflow to inf or NaN (finite inputs
    // near 1e308); each bounded quantity below is checked where it leaves its bound, off the
    // common path, and such a step ends in the safe command with kFlagNonFiniteOutput.
    bool overflow = false;

    // --- eq (13): thrust along z_B -----------------------------------------------------
    Scalar T = z_B.dot(u_a) + g * z_B.z();
    std::uint32_t flags = kFlagNone;
    if (!(T >= limits_.thrust_min)) {  // also catches NaN
      overflow = !math::finite(T);
      T = limits_.thrust_min;
      flags |= kFlagThrustLimited;
    } else if (T > limits_.thrust_max) {
      overflow = !math::finite(T);
      T = limits_.thrust_max;
      flags |= kFlagThrustLimited;
    }
    const Scalar inv_T = Scalar(1) / T;  // T >= thrust_min > 0

    // --- integral action on the position error (held in u_a units, k_i_a * int e_p) ---------
    // Frozen while the thrust is limited (no windup against the rotors' range) and bounded
    // per axis by position_integral_max. A wrong mass or k_T scales the achieved thrust, and
    // in a steady wind eq (13)'s projection z_B . (u_a + g e_z) falls short of the tilted
    // thrust the drag needs: both leave a steady height error that this removes.
    if (dt > Scalar(0) && dt < Scalar(1) && !(flags & kFlagThrustLimited)) {
      const Scalar imax = limits_.position_integral_max;
      FLATRATE_UNROLL
      for (int k = 0; k < 3; ++k) {
        if (gains_.k_i_a(k) == Scalar(0)) continue;
        const Scalar v = position_integral_(k) + gains_.k_i_a(k) * e_p(k) * dt;
        position_integral_(k) = v > imax ? imax : (v < -imax ? -imax : v);  // inf bounded too
      }
    }

    // --- eq (14): roll and pitch rates from the jerk command ------------------------------
    Scalar w_x = -y_B.dot(u_j) * inv_T;
    Scalar w_y = x_B.dot(u_j) * inv_T;

    // --- yaw P(I) and the heading rate (exact form of eq 8, control/heading.hpp) -------------
    // Heading of x_B in the horizontal plane: the one atan2 of the control step.
    // With ref.follow_heading the reference heading is the current one: no yaw error, no
    // call.
    const Scalar e_yaw = ref.follow_heading ? Scalar(0) : math::wrap_angle(ref.yaw - math::atan2(R_WB(1, 0), R_WB(0, 0)));
    if (!ref.follow_heading && dt > Scalar(0) && dt < Scalar(1) && gains_.k_yaw_i > Scalar(0)) {
      yaw_integral_ += e_yaw * dt;
      if (yaw_integral_ > limits_.yaw_integral_max) {
        yaw_integral_ = limits_.yaw_integral_max;
        flags |= kFlagYawIntegratorLimited;
      } else if (yaw_integral_ < -limits_.yaw_integral_max) {
        yaw_integral_ = -limits_.yaw_integral_max;
        flags |= kFlagYawIntegratorLimited;
      }
    }
    const Scalar yaw_rate =
        ref.follow_heading ? Scalar(0) : ref.yaw_rate + gains_.k_yaw * e_yaw + gains_.k_yaw_i * yaw_integral_;
    // --- bound the rates; w_z from the bounded w_y (what is commanded) -------------------------
    const Scalar rxy = limits_.rate_max_xy, rz = limits_.rate_max_z;
    if (!(w_x <= rxy && w_x >= -rxy) || !(w_y <= rxy && w_y >= -rxy)) {
      overflow = overflow || !(math::finite(w_x) && math::finite(w_y));
      w_x = math::clamp(w_x, -rxy, rxy);
      w_y = math::clamp(w_y, -rxy, rxy);
      flags |= kFlagRateLimited;
    }
    // The paper's eq (8), w_z = psi_dot z_W . z_B, leaves out how the pitch rate turns the
    // heading; the exact map (heading_body_rate) keeps it, at the cost of one division. The
    // coupling is fed forward from the reference's pitch rate x_B . j_ref / T (eq 6 with the
    // reference jerk): the feedback part of w_y (noisy through e_a) would turn into yaw
    // activity, which the rotors' asymmetric spin-up/down lag turns into thrust noise (on
    // `fast3d` with the paper's noise the z error grew from 0.56 to 0.93 cm RMS with the full
    // w_y). The heading error the feedback part leaves is the yaw P loop's. On the reference
    // (zero errors) both are the same, and the map is exact.
    Scalar w_y_ff = x_B.dot(ref.j) * inv_T;
    if (!(w_y_ff <= rxy && w_y_ff >= -rxy)) {
      overflow = overflow || !math::finite(w_y_ff);
      w_y_ff = math::clamp(w_y_ff, -rxy, rxy);
    }
    Scalar w_z = heading_body_rate<Scalar>(R_WB, yaw_rate, w_y_ff);
    if (!(w_z <= rz && w_z >= -rz)) {
      overflow = overflow || !math::finite(w_z);
      w_z = math::clamp(w_z, -rz, rz);
      flags |= kFlagRateLimited;
    }
    cmd.w_B = Vector3(w_x, w_y, w_z);
    cmd.thrust = T;

    // --- angular-acceleration feed-forward (derivative of eq 4 and of the heading rate) ------
    // With h = R' j / T: T w_dot_y = x_B.s - T w_x w_z - 2 T_dot w_y,
    //                    T w_dot_x = -y_B.s + T w_y w_z - 2 T_dot w_x, T_dot = z_B.j (eq 7),
    // and w_dot_z the derivative of heading_body_rate (heading_body_acceleration). docs/control.md.
    if (limits_.angular_acceleration_feedforward) {
      const Scalar T_dot = z_B.dot(u_j);
      const Scalar s_x = x_B.dot(ref.snap), s_y = y_B.dot(ref.snap);
      const Scalar amax = limits_.angular_acceleration_ff_max;
      Scalar wd_x = (-s_y - Scalar(2) * T_dot * w_x) * inv_T + w_y * w_z;
      Scalar wd_y = (s_x - Scalar(2) * T_dot * w_y) * inv_T - w_x * w_z;
      const Scalar yaw_acc = ref.follow_heading ? Scalar(0) : ref.yaw_acceleration;
      Scalar wd_z = heading_body_acceleration<Scalar>(R_WB, Vector3(w_x, w_y_ff, w_z), yaw_rate, yaw_acc, wd_y);
      if (!(wd_x <= amax && wd_x >= -amax && wd_y <= amax && wd_y >= -amax && wd_z <= amax && wd_z >= -amax)) {
        overflow = overflow || !(math::finite(wd_x) && math::finite(wd_y) && math::finite(wd_z));
        wd_x = math::clamp(wd_x, -amax, amax);
        wd_y = math::clamp(wd_y, -amax, amax);
        wd_z = math::clamp(wd_z, -amax, amax);
      }
      cmd.w_dot_B_ff = Vector3(wd_x, wd_y, wd_z);
    }

    // --- last line of defence: an overflow in a finite input ------------------------------
    if (overflow) {
      cmd.w_B.setZero();
      cmd.w_dot_B_ff.setZero();
      cmd.thrust = g;
      cmd.status = Status::kInvalidArgument;
      cmd.flags = flags | kFlagNonFiniteOutput;
      return cmd;
    }
    cmd.flags = flags;
    cmd.status = flags == kFlagNone ? Status::kOk : Status::kLimited;
    return cmd;
  }

 private:
  // The drag's terms added to the pseudo commands, out of the step's way: inline, even when
  // not taken, the branch cost the control step 9-12 instructions (bench/README.md).
  FLATRATE_NOINLINE void add_drag(const Matrix3& R_WB, const Vector3& w_B, const FlatReference<Scalar>& ref,
                                  Vector3* u_a, Vector3* u_j) const {
    const DragFeedForward<Scalar> ff = drag_.feedforward(R_WB, w_B, ref.v, ref.a);
    *u_a += ff.a;
    *u_j += ff.j;
  }
  Gains gains_;
  Limits limits_;
  Scalar yaw_integral_ = Scalar(0);  // [rad s]
  Vector3 position_integral_ = Vector3::Zero();  // k_i_a * int e_p [m/s^2]
  RotorDrag<Scalar> drag_;  // D fed forward (0: none)
};

using PositionControllerD = PositionController<double>;
using PositionControllerF = PositionController<float>;

}  // namespace flatrate
