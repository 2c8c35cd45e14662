// flatrate — error-state (indirect) EKF for pose + IMU fusion.
//
// Nominal state (paper eq (1), Achtelik et al. IROS 2013, Sec. II-A):
//   x = [p_W, v_W, q_WB, b_w, b_a]
// with the IMU driving the prediction at its own rate (1 kHz in the paper, Sec. II-C) and
// pose or position measurements (20 Hz, σ = 1 cm in the paper's tests, Sec. V) correcting it.
// The framework is that of Weiss et al., "Versatile distributed pose estimation and sensor
// self-calibration for an autonomous MAV", ICRA 2012 (the paper's reference [3]), reduced to
// the part of the state the controller needs. The error-state equations follow the
// derivation in J. Solà, "Quaternion kinematics for the error-state Kalman filter", 2017
// (local attitude error, Sec. 5 and 7 there); docs/estimation_pose_ekf.md summarises it.
//
// Header-only, Eigen only, fixed-size types: predict() and the update functions never
// allocate heap memory, never throw and never print.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <limits>

#include "flatrate/status.hpp"

namespace flatrate {

/// Noise model, measurement model and gates of the PoseEkf. All densities are
/// continuous-time (one-sided) noise densities; the filter discretises them with the
/// actual IMU period dt. Defaults: Analog Devices ADIS16448 (REFERENCES.md, "A MEMS IMU").
template <class Scalar>
struct PoseEkfOptions {
  /// Gyroscope white noise density [rad/s/√Hz] (ADIS16448: 3.39e-4).
  Scalar gyro_noise_density = Scalar(3.39e-4);
  /// Gyroscope bias random walk density [rad/s²/√Hz] (ADIS16448: 3.88e-5).
  Scalar gyro_bias_random_walk = Scalar(3.88e-5);
  /// Accelerometer white noise density [m/s²/√Hz] (ADIS16448: 4.0e-3).
  Scalar accel_noise_density = Scalar(4.0e-3);
  /// Accelerometer bias random walk density [m/s³/√Hz] (ADIS16448: 6.0e-3).
  Scalar accel_bias_random_walk = Scalar(6.0e-3);
  /// Gravity magnitude [m/s²]; world z is up, gravity is -gravity·e_z (DESIGN.md 3).
  Scalar gravity = Scalar(9.81);
  /// Standard deviation of a position measurement, per axis [m] (paper Sec. V: 1 cm).
  Scalar position_sigma = Scalar(0.01);
  /// Standard deviation of an attitude measurement, per axis of the local rotation
  /// error [rad].
  Scalar attitude_sigma = Scalar(0.01);
  /// Chi-square gate on the squared Mahalanobis distance of a pose innovation (6 DOF).
  /// Default: the 99.9 % quantile of χ²(6). +infinity disables the gate.
  Scalar gate_chi2_pose = Scalar(22.458);
  /// Chi-square gate for a position-only innovation (3 DOF). Default: the 99.9 %
  /// quantile of χ²(3). +infinity disables the gate.
  Scalar gate_chi2_position = Scalar(16.266);
  /// Largest accepted IMU period [s]; a longer gap is reported as bad input.
  Scalar max_imu_dt = Scalar(0.1);
  /// Accepted deviation of a quaternion's norm from 1 (it is normalised afterwards).
  Scalar quaternion_norm_tolerance = Scalar(1e-3);

