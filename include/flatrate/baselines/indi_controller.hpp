// flatrate — COMPARISON CONTROLLER, not the library's controller: a flatness-based reference
// with incremental nonlinear dynamic inversion (INDI) on the specific force and on the angular
// acceleration, written from E. Tal, S. Karaman, "Accurate Tracking of Aggressive Quadrotor
// Trajectories using Incremental Nonlinear Dynamic Inversion and Differential Flatness"
// (CDC 2018; IEEE TCST 2021) and E. J. J. Smeur, Q. Chu, G. de Croon, "Adaptive Incremental
// Nonlinear Dynamic Inversion for Attitude Control of Micro Air Vehicles" (JGCD 2016), for the
// comparison of issue 26. Held to the rules of the other outer loops: finite, bounded output for
// any input, no heap, float and double, and the same u_i = [w_dot; T] for the same Allocator.
//
// In this library's z-up world, mass-normalized thrust and angular acceleration (the allocation
// takes u_i = [w_dot; T], so "torque" is J w_dot and "force" is m T; eq 15 of the paper):
//
//   a_c   = a_ref + k_p e_p + k_v e_v                        position PD and feed-forward
//   tau_c = H[T_r z_B] + a_c - H[a]                          INDI on the specific force: the
//           thrust vector the rotors make (filtered) plus the acceleration still missing
//           (filtered measured acceleration a, gravity removed: H[a] + g e_z - H[T_r z_B] is
//           the external specific force, wind and drag included, that the increment removes)
//   T_c   = tau_c . z_B                                      thrust along the current body axis
//   R_c   = the attitude with z axis tau_c / |tau_c| and the reference heading (heading.hpp)
//   W_r, W_r_dot  from the reference jerk and snap through the flat map with R_c, |tau_c|
//           (the angular-rate and angular-acceleration feed-forward of Tal & Karaman)
//   W_c   = R' R_c W_r - k_att e_R,  e_R = 1/2 vee(R_c' R - R' R_c)        (Lee's error)
//   alpha_c = R' R_c W_r_dot + k_rate (W_c - W)              rate P loop and feed-forward
//   w_dot_c = H[w_dot_r] + alpha_c - H[W]'                   INDI on the angular acceleration:
//           the angular acceleration the rotors make (filtered) plus what is still missing
//           (H[W]' the derivative of the filtered gyro)
//
// H is one second-order low-pass filter (Butterworth, cutoff `filter_hz`), applied alike to the
// measured side (gyro, accelerometer) and to the rotors' side, as INDI requires: with the
// effectiveness right the increment cancels the filter and w_dot tracks alpha_c through the
// motors alone. The rotors' side u_r = [w_dot_r; T_r] is a first-order motor model (time
// constant `motor_tau`) of what the allocation achieved last step (observe_applied: its
// saturation is part of what INDI sees), corrected below `correction_hz` towards the virtual
// input of the measured rotor speeds (effectiveness times n^2; observe_rotor_output) where the
// vehicle reports them: a failed or weak rotor shows within a fraction of a second, and the
// readings' quantization stays out of the loop's bandwidth. The
// filter is discretized by the bilinear transform (stable for any step), the motor model by
// backward Euler: no transcendental call besides the reference heading's cos and sin.
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "flatrate/baselines/flat_attitude.hpp"
#include "flatrate/control/heading.hpp"
#include "flatrate/control/low_pass.hpp"
#include "flatrate/control/math.hpp"
#include "flatrate/control/rotor_drag.hpp"
#include "flatrate/control/types.hpp"
#include "flatrate/status.hpp"

