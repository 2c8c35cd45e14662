// flatrate — error-state (indirect) EKF for pose + IMU fusion, sized for a flight controller.
//
// Nominal state (paper eq (1), Achtelik et al. IROS 2013, Sec. II-A):
//   x = [p_W, v_W, q_WB, b_w, b_a]
// with the IMU driving the prediction at its own rate (1 kHz in the paper, Sec. II-C) and
// pose or position measurements (20 Hz, σ = 1 cm in the paper's tests, Sec. V) correcting it.
// The framework is that of Weiss et al., "Versatile distributed pose estimation and sensor
// self-calibration for an autonomous MAV", ICRA 2012 (the paper's reference [3]), reduced to
// the part of the state the controller needs. The error-state equations follow the
// derivation in J. Solà, "Quaternion kinematics for the error-state Kalman filter", 2017
// (local attitude error, Sec. 5 and 7 there); docs/estimation.md summarises it.
//
// Delayed measurements (issue 23, part 5): a delayed-horizon filter with an output
// predictor, in the spirit of PX4's EKF2, but with a horizon that follows the measured delay:
//   - the filter proper (nominal state and covariance) lives at the *horizon*, which trails
//     the newest IMU sample by the largest latency of the recent measurements;
//   - the IMU samples between the horizon and now are kept (6 scalars each, no covariance);
//   - a measurement is queued until the horizon reaches its capture time (the nearest IMU
//     sample), then fused there, exactly as if it had arrived on time;
//   - the *front* (what the controller reads) is the horizon's nominal state propagated
//     through the kept samples. After a fusion it is re-propagated, at most kShadowSteps
//     samples per predict() from the next one on, so that no single call costs more than a
//     bounded amount;
//   - the covariance steps once per run of covariance_stride samples (Φ and Q_d over the run),
//     the nominal state with every sample.
// With the measurements' latency constant, every measurement is fused when it arrives, at its
// capture time: the filter of the 256-covariance buffer it replaces, with a 15x15 covariance
// in all instead of one per IMU sample. With no latency the horizon is the front.
//
// Covariance propagation exploits the block structure of Φ (propagate_covariance): 33
// products of 3x3 blocks instead of two 15x15 products. The updates select their rows (H is a
// selection), use a hand-written Cholesky factorization and the symmetric form P - Wᵀ W: no
// general matrix product, no Eigen solver, no function-local statics.
//
// Header-only, Eigen only, fixed-size types: no heap, no exceptions, no printing, no
// formatting in predict() and the update functions (error texts are fixed strings), time as
// integer microseconds (flatrate/time.hpp): nothing in double precision in a float build.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

#include "flatrate/status.hpp"
#include "flatrate/time.hpp"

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
  /// Expected latency of the measurements [s]: the filter's horizon stays at least this far
  /// behind the newest IMU sample from the start. 0 (default): it learns the latency from the
  /// measurements, and the first one later than any before is refused as too old. At most
  /// the kept samples' span (PoseEkf's kImuCapacity periods); in [0, 10].
  Scalar pose_latency = Scalar(0);
  /// IMU samples per covariance step [samples], in [1, 16]. The nominal state is propagated
  /// with every sample (Sec. II-C); the covariance takes one step of Φ and Q_d over each run of
  /// this many samples, with their mean rate and specific force (and always up to the sample a
  /// measurement is fused at), as PX4's EKF2 runs its covariance below the IMU rate. 4 at
  /// 1 kHz: a 4 ms step, whose linearization error is far below the noise it propagates
  /// (docs/estimation.md §7, the before/after table in bench/README.md); 1: every sample.
  int covariance_stride = 4;
  /// Noise adaptation (issue 27 part 4, docs/estimation.md §8): the largest factor the
  /// accelerometer and gyroscope white-noise variances may be raised by when the pose
  /// innovations are consistently larger than the noise model explains (rotor vibration on the
  /// IMU). 1 disables it. Default 1e4: the densities up to 100x (0.4 m/s²/√Hz for the
  /// ADIS16448 default), in [1, 1e8].
  Scalar noise_adaptation_limit = Scalar(1e4);
  /// Consecutive gated measurements after which the next one restarts the position and
  /// velocity (and, for a pose, the attitude): their covariance is widened to 1 m, 1 m/s,
  /// 0.2 rad, uncorrelated, so that the next measurement passes the gate and sets them
  /// (PoseEkfCounters::reinitialized). 0 disables it. Default 5 (a quarter second at 20 Hz:
  /// the restart comes with the 6th, before the Autopilot's pose_timeout of 0.5 s), in [0, 1000].
  int reinit_after_gated = 5;

  /// kOk, or kInvalidArgument naming the first field that is negative, zero where it
  /// must be positive, or not finite.
  FLATRATE_COLD Error validate() const {
    const Scalar nonneg[] = {gyro_noise_density, gyro_bias_random_walk, accel_noise_density,
                             accel_bias_random_walk, gravity};
    const char* nonneg_names[] = {"gyro_noise_density", "gyro_bias_random_walk",
                                  "accel_noise_density", "accel_bias_random_walk", "gravity"};
    for (int i = 0; i < 5; ++i) {
      if (!is_finite(nonneg[i]) || nonneg[i] < Scalar(0)) {
        return make_error(Status::kInvalidArgument,
                          "PoseEkfOptions.%s = %g must be finite and >= 0", nonneg_names[i],
                          message_arg(nonneg[i]));
      }
    }
    const Scalar pos[] = {position_sigma, attitude_sigma, max_imu_dt, quaternion_norm_tolerance};
    const char* pos_names[] = {"position_sigma", "attitude_sigma", "max_imu_dt",
                               "quaternion_norm_tolerance"};
    for (int i = 0; i < 4; ++i) {
      if (!is_finite(pos[i]) || !(pos[i] > Scalar(0))) {
        return make_error(Status::kInvalidArgument,
                          "PoseEkfOptions.%s = %g must be finite and > 0", pos_names[i],
                          message_arg(pos[i]));
      }
    }
    if (!(is_finite(pose_latency) && pose_latency >= Scalar(0) && pose_latency <= Scalar(10)))
      return make_error(Status::kInvalidArgument, "PoseEkfOptions.pose_latency = %g must be in [0, 10] s",
                        message_arg(pose_latency));
    if (!(covariance_stride >= 1 && covariance_stride <= 16))
      return make_error(Status::kInvalidArgument, "PoseEkfOptions.covariance_stride = %d must be in [1, 16] samples",
                        covariance_stride);
    if (!(noise_adaptation_limit >= Scalar(1) && noise_adaptation_limit <= Scalar(1e8)))
      return make_error(Status::kInvalidArgument, "PoseEkfOptions.noise_adaptation_limit = %g must be in [1, 1e8]",
                        message_arg(noise_adaptation_limit));
    if (!(reinit_after_gated >= 0 && reinit_after_gated <= 1000))
      return make_error(Status::kInvalidArgument, "PoseEkfOptions.reinit_after_gated = %d must be in [0, 1000]",
                        reinit_after_gated);
    if (!(max_imu_dt <= Scalar(1)))
      return make_error(Status::kInvalidArgument, "PoseEkfOptions.max_imu_dt = %g must be <= 1 s",
                        message_arg(max_imu_dt));
    if (gate_chi2_pose != gate_chi2_pose || !(gate_chi2_pose > Scalar(0))) {
      return make_error(Status::kInvalidArgument,
                        "PoseEkfOptions.gate_chi2_pose = %g must be > 0 (or +inf)",
                        message_arg(gate_chi2_pose));
    }
    if (gate_chi2_position != gate_chi2_position || !(gate_chi2_position > Scalar(0))) {
      return make_error(Status::kInvalidArgument,
                        "PoseEkfOptions.gate_chi2_position = %g must be > 0 (or +inf)",
                        message_arg(gate_chi2_position));
    }
    return ok_error();
  }
};