  /// kOk, or kInvalidArgument naming the first field that is negative, zero where it
  /// must be positive, or not finite.
  Error validate() const {
    const Scalar nonneg[] = {gyro_noise_density, gyro_bias_random_walk, accel_noise_density,
                             accel_bias_random_walk, gravity};
    const char* nonneg_names[] = {"gyro_noise_density", "gyro_bias_random_walk",
                                  "accel_noise_density", "accel_bias_random_walk", "gravity"};
    for (int i = 0; i < 5; ++i) {
      if (!std::isfinite(nonneg[i]) || nonneg[i] < Scalar(0)) {
        return make_error(Status::kInvalidArgument,
                          "PoseEkfOptions.%s = %g must be finite and >= 0", nonneg_names[i],
                          static_cast<double>(nonneg[i]));
      }
    }
    const Scalar pos[] = {position_sigma, attitude_sigma, max_imu_dt, quaternion_norm_tolerance};
    const char* pos_names[] = {"position_sigma", "attitude_sigma", "max_imu_dt",
                               "quaternion_norm_tolerance"};
    for (int i = 0; i < 4; ++i) {
      if (!std::isfinite(pos[i]) || !(pos[i] > Scalar(0))) {
        return make_error(Status::kInvalidArgument,
                          "PoseEkfOptions.%s = %g must be finite and > 0", pos_names[i],
                          static_cast<double>(pos[i]));
      }
    }
    if (std::isnan(gate_chi2_pose) || !(gate_chi2_pose > Scalar(0))) {
      return make_error(Status::kInvalidArgument,
                        "PoseEkfOptions.gate_chi2_pose = %g must be > 0 (or +inf)",
                        static_cast<double>(gate_chi2_pose));
    }
    if (std::isnan(gate_chi2_position) || !(gate_chi2_position > Scalar(0))) {
      return make_error(Status::kInvalidArgument,
                        "PoseEkfOptions.gate_chi2_position = %g must be > 0 (or +inf)",
                        static_cast<double>(gate_chi2_position));
    }
    return ok_error();
  }
};

/// Initial nominal state and its (diagonal) uncertainty.
template <class Scalar>
struct PoseEkfInitialState {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  double t = 0.0;                                                   ///< time [s]
  Vector3 p_W = Vector3::Zero();                                    ///< position [m]
  Vector3 v_W = Vector3::Zero();                                    ///< velocity [m/s]
  Eigen::Quaternion<Scalar> q_WB = Eigen::Quaternion<Scalar>::Identity();  ///< attitude
  Vector3 b_w = Vector3::Zero();  ///< gyroscope bias [rad/s]
  Vector3 b_a = Vector3::Zero();  ///< accelerometer bias [m/s²]
  Scalar sigma_position = Scalar(0.1);   ///< per axis [m]
  Scalar sigma_velocity = Scalar(0.1);   ///< per axis [m/s]
  Scalar sigma_attitude = Scalar(0.1);   ///< per axis of the local rotation error [rad]
  /// Per axis [rad/s]; default the ADIS16448 turn-on bias σ (REFERENCES.md).
  Scalar sigma_gyro_bias = Scalar(8.7e-3);
  /// Per axis [m/s²]; default the ADIS16448 turn-on bias σ (REFERENCES.md).
  Scalar sigma_accel_bias = Scalar(0.196);
};

/// What happened to a measurement handed to PoseEkf::update_pose / update_position.
enum class PoseEkfVerdict : int {
  kApplied = 0,          ///< fused (at its capture time, then re-propagated to now)
  kRejectedOutlier,      ///< innovation failed the chi-square gate; state unchanged
  kRejectedTooOld,       ///< captured before the oldest buffered state; state unchanged
  kRejectedOutOfOrder,   ///< captured before an already fused measurement; state unchanged
  kRejectedInvalid,      ///< bad input or numerical failure; state unchanged
};

/// Result of a measurement update.
/// status: kOk when applied; kLimited for a gated outlier (a usable outcome: the filter
/// goes on without it); kNotAvailable for a measurement too old or out of order;
/// kInvalidArgument for bad input (non-finite values, bad quaternion, future stamp);
/// kNumericalError if the innovation covariance was not positive definite.
template <class Scalar>
struct PoseEkfUpdateResult {
  Status status = Status::kOk;  ///< see above
  Message message;              ///< empty when applied
  PoseEkfVerdict verdict = PoseEkfVerdict::kApplied;  ///< what happened
  /// Squared Mahalanobis distance r^T S^-1 r of the innovation (NaN if not computed).
  Scalar mahalanobis_sq = std::numeric_limits<Scalar>::quiet_NaN();
  Scalar gate = Scalar(0);  ///< the chi-square threshold it was compared with
  /// How many IMU samples back from the newest state the measurement was applied.
  int samples_back = 0;