namespace flatrate {
namespace baselines {

/// Gains and settings of the INDI controller, per unit mass / unit inertia.
template <class Scalar = double>
struct IndiGains {
  Scalar k_p = Scalar(16);      ///< position [1/s^2]
  Scalar k_v = Scalar(6.4);     ///< velocity [1/s]
  Scalar k_att = Scalar(12.5);  ///< attitude, roll and pitch [1/s] (yaw: k_att_z)
  Scalar k_att_z = Scalar(6.25);  ///< attitude, yaw [1/s]
  Scalar k_rate = Scalar(32);   ///< rate, roll and pitch [1/s] (yaw: k_rate_z)
  Scalar k_rate_z = Scalar(16); ///< rate, yaw [1/s]
  Scalar filter_hz = Scalar(30);   ///< cutoff of the second-order low-pass H [Hz]
  Scalar motor_tau = Scalar(0.025);  ///< first-order motor model [s] (0: no lag modelled)
  /// The measured rotor output corrects the motor model below this frequency [Hz] (a
  /// complementary split: the model above it). Quantized readings in the loop itself (the
  /// FireFly's 5.3 rad/s steps, eq 19) limit-cycle the thrust: 6 cm RMS height error in a
  /// hover at a 60 Hz filter, against 0.56 cm on the model (bench/README.md, "INDI").
  Scalar correction_hz = Scalar(2);
  Scalar thrust_min = Scalar(0.5);           ///< [m/s^2]
  Scalar thrust_max = Scalar(4 * kGravity);  ///< [m/s^2]
  Scalar rate_max_xy = Scalar(10);  ///< |W_c| bound, roll and pitch [rad/s]
  Scalar rate_max_z = Scalar(4);    ///< |W_c| bound, yaw [rad/s]
  Scalar w_dot_max = Scalar(200);   ///< |w_dot_c| bound per axis [rad/s^2]
  Scalar gravity = Scalar(kGravity);
};

/// The flatness-based INDI controller (Tal & Karaman 2018/2021, Smeur et al. 2016).
template <class Scalar = double>
class IndiController {
 public:
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Vector4 = Eigen::Matrix<Scalar, 4, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Gains = IndiGains<Scalar>;

  /// The linear rotor drag D = diag(d) [1/s] (control/rotor_drag.hpp); 0 (default): none. The
  /// thrust needs no drag term here: the specific-force increment measures the drag with the
  /// rest of the external force. Only the flat map's jerk gets the drag's derivative, for the
  /// body rates and the angular acceleration fed forward.
  Error set_rotor_drag(const Vector3& d) { return drag_.set(d, "indi"); }

  /// Check and take gains (finite; the loop gains and bounds positive, motor_tau >= 0, the
  /// thrust range ordered, the filter's cutoff in (0, 1000] Hz). The filters restart.
  Error set_gains(const Gains& g) {
    const Scalar v[13] = {g.k_p,        g.k_v,         g.k_att,       g.k_att_z,   g.k_rate,
                          g.k_rate_z,   g.filter_hz,   g.correction_hz, g.thrust_min, g.rate_max_xy,
                          g.rate_max_z, g.w_dot_max,   g.gravity};
    const char* const names[13] = {"k_p",        "k_v",        "k_att",         "k_att_z",    "k_rate",
                                   "k_rate_z",   "filter_hz",  "correction_hz", "thrust_min", "rate_max_xy",
                                   "rate_max_z", "w_dot_max",  "gravity"};
    for (int i = 0; i < 13; ++i)
      if (!(math::finite(v[i]) && v[i] > Scalar(0)))
        return make_error(Status::kInvalidArgument, "indi: %s must be positive and finite", names[i]);
    if (!(math::finite(g.motor_tau) && g.motor_tau >= Scalar(0)))
      return make_error(Status::kInvalidArgument, "indi: motor_tau must be finite and >= 0");
    if (!(g.filter_hz <= Scalar(1000))) return make_error(Status::kInvalidArgument, "indi: filter_hz must be <= 1000");
    if (!(math::finite(g.thrust_max) && g.thrust_max > g.thrust_min))
      return make_error(Status::kInvalidArgument, "indi: thrust range empty");
    gains_ = g;
    started_ = false;
    return ok_error();
  }
  const Gains& gains() const { return gains_; }
  /// set_gains() for gains known to pass its checks (scaled copies of checked ones: the control
  /// chain after a rotor failure), keeping the filters and the motor model; no message formatted.
  void set_gains_checked(const Gains& g) { gains_ = g; }

  /// Forget the filters and the motor model: the next update() starts them on its inputs.
  void reset() {
    started_ = false;
    measured_fresh_ = false;
    applied_valid_ = false;
  }

  /// What the allocation achieved with the last command, u = [w_dot; T] of its rotor speeds
  /// (the motor model's input for the next step). Non-finite input is ignored.
  void observe_applied(const Vector4& u) {
    if (!detail::all_finite(u)) return;
    applied_ = u;
    applied_valid_ = true;
  }
  /// The virtual input of measured rotor speeds (effectiveness times n^2): the next update()
  /// corrects its motor model towards it below correction_hz (the first update() after a restart
  /// starts on it). Non-finite input is ignored.
  void observe_rotor_output(const Vector4& u) {
    if (!detail::all_finite(u)) return;
    measured_ = u;
    measured_fresh_ = true;
  }
  /// True when the last update() had a measured rotor output to correct the motor model with.
  bool used_measured_rotors() const { return used_measured_; }
  /// The filtered external specific force H[a] + g e_z - H[T_r z_B] the last update() removed,
  /// W [m/s^2] (wind, drag, a wrong mass or k_T).
  Vector3 external_specific_force() const { return external_; }