/// Initial nominal state and its (diagonal) uncertainty.
template <class Scalar>
struct PoseEkfInitialState {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  Time t;                                                           ///< time [us]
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
  kApplied = 0,          ///< fused (at its capture time, the front re-propagated to now)
  kRejectedOutlier,      ///< innovation failed the chi-square gate; state unchanged
  kRejectedTooOld,       ///< captured before the filter's horizon (or the kept samples); unchanged
  kRejectedOutOfOrder,   ///< captured before an already received measurement; unchanged
  kRejectedInvalid,      ///< bad input or numerical failure; state unchanged
  kQueued,               ///< accepted: fused once the horizon reaches its capture time
  kRejectedQueueFull,    ///< too many measurements waiting for the horizon; not kept
};

/// Result of a measurement update.
/// status: kOk when applied or queued; kLimited for a gated outlier (a usable outcome: the
/// filter goes on without it); kNotAvailable for a measurement too old, out of order or
/// beyond the queue; kInvalidArgument for bad input (non-finite values, bad quaternion,
/// future stamp); kNumericalError if the innovation covariance was not positive definite.
template <class Scalar>
struct PoseEkfUpdateResult {
  Status status = Status::kOk;  ///< see above
  const char* message = "";     ///< why it was not applied (static text; empty when applied)
  PoseEkfVerdict verdict = PoseEkfVerdict::kApplied;  ///< what happened
  /// Squared Mahalanobis distance r^T S^-1 r of the innovation (NaN if not computed).
  Scalar mahalanobis_sq = std::numeric_limits<Scalar>::quiet_NaN();
  Scalar gate = Scalar(0);  ///< the chi-square threshold it was compared with
  /// How many IMU samples back from the newest state the measurement was fused.
  int samples_back = 0;

  /// True when the measurement was fused.
  bool applied() const { return verdict == PoseEkfVerdict::kApplied; }
};

/// What became of the measurements (queued ones are decided later, when the horizon
/// reaches them).
struct PoseEkfCounters {
  std::uint64_t fused = 0;     ///< fused into the filter
  std::uint64_t gated = 0;     ///< rejected by the chi-square gate
  std::uint64_t rejected = 0;  ///< refused (bad input, too old, out of order, queue full, numerical)
  /// Times the noise model was raised from its nominal level (PoseEkf::noise_scale()).
  std::uint64_t adaptations = 0;
  /// Restarts of position and velocity after reinit_after_gated gated measurements in a row
  /// (their covariance widened; the next measurement sets them).
  std::uint64_t reinitialized = 0;
};

/// The estimate as the position controller consumes it (paper Sec. II-C, III-A).
template <class Scalar>
struct PoseEkfEstimate {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  Time t;                  ///< time of the newest IMU sample [us]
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

/// In-place Cholesky factorization S = L Lᵀ of the leading m x m block of a small symmetric
/// matrix (lower triangle read and overwritten with L; the strict upper triangle is left
/// alone). False when S is not positive definite (or not finite).
template <class Scalar, int MaxM>
bool cholesky(Eigen::Matrix<Scalar, MaxM, MaxM>& S, int m) {
  for (int j = 0; j < m; ++j) {
    Scalar d = S(j, j);
    for (int k = 0; k < j; ++k) d -= S(j, k) * S(j, k);
    if (!(d > Scalar(0)) || !is_finite(d)) return false;
    const Scalar l = std::sqrt(d);
    S(j, j) = l;
    const Scalar inv = Scalar(1) / l;
    for (int i = j + 1; i < m; ++i) {
      Scalar s = S(i, j);
      for (int k = 0; k < j; ++k) s -= S(i, k) * S(j, k);
      S(i, j) = s * inv;
    }
  }
  return true;
}

/// Solve L y = b in place for the leading m rows (L lower triangular, from cholesky), for C
/// right-hand sides (one division per row, not per entry).
template <class Scalar, int MaxM, int C>
void forward_substitute(const Eigen::Matrix<Scalar, MaxM, MaxM>& L, int m, Eigen::Matrix<Scalar, MaxM, C>& B) {
  Scalar inv[MaxM];
  for (int i = 0; i < m; ++i) inv[i] = Scalar(1) / L(i, i);
  for (int c = 0; c < C; ++c)
    for (int i = 0; i < m; ++i) {
      Scalar s = B(i, c);
      for (int k = 0; k < i; ++k) s -= L(i, k) * B(k, c);
      B(i, c) = s * inv[i];
    }
}

/// out = A B (3x3, column-major): each coefficient summed as Eigen's unrolled lazy product
/// of fixed-size 3x3 matrices sums it, a0 b0 + (a1 b1 + a2 b2) (Redux.h: halves), so bit for
/// bit the inline product. Out of line: one body for the transition's products (code size on
/// a microcontroller), about 70 instructions more per product than inline.
template <class Scalar>
FLATRATE_NOINLINE void product3(const Eigen::Matrix<Scalar, 3, 3>& A, const Eigen::Matrix<Scalar, 3, 3>& B,
                                Eigen::Matrix<Scalar, 3, 3>& out) {
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 3; ++i) out(i, j) = A(i, 0) * B(0, j) + (A(i, 1) * B(1, j) + A(i, 2) * B(2, j));
}