  /// True when the measurement was fused.
  bool applied() const { return verdict == PoseEkfVerdict::kApplied; }
};

/// The estimate as the position controller consumes it (paper Sec. II-C, III-A).
template <class Scalar>
struct PoseEkfEstimate {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  double t = 0.0;          ///< time of the newest IMU sample [s]
  Vector3 p_W;             ///< position of the IMU in W [m]
  Vector3 v_W;             ///< velocity in W [m/s]
  Eigen::Quaternion<Scalar> q_WB;  ///< attitude (Hamilton, unit)
  Eigen::Matrix<Scalar, 3, 3> R_WB;  ///< attitude as rotation matrix, columns x_B y_B z_B
  Vector3 w_B;             ///< bias-corrected angular rate ω_m - b_w, body frame [rad/s]
  /// Bias-corrected acceleration in W, gravity removed: R_WB (f_m - b_a) - g e_z [m/s²].
  Vector3 a_W;
  Vector3 b_w;             ///< gyroscope bias estimate [rad/s]
  Vector3 b_a;             ///< accelerometer bias estimate [m/s²]
};

namespace pose_ekf_detail {

template <class Scalar>
Eigen::Matrix<Scalar, 3, 3> skew(const Eigen::Matrix<Scalar, 3, 1>& v) {
  Eigen::Matrix<Scalar, 3, 3> m;
  m << Scalar(0), -v.z(), v.y(), v.z(), Scalar(0), -v.x(), -v.y(), v.x(), Scalar(0);
  return m;
}

/// Quaternion exponential Exp(θ) = [cos(|θ|/2), sin(|θ|/2) θ/|θ|]. For small angles (all
/// IMU increments in normal flight) a Taylor series is used, so predict() calls no
/// transcendental function; its truncation error is below |θ|^6/46080.
template <class Scalar>
Eigen::Quaternion<Scalar> quat_exp(const Eigen::Matrix<Scalar, 3, 1>& theta) {
  const Scalar t2 = theta.squaredNorm();
  Scalar c, s;  // q = [c, s·θ]
  if (t2 < Scalar(0.0025)) {  // |θ| < 0.05 rad
    c = Scalar(1) - t2 / Scalar(8) + t2 * t2 / Scalar(384);
    s = Scalar(0.5) - t2 / Scalar(48) + t2 * t2 / Scalar(3840);
  } else {
    const Scalar t = std::sqrt(t2);
    c = std::cos(t / Scalar(2));
    s = std::sin(t / Scalar(2)) / t;
  }
  return Eigen::Quaternion<Scalar>(c, s * theta.x(), s * theta.y(), s * theta.z());
}

/// Quaternion logarithm of a unit quaternion: the rotation vector θ with Exp(θ) = ±q,
/// |θ| <= π.
template <class Scalar>
Eigen::Matrix<Scalar, 3, 1> quat_log(const Eigen::Quaternion<Scalar>& q_in) {
  Eigen::Quaternion<Scalar> q = q_in;
  if (q.w() < Scalar(0)) q.coeffs() = -q.coeffs();
  const Eigen::Matrix<Scalar, 3, 1> u = q.vec();
  const Scalar n = u.norm();
  if (n < Scalar(1e-6)) return (Scalar(2) / q.w()) * u;  // 2 atan(n/w)/n ≈ 2/w
  return (Scalar(2) * std::atan2(n, q.w()) / n) * u;
}

}  // namespace pose_ekf_detail

/// Error-state EKF fusing a 1 kHz IMU with pose (position + attitude) or position-only
/// measurements that arrive late.
///
/// Model (world W z-up, body B, Hamilton quaternion q_WB with R_WB = R(q_WB)):
///   gyroscope      ω_m = ω_B + b_w + n_w,        ḃ_w = n_bw
///   accelerometer  f_m = R_WBᵀ (a_W + g e_z) + b_a + n_a,   ḃ_a = n_ba
/// Nominal kinematics (paper eq (1) state): ṗ = v, v̇ = R (f_m - b_a) - g e_z,
/// q̇ = ½ q ⊗ [0, ω_m - b_w]. Error state (15): δx = [δp, δv, δθ, δb_w, δb_a], with the
/// attitude error local (body frame): q_true = q ⊗ Exp(δθ).
///
/// Latency: the filter keeps a ring buffer of the last `kBufferCapacity` IMU samples, each
/// with the nominal state and covariance after it. A measurement stamped with its capture
/// time is applied to the buffered state nearest to that time; the states and
/// covariances after it are then re-propagated through the stored IMU samples to the
/// newest one. Measurements must arrive in capture-time order (an older one than the last
/// fused is rejected as out of order); one older than the buffer is rejected as too old.
///
/// Size: about kBufferCapacity · (15² + 30) scalars (≈ 0.5 MB for double and the default
/// 256); construct it once (static storage or the heap) and reuse it.
///
/// \tparam Scalar float or double.
/// \tparam kBufferCapacity number of IMU samples kept for delayed measurements; the
///         default 256 covers 256 ms of latency at 1 kHz.
template <class Scalar, int kBufferCapacity = 256>
class PoseEkf {
  static_assert(kBufferCapacity >= 2, "the buffer needs at least two entries");

 public:
  static constexpr int kErrorDim = 15;  ///< dimension of the error state
  static constexpr int kP = 0;          ///< index of δp in the error state
  static constexpr int kV = 3;          ///< index of δv
  static constexpr int kTheta = 6;      ///< index of δθ (local attitude error)
  static constexpr int kBw = 9;         ///< index of δb_w
  static constexpr int kBa = 12;        ///< index of δb_a
  static constexpr int kCapacity = kBufferCapacity;  ///< buffer capacity [IMU samples]

  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;                   ///< 3-vector
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;                   ///< 3×3 matrix
  using Quaternion = Eigen::Quaternion<Scalar>;                  ///< Hamilton quaternion
  using Covariance = Eigen::Matrix<Scalar, kErrorDim, kErrorDim>;  ///< error covariance
  using Options = PoseEkfOptions<Scalar>;                        ///< options type
  using InitialState = PoseEkfInitialState<Scalar>;              ///< initial state type
  using UpdateResult = PoseEkfUpdateResult<Scalar>;              ///< update result type
  using Estimate = PoseEkfEstimate<Scalar>;                      ///< output type