  /// One step at the control rate; dt [s] since the last step (the filters and the motor
  /// model; a step that is not in (0, 0.1) s restarts them on this step's inputs). Always
  /// finite: with a non-finite reference or state, or a zero quaternion, hover thrust and zero
  /// angular acceleration with kInvalidArgument and flags saying why.
  VirtualCommand<Scalar> update(const FlatReference<Scalar>& ref, const VehicleState<Scalar>& state, Scalar dt) {
    VirtualCommand<Scalar> out;
    const Scalar g = gains_.gravity;
    out.u_i = VirtualInput<Scalar>(Scalar(0), Scalar(0), Scalar(0), g);
    Matrix3 R;
    const bool ref_ok =
        detail::all_finite_of<Scalar>(ref.p, ref.v, ref.a, ref.j, ref.snap, ref.yaw_rate, ref.yaw_acceleration) &&
        ref.yaw < Scalar(1e6) && ref.yaw > Scalar(-1e6);
    const bool state_ok = detail::all_finite_of<Scalar>(state.p_W, state.v_W, state.a_W, state.w_B);
    const bool att_ok = detail::rotation_from_quaternion(state.q_WB, &R);
    if (!(ref_ok && state_ok && att_ok)) {
      out.status = Status::kInvalidArgument;
      out.flags = (ref_ok ? 0u : kFlagNonFiniteReference) | (state_ok ? 0u : kFlagNonFiniteState) |
                  (att_ok ? 0u : kFlagInvalidAttitude);
      return out;
    }
    const Vector3 z_B = R.col(2);

    // --- the rotors' side u_r: the motor model of the last achieved command, corrected towards
    // the measured rotor output below correction_hz ----------------------------------------------
    const bool stepping = started_ && dt > Scalar(0) && dt < Scalar(0.1);
    if (!stepping || !applied_valid_) {
      // No history: the rotors taken as making what the accelerometer shows along z_B (no
      // external force) and no angular acceleration; the measured output where there is one.
      model_ = measured_fresh_ ? measured_
                               : Vector4(Scalar(0), Scalar(0), Scalar(0), (state.a_W + g * Vector3::UnitZ()).dot(z_B));
      correction_.setZero();
    } else {
      if (gains_.motor_tau > Scalar(0)) {
        model_ += dt / (gains_.motor_tau + dt) * (applied_ - model_);  // backward Euler of the lag
      } else {
        model_ = applied_;
      }
      if (measured_fresh_) {
        const Scalar tc = Scalar(1) / (Scalar(2 * 3.14159265358979323846) * gains_.correction_hz);
        correction_ += dt / (tc + dt) * (measured_ - model_ - correction_);
      }
    }
    used_measured_ = measured_fresh_;
    measured_fresh_ = false;
    const Vector4 rotors = model_ + correction_;
    const Vector3 thrust_vector = rotors(3) * z_B;  // T_r z_B, W
    const Vector3 w_dot_r = rotors.template head<3>();

    // --- H on both sides ----------------------------------------------------------------------
    if (!stepping) {
      acceleration_.reset(state.a_W);
      thrust_vector_.reset(thrust_vector);
      rate_.reset(state.w_B);
      w_dot_rotors_.reset(w_dot_r);
      started_ = true;
    } else {
      const Scalar w = Scalar(2 * 3.14159265358979323846) * gains_.filter_hz, zeta = Scalar(0.70710678118654752);
      acceleration_.step(state.a_W, w, zeta, dt);
      thrust_vector_.step(thrust_vector, w, zeta, dt);
      rate_.step(state.w_B, w, zeta, dt);
      w_dot_rotors_.step(w_dot_r, w, zeta, dt);
    }

    std::uint32_t flags = kFlagNone;
    // --- INDI on the specific force -------------------------------------------------------------
    const Vector3 a_c = ref.a + gains_.k_p * (ref.p - state.p_W) + gains_.k_v * (ref.v - state.v_W);
    external_ = acceleration_.y + g * Vector3::UnitZ() - thrust_vector_.y;
    const Vector3 tau_c = a_c + g * Vector3::UnitZ() - external_;
    Scalar T = tau_c.dot(z_B);
    if (!(T >= gains_.thrust_min)) {
      T = gains_.thrust_min;
      flags |= kFlagThrustLimited;
    } else if (T > gains_.thrust_max) {
      T = gains_.thrust_max;
      flags |= kFlagThrustLimited;
    }
    // --- the attitude asked for, and the flat map's rate and angular-acceleration feed-forward --
    // (flat_attitude.hpp, shared with SE(3))
    const Vector3 j = drag_.on() ? Vector3(ref.j + drag_.feedforward(R, state.w_B, ref.v, ref.a).j) : ref.j;
    const FlatAttitude<Scalar> fa = flat_attitude<Scalar>(tau_c, ref, R, gains_.thrust_min, j);
    const Matrix3& R_c = fa.R_d;
    const Vector3& W_r = fa.W_d;
    const Scalar inv_F = fa.inv_F, yaw_rate = fa.yaw_rate;
    const Scalar yaw_acc = ref.follow_heading ? Scalar(0) : ref.yaw_acceleration;
    // d/dt of W_r (with T_dot = z_c . j): as the inversion's feed-forward (position_controller.hpp)
    const Scalar T_dot = R_c.col(2).dot(j);
    const Scalar Wd_x = (-R_c.col(1).dot(ref.snap) - Scalar(2) * T_dot * W_r.x()) * inv_F + W_r.y() * W_r.z();
    const Scalar Wd_y = (R_c.col(0).dot(ref.snap) - Scalar(2) * T_dot * W_r.y()) * inv_F - W_r.x() * W_r.z();
    const Vector3 W_r_dot(Wd_x, Wd_y, heading_body_acceleration<Scalar>(R_c, W_r, yaw_rate, yaw_acc, Wd_y));

    // --- attitude -> rates -> angular acceleration asked for -----------------------------------
    Matrix3 X;  // R_c' R
    const Vector3 e_R = attitude_error<Scalar>(R_c, R, &X);
    const Matrix3 Xt = X.transpose();  // R' R_c
    Vector3 W_c = Xt * W_r - Vector3(gains_.k_att * e_R.x(), gains_.k_att * e_R.y(), gains_.k_att_z * e_R.z());
    const Scalar rxy = gains_.rate_max_xy, rz = gains_.rate_max_z;
    if (!(W_c.x() <= rxy && W_c.x() >= -rxy && W_c.y() <= rxy && W_c.y() >= -rxy && W_c.z() <= rz &&
          W_c.z() >= -rz)) {
      W_c = Vector3(math::clamp(W_c.x(), -rxy, rxy), math::clamp(W_c.y(), -rxy, rxy), math::clamp(W_c.z(), -rz, rz));
      flags |= kFlagRateLimited;
    }
    const Vector3 e_W = W_c - state.w_B;
    const Vector3 alpha_c =
        Xt * W_r_dot + Vector3(gains_.k_rate * e_W.x(), gains_.k_rate * e_W.y(), gains_.k_rate_z * e_W.z());
    // --- INDI on the angular acceleration -------------------------------------------------------
    Vector3 w_dot = w_dot_rotors_.y + alpha_c - rate_.y_dot;
    const Scalar m = gains_.w_dot_max;
    for (int i = 0; i < 3; ++i)
      if (!(w_dot(i) <= m && w_dot(i) >= -m)) {
        w_dot(i) = math::clamp(w_dot(i), -m, m);
        flags |= kFlagRateLimited;
      }
    out.u_i = VirtualInput<Scalar>(w_dot(0), w_dot(1), w_dot(2), T);
    if (!detail::all_finite(out.u_i) || !detail::all_finite(external_)) {
      out.u_i = VirtualInput<Scalar>(Scalar(0), Scalar(0), Scalar(0), g);
      out.status = Status::kInvalidArgument;
      out.flags = flags | kFlagNonFiniteOutput;
      started_ = false;  // the filters may hold the overflow: start again
      return out;
    }
    out.flags = flags;
    out.status = flags == kFlagNone ? Status::kOk : Status::kLimited;
    return out;
  }

 private:
  Gains gains_;
  bool started_ = false;
  bool measured_fresh_ = false, used_measured_ = false, applied_valid_ = false;
  Vector4 applied_ = Vector4::Zero(), measured_ = Vector4::Zero();
  Vector4 model_ = Vector4::Zero();       // the motor model of the achieved commands
  Vector4 correction_ = Vector4::Zero();  // measured - model below correction_hz
  Vector3 external_ = Vector3::Zero();
  SecondOrderLowPass<Scalar, 3> acceleration_, thrust_vector_, rate_, w_dot_rotors_;
  RotorDrag<Scalar> drag_;  // D fed forward into the flat map's jerk (0: none)
};

using IndiControllerD = IndiController<double>;
using IndiControllerF = IndiController<float>;

}  // namespace baselines
}  // namespace flatrate
