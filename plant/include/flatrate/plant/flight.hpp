// flatrate — the closed-loop flight runner (issue 6, DESIGN.md section 1).
//
// One call flies a vehicle from a URDF through one of the paper's experiments (Sec. V) on
// the Simbody plant:
//
//   plant (1 kHz) ──IMU 1 kHz, pose 20 Hz──► PoseEkf ──p, v, R, a_W, w_B──► outer loop
//   outer loop (inversion eq 9-14 | SE(3) | cascade) ──► rate loop ──u_i──► Allocator (eq 17)
//   ──► rotor speed commands ──► plant (held over the next tick)
//
// Every stage runs once per plant tick (1 kHz). The controllers see the EKF's estimate,
// never the truth (FlightConfig::use_truth_state exists for debugging only). The runner
// logs truth, estimate, reference, commands and rotor speeds to CSV and computes the
// metrics of issue 6. Like the plant header, this one includes no Simbody header.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "flatrate/status.hpp"

namespace flatrate {
namespace plant {

/// Which outer loop flies the vehicle.
enum class ControllerType : int {
  kInversion = 0,  ///< the paper's inversion-based direct rate controller (eq 9-14) + P rate loop
  kSe3,            ///< geometric tracking on SE(3), Lee, Leok, McClamroch, CDC 2010
  kCascade,        ///< cascaded position -> attitude -> rate PID (the usual alternative)
};

/// "inversion", "se3" or "cascade".
const char* controller_name(ControllerType type);
/// Parse a controller name; kInvalidArgument for an unknown one.
Error parse_controller(const std::string& name, ControllerType* type);

/// Names of the built-in scenarios, in the order of the paper's Sec. V, then the extra ones:
/// hover, diagonal, square-acceleration, square-jerk, square-snap, fast, fast3d, outdoor,
/// rotor-failure, gust, dropout.
const std::vector<std::string>& scenario_names();

/// What to fly and how. Negative numbers mean "the scenario's default".
struct FlightConfig {
  std::string urdf_path;          ///< vehicle (and plant) model
  std::string scenario = "hover"; ///< one of scenario_names(), or "waypoints" with waypoints_file
  /// A user's own waypoints (CSV or whitespace separated "x, y, z" lines, '#' comments); when
  /// set, the scenario's waypoints are replaced (scenario limits and cost kept; "hover" then
  /// flies them with the diagonal flight's limits).
  std::string waypoints_file;
  ControllerType controller = ControllerType::kInversion;
  bool noise = true;       ///< true: the paper's noise (pose 20 Hz sigma 1 cm, IMU, biases); false: none
  std::uint64_t seed = 1;  ///< seeds the plant's sensors and gusts
  double wind_speed = -1;  ///< steady wind along +x [m/s] with Dryden gusts (w20 = speed); < 0: default
  double duration = -1;    ///< flight time measured [s] after the settle phase; < 0: default
  double settle_time = -1; ///< hover before the measured part, the EKF converges [s]; < 0: default
  std::string log_path;    ///< CSV log file; empty: no log
  int log_decimation = 10; ///< log every n-th tick (10: 100 Hz)
  bool use_truth_state = false;  ///< debugging only: feed the controller the true state
  /// Debugging only: the true acceleration a_W and rates w_B, the rest from the EKF
  /// (separates the accelerometer/gyro noise path from the pose noise path, docs/flight.md).
  bool use_truth_inertial = false;
  double pose_latency = 0.0;     ///< delay of the pose measurements [s]
};

/// The gains every controller runs with. Every controller is described by the same two
/// numbers, a translational bandwidth and an inner-loop (attitude/rate) bandwidth, mapped
/// onto its own gains; docs/flight.md says how each pair was chosen (the same grid search
/// for every controller).
struct FlightGains {
  // --- inversion (eq 11): pole placement per channel (control/gain_design.hpp) -------------
  double jerk_omega = 4.0;   ///< jerk channel: (s^2 + 2 zeta w s + w^2)(s + alpha w) [rad/s]
  double jerk_zeta = 0.8;    ///< jerk channel damping
  double jerk_alpha = 2.0;   ///< jerk channel real pole / omega
  double accel_omega = 4.0;  ///< acceleration channel s^2 + 2 zeta w s + w^2 [rad/s]
  double accel_zeta = 0.8;   ///< acceleration channel damping
  double k_a_a = 0.0;        ///< u_a on the acceleration error [1]
  double yaw_p = 2.0;        ///< yaw P gain [1/s]
  double rate_kp_xy = 20.0;  ///< rate loop roll/pitch [1/s]
  double rate_kp_z = 10.0;   ///< rate loop yaw [1/s]
  // --- SE(3), Lee et al. 2010 (baselines/se3_controller.hpp) --------------------------------
  double se3_k_x = 16.0;  ///< position [1/s^2]
  double se3_k_v = 6.4;   ///< velocity [1/s]
  double se3_k_R = 400.0; ///< attitude [1/s^2]
  double se3_k_W = 32.0;  ///< angular velocity [1/s]
  // --- cascade (baselines/cascaded_controller.hpp) ------------------------------------------
  double cas_k_p = 2.5;    ///< position P [1/s]
  double cas_k_vp = 6.4;   ///< velocity P [1/s]
  double cas_k_vi = 1.0;   ///< velocity I [1/s^2]
  double cas_k_vd = 0.0;   ///< velocity D (on the acceleration error) [1]
  double cas_k_att = 15.0; ///< attitude P [1/s]
  double cas_k_wp = 30.0;  ///< rate P [1/s]
  double cas_k_wi = 2.0;   ///< rate I [1/s^2]
  double cas_k_wd = 0.0;   ///< rate D [1]