  /// Nominal state (paper eq (1)).
  struct Nominal {
    Vector3 p_W = Vector3::Zero();               ///< position [m]
    Vector3 v_W = Vector3::Zero();               ///< velocity [m/s]
    Quaternion q_WB = Quaternion::Identity();    ///< attitude
    Vector3 b_w = Vector3::Zero();               ///< gyroscope bias [rad/s]
    Vector3 b_a = Vector3::Zero();               ///< accelerometer bias [m/s²]
  };

  /// Default options, state at rest at the origin with the default initial uncertainty.
  PoseEkf() { reset_unchecked(InitialState{}); }

  /// Validate options and the initial state, then restart the filter from it (the buffer
  /// is emptied). On error nothing changes.
  Error initialize(const Options& options, const InitialState& init) {
    Error e = options.validate();
    if (!e.ok()) return e;
    e = check_initial(init, options.quaternion_norm_tolerance);
    if (!e.ok()) return e;
    options_ = options;
    reset_unchecked(init);
    return ok_error();
  }

  /// Replace the options (noise, gates) without touching the state. On error nothing
  /// changes.
  Error set_options(const Options& options) {
    Error e = options.validate();
    if (!e.ok()) return e;
    options_ = options;
    return ok_error();
  }

  /// IMU prediction over one sample period (Sec. II-C: at the IMU rate).
  /// \param w_m measured angular rate, body frame [rad/s]
  /// \param f_m measured specific force, body frame [m/s²]
  /// \param dt  time since the previous sample [s], 0 < dt <= options.max_imu_dt
  /// The sample is held constant over the period ending at the new time time() + dt.
  /// Returns kInvalidArgument (state unchanged) for non-finite input or a bad dt, and
  /// kNumericalError (state unchanged) if the result would not be finite.
  Error predict(const Vector3& w_m, const Vector3& f_m, Scalar dt) {
    if (!w_m.allFinite() || !f_m.allFinite()) {
      return make_error(Status::kInvalidArgument, "PoseEkf::predict: IMU sample not finite");
    }
    if (!std::isfinite(dt) || !(dt > Scalar(0)) || dt > options_.max_imu_dt) {
      return make_error(Status::kInvalidArgument,
                        "PoseEkf::predict: dt = %g s must be in (0, %g]",
                        static_cast<double>(dt), static_cast<double>(options_.max_imu_dt));
    }
    Entry next;
    propagate(buffer_[head_], w_m, f_m, dt, next);
    if (!finite(next)) {
      return make_error(Status::kNumericalError,
                        "PoseEkf::predict: propagation overflowed (IMU sample too large?)");
    }
    head_ = (head_ + 1) % kBufferCapacity;
    buffer_[head_] = next;
    if (size_ < kBufferCapacity) ++size_;
    return ok_error();
  }

  /// Pose update: position p_W [m] and attitude q_WB measured at capture time t [s]
  /// (same clock as time()). Noise: options.position_sigma, options.attitude_sigma.
  UpdateResult update_pose(const Vector3& p_W, const Quaternion& q_WB, double t) {
    UpdateResult result;
    if (!p_W.allFinite() || !q_WB.coeffs().allFinite()) {
      return reject(result, PoseEkfVerdict::kRejectedInvalid, Status::kInvalidArgument,
                    "PoseEkf::update_pose: measurement not finite");
    }
    const Scalar qn = q_WB.norm();
    if (!(std::abs(qn - Scalar(1)) <= options_.quaternion_norm_tolerance)) {
      return reject(result, PoseEkfVerdict::kRejectedInvalid, Status::kInvalidArgument,
                    "PoseEkf::update_pose: quaternion norm %g is not 1 (tolerance %g)",
                    static_cast<double>(qn),
                    static_cast<double>(options_.quaternion_norm_tolerance));
    }
    int index = 0;
    if (!locate(t, result, index)) return result;
    const Entry& e = buffer_[index];
    const Quaternion q_meas(q_WB.coeffs() / qn);
    Eigen::Matrix<Scalar, 6, 1> r;
    r.template head<3>() = p_W - e.x.p_W;
    // local attitude residual: q_meas = q ⊗ Exp(δθ)
    r.template tail<3>() = pose_ekf_detail::quat_log(Quaternion(e.x.q_WB.conjugate() * q_meas));
    Eigen::Matrix<Scalar, 6, 1> var;
    var.template head<3>().setConstant(options_.position_sigma * options_.position_sigma);
    var.template tail<3>().setConstant(options_.attitude_sigma * options_.attitude_sigma);
    const int sel[6] = {kP, kP + 1, kP + 2, kTheta, kTheta + 1, kTheta + 2};
    return fuse<6>(index, r, var, sel, options_.gate_chi2_pose, result);
  }