/// q's rotation matrix (Eigen's toRotationMatrix), out of line: one body for the nominal
/// step, the transition and the estimate (code size on a microcontroller).
template <class Scalar>
FLATRATE_NOINLINE Eigen::Matrix<Scalar, 3, 3> rotation_matrix(const Eigen::Quaternion<Scalar>& q) {
  return q.toRotationMatrix();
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
/// Latency (see the file comment): the IMU samples of the last kImuCapacity periods are
/// kept, not the states; a measurement may be captured up to that long before the newest
/// sample. Measurements must arrive in capture-time order (an older one than the last
/// received is rejected as out of order); one older than the horizon is rejected as too
/// old (the horizon follows the largest latency of the last 8 measurements, so that happens
/// only when the latency jumps up).
///
/// Size: kImuCapacity · (6 scalars + 4 bytes) + a 15x15 covariance + kQueueCapacity pending
/// measurements: about 9 KB for float and the default 256 samples (255 ms at 1 kHz).
///
/// \tparam Scalar float or double.
/// \tparam kImuCapacity IMU samples kept for delayed measurements (256: 255 ms at 1 kHz).
/// \tparam kQueueCapacity measurements that may wait for the horizon at once.
template <class Scalar, int kImuCapacity = 256, int kQueueCapacity = 8>
class PoseEkf {
  static_assert(kImuCapacity >= 2, "keep at least two IMU samples");
  static_assert(kQueueCapacity >= 1, "the queue needs at least one entry");

 public:
  static constexpr int kErrorDim = 15;  ///< dimension of the error state
  static constexpr int kP = 0;          ///< index of δp in the error state
  static constexpr int kV = 3;          ///< index of δv
  static constexpr int kTheta = 6;      ///< index of δθ (local attitude error)
  static constexpr int kBw = 9;         ///< index of δb_w
  static constexpr int kBa = 12;        ///< index of δb_a
  static constexpr int kCapacity = kImuCapacity;  ///< IMU samples kept [samples]
  /// Largest number of samples the front is re-propagated by in one call after a fusion.
  static constexpr int kShadowSteps = 8;
  /// Largest number of horizon steps (covariance propagations) in one call beyond the one
  /// the new sample brings: how fast the horizon catches up when the latency drops.
  static constexpr int kCatchUpSteps = 2;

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
  FLATRATE_COLD PoseEkf() { reset_unchecked(InitialState{}); }

  /// Validate options and the initial state, then restart the filter from it (the kept
  /// samples and the queue are emptied). On error nothing changes.
  Error initialize(const Options& options, const InitialState& init) {
    Error e = options.validate();
    if (!e.ok()) return e;
    if (!initial_ok(init, options.quaternion_norm_tolerance))
      return error_text(Status::kInvalidArgument,
                        "PoseEkf::initialize: initial state not finite, quaternion norm not 1, or a sigma not "
                        "positive and finite");
    options_ = options;
    min_lag_us_ = lag_of(options);
    reset_unchecked(init);
    return ok_error();
  }

  /// Restart from an initial state with the options in use (validated before): what a
  /// flight controller calls in flight (no formatting on any path). On error nothing changes.
  Error restart(const InitialState& init) {
    if (!initial_ok(init, options_.quaternion_norm_tolerance))
      return error_text(Status::kInvalidArgument,
                        "PoseEkf::restart: initial state not finite, quaternion norm not 1, or a sigma not "
                        "positive and finite");
    reset_unchecked(init);
    return ok_error();
  }

  /// Replace the options (noise, gates) without touching the state. On error nothing
  /// changes.
  FLATRATE_COLD Error set_options(const Options& options) {
    Error e = options.validate();
    if (!e.ok()) return e;
    options_ = options;
    min_lag_us_ = lag_of(options);
    if (lag_us_ < min_lag_us_) lag_us_ = min_lag_us_;
    return ok_error();
  }

  /// IMU prediction over one sample period dt (Sec. II-C: at the IMU rate): the sample
  /// (w_m [rad/s], f_m [m/s²], body frame) is held over (time(), time() + dt].
  /// 0 < dt <= options.max_imu_dt. Returns kInvalidArgument (state unchanged) for
  /// non-finite input, a bad dt, or a sample beyond 1e4 rad/s or 1e5 m/s² (no IMU reads
  /// that), and kNumericalError (state unchanged) if the result would not be finite.
  Error predict(const Vector3& w_m, const Vector3& f_m, Time dt) {
    if (!all_finite(w_m) || !all_finite(f_m))
      return error_text(Status::kInvalidArgument, "PoseEkf::predict: IMU sample not finite");
    if (!(w_m.cwiseAbs().maxCoeff() <= Scalar(1e4) && f_m.cwiseAbs().maxCoeff() <= Scalar(1e5)))
      return error_text(Status::kInvalidArgument, "PoseEkf::predict: IMU sample beyond any sensor's range");
    const Scalar dts = diff_seconds<Scalar>(dt, Time(0));
    if (!(dt.us > 0) || !(dts <= options_.max_imu_dt))
      return error_text(Status::kInvalidArgument, "PoseEkf::predict: dt must be in (0, max_imu_dt]");
    // The horizon is the front (no latency, nothing kept or pending): one full step.
    if (count_ == 0 && shadow_ < 0 && queue_count_ == 0 && lag_us_ == 0) {
      if (!horizon_take(w_m, f_m, static_cast<std::int32_t>(dt.us)))
        return error_text(Status::kNumericalError,
                          "PoseEkf::predict: propagation not finite, or the covariance has diverged");
      t_horizon_ = t_horizon_ + dt;
      front_ = horizon_;
      t_front_ = t_horizon_;
      w_front_ = w_m;
      f_front_ = f_m;
      last_dt_us_ = static_cast<std::int32_t>(dt.us);
      return ok_error();
    }
    // The general case: keep the sample, move the front, then the horizon.
    for (int i = 0; i < kErrorDim; ++i)
      if (!(P_(i, i) <= Scalar(kMaxVariance)))
        return error_text(Status::kNumericalError, "PoseEkf::predict: the covariance has diverged");
    // The front moves on with every sample, also while its re-propagation after a fusion
    // (the shadow) is under way: until the shadow has caught up it is the best there is.
    const Nominal xf = step_nominal(front_, w_m, f_m, dts);
    if (!finite(xf)) return error_text(Status::kNumericalError, "PoseEkf::predict: propagation overflowed");
    if (count_ == kImuCapacity) {  // full: the horizon must move on (measurements older get refused)
      advance_horizon(0);          // a measurement due at the horizon first
      if (count_ == kImuCapacity) step_horizon();
    }
    Sample& s = ring_[(head_ + count_) % kImuCapacity];
    s.w_m = w_m;
    s.f_m = f_m;
    s.dt_us = static_cast<std::int32_t>(dt.us);
    ++count_;
    front_ = xf;
    t_front_ = t_front_ + dt;
    w_front_ = w_m;
    f_front_ = f_m;
    advance_shadow();
    advance_horizon(1 + kCatchUpSteps);
    return ok_error();
  }

  /// predict() with dt in seconds (rounded to the microsecond).
  Error predict(const Vector3& w_m, const Vector3& f_m, Scalar dt) {
    if (!is_finite(dt) || !(dt > Scalar(0)) || !(dt <= options_.max_imu_dt))
      return error_text(Status::kInvalidArgument, "PoseEkf::predict: dt must be in (0, max_imu_dt]");
    const std::int32_t us = static_cast<std::int32_t>(dt * Scalar(1e6) + Scalar(0.5));
    return predict(w_m, f_m, Time(us > 0 ? us : 1));
  }

  /// Pose update: position p_W [m] and attitude q_WB measured at capture time t (same
  /// clock as time()). Noise: options.position_sigma, options.attitude_sigma.
  UpdateResult update_pose(const Vector3& p_W, const Quaternion& q_WB, Time t) {
    UpdateResult result;
    if (!all_finite(p_W) || !all_finite(q_WB.coeffs()))
      return reject(result, PoseEkfVerdict::kRejectedInvalid, Status::kInvalidArgument,
                    "PoseEkf::update_pose: measurement not finite");
    const Scalar qn = q_WB.norm();
    if (!(std::abs(qn - Scalar(1)) <= options_.quaternion_norm_tolerance))
      return reject(result, PoseEkfVerdict::kRejectedInvalid, Status::kInvalidArgument,
                    "PoseEkf::update_pose: quaternion norm is not 1 (quaternion_norm_tolerance)");
    return receive(t, p_W, Quaternion(q_WB.coeffs() / qn), true, result);
  }

  /// Position-only update: p_W [m] measured at capture time t, noise options.position_sigma.
  UpdateResult update_position(const Vector3& p_W, Time t) {
    UpdateResult result;
    if (!all_finite(p_W))
      return reject(result, PoseEkfVerdict::kRejectedInvalid, Status::kInvalidArgument,
                    "PoseEkf::update_position: measurement not finite");
    return receive(t, p_W, Quaternion::Identity(), false, result);
  }

  /// Host conveniences: the capture time in seconds (double; a non-finite time is rejected).
  UpdateResult update_pose(const Vector3& p_W, const Quaternion& q_WB, double t_seconds) {
    Time t;
    if (!Time::from_seconds(t_seconds, &t)) return invalid_time();
    return update_pose(p_W, q_WB, t);
  }
  UpdateResult update_position(const Vector3& p_W, double t_seconds) {
    Time t;
    if (!Time::from_seconds(t_seconds, &t)) return invalid_time();
    return update_position(p_W, t);
  }

  /// The newest estimate (the front) with the bias-corrected IMU readings the controller
  /// needs.
  Estimate estimate() const {
    Estimate out;
    out.t = t_front_;
    out.p_W = front_.p_W;
    out.v_W = front_.v_W;
    out.q_WB = front_.q_WB;
    out.R_WB = pose_ekf_detail::rotation_matrix(front_.q_WB);
    out.w_B = w_front_ - front_.b_w;
    out.a_W = out.R_WB * (f_front_ - front_.b_a) - options_.gravity * Vector3::UnitZ();
    out.b_w = front_.b_w;
    out.b_a = front_.b_a;
    return out;
  }

  /// Nominal state at the newest IMU sample (the front).
  const Nominal& nominal() const { return front_; }
  /// Nominal state of the filter at horizon_time().
  const Nominal& horizon_nominal() const { return horizon_; }
  /// Error-state covariance of the filter (order: δp δv δθ δb_w δb_a), at horizon_time()
  /// less the samples of the covariance's current run (at most covariance_stride - 1;
  /// covariance_time()).
  const Covariance& covariance() const { return P_; }
  /// The time the covariance is at: horizon_time() less the run not yet stepped over.
  Time covariance_time() const { return Time(t_horizon_.us - (run_count_ > 0 ? run_us_ : 0)); }
  /// Time of the newest IMU sample.
  Time time() const { return t_front_; }
  /// Time of the filter's state (the horizon): time() minus the kept samples.
  Time horizon_time() const { return t_horizon_; }
  /// The oldest capture time a measurement can have now: the horizon, less half a period.
  Time oldest_time() const { return Time(t_horizon_.us - half_period_us()); }
  /// IMU samples kept between the horizon and the newest sample (0 .. kImuCapacity).
  int buffered() const { return count_; }
  /// Measurements waiting for the horizon.
  int pending() const { return queue_count_; }
  /// The horizon's current lag target: the largest latency of the last 8 measurements, at
  /// least options.pose_latency [us].
  std::int32_t lag() const { return lag_us_; }
  /// Capture time of the newest fused measurement (Time(INT64_MIN) before any).
  Time last_fused_time() const { return last_fused_; }
  /// What became of the measurements so far.
  const PoseEkfCounters& counters() const { return counters_; }
  /// The options in use.
  const Options& options() const { return options_; }
  /// The factor the accelerometer's white-noise variance is raised by (1: the nominal
  /// options.accel_noise_density; at most options.noise_adaptation_limit).
  Scalar accel_noise_scale() const { return accel_scale_; }
  /// The factor the gyroscope's white-noise variance is raised by (1: nominal).
  Scalar gyro_noise_scale() const { return gyro_scale_; }
  /// True while the noise model is raised above the options' (the innovations were
  /// consistently too large for it; docs/estimation.md §8).
  bool noise_adapted() const { return accel_scale_ > Scalar(1) || gyro_scale_ > Scalar(1); }
  /// Mean of the recent position innovations' squared Mahalanobis distance per degree of
  /// freedom (an exponential average over about kNisWindow measurements; 1 when the noise
  /// model is right).
  Scalar position_nis() const { return nis_p_; }

  /// Error-state transition matrix Φ of one IMU period (first and leading second-order
  /// terms of exp(A dt), see docs/estimation.md), for nominal state x, IMU sample (w_m, f_m)
  /// and period dt, as a dense matrix: for tests against finite differences and against
  /// propagate_covariance.
  static Covariance transition(const Nominal& x, const Vector3& w_m, const Vector3& f_m,
                               Scalar dt) {
    const Blocks b = blocks(x, w_m, f_m, dt);
    const Matrix3 I = Matrix3::Identity();
    Covariance F = Covariance::Identity();
    F.template block<3, 3>(kP, kV) = I * dt;
    F.template block<3, 3>(kP, kTheta) = b.Fvt * (Scalar(0.5) * dt);
    F.template block<3, 3>(kP, kBw) = b.Fvg * (Scalar(0.5) * dt);
    F.template block<3, 3>(kP, kBa) = b.Fva * (Scalar(0.5) * dt);
    F.template block<3, 3>(kV, kTheta) = b.Fvt;
    F.template block<3, 3>(kV, kBw) = b.Fvg;
    F.template block<3, 3>(kV, kBa) = b.Fva;
    F.template block<3, 3>(kTheta, kTheta) = b.Ftt;
    F.template block<3, 3>(kTheta, kBw) = b.Ftg;
    return F;
  }

  /// Nominal propagation over one IMU period (what predict() does to the state), exposed
  /// for tests.
  static Nominal propagate_nominal(const Nominal& x, const Vector3& w_m, const Vector3& f_m,
                                   Scalar dt, Scalar gravity) {
    const Vector3 w = w_m - x.b_w;
    const Vector3 f = f_m - x.b_a;
    const Quaternion dq = pose_ekf_detail::quat_exp<Scalar>(w * dt);
    const Matrix3 R0 = pose_ekf_detail::rotation_matrix(x.q_WB);
    const Matrix3 dR = pose_ekf_detail::rotation_matrix(dq);
    Matrix3 R1;
    pose_ekf_detail::product3<Scalar>(R0, dR, R1);  // R0 dR, summed as the inline product
    return nominal_step(x, dq, R0, R1, f, dt, gravity);
  }

  /// The covariance step P <- Φ P Φᵀ + Q_d of one IMU period from nominal state x, by the
  /// blocks of Φ (docs/estimation.md, "Covariance by blocks"): the rows of δp are
  /// e_p + (dt/2)(e_v + Φ_v), so 33 products of 3x3 blocks give the upper block triangle.
  /// Exposed for the test against the dense product Φ P Φᵀ.
  static void propagate_covariance(const Nominal& x, const Vector3& w_m, const Vector3& f_m, Scalar dt,
                                   const Options& o, Covariance& P) {
    const Blocks b = blocks(x, w_m, f_m, dt);
    covariance_step(b, dt, o, P);
  }

 private:
  struct Sample {
    Vector3 w_m = Vector3::Zero();  // IMU sample that ends at its time
    Vector3 f_m = Vector3::Zero();
    std::int32_t dt_us = 0;         // its period
  };
  struct Pending {
    Time t;
    Vector3 p = Vector3::Zero();
    Quaternion q = Quaternion::Identity();
    bool attitude = false;
  };
  // The non-identity blocks of Φ (transition): rows δv and δθ; the row δp follows from δv.
  struct Blocks {
    Matrix3 R0, R1, dR;
    Quaternion dq;
    Vector3 f;                    // f_m - b_a
    Matrix3 Fvt, Fvg, Fva;        // ∂δv+/∂δθ, ∂δv+/∂δb_w, ∂δv+/∂δb_a
    Matrix3 Ftt, Ftg;             // ∂δθ+/∂δθ = dRᵀ, ∂δθ+/∂δb_w = -J_r dt
  };

  template <class Derived>
  static bool all_finite(const Eigen::MatrixBase<Derived>& m) {
    for (int j = 0; j < m.cols(); ++j)
      for (int i = 0; i < m.rows(); ++i)
        if (!is_finite(m(i, j))) return false;
    return true;
  }

  // Φ = ∂(discrete nominal step)/∂δx for the trapezoidal step below
  // (docs/estimation.md, "Transition"). R1 = R0 dR.
  static Blocks blocks(const Nominal& x, const Vector3& w_m, const Vector3& f_m, Scalar dt) {
    using pose_ekf_detail::skew;
    Blocks b;
    const Vector3 w = w_m - x.b_w;
    b.f = f_m - x.b_a;
    b.dq = pose_ekf_detail::quat_exp<Scalar>(w * dt);
    b.R0 = pose_ekf_detail::rotation_matrix(x.q_WB);
    b.dR = pose_ekf_detail::rotation_matrix(b.dq);
    // the 3x3 products by pose_ekf_detail::product3, the same sums as the inline expressions
    // (R1 = R0 dR, A = (-½ R0)(...), B = (((½ R1) [f]x) Jr) dt: Eigen evaluates a product
    // nested in a product into a temporary first)
    using pose_ekf_detail::product3;
    product3<Scalar>(b.R0, b.dR, b.R1);
    const Matrix3 I = Matrix3::Identity();
    // ∂a_W/∂δθ for a_W = ½ (R0 + R0 dR) f with R0 -> R0 Exp(δθ)
    Matrix3 A;
    product3<Scalar>(Scalar(-0.5) * b.R0, skew<Scalar>(b.f) + skew<Scalar>(b.dR * b.f), A);
    // ∂a_W/∂δb_w: only R1 depends on the gyro bias, through dR = Exp((ω_m - b_w) dt)
    const Matrix3 Jr = I - Scalar(0.5) * dt * skew<Scalar>(w);  // right Jacobian, 1st order
    Matrix3 RS, RSJ;
    product3<Scalar>(Scalar(0.5) * b.R1, skew<Scalar>(b.f), RS);
    product3<Scalar>(RS, Jr, RSJ);
    const Matrix3 B = RSJ * dt;
    b.Fvt = A * dt;
    b.Fvg = B * dt;
    b.Fva = (Scalar(-0.5) * dt) * (b.R0 + b.R1);
    b.Ftt = b.dR.transpose();  // Exp(-ω dt)
    b.Ftg = -Jr * dt;
    return b;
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

  Nominal step_nominal(const Nominal& x, const Vector3& w_m, const Vector3& f_m, Scalar dt) const {
    return propagate_nominal(x, w_m, f_m, dt, options_.gravity);
  }

  // The horizon takes one sample: its nominal state steps now, the covariance joins the run
  // of samples it steps over (options_.covariance_stride of them; flush_covariance). False
  // (nothing changes) when the nominal result is not finite or the covariance has diverged
  // (a variance above kMaxVariance): below it, one step of a run of bounded samples
  // (predict() refuses larger ones) cannot overflow, so the covariance is stepped in place.
  bool horizon_take(const Vector3& w_m, const Vector3& f_m, std::int32_t dt_us) {
    for (int i = 0; i < kErrorDim; ++i)
      if (!(P_(i, i) <= Scalar(kMaxVariance))) return false;  // also NaN
    const Scalar dt = diff_seconds<Scalar>(Time(dt_us), Time(0));
    const Nominal y = propagate_nominal(horizon_, w_m, f_m, dt, options_.gravity);
    if (!finite(y)) return false;
    if (run_count_ == 0) {
      run_start_ = horizon_;
      run_w_dt_.setZero();
      run_f_dt_.setZero();
      run_us_ = 0;
    }
    run_w_dt_ += w_m * dt;
    run_f_dt_ += f_m * dt;
    run_us_ += dt_us;
    ++run_count_;
    horizon_ = y;
    if (run_count_ >= options_.covariance_stride) flush_covariance();
    return true;
  }

  // The covariance steps over the run of samples the horizon took since the last step: Φ and
  // Q_d of one period T (the run's span) from the state at its start, with the run's mean
  // rate and specific force (the same trapezoidal linearization as one sample, docs/
  // estimation.md §7). Before a fusion and whenever the run is full.
  void flush_covariance() {
    if (run_count_ == 0) return;
    const Scalar T = diff_seconds<Scalar>(Time(run_us_), Time(0));
    const Scalar inv_T = Scalar(1) / T;
    const Blocks b = blocks(run_start_, run_w_dt_ * inv_T, run_f_dt_ * inv_T, T);
    covariance_step(b, T, options_, P_, accel_scale_, gyro_scale_);
    run_count_ = 0;
  }
  static constexpr double kMaxVariance = 1e20;  // [m^2 ...]: a filter beyond it has diverged

  // P <- Φ P Φᵀ + Q_d by blocks (see propagate_covariance). With M = Φ P and N = M Φᵀ:
  //   M_v = P_v + Fvt P_θ + Fvg P_g + Fva P_a,  M_p = P_p + (dt/2)(P_v + M_v),
  //   M_θ = Ftt P_θ + Ftg P_g,                  M_g = P_g, M_a = P_a,
  //   N_iv = M_iv + M_iθ Fvtᵀ + M_ig Fvgᵀ + M_ia Fvaᵀ,   N_ip = M_ip + (dt/2)(M_iv + N_iv),
  //   N_iθ = M_iθ Fttᵀ + M_ig Ftgᵀ,             N_ig = M_ig, N_ia = M_ia;
  // only the blocks i <= j are formed, the rest mirrored.
  static void covariance_step(const Blocks& b, Scalar dt, const Options& o, Covariance& P,
                              Scalar accel_scale = Scalar(1), Scalar gyro_scale = Scalar(1)) {
    enum { p = 0, v = 3, t = 6, g = 9, a = 12 };
    auto blk = [&P](int i, int j) { return P.template block<3, 3>(i, j); };
    const Scalar h = Scalar(0.5) * dt;
    // M rows v (all five columns) and θ (columns θ, g, a); M row p from them.
    Matrix3 Mv[5], Mt[3], Mp[5];
    const int col[5] = {p, v, t, g, a};
    for (int c = 0; c < 5; ++c) {
      const int j = col[c];
      Mv[c] = blk(v, j) + b.Fvt.lazyProduct(blk(t, j)) + b.Fvg.lazyProduct(blk(g, j)) + b.Fva.lazyProduct(blk(a, j));
      Mp[c] = blk(p, j) + h * (blk(v, j) + Mv[c]);
    }
    for (int c = 2; c < 5; ++c) {
      const int j = col[c];
      Mt[c - 2] = b.Ftt.lazyProduct(blk(t, j)) + b.Ftg.lazyProduct(blk(g, j));
    }
    // N, upper block triangle, by loops over the rows that share a formula (the rows p and v
    // against the column v, the rows p, v, θ against θ), so that each product's code exists
    // once. (lazyProduct: the 3x3 products evaluated inline, coefficient by coefficient.)
    Matrix3 Nxv[2];  // Npv, Nvv
    const Matrix3* const rows_v[2] = {Mp, Mv};
    for (int r = 0; r < 2; ++r) {
      const Matrix3* X = rows_v[r];
      Nxv[r] = X[1] + X[2].lazyProduct(b.Fvt.transpose()) + X[3].lazyProduct(b.Fvg.transpose()) +
               X[4].lazyProduct(b.Fva.transpose());
    }
    Matrix3 Nxt[3];  // Npt, Nvt, Ntt
    const Matrix3* const rows_t[3] = {Mp + 2, Mv + 2, Mt};
    for (int r = 0; r < 3; ++r) {
      const Matrix3* X = rows_t[r];
      Nxt[r] = X[0].lazyProduct(b.Ftt.transpose()) + X[1].lazyProduct(b.Ftg.transpose());
    }
    const Matrix3& Npv = Nxv[0];
    const Matrix3& Nvv = Nxv[1];
    const Matrix3 Npp = Mp[0] + h * (Mp[1] + Npv);
    const Matrix3& Npt = Nxt[0];
    const Matrix3& Nvt = Nxt[1];
    const Matrix3& Ntt = Nxt[2];
    // write back: diagonal blocks symmetrized, off-diagonal ones mirrored
    auto put = [&P](int i, int j, const Matrix3& X) {
      P.template block<3, 3>(i, j) = X;
      P.template block<3, 3>(j, i) = X.transpose();
    };
    auto put_diag = [&P](int i, const Matrix3& X) {
      P.template block<3, 3>(i, i) = Scalar(0.5) * (X + X.transpose());
    };
    put_diag(p, Npp);
    put(p, v, Npv);
    put(p, t, Npt);
    put(p, g, Mp[3]);
    put(p, a, Mp[4]);
    put_diag(v, Nvv);
    put(v, t, Nvt);
    put(v, g, Mv[3]);
    put(v, a, Mv[4]);
    put_diag(t, Ntt);
    put(t, g, Mt[1]);
    put(t, a, Mt[2]);
    // (g, g), (g, a), (a, a) are unchanged by Φ
    add_process_noise(b.R0, dt, o, P, accel_scale, gyro_scale);
  }

  // Q_d = ∫_0^dt Φ(τ) G Q_c Gᵀ Φ(τ)ᵀ dτ to leading order in dt for every block (the
  // chains δv→δp, δb_w→δθ and δb_a→δv), docs/estimation.md.
  // accel_scale, gyro_scale: the adapted white-noise variances' factors (1: nominal, exact).
  static void add_process_noise(const Matrix3& R0, Scalar dt, const Options& o, Covariance& P, Scalar accel_scale,
                                Scalar gyro_scale) {
    const Scalar sa2 = o.accel_noise_density * o.accel_noise_density * accel_scale;
    const Scalar sg2 = o.gyro_noise_density * o.gyro_noise_density * gyro_scale;
    const Scalar sbg2 = o.gyro_bias_random_walk * o.gyro_bias_random_walk;
    const Scalar sba2 = o.accel_bias_random_walk * o.accel_bias_random_walk;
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

  static bool finite(const Nominal& x) {
    return all_finite(x.p_W) && all_finite(x.v_W) && all_finite(x.q_WB.coeffs()) && all_finite(x.b_w) &&
           all_finite(x.b_a);
  }

  FLATRATE_NOINLINE static bool initial_ok(const InitialState& s, Scalar tolerance) {
    if (!all_finite(s.p_W) || !all_finite(s.v_W) || !all_finite(s.q_WB.coeffs()) || !all_finite(s.b_w) ||
        !all_finite(s.b_a))
      return false;
    if (!(std::abs(s.q_WB.norm() - Scalar(1)) <= tolerance)) return false;
    const Scalar sig[] = {s.sigma_position, s.sigma_velocity, s.sigma_attitude, s.sigma_gyro_bias,
                          s.sigma_accel_bias};
    for (Scalar v : sig)
      if (!is_finite(v) || !(v > Scalar(0))) return false;
    return true;
  }

  void reset_unchecked(const InitialState& s) {
    horizon_.p_W = s.p_W;
    horizon_.v_W = s.v_W;
    horizon_.q_WB = Quaternion(s.q_WB.coeffs() / s.q_WB.norm());
    horizon_.b_w = s.b_w;
    horizon_.b_a = s.b_a;
    Eigen::Matrix<Scalar, kErrorDim, 1> d;
    d.template segment<3>(kP).setConstant(s.sigma_position * s.sigma_position);
    d.template segment<3>(kV).setConstant(s.sigma_velocity * s.sigma_velocity);
    d.template segment<3>(kTheta).setConstant(s.sigma_attitude * s.sigma_attitude);
    d.template segment<3>(kBw).setConstant(s.sigma_gyro_bias * s.sigma_gyro_bias);
    d.template segment<3>(kBa).setConstant(s.sigma_accel_bias * s.sigma_accel_bias);
    P_ = d.asDiagonal();
    t_horizon_ = s.t;
    front_ = horizon_;
    t_front_ = s.t;
    // an IMU "sample" consistent with rest, so estimate() reads w_B = 0, a_W = 0
    w_front_ = horizon_.b_w;
    f_front_ = horizon_.q_WB.conjugate() * (options_.gravity * Vector3::UnitZ()) + horizon_.b_a;
    head_ = 0;
    count_ = 0;
    shadow_ = -1;
    queue_head_ = 0;
    queue_count_ = 0;
    last_fused_ = Time(std::numeric_limits<std::int64_t>::min());
    last_received_ = last_fused_;
    last_dt_us_ = 0;
    run_count_ = 0;
    for (std::int32_t& l : latencies_) l = 0;
    latency_next_ = 0;
    lag_us_ = min_lag_us_;
    nis_p_ = Scalar(1);
    nis_a_ = Scalar(1);
    accel_scale_ = Scalar(1);
    gyro_scale_ = Scalar(1);
    gated_run_ = 0;
  }

  static UpdateResult& reject(UpdateResult& r, PoseEkfVerdict verdict, Status status, const char* text) {
    r.verdict = verdict;
    r.status = status;
    r.message = text;
    return r;
  }
  UpdateResult invalid_time() {
    UpdateResult r;
    ++counters_.rejected;
    return reject(r, PoseEkfVerdict::kRejectedInvalid, Status::kInvalidArgument, "PoseEkf: measurement time not finite");
  }

  // Half an IMU period of slack either side (nearest-sample association); before the
  // first sample, half of max_imu_dt.
  std::int64_t half_period_us() const {
    if (count_ > 0) return ring_[(head_ + count_ - 1) % kImuCapacity].dt_us / 2;
    if (last_dt_us_ > 0) return last_dt_us_ / 2;
    return static_cast<std::int32_t>(options_.max_imu_dt * Scalar(5e5));  // <= 1 s: fits 32 bits
  }

  // A measurement arrives: check its time, queue it, let the horizon reach it.
  UpdateResult& receive(Time t, const Vector3& p, const Quaternion& q, bool attitude, UpdateResult& result) {
    const std::int64_t half = half_period_us();
    constexpr std::int64_t kMaxUs = static_cast<std::int64_t>(Time::kMaxSeconds * 1e6);
    if (!(t.us >= -kMaxUs && t.us <= kMaxUs)) {
      ++counters_.rejected;
      return reject(result, PoseEkfVerdict::kRejectedInvalid, Status::kInvalidArgument,
                    "PoseEkf: measurement time out of range");
    }
    if (t.us > t_front_.us + half) {
      ++counters_.rejected;
      return reject(result, PoseEkfVerdict::kRejectedInvalid, Status::kInvalidArgument,
                    "PoseEkf: measurement stamped after the newest IMU sample");
    }
    if (t < last_received_) {
      ++counters_.rejected;
      return reject(result, PoseEkfVerdict::kRejectedOutOfOrder, Status::kNotAvailable,
                    "PoseEkf: measurement stamped before one already received");
    }
    remember_latency(t);  // also when too old: the horizon waits longer for the next ones
    if (t.us < t_horizon_.us - half) {
      ++counters_.rejected;
      return reject(result, PoseEkfVerdict::kRejectedTooOld, Status::kNotAvailable,
                    "PoseEkf: measurement stamped before the filter's horizon (latency above the kept samples or "
                    "the recent ones)");
    }
    if (queue_count_ == kQueueCapacity) {
      ++counters_.rejected;
      return reject(result, PoseEkfVerdict::kRejectedQueueFull, Status::kNotAvailable,
                    "PoseEkf: too many measurements waiting for the horizon");
    }
    Pending& m = queue_[(queue_head_ + queue_count_) % kQueueCapacity];
    m.t = t;
    m.p = p;
    m.q = q;
    m.attitude = attitude;
    ++queue_count_;
    last_received_ = t;
    // Fused now when the horizon is at (or a step or two from) its nearest sample, as with a
    // constant latency; else it waits in the queue and predict() fuses it later. Only when
    // it is the one measurement waiting is the outcome this call's to report.
    UpdateResult fused;
    fused_now_ = false;
    last_result_ = queue_count_ == 1 ? &fused : nullptr;
    advance_horizon(kCatchUpSteps);
    last_result_ = nullptr;
    if (fused_now_) {
      fused_now_ = false;
      result = fused;
      return result;
    }
    result.verdict = PoseEkfVerdict::kQueued;
    result.status = Status::kOk;
    result.message = "";
    return result;
  }

  void remember_latency(Time t) {
    std::int64_t l = t_front_.us - t.us;
    if (l < 0) l = 0;
    const std::int64_t cap = 2000000000;
    latencies_[latency_next_] = static_cast<std::int32_t>(l < cap ? l : cap);
    latency_next_ = (latency_next_ + 1) % kLatencyWindow;
    std::int32_t m = 0;
    for (std::int32_t x : latencies_) m = x > m ? x : m;
    lag_us_ = m > min_lag_us_ ? m : min_lag_us_;
  }

  // The horizon moves to the next kept sample: nominal and covariance. False (nothing
  // changes) when the result would not be finite.
  bool step_horizon() {
    const Sample& s = ring_[head_];
    if (!horizon_take(s.w_m, s.f_m, s.dt_us)) {
      // drop the sample from the horizon's path (covariance kept): a corrupt sample must
      // not stop the filter; the front already refused non-finite results
      head_ = (head_ + 1) % kImuCapacity;
      --count_;
      t_horizon_ = t_horizon_ + Time(s.dt_us);
      if (shadow_ > 0) --shadow_;
      return false;
    }
    t_horizon_ = t_horizon_ + Time(s.dt_us);
    last_dt_us_ = s.dt_us;
    head_ = (head_ + 1) % kImuCapacity;
    --count_;
    if (shadow_ > 0)
      --shadow_;
    else if (shadow_ == 0)
      shadow_state_ = horizon_;  // the shadow was at the horizon: it restarts from the new one
    if (count_ == 0) {  // the horizon is the front again (the same samples, the newest fusion)
      shadow_ = -1;
      front_ = horizon_;
    }
    return true;
  }

  // Advance the horizon toward time() - lag(), fusing each queued measurement at its nearest
  // sample; at most max_steps horizon steps per call, none after a fusion, and a fusion only
  // after at most one step.
  void advance_horizon(int max_steps) {
    std::int64_t target = t_front_.us - lag_us_;
    if (last_received_.us > target) target = last_received_.us;
    int steps = 0;
    for (;;) {
      if (queue_count_ > 0) {
        const Pending& m = queue_[queue_head_];
        const std::int64_t next_dt = count_ > 0 ? ring_[head_].dt_us : 0;
        // nearest sample: |m.t - t_h| <= |m.t - (t_h + dt)|
        const bool nearest = count_ == 0 || 2 * (m.t.us - t_horizon_.us) <= next_dt;
        if (nearest) {
          // a fusion after more than one step waits for the next call, where it comes first:
          // a call pays for catching up or for a fusion, not both (the worst call)
          if (steps > 1) break;
          fuse(m);
          queue_head_ = (queue_head_ + 1) % kQueueCapacity;
          --queue_count_;
          // one fusion and no more steps in this call (the worst call: docs/embedded.md); the
          // next calls catch up (kCatchUpSteps)
          break;
        }
      }
      if (steps >= max_steps || count_ == 0) break;
      const std::int64_t t_next = t_horizon_.us + ring_[head_].dt_us;
      const bool needed = queue_count_ > 0;  // a measurement beyond: its nearest sample is ahead
      if (t_next > target && !needed) break;
      step_horizon();
      ++steps;
    }
  }

  // The front re-propagated from the horizon after a fusion: kShadowSteps samples per call.
  void advance_shadow() {
    if (shadow_ < 0) return;
    for (int k = 0; k < kShadowSteps && shadow_ < count_; ++k, ++shadow_) {
      const Sample& s = ring_[(head_ + shadow_) % kImuCapacity];
      shadow_state_ = step_nominal(shadow_state_, s.w_m, s.f_m, diff_seconds<Scalar>(Time(s.dt_us), Time(0)));
    }
    if (shadow_ == count_) {
      front_ = shadow_state_;
      shadow_ = -1;
    }
  }

  // Gate and fuse a measurement at the horizon (its nearest sample), then start the front's
  // re-propagation.
  void fuse(const Pending& m) {
    flush_covariance();  // the covariance up to the horizon's sample
    UpdateResult r;
    r.samples_back = count_;
    Scalar nis_p = Scalar(0);
    measurement_update(m, m.attitude ? options_.gate_chi2_pose : options_.gate_chi2_position, r, nis_p);
    if (is_finite(r.mahalanobis_sq)) adapt_noise(nis_p, r.mahalanobis_sq - nis_p, m.attitude);
    if (r.verdict != PoseEkfVerdict::kRejectedOutlier) {
      gated_run_ = 0;
    } else if (options_.reinit_after_gated > 0 && ++gated_run_ >= options_.reinit_after_gated) {
      // A run of gated measurements: the filter has lost them (its noise model is wrong, or the
      // measurements jumped). The next one restarts position and velocity (and attitude), as
      // PX4's EKF2 resets its position to a GPS it has rejected for too long; not this one, so
      // that no call fuses twice (the worst tick, docs/embedded.md).
      widen_for_reinit(m.attitude);
      ++counters_.reinitialized;
      gated_run_ = 0;
    }
    if (r.applied()) {
      ++counters_.fused;
      last_fused_ = m.t;
      if (count_ == 0) {
        front_ = horizon_;
        shadow_ = -1;
      } else {
        // the re-propagation starts with the next sample (predict), not in the fusion's own
        // call: a call never pays for both (the worst tick, docs/embedded.md)
        shadow_state_ = horizon_;
        shadow_ = 0;
      }
    } else if (r.verdict == PoseEkfVerdict::kRejectedOutlier) {
      ++counters_.gated;
    } else {
      ++counters_.rejected;
    }
    if (last_result_ != nullptr) {
      *last_result_ = r;
      fused_now_ = true;
    }
  }

  // The residual of a pose or position measurement at the horizon and its gated update;
  // nis_p: the position part of the squared distance (the first three of L⁻¹ r).
  void measurement_update(const Pending& m, Scalar gate, UpdateResult& r, Scalar& nis_p) {
    if (m.attitude) {
      Eigen::Matrix<Scalar, 6, 1> res, var;
      res.template head<3>() = m.p - horizon_.p_W;
      // local attitude residual: q_meas = q ⊗ Exp(δθ)
      res.template tail<3>() = pose_ekf_detail::quat_log(Quaternion(horizon_.q_WB.conjugate() * m.q));
      var.template head<3>().setConstant(options_.position_sigma * options_.position_sigma);
      var.template tail<3>().setConstant(options_.attitude_sigma * options_.attitude_sigma);
      const int sel[6] = {kP, kP + 1, kP + 2, kTheta, kTheta + 1, kTheta + 2};
      update(6, res.data(), var.data(), sel, gate, r, nis_p);
    } else {
      const Vector3 res = m.p - horizon_.p_W;
      Vector3 var;
      var.setConstant(options_.position_sigma * options_.position_sigma);
      const int sel[3] = {kP, kP + 1, kP + 2};
      update(3, res.data(), var.data(), sel, gate, r, nis_p);
    }
  }

  // Noise adaptation (docs/estimation.md §8), once per measurement with a computed distance,
  // fused or gated. The squared distance splits into a position part (r_pᵀ S_pp⁻¹ r_p, χ²(3)
  // when the model is right) and the attitude part given the position (χ²(3)): each part per
  // degree of freedom, clipped at kNisClip, feeds an exponential average (window kNisWindow).
  // Nominal (scale 1) until that average exceeds kNisOn, which a right model practically never
  // gives (2 grossly gated measurements in a row); from then on each measurement steps the scale
  // by 1 + kAdaptGain (ratio - 1) (at least 1/2), or by the ratio itself (at most kMaxStep)
  // from kFastRatio on (3: 3 % of the measurements when the model is right), within
  // [1, noise_adaptation_limit]:
  // raised while the innovations are larger than the model predicts, lowered while smaller,
  // nominal again (exactly 1) when it would fall below 1.
  void adapt_noise(Scalar nis_p, Scalar nis_a, bool attitude) {
    const Scalar limit = options_.noise_adaptation_limit;
    if (!(limit > Scalar(1))) return;
    adapt_one(nis_p / Scalar(3), nis_p_, accel_scale_, limit);
    if (attitude) adapt_one(nis_a / Scalar(3), nis_a_, gyro_scale_, limit);
  }
  // (out of line: one body for the position and the attitude part)
  FLATRATE_NOINLINE void adapt_one(Scalar ratio, Scalar& avg, Scalar& scale, Scalar limit) {
    const Scalar r = ratio < Scalar(kNisClip) ? (ratio > Scalar(0) ? ratio : Scalar(0)) : Scalar(kNisClip);
    avg += (r - avg) * Scalar(1.0 / kNisWindow);
    if (scale == Scalar(1)) {
      if (!(avg > Scalar(kNisOn))) return;
      ++counters_.adaptations;
    }
    Scalar step = Scalar(1) + Scalar(kAdaptGain) * (r - Scalar(1));
    step = step < Scalar(0.5) ? Scalar(0.5) : step;
    if (r >= Scalar(kFastRatio)) step = r < Scalar(kMaxStep) ? r : Scalar(kMaxStep);  // far off: catch up fast
    scale *= step;
    scale = scale < Scalar(1) ? Scalar(1) : (scale > limit ? limit : scale);
  }

  // A restart from the next measurement: position and velocity (and attitude) uncorrelated
  // with the rest, 1 m, 1 m/s, 0.2 rad per axis (as the Autopilot's restart after an IMU gap).
  FLATRATE_COLD void widen_for_reinit(bool attitude) {
    const int n = attitude ? 9 : 6;
    for (int i = 0; i < n; ++i) {
      P_.row(i).setZero();
      P_.col(i).setZero();
    }
    for (int i = 0; i < 3; ++i) {
      P_(kP + i, kP + i) = Scalar(1);
      P_(kV + i, kV + i) = Scalar(1);
      if (attitude) P_(kTheta + i, kTheta + i) = Scalar(0.04);
    }
  }

  // The Kalman update with H selecting the m error-state entries sel (position: m = 3, pose:
  // m = 6, position first), residual r and noise variances var (m each): S = P_ss + R,
  // K = P_·s S⁻¹, P <- P - K H P in the symmetric form P - Wᵀ W (below), the injection and
  // the reset Jacobian G = I - ½[δθ]× (Solà 2017, Sec. 6.2-6.3). One body for both sizes
  // (code size on a microcontroller), on storage for the larger; the squared norms are
  // Eigen's fixed-size ones, so each size sums as its own fixed-size code did. Never
  // inlined: its 1.5-1.8 KB frame must not add up with its callers' (the firmware's static
  // stack, docs/embedded.md).
  FLATRATE_NOINLINE void update(int m, const Scalar* r, const Scalar* var, const int* sel, Scalar gate,
                                UpdateResult& result, Scalar& nis_p) {
    constexpr int kMaxM = 6;
    result.gate = gate;
    Eigen::Matrix<Scalar, kMaxM, kMaxM> L;
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < m; ++j) L(i, j) = P_(sel[i], sel[j]);
    for (int i = 0; i < m; ++i) L(i, i) += var[i];
    if (!pose_ekf_detail::cholesky(L, m)) {
      reject(result, PoseEkfVerdict::kRejectedInvalid, Status::kNumericalError,
             "PoseEkf: innovation covariance not positive definite");
      return;
    }
    Eigen::Matrix<Scalar, kMaxM, 1> y;  // L y = r: d² = |y|²
    for (int i = 0; i < m; ++i) y(i) = r[i];
    pose_ekf_detail::forward_substitute(L, m, y);
    nis_p = y.template head<3>().squaredNorm();  // sel starts with δp: r_pᵀ S_pp⁻¹ r_p
    const Scalar d2 = m == kMaxM ? y.squaredNorm() : nis_p;
    result.mahalanobis_sq = d2;
    if (!is_finite(d2)) {
      reject(result, PoseEkfVerdict::kRejectedInvalid, Status::kNumericalError,
             "PoseEkf: innovation distance not finite");
      return;
    }
    if (d2 > gate) {
      reject(result, PoseEkfVerdict::kRejectedOutlier, Status::kLimited,
             "PoseEkf: outlier, squared Mahalanobis distance above the gate");
      return;
    }
    // With S = L Lᵀ and W = L⁻¹ H P (M x 15, one triangular solve): the gain K = P Hᵀ S⁻¹ =
    // Wᵀ L⁻¹, so the correction K r = Wᵀ y and the posterior P - K H P = P - Wᵀ W, formed
    // symmetric (upper triangle, mirrored) in M multiply-adds per entry. The expanded Joseph
    // form this replaces (P - K H P - (K H P)ᵀ + K S Kᵀ) cost three times as much and cancels
    // its O(P) terms to the same O(R) result, so it had the same round-off; W's own round-off
    // enters as for any symmetric form (tests: against the dense textbook update in double).
    Eigen::Matrix<Scalar, kMaxM, kErrorDim> W;
    for (int i = 0; i < m; ++i) W.row(i) = P_.row(sel[i]);
    pose_ekf_detail::forward_substitute(L, m, W);
    Eigen::Matrix<Scalar, kErrorDim, 1> dx;
    for (int j = 0; j < kErrorDim; ++j) {
      Scalar v = Scalar(0);
      for (int k = 0; k < m; ++k) v += W(k, j) * y(k);
      dx(j) = v;
    }
    Covariance Pn;
    for (int j = 0; j < kErrorDim; ++j)
      for (int i = 0; i <= j; ++i) {
        Scalar v = P_(i, j);
        for (int k = 0; k < m; ++k) v -= W(k, i) * W(k, j);
        Pn(i, j) = v;
        Pn(j, i) = v;
      }
    // Reset Jacobian on the attitude block: P <- G P Gᵀ, G = I except G_θθ.
    const Vector3 dth = dx.template segment<3>(kTheta);
    const Matrix3 Gtt = Matrix3::Identity() - Scalar(0.5) * pose_ekf_detail::skew<Scalar>(dth);
    for (int j = 0; j < kErrorDim; ++j) {  // rows θ: G_θθ P_θ·
      const Vector3 c = Gtt * Pn.template block<3, 1>(kTheta, j);
      Pn.template block<3, 1>(kTheta, j) = c;
    }
    for (int i = 0; i < kErrorDim; ++i) {  // columns θ: P_·θ G_θθᵀ
      const Eigen::Matrix<Scalar, 1, 3> rrow = Pn.template block<1, 3>(i, kTheta) * Gtt.transpose();
      Pn.template block<1, 3>(i, kTheta) = rrow;
    }
    for (int i = 0; i < kErrorDim; ++i)  // symmetric to round-off: take the mean
      for (int j = 0; j < i; ++j) {
        const Scalar m = Scalar(0.5) * (Pn(i, j) + Pn(j, i));
        Pn(i, j) = m;
        Pn(j, i) = m;
      }
    Nominal x = horizon_;
    x.p_W += dx.template segment<3>(kP);
    x.v_W += dx.template segment<3>(kV);
    x.q_WB = (horizon_.q_WB * pose_ekf_detail::quat_exp<Scalar>(dth)).normalized();
    x.b_w += dx.template segment<3>(kBw);
    x.b_a += dx.template segment<3>(kBa);
    if (!finite(x) || !all_finite(Pn)) {
      reject(result, PoseEkfVerdict::kRejectedInvalid, Status::kNumericalError, "PoseEkf: update not finite");
      return;
    }
    horizon_ = x;
    P_ = Pn;
    result.verdict = PoseEkfVerdict::kApplied;
    result.status = Status::kOk;
    result.message = "";
  }

  static constexpr int kLatencyWindow = 8;
  // noise adaptation (adapt_noise): averaging window [measurements], clip of one ratio, the
  // average that starts it, and the step gain
  static constexpr int kNisWindow = 8;
  static constexpr double kNisClip = 10.0;
  static constexpr double kNisOn = 3.0;
  static constexpr double kAdaptGain = 0.25;
  static constexpr double kFastRatio = 3.0;  // from this ratio on the step is the ratio (at most kMaxStep)
  static constexpr double kMaxStep = 8.0;
  static std::int32_t lag_of(const Options& o) { return static_cast<std::int32_t>(o.pose_latency * Scalar(1e6)); }  // <= 10 s

  Options options_;
  // the filter, at the horizon
  Nominal horizon_;
  Covariance P_;  // set by every constructor's reset_unchecked (an initializer here was 0.5 KB of code)
  // the run of samples the horizon took since the covariance's last step (flush_covariance)
  Nominal run_start_;
  Vector3 run_w_dt_ = Vector3::Zero(), run_f_dt_ = Vector3::Zero();
  std::int32_t run_us_ = 0;
  int run_count_ = 0;
  Time t_horizon_;
  std::int32_t last_dt_us_ = 0;  // period of the last sample the horizon took (0: none yet)
  // the front (what the controller reads) and its newest sample
  Nominal front_;
  Time t_front_;
  Vector3 w_front_ = Vector3::Zero(), f_front_ = Vector3::Zero();
  // the front's re-propagation after a fusion: -1 none, else samples past the horizon done
  Nominal shadow_state_;
  int shadow_ = -1;
  // IMU samples kept after the horizon: count_ of them from head_
  std::array<Sample, kImuCapacity> ring_;
  int head_ = 0, count_ = 0;
  // measurements waiting for the horizon
  std::array<Pending, kQueueCapacity> queue_;
  int queue_head_ = 0, queue_count_ = 0;
  Time last_fused_, last_received_;
  std::array<std::int32_t, kLatencyWindow> latencies_{};
  int latency_next_ = 0;
  std::int32_t lag_us_ = 0;
  std::int32_t min_lag_us_ = 0;  // options.pose_latency
  PoseEkfCounters counters_;
  // noise adaptation: averages of the position / attitude NIS per dof, the variance factors,
  // the gated measurements in a row
  Scalar nis_p_ = Scalar(1), nis_a_ = Scalar(1);
  Scalar accel_scale_ = Scalar(1), gyro_scale_ = Scalar(1);
  int gated_run_ = 0;
  UpdateResult* last_result_ = nullptr;  // where fuse() reports during receive()
  bool fused_now_ = false;
};

/// Double-precision filter with the default 256-sample IMU history.
using PoseEkfD = PoseEkf<double>;
/// Single-precision filter with the default 256-sample IMU history.
using PoseEkfF = PoseEkf<float>;

}  // namespace flatrate