  /// Set one gain by its field name ("jerk_omega", "se3_k_R", ...); kInvalidArgument for an
  /// unknown name or a non-finite value.
  Error set(const std::string& name, double value);
};

/// What issue 6 asks of every flight. Errors are truth minus reference over the measured part.
struct FlightMetrics {
  double rms_position_error = 0;               ///< sqrt(mean |e_p|^2) [m]
  double max_position_error = 0;               ///< max |e_p| [m]
  std::array<double, 3> rms_position_error_xyz{};  ///< per axis [m]
  double max_z_error = 0;                      ///< max |e_z| [m]
  /// RMS of the angle between the true attitude and the one the reference's acceleration
  /// and yaw imply (z_B along a_ref + g e_z, Mellinger & Kumar 2011) [rad].
  double rms_attitude_error = 0;
  /// Max over time and rotors of the commanded speed over the rotor's n_max (1 = at the limit).
  double max_rotor_saturation = 0;
  double duration = 0;                         ///< measured flight time [s]
  bool crashed = false;  ///< |e_p| > 1 m, an unplanned ground hit, or a non-finite value
  std::string crash_reason;                    ///< empty when not crashed
  double rms_estimation_error = 0;             ///< sqrt(mean |p_est - p_true|^2) [m]
  double max_speed = 0;                        ///< max |v_ref| [m/s]
  double max_tilt = 0;                         ///< max angle of z_B from vertical [rad]
  // rotor-failure and gust scenarios (disturbance at t_event; zero otherwise)
  bool has_event = false;          ///< true when the scenario has a failure or a gust
  double altitude_loss = 0;        ///< max(z_ref - z) after the event [m]
  double lateral_deviation = 0;    ///< max horizontal error after the event [m]
  double recovery_time = 0;        ///< from the event until |e_p| stays < 0.1 m [s]; -1: never
  double event_time = 0;           ///< time of the event, from the start of the measured part [s]
};

/// Fly one scenario. kInvalidArgument for an unknown scenario or a bad option, the loader's
/// errors for a bad URDF, kInfeasible when the trajectory cannot be planned, kIoError when the
/// log or waypoints file cannot be used. A crash is a result (metrics->crashed), not an error.
Error fly(const FlightConfig& config, FlightMetrics* metrics);

/// The same with explicit gains (tuning, tests).
Error fly(const FlightConfig& config, const FlightGains& gains, FlightMetrics* metrics);

/// The metrics as one JSON object (the keys of issue 6 plus scenario, controller, seed).
std::string metrics_json(const FlightConfig& config, const FlightMetrics& metrics);

}  // namespace plant
}  // namespace flatrate