  /// Position-only update: p_W [m] measured at capture time t [s], noise
  /// options.position_sigma.
  UpdateResult update_position(const Vector3& p_W, double t) {
    UpdateResult result;
    if (!p_W.allFinite()) {
      return reject(result, PoseEkfVerdict::kRejectedInvalid, Status::kInvalidArgument,
                    "PoseEkf::update_position: measurement not finite");
    }
    int index = 0;
    if (!locate(t, result, index)) return result;
    const Vector3 r = p_W - buffer_[index].x.p_W;
    Vector3 var;
    var.setConstant(options_.position_sigma * options_.position_sigma);
    const int sel[3] = {kP, kP + 1, kP + 2};
    return fuse<3>(index, r, var, sel, options_.gate_chi2_position, result);
  }

  /// The newest estimate with the bias-corrected IMU readings the controller needs.
  Estimate estimate() const {
    const Entry& e = buffer_[head_];
    Estimate out;
    out.t = e.t;
    out.p_W = e.x.p_W;
    out.v_W = e.x.v_W;
    out.q_WB = e.x.q_WB;
    out.R_WB = e.x.q_WB.toRotationMatrix();
    out.w_B = e.w_m - e.x.b_w;
    out.a_W = out.R_WB * (e.f_m - e.x.b_a) - options_.gravity * Vector3::UnitZ();
    out.b_w = e.x.b_w;
    out.b_a = e.x.b_a;
    return out;
  }

  /// Nominal state at the newest IMU sample.
  const Nominal& nominal() const { return buffer_[head_].x; }
  /// Error-state covariance at the newest IMU sample (order: δp δv δθ δb_w δb_a).
  const Covariance& covariance() const { return buffer_[head_].P; }
  /// Time of the newest IMU sample [s].
  double time() const { return buffer_[head_].t; }
  /// Time of the oldest buffered state [s]: measurements captured (much) earlier are
  /// rejected as too old.
  double oldest_time() const { return buffer_[oldest_index()].t; }
  /// Number of buffered states (1 after initialize, at most kBufferCapacity).
  int buffer_size() const { return size_; }
  /// The options in use.
  const Options& options() const { return options_; }

  /// Error-state transition matrix Φ of one IMU period (first and leading second-order
  /// terms of exp(A dt), see docs/estimation_pose_ekf.md), for nominal state x, IMU
  /// sample (w_m, f_m) and period dt. Exposed for tests against finite differences.
  static Covariance transition(const Nominal& x, const Vector3& w_m, const Vector3& f_m,
                               Scalar dt) {
    const Vector3 w = w_m - x.b_w;
    const Vector3 f = f_m - x.b_a;
    const Matrix3 R0 = x.q_WB.toRotationMatrix();
    const Matrix3 dR = pose_ekf_detail::quat_exp<Scalar>(w * dt).toRotationMatrix();
    return transition_impl(R0, dR, f, w, dt);
  }

  /// Nominal propagation over one IMU period (what predict() does to the state), exposed
  /// for tests.
  static Nominal propagate_nominal(const Nominal& x, const Vector3& w_m, const Vector3& f_m,
                                   Scalar dt, Scalar gravity) {
    const Vector3 w = w_m - x.b_w;
    const Vector3 f = f_m - x.b_a;
    const Quaternion dq = pose_ekf_detail::quat_exp<Scalar>(w * dt);
    const Matrix3 R0 = x.q_WB.toRotationMatrix();
    const Matrix3 dR = dq.toRotationMatrix();
    return nominal_step(x, dq, R0, R0 * dR, f, dt, gravity);
  }

 private:
  struct Entry {
    double t = 0.0;             // time after the IMU sample [s]
    Nominal x;                  // nominal state at t (posterior if a measurement was fused)
    Covariance P = Covariance::Identity();
    Vector3 w_m = Vector3::Zero();  // IMU sample that led to this entry
    Vector3 f_m = Vector3::Zero();
    Scalar dt = Scalar(0);          // its period (0 for the initial entry)
  };

