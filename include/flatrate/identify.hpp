// flatrate — identification of the lumped parameters k (paper Sec. III-D, eq 18-21) from a
// sensor log: the three estimators run side by side on the same readings (issue 11 part 3).
//
//   sensor log (bias-corrected gyro and specific force, quantized rotor speeds, eq 19)
//     ─► RateGainEkf per axis (eq 20-21)            ─► "ekf":   k_wx, k_wy, k_wz
//     ─► ThrustScaleEstimator (ML, ref. [13])       ─► "ml":    k_T
//     ─► fit_lumped_parameters (Ceres, covariance)  ─► "batch": all four with sigma
//
// Part of flatrate::fit (compiled, links Ceres through fit.cpp). docs/identification.md.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/fit.hpp"
#include "flatrate/status.hpp"

namespace flatrate {

/// The readings of an identification flight, one row per IMU sample (CSV format in
/// docs/identification.md): bias-corrected gyro w_B [rad/s] and specific force f_B [m/s^2],
/// and the rotor speed readings [rad/s] (quantized, eq 19) of the same tick.
struct SensorLog {
  Eigen::VectorXd t;             ///< N times [s], strictly increasing
  Eigen::MatrixX3d w_B;          ///< N x 3 [rad/s]
  Eigen::MatrixX3d f_B;          ///< N x 3 [m/s^2]
  Eigen::MatrixXd rotor_speeds;  ///< N x r [rad/s]
  int num_rotors = 0;            ///< r (columns n1..nr)
  bool has_truth = false;        ///< the log says which k the plant had (header "# truth_k")
  Eigen::Vector4d truth_k = Eigen::Vector4d::Zero();  ///< [k_wx, k_wy, k_wz, k_T]
  double c_rpm = 50.75;          ///< rpm per rotor speed step (header "# c_rpm"; eq 19)
  double sigma_gyro = 0.0107;    ///< gyro noise per sample [rad/s] (header "# sigma_gyro")
  double sigma_accel = 0.126;    ///< accelerometer noise per sample [m/s^2] (header "# sigma_accel")
  long skipped_rows = 0;         ///< rows with a NaN or inf value, skipped
  long first_skipped_line = 0;   ///< file line of the first skipped row (1-based; 0: none)
};

/// Read a sensor log. kIoError (cannot open), kParseError with the file line (a row that is
/// no number, a wrong column count, time not increasing, a bad header), kInvalidArgument
/// (empty: no data row). Rows holding NaN or inf are skipped and counted, never used.
Error read_sensor_log(const std::string& path, SensorLog* out);

/// Settings of identify().
struct IdentifyOptions {
  /// Initial k of the EKFs and the batch fit; zero: the URDF's own lumped_parameters().
  Eigen::Vector4d k_initial = Eigen::Vector4d::Zero();
  double sigma_k0_fraction = 0.5;  ///< EKF prior sigma of k as a fraction of k_initial
  /// Unmodelled angular acceleration in the EKFs (gyroscopic coupling, drag moments)
  /// [rad/s^2/sqrt(Hz)].
  double q_omega = 0.05;
  /// Remove the gyroscopic acceleration -J^-1 (w x J w) of Euler's equation (not in eq 20)
  /// from the rates before estimating, with the URDF's inertia: rates of ~2 rad/s on two axes
  /// at once otherwise bias k_wx, k_wy by ~2 % on the FireFly (docs/identification.md). Only
  /// the inertia's ratios matter, so a wrong inertia scale does not spoil it.
  bool gyroscopic = true;
  /// A rate axis counts as not excited (and gets no number) when the standard deviation of
  /// its measured rate is below this [rad/s] or its EKF's relative sigma stays above
  /// max_relative_sigma.
  double min_rate_std = 0.1;
  double max_relative_sigma = 0.1;
  /// How far from the URDF's k an estimate may end and still count as identified: every
  /// estimate (EKF, ML, batch) must lie within [1/max_factor, max_factor] x the URDF's k, and
  /// the start k_initial within that factor of it too. The EKFs' prior (sigma_k0_fraction of
  /// the start) does not reach farther: started 1000x low they end 4-157x off with a sigma of
  /// 0.2 % (docs/identification.md). An estimate beyond the factor means the URDF is not the
  /// vehicle that flew (wrong rotor geometry, a hover thrust the URDF's mass and k_n do not
  /// give): it is given no number.
  double max_factor = 2.0;
  bool batch = true;           ///< run the Ceres fit (seconds on long logs)
  /// The batch fit's nuisance parameters (FitOptions::yaw_damping, FitOptions::accel_bias):
  /// a yaw damping d_z and an accelerometer bias b_z, estimated with k and not reported as k.
  bool batch_yaw_damping = true;
  bool batch_accel_bias = true;
  /// The batch fit's rotor drag yaw moment (FitOptions::rotor_drag_moment, with the log's f_x, f_y
  /// and the URDF's hub positions): removes the 1.1-1.3 % low k_wz bias (docs/identification.md,
  /// "Yaw bias"); adds the nuisance m / J_zz.
  bool batch_rotor_drag_moment = true;
  /// Fit the linear rotor drag D = diag(d_x, d_y, d_z) beside k (fit_rotor_drag, with batch; its
  /// window and excitation threshold in `drag_fit`). docs/identification.md, "Rotor drag".
  bool drag = true;
  DragFitOptions drag_fit;
  double trace_interval = 0.01; ///< spacing of the recorded estimate history [s]; 0: none
  Error validate() const;
};

/// One estimate of one parameter.
struct ParameterEstimate {
  bool valid = false;     ///< false: not observable / not available (no number printed)
  double value = 0.0;
  double sigma = 0.0;
};

/// History of the online estimates (the Fig. 5 picture): one row every trace_interval.
struct IdentifyTrace {
  std::vector<double> t;                  ///< [s] from the start of the log
  std::vector<Eigen::Vector4d> k;         ///< EKF k_wx, k_wy, k_wz and ML k_T
  std::vector<Eigen::Vector4d> sigma;     ///< their sigmas
};

/// What identify() found.
struct IdentifyResult {
  /// kOk: every parameter identified (and the batch fit, when run, succeeded for all four);
  /// kLimited: some parameter has no number (not excited, or refused by the checks of
  /// IdentifyOptions), or the batch fit failed; an error otherwise.
  Status status = Status::kNotAvailable;
  std::string message;                    ///< which parameters have no number and why, or what went wrong
  long samples = 0;
  double duration = 0.0;                  ///< [s]
  ParameterEstimate ekf[3];               ///< eq (20-21), k_wx, k_wy, k_wz
  ParameterEstimate ml;                   ///< k_T, ML of ref. [13]
  ParameterEstimate batch[4];             ///< the Ceres fit, sigma from ceres::Covariance
  ParameterEstimate batch_yaw_damping;    ///< the fit's yaw damping d_z [1/s] (a nuisance, not a k)
  ParameterEstimate batch_accel_bias;     ///< the fit's accelerometer bias b_z [m/s^2] (a nuisance)
  ParameterEstimate batch_drag_moment;    ///< the fit's m / J_zz of the drag force's yaw moment [1/m^2] (a nuisance)
  Status batch_status = Status::kNotAvailable;
  std::string batch_message;
  /// The linear drag d_x, d_y, d_z [1/s] (mass-normalized, Faessler et al. 2018) with sigma from
  /// ceres::Covariance; valid only when the fit succeeded and the axis was excited (the
  /// reconstructed velocity's spread >= DragFitOptions::min_velocity_std). A drag without a number
  /// does not change `status` (k is what identification is for); it is named in drag_message.
  ParameterEstimate drag[3];
  Status drag_status = Status::kNotAvailable;
  std::string drag_message;               ///< the fit's failure, or the axes given no number and why
  Eigen::Vector3d drag_velocity_std = Eigen::Vector3d::Zero();  ///< [m/s], per body axis
  bool excited[3] = {false, false, false};  ///< per rate axis: excited and its EKF estimate accepted
  bool identified[4] = {false, false, false, false};  ///< per parameter: its online estimate (EKF, ML) accepted
  double rate_std[3] = {0, 0, 0};         ///< measured rate standard deviation per axis [rad/s]
  IdentifyTrace trace;
};

/// Identify k from a log flown with `geometry` (its allocation matrix A of eq 15 and, unless
/// options.k_initial is set, its k as the starting guess). kInvalidArgument: rotor count
/// mismatch, too short a log (< 100 samples or < 0.5 s), bad options, a k_initial more than
/// options.max_factor from the URDF's k.
IdentifyResult identify(const SensorLog& log, const RotorGeometryD& geometry, const IdentifyOptions& options = {});

/// The result as one JSON object: keys samples, duration, skipped_rows, ekf, ml, batch, drag,
/// truth (when the log has one), unobservable (the parameters whose online estimate was given
/// no number).
std::string identify_json(const SensorLog& log, const IdentifyResult& result);

}  // namespace flatrate
