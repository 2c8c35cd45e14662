// flatrate — batch fit of the lumped parameters k over a recorded flight (flatrate::fit,
// Ceres). Paper Sec. III-D, eq (18)-(21); docs/estimation.md, section 5.
//
// Not part of the header-only core: link flatrate::fit. No Ceres type appears here.
#pragma once

#include <Eigen/Core>

#include "flatrate/status.hpp"

namespace flatrate {

/// A recorded flight, N samples. Rotor speeds are the readings (quantized, eq 19), held
/// from one sample to the next (zero-order hold). Everything bias-corrected already.
struct FlightLog {
  Eigen::VectorXd t;             ///< N sample times [s], strictly increasing
  Eigen::MatrixX3d w_B;          ///< N x 3 gyro readings, body frame [rad/s]
  Eigen::VectorXd a_z;           ///< N accelerometer readings along z_B [m/s^2]
  Eigen::MatrixXd rotor_speeds;  ///< N x r rotor speed readings [rad/s]
  /// 4 x r allocation matrix A of eq (15) (the eq 16 factors removed): rows map n^2 to
  /// roll, pitch, yaw and thrust; row i times diag(k) gives u_i (eq 18).
  Eigen::MatrixXd allocation;
  /// Optional, for the rotor drag terms (docs/identification.md, "Yaw bias" and "Rotor drag"):
  /// N x 2 accelerometer readings along x_B, y_B [m/s^2] (bias-corrected like a_z), and the
  /// rotors' hub positions relative to the CoM and unit thrust axes, body frame, 3 x r [m].
  /// All three empty: no rotor drag terms (the yaw model falls back to -d_z w_z).
  Eigen::MatrixX2d f_xy;
  /// Optional N x 3 gyro readings [rad/s] for the rate-dependent drag terms and the drag fit's
  /// dead reckoning, when w_B is not the gyro itself (identify() removes the integrated
  /// gyroscopic acceleration from w_B, which leaves w_B drifting off the true rates); empty: w_B.
  Eigen::MatrixX3d gyro_B;
  Eigen::Matrix3Xd rotor_p_B;
  Eigen::Matrix3Xd rotor_axis_B;
};

/// Noise model and settings of fit_lumped_parameters().
struct FitOptions {
  double sigma_gyro = 0.0107;   ///< gyro noise per sample [rad/s] (ADIS16448 at 1 kHz)
  double sigma_accel = 0.126;   ///< accelerometer noise per sample [m/s^2] (ADIS16448 at 1 kHz)
  double sigma_m = 1.53417;     ///< rotor speed reading noise [rad/s], eq (19) with c_rpm = 50.75
  /// Length of the windows over which the rates are integrated from a free initial rate
  /// [s] (output-error model, docs/estimation.md 5). Quantized rotor speed readings give
  /// input errors that are correlated over many samples; the fit treats them as white, which
  /// holds over short windows. 0.05 s keeps the returned covariance honest on FireFly-like
  /// data (tested); 0.25 s and more make it optimistic by 2-6x.
  double window = 0.05;
  /// Estimate a yaw damping d_z >= 0 [1/s] with k_wz: w_z' = k_wz A_3 n^2 - d_z w_z (rotor
  /// drag makes a yaw rate a drag moment; eq 20 has no such term). A nuisance parameter,
  /// reported in FitResult::yaw_damping, not part of k. docs/identification.md, "Yaw damping".
  bool yaw_damping = true;
  /// Model the yaw moment of rotor drag F_j = -c_d n_j v_perp,j at the hubs (needs
  /// FlightLog::f_xy, rotor_p_B, rotor_axis_B; otherwise ignored): the damping part becomes
  /// -d_z G/G_mean with G = sum_j n_j (p_j x P_j (w x p_j))_z - sum n (c x P (w x c))_z, and the
  /// moment of the measured drag force m f_perp acting at the speed-weighted hub centroid
  /// c = sum n_j p_j / sum n_j adds beta (c x f_perp)_z, beta = m / J_zz a second nuisance
  /// parameter (FitResult::drag_mass_over_inertia). Derivation: docs/identification.md, "Yaw bias".
  bool rotor_drag_moment = true;
  /// Estimate a constant accelerometer bias b_z [m/s^2] with k_T: a_z = k_T A_4 n^2 + b_z
  /// (the log's accelerometer is corrected by an EKF's bias estimate whose error the white
  /// noise model does not carry). A nuisance parameter, reported in FitResult::accel_bias; it
  /// makes sigma(k_T) include the bias' uncertainty. docs/identification.md, "The sigma of k_T".
  bool accel_bias = true;
  int max_iterations = 50;      ///< Levenberg-Marquardt iterations
  /// Initial k = [k_wx, k_wy, k_wz, k_T]; all zero (default) means: start from a
  /// finite-difference least-squares guess computed from the log itself.
  Eigen::Vector4d k_initial = Eigen::Vector4d::Zero();