  // Φ = ∂(discrete nominal step)/∂δx, derived for the trapezoidal step below
  // (docs/estimation_pose_ekf.md, "Transition"). R1 = R0 dR.
  static Covariance transition_impl(const Matrix3& R0, const Matrix3& dR, const Vector3& f,
                                    const Vector3& w, Scalar dt) {
    using pose_ekf_detail::skew;
    const Matrix3 I = Matrix3::Identity();
    const Matrix3 R1 = R0 * dR;
    const Matrix3 Rm = Scalar(0.5) * (R0 + R1);
    // ∂a_W/∂δθ for a_W = ½ (R0 + R0 dR) f with R0 -> R0 Exp(δθ)
    const Matrix3 A = Scalar(-0.5) * R0 * (skew<Scalar>(f) + skew<Scalar>(dR * f));
    // ∂a_W/∂δb_w: only R1 depends on the gyro bias, through dR = Exp((ω_m - b_w) dt)
    const Matrix3 Jr = I - Scalar(0.5) * dt * skew<Scalar>(w);  // right Jacobian, 1st order
    const Matrix3 B = Scalar(0.5) * R1 * skew<Scalar>(f) * Jr * dt;
    const Scalar dt2 = dt * dt / Scalar(2);
    Covariance F = Covariance::Identity();
    F.template block<3, 3>(kP, kV) = I * dt;
    F.template block<3, 3>(kP, kTheta) = A * dt2;
    F.template block<3, 3>(kP, kBw) = B * dt2;
    F.template block<3, 3>(kP, kBa) = -Rm * dt2;
    F.template block<3, 3>(kV, kTheta) = A * dt;
    F.template block<3, 3>(kV, kBw) = B * dt;
    F.template block<3, 3>(kV, kBa) = -Rm * dt;
    F.template block<3, 3>(kTheta, kTheta) = dR.transpose();  // Exp(-ω dt)
    F.template block<3, 3>(kTheta, kBw) = -Jr * dt;
    return F;
  }

  static Nominal nominal_step(const Nominal& x, const Quaternion& dq, const Matrix3& R0,
                              const Matrix3& R1, const Vector3& f, Scalar dt, Scalar g) {
    Nominal y = x;
    // trapezoidal rotation of the specific force over the period: O(dt²) per step
    const Vector3 a_W = Scalar(0.5) * (R0 + R1) * f - g * Vector3::UnitZ();
    y.p_W = x.p_W + x.v_W * dt + a_W * (Scalar(0.5) * dt * dt);
    y.v_W = x.v_W + a_W * dt;
    y.q_WB = (x.q_WB * dq).normalized();
    return y;
  }

  void propagate(const Entry& a, const Vector3& w_m, const Vector3& f_m, Scalar dt,
                 Entry& b) const {
    const Vector3 w = w_m - a.x.b_w;
    const Vector3 f = f_m - a.x.b_a;
    const Quaternion dq = pose_ekf_detail::quat_exp<Scalar>(w * dt);
    const Matrix3 R0 = a.x.q_WB.toRotationMatrix();
    const Matrix3 dR = dq.toRotationMatrix();
    b.x = nominal_step(a.x, dq, R0, R0 * dR, f, dt, options_.gravity);
    const Covariance F = transition_impl(R0, dR, f, w, dt);
    Covariance P = F * a.P * F.transpose();
    add_process_noise(R0, dt, P);
    b.P = Scalar(0.5) * (P + P.transpose());
    b.t = a.t + static_cast<double>(dt);
    b.w_m = w_m;
    b.f_m = f_m;
    b.dt = dt;
  }

  // Q_d = ∫_0^dt Φ(τ) G Q_c Gᵀ Φ(τ)ᵀ dτ to leading order in dt for every block (the
  // chains δv→δp, δb_w→δθ and δb_a→δv), docs/estimation_pose_ekf.md.
  void add_process_noise(const Matrix3& R0, Scalar dt, Covariance& P) const {
    const Scalar sa2 = options_.accel_noise_density * options_.accel_noise_density;
    const Scalar sg2 = options_.gyro_noise_density * options_.gyro_noise_density;
    const Scalar sbg2 = options_.gyro_bias_random_walk * options_.gyro_bias_random_walk;
    const Scalar sba2 = options_.accel_bias_random_walk * options_.accel_bias_random_walk;
    const Scalar dt2 = dt * dt / Scalar(2);
    const Scalar dt3 = dt * dt * dt / Scalar(3);
    for (int i = 0; i < 3; ++i) {
      P(kP + i, kP + i) += sa2 * dt3;
      P(kP + i, kV + i) += sa2 * dt2;
      P(kV + i, kP + i) += sa2 * dt2;
      P(kV + i, kV + i) += sa2 * dt + sba2 * dt3;
      P(kTheta + i, kTheta + i) += sg2 * dt + sbg2 * dt3;
      P(kTheta + i, kBw + i) -= sbg2 * dt2;
      P(kBw + i, kTheta + i) -= sbg2 * dt2;
      P(kBw + i, kBw + i) += sbg2 * dt;
      P(kBa + i, kBa + i) += sba2 * dt;
    }
    const Matrix3 Qvb = -R0 * (sba2 * dt2);
    P.template block<3, 3>(kV, kBa) += Qvb;
    P.template block<3, 3>(kBa, kV) += Qvb.transpose();
  }

  static bool finite(const Entry& e) {
    return e.x.p_W.allFinite() && e.x.v_W.allFinite() && e.x.q_WB.coeffs().allFinite() &&
           e.x.b_w.allFinite() && e.x.b_a.allFinite() && e.P.allFinite();
  }

