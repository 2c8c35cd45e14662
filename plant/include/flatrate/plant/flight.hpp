// flatrate — the closed-loop flight runner (issue 6, DESIGN.md section 1).
//
// One call flies a vehicle from a URDF through one of the paper's experiments (Sec. V) on
// the Simbody plant. fly() composes the parts, each with one job:
//
//   Scenario (scenario.hpp: data + timed events) ─► World (world.hpp: plant, sensors, faults)
//   World ──IMU 1 kHz, pose 20 Hz, rotor speeds──► Autopilot (autopilot/autopilot.hpp: EKF,
//   reference, outer loop, rate loop, allocation, failure handling) ──rotor speeds──► World
//   FlightScorer (flight_metrics.hpp) and the CSV log watch truth and the autopilot's output.
//
// Every stage runs once per plant tick (1 kHz). The controllers see the EKF's estimate,
// never the truth (FlightConfig::use_truth_state exists for debugging only). Like the plant
// header, this one includes no Simbody header.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "flatrate/autopilot/outer_loop.hpp"
#include "flatrate/control/controller_gains.hpp"
#include "flatrate/plant/flight_metrics.hpp"
#include "flatrate/plant/model_error.hpp"
#include "flatrate/plant/scenario.hpp"
#include "flatrate/status.hpp"

namespace flatrate {
namespace plant {

/// Which outer loop flies the vehicle (the Autopilot's OuterLoopType).
using ControllerType = OuterLoopType;

/// "inversion", "se3" or "cascade".
const char* controller_name(ControllerType type);
/// Parse a controller name; kInvalidArgument for an unknown one.
Error parse_controller(const std::string& name, ControllerType* type);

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
  /// Model error of the plant's vehicle (model_error.hpp, issue 11): a SPEC such as
  /// "mass=0.2,kn=-0.15" or "random:0.1" (drawn from `seed`); empty: the plant is the URDF.
  /// The autopilot always flies the URDF as it is.
  std::string model_error;
};

/// The gains every controller runs with: the core's ControllerGains, the one source of the
/// tuned defaults (control/controller_gains.hpp; docs/flight.md says how they were chosen).
using FlightGains = ControllerGains;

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