  /// Positive, finite noise levels and window; k_initial zero or all positive.
  Error validate() const;
};

/// Result of fit_lumped_parameters(): the estimate, its covariance, and how it went.
struct FitResult {
  /// kOk; kNotConverged (iteration limit: k and covariance are filled in but not final);
  /// or an error (k not valid).
  Status status = Status::kNotAvailable;
  Message message;                        ///< what was wrong (empty when kOk)
  Eigen::Vector4d k = Eigen::Vector4d::Zero();           ///< [k_wx, k_wy, k_wz, k_T] (eq 18)
  Eigen::Matrix4d covariance = Eigen::Matrix4d::Zero();  ///< of k (ceres::Covariance), marginal over the nuisance rates
  Eigen::Vector4d sigma = Eigen::Vector4d::Zero();       ///< sqrt of the covariance diagonal
  double yaw_damping = 0.0;               ///< fitted d_z [1/s] (FitOptions::yaw_damping; else 0)
  double yaw_damping_sigma = 0.0;         ///< its sigma [1/s] (ceres::Covariance)
  /// fitted beta = m / J_zz [1/m^2] of the drag force's yaw moment (FitOptions::rotor_drag_moment
  /// with a log that has the drag inputs; else 0), and its sigma
  double drag_mass_over_inertia = 0.0;
  double drag_mass_over_inertia_sigma = 0.0;
  bool drag_moment_used = false;          ///< the yaw model had the rotor drag moment terms
  double accel_bias = 0.0;                ///< fitted b_z [m/s^2] (FitOptions::accel_bias; else 0)
  double accel_bias_sigma = 0.0;          ///< its sigma [m/s^2]
  int iterations = 0;                     ///< solver iterations
  int windows = 0;                        ///< rate windows used
  double final_cost = 0.0;                ///< 1/2 sum of squared weighted residuals
  double initial_cost = 0.0;              ///< the same at the start
};

/// Fit k to a log by weighted least squares (Ceres, Levenberg-Marquardt): the rate axes by
/// an output-error model per window (w_i = w_0,window + k_w * integral of A_i n^2 dt,
/// weighted by 1/sqrt(sigma_gyro^2 + k_w^2 Var[integral]), eq 20 with zero-order hold), the
/// thrust by the profile likelihood of the two-noisy-measurements model of
/// thrust_estimator.hpp ((a_z - b_z - k_T f)^2 / (sigma_a^2 + k_T^2 sigma_f^2)), with the
/// nuisance parameters d_z (yaw damping) and b_z (accelerometer bias) of FitOptions. Returns the
/// covariance of k from ceres::Covariance. Bad input (empty, NaN, length mismatch,
/// non-increasing time, bad options) gives kInvalidArgument with a message; an
/// unexcited axis gives kNumericalError (covariance rank deficient).
FitResult fit_lumped_parameters(const FlightLog& log, const FitOptions& options = FitOptions{});

/// Settings of fit_rotor_drag().
struct DragFitOptions {
  double sigma_accel = 0.126;   ///< accelerometer noise per sample [m/s^2]
  double sigma_m = 1.53417;     ///< rotor speed reading noise [rad/s] (eq 19)
  double gravity = 9.81;        ///< g [m/s^2] (DESIGN.md section 3)
  /// Length of the windows over which the velocity is dead-reckoned from the IMU, each from its
  /// own free initial body velocity and roll/pitch [s].
  /// Longer windows pin the velocity better (exact sensors, the FireFly: d_x 1.6 % low with 2 s,
  /// 0.4 % with 6 s); the gyro's noise tilts the dead reckoning by ~1e-3 rad over 6 s.
  double window = 6.0;
  /// An axis counts as excited when the reconstructed rotor-plane velocity along it has at least
  /// this standard deviation over the log [m/s]; otherwise its d gets no number.
  double min_velocity_std = 0.05;
  int max_iterations = 100;
  /// Positive, finite noise, gravity, window and threshold; max_iterations > 0.
  Error validate() const;
};

/// Result of fit_rotor_drag(): the diagonal D of the linear drag model, mass-normalized.
struct DragFitResult {
  Status status = Status::kNotAvailable;  ///< kOk, kNotConverged, or an error
  Message message;
  Eigen::Vector3d d = Eigen::Vector3d::Zero();      ///< [d_x, d_y, d_z] [1/s]
  Eigen::Vector3d sigma = Eigen::Vector3d::Zero();  ///< their sigmas (ceres::Covariance)
  bool excited[3] = {false, false, false};          ///< per axis: velocity std >= min_velocity_std
  Eigen::Vector3d velocity_std = Eigen::Vector3d::Zero();  ///< reconstructed rotor-plane velocity std [m/s]
  Eigen::Vector3d accel_bias = Eigen::Vector3d::Zero();    ///< fitted accelerometer offsets [m/s^2] (nuisance)
  double k_T = 0.0;                                 ///< the thrust scale fitted with d_z (nuisance here)
  int windows = 0;
  int iterations = 0;
};

/// Linear rotor drag a_drag = -R D R^T v (Faessler, Franchi, Scaramuzza, RA-L 2018: the drag
/// term of their translational dynamics; equation numbers not checked against the paper here),
/// D = diag(d_x, d_y, d_z) mass-normalized, from the same log as k: in body axes the
/// accelerometer reads f = k_T A_4 n^2 e_z - D v_h + b, with v_h = v_B + w x c the velocity of the
/// speed-weighted hub centroid c = sum n_j p_j / sum n_j (where the plant's and a real rotor's
/// drag acts) and b a constant offset. The log has no velocity: it is dead-reckoned per window
/// from the IMU, v_B(t) = dR(t)^T (v_0 + int dR f dt - g (t - t0) R_0^T e_z), dR the gyro's
/// attitude change since the window start, v_0 and R_0's roll and pitch free per window (with a
/// weak prior: v_0 ~ 0 within 1 m/s, roll and pitch within 0.1 rad of the gyro's attitude
/// integrated from a level start, which pins them only where there is no drag to do it).
/// Needs log.f_xy (N x 2) and, for c, rotor_p_B (empty: c = 0); the gyro is log.gyro_B (empty:
/// log.w_B). kInvalidArgument on bad input or options; kNumericalError when the solver or the
/// covariance fails.
DragFitResult fit_rotor_drag(const FlightLog& log, const DragFitOptions& options = DragFitOptions{});

}  // namespace flatrate