  int oldest_index() const {
    return (head_ - (size_ - 1) + kBufferCapacity) % kBufferCapacity;
  }

  static Error check_initial(const InitialState& s, Scalar tolerance) {
    if (!std::isfinite(s.t) || !s.p_W.allFinite() || !s.v_W.allFinite() ||
        !s.q_WB.coeffs().allFinite() || !s.b_w.allFinite() || !s.b_a.allFinite()) {
      return make_error(Status::kInvalidArgument, "PoseEkf::initialize: state not finite");
    }
    const Scalar qn = s.q_WB.norm();
    if (!(std::abs(qn - Scalar(1)) <= tolerance)) {
      return make_error(Status::kInvalidArgument,
                        "PoseEkf::initialize: quaternion norm %g is not 1",
                        static_cast<double>(qn));
    }
    const Scalar sig[] = {s.sigma_position, s.sigma_velocity, s.sigma_attitude,
                          s.sigma_gyro_bias, s.sigma_accel_bias};
    for (Scalar v : sig) {
      if (!std::isfinite(v) || !(v > Scalar(0))) {
        return make_error(Status::kInvalidArgument,
                          "PoseEkf::initialize: initial sigma %g must be finite and > 0",
                          static_cast<double>(v));
      }
    }
    return ok_error();
  }

  void reset_unchecked(const InitialState& s) {
    Entry& e = buffer_[0];
    e.t = s.t;
    e.x.p_W = s.p_W;
    e.x.v_W = s.v_W;
    e.x.q_WB = Quaternion(s.q_WB.coeffs() / s.q_WB.norm());
    e.x.b_w = s.b_w;
    e.x.b_a = s.b_a;
    Eigen::Matrix<Scalar, kErrorDim, 1> d;
    d.template segment<3>(kP).setConstant(s.sigma_position * s.sigma_position);
    d.template segment<3>(kV).setConstant(s.sigma_velocity * s.sigma_velocity);
    d.template segment<3>(kTheta).setConstant(s.sigma_attitude * s.sigma_attitude);
    d.template segment<3>(kBw).setConstant(s.sigma_gyro_bias * s.sigma_gyro_bias);
    d.template segment<3>(kBa).setConstant(s.sigma_accel_bias * s.sigma_accel_bias);
    e.P = d.asDiagonal();
    // an IMU "sample" consistent with rest, so estimate() reads w_B = 0, a_W = 0
    e.w_m = e.x.b_w;
    e.f_m = e.x.q_WB.conjugate() * (options_.gravity * Vector3::UnitZ()) + e.x.b_a;
    e.dt = Scalar(0);
    head_ = 0;
    size_ = 1;
    last_fused_t_ = -std::numeric_limits<double>::infinity();
  }

#if defined(__GNUC__)
  __attribute__((format(printf, 4, 5)))
#endif
  static UpdateResult&
  reject(UpdateResult& r, PoseEkfVerdict verdict, Status status, const char* fmt, ...) {
    r.verdict = verdict;
    r.status = status;
    char buffer[Message::kCapacity];
    va_list args;
    va_start(args, fmt);
    std::vsnprintf(buffer, sizeof(buffer), fmt, args);
    va_end(args);
    r.message.set("%s", buffer);
    return r;
  }

  // Find the buffered state nearest to capture time t. False (with `result` filled) if
  // the measurement cannot be applied.
  bool locate(double t, UpdateResult& result, int& index) const {
    if (!std::isfinite(t)) {
      reject(result, PoseEkfVerdict::kRejectedInvalid, Status::kInvalidArgument,
             "PoseEkf: measurement time not finite");
      return false;
    }
    const Entry& newest = buffer_[head_];
    // half an IMU period of slack either side (nearest-sample association)
    const double half = 0.5 * static_cast<double>(newest.dt > Scalar(0) ? newest.dt
                                                                          : options_.max_imu_dt);
    if (t > newest.t + half) {
      reject(result, PoseEkfVerdict::kRejectedInvalid, Status::kInvalidArgument,
             "PoseEkf: measurement stamped %.6f s, after the newest IMU sample %.6f s", t,
             newest.t);
      return false;
    }
    int k = head_;
    int back = 0;
    while (back + 1 < size_) {
      const int prev = (k - 1 + kBufferCapacity) % kBufferCapacity;
      if (std::abs(buffer_[prev].t - t) > std::abs(buffer_[k].t - t)) break;
      k = prev;
      ++back;
    }
    const Entry& found = buffer_[k];
    const double tol = half;
    if (back + 1 == size_ && t < found.t - tol) {
      reject(result, PoseEkfVerdict::kRejectedTooOld, Status::kNotAvailable,
             "PoseEkf: measurement stamped %.6f s is older than the buffer (from %.6f s)", t,
             found.t);
      return false;
    }
    if (found.t < last_fused_t_) {
      reject(result, PoseEkfVerdict::kRejectedOutOfOrder, Status::kNotAvailable,
             "PoseEkf: measurement stamped %.6f s is older than the last fused one (%.6f s)",
             t, last_fused_t_);
      return false;
    }
    result.samples_back = back;
    index = k;
    return true;
  }

  // Gate, fuse at buffer entry `index`, re-propagate to the newest entry.
  template <int M>
  UpdateResult& fuse(int index, const Eigen::Matrix<Scalar, M, 1>& r,
                     const Eigen::Matrix<Scalar, M, 1>& var, const int (&sel)[M], Scalar gate,
                     UpdateResult& result) {
    using MatM = Eigen::Matrix<Scalar, M, M>;
    using MatMN = Eigen::Matrix<Scalar, M, kErrorDim>;
    Entry& e = buffer_[index];
    result.gate = gate;
    MatMN H = MatMN::Zero();
    for (int i = 0; i < M; ++i) H(i, sel[i]) = Scalar(1);
    const MatMN HP = H * e.P;
    MatM S = HP * H.transpose();
    S.diagonal() += var;
    const Eigen::LLT<MatM> llt(S);
    if (llt.info() != Eigen::Success) {
      return reject(result, PoseEkfVerdict::kRejectedInvalid, Status::kNumericalError,
                    "PoseEkf: innovation covariance not positive definite");
    }
    const Eigen::Matrix<Scalar, M, 1> Sinv_r = llt.solve(r);
    const Scalar d2 = r.dot(Sinv_r);
    result.mahalanobis_sq = d2;
    if (!std::isfinite(d2)) {
      return reject(result, PoseEkfVerdict::kRejectedInvalid, Status::kNumericalError,
                    "PoseEkf: innovation distance not finite");
    }
    if (d2 > gate) {
      return reject(result, PoseEkfVerdict::kRejectedOutlier, Status::kLimited,
                    "PoseEkf: outlier, squared Mahalanobis distance %g > gate %g",
                    static_cast<double>(d2), static_cast<double>(gate));
    }
    // K = P Hᵀ S⁻¹ = (S⁻¹ H P)ᵀ
    const Eigen::Matrix<Scalar, kErrorDim, M> K = llt.solve(HP).transpose();
    const Eigen::Matrix<Scalar, kErrorDim, 1> dx = K * r;
    // Joseph form: P = (I - K H) P (I - K H)ᵀ + K Rm Kᵀ
    const Covariance IKH = Covariance::Identity() - K * H;
    Covariance P = IKH * e.P * IKH.transpose() + K * var.asDiagonal() * K.transpose();
    // Injection (Solà 2017 Sec. 6.2) and reset Jacobian G = I - ½[δθ]× on the attitude
    // block (Sec. 6.3)
    const Vector3 dth = dx.template segment<3>(kTheta);
    Covariance G = Covariance::Identity();
    G.template block<3, 3>(kTheta, kTheta) -= Scalar(0.5) * pose_ekf_detail::skew<Scalar>(dth);
    P = (G * P * G.transpose()).eval();
    Entry updated = e;
    updated.x.p_W += dx.template segment<3>(kP);
    updated.x.v_W += dx.template segment<3>(kV);
    updated.x.q_WB = (e.x.q_WB * pose_ekf_detail::quat_exp<Scalar>(dth)).normalized();
    updated.x.b_w += dx.template segment<3>(kBw);
    updated.x.b_a += dx.template segment<3>(kBa);
    updated.P = Scalar(0.5) * (P + P.transpose());
    if (!finite(updated)) {
      return reject(result, PoseEkfVerdict::kRejectedInvalid, Status::kNumericalError,
                    "PoseEkf: update not finite");
    }
    e = updated;
    last_fused_t_ = e.t;
    // re-propagate the newer states through their stored IMU samples
    int k = index;
    while (k != head_) {
      const int next = (k + 1) % kBufferCapacity;
      Entry& b = buffer_[next];
      const Vector3 w_m = b.w_m;
      const Vector3 f_m = b.f_m;
      const Scalar dt = b.dt;
      propagate(buffer_[k], w_m, f_m, dt, b);
      k = next;
    }
    result.verdict = PoseEkfVerdict::kApplied;
    result.status = Status::kOk;
    return result;
  }

  Options options_;
  std::array<Entry, kBufferCapacity> buffer_;
  int head_ = 0;  // newest entry
  int size_ = 1;  // valid entries, ending at head_
  double last_fused_t_ = -std::numeric_limits<double>::infinity();
};

/// Double-precision filter with the default 256-sample buffer.
using PoseEkfD = PoseEkf<double>;
/// Single-precision filter with the default 256-sample buffer.
using PoseEkfF = PoseEkf<float>;

}  // namespace flatrate
