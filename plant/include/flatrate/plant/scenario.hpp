// flatrate — a flight scenario as data: where to fly, with which limits, and a list of timed
// events (wind step, rotor stop, pose dropout). Issue 9 part 4; the scenarios are those of the
// paper's Sec. V and a few beyond it (docs/flight.md). Waypoints come from examples/data/.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "flatrate/status.hpp"
#include "flatrate/trajectory/circle.hpp"
#include "flatrate/trajectory/problem.hpp"

namespace flatrate {
namespace plant {

/// Something that happens during a flight, at `time` [s] from the start of the measured part.
struct ScenarioEvent {
  enum class Type : int {
    kWindStep = 0,    ///< wind_W is added to the wind from `time` on
    kRotorStop = 1,   ///< rotor `rotor` (0-based) stops at `time`
    kPoseDropout = 2, ///< no pose is delivered for `length` seconds from `time`
  };
  Type type = Type::kWindStep;
  double time = 0.0;                                 ///< [s] from the start of the measured part
  Eigen::Vector3d wind_W = Eigen::Vector3d::Zero();  ///< kWindStep [m/s]
  int rotor = 0;                                     ///< kRotorStop
  double length = 0.0;                               ///< kPoseDropout [s]
};

/// An excitation like a pilot's for an identification flight (paper Fig. 5, issue 11): the
/// autopilot follows a manoeuvre about the hover point whose feed-forward makes the body rates
/// swing as stick commands would. Per axis a sine of frequency f_i: y = -a_x g / W_x^3 sin(W_x t)
/// (roll rate w_x ~ -j_y / g of amplitude a_x), x = a_y g / W_y^3 sin(W_y t) (pitch rate a_y),
/// yaw = a_z / W_z sin(W_z t) (yaw rate a_z), z = a_T / W_T^2 sin(W_T t) (thrust swing a_T),
/// W = 2 pi f, each faded in by a C4-smooth envelope over max(ramp, 1.5 / f_i) seconds.
struct Excitation {
  bool enabled = false;
  /// Roll, pitch, yaw rate amplitudes [rad/s] and the thrust swing [m/s^2].
  Eigen::Vector4d amplitude = Eigen::Vector4d::Zero();
  Eigen::Vector4d frequency = Eigen::Vector4d::Ones();  ///< per axis [Hz], > 0
  double ramp = 1.0;  ///< shortest fade-in time [s], > 0
};

/// A scenario before the command-line overrides.
struct Scenario {
  std::string name;
  std::vector<Eigen::Vector3d> waypoints;           ///< empty: hover at hover_point
  Eigen::Vector3d hover_point = Eigen::Vector3d(0, 0, 1);  ///< [m]
  trajectory::Cost cost = trajectory::Cost::kSnap;  ///< eq (23)
  double vmax = 2.0;                                ///< planner limit on |v| [m/s]
  double amax = 2.5;                                ///< planner limit on |a| [m/s^2]
  /// Measured time [s]: for hover scenarios the whole flight, for trajectories the hover
  /// after the end.
  double duration = 0.0;
  double wind_speed = 0.0;  ///< steady wind along +x with Dryden gusts (w20 = speed) [m/s]
  std::vector<ScenarioEvent> events;
  Excitation excitation;  ///< the identification flight's (scenario `identify`)
  /// has_circle: fly the closed-form `circle` instead of waypoints (trajectory/circle.hpp);
  /// the measured time is the circle's duration plus `duration` of hover at its end.
  bool has_circle = false;
  trajectory::Circle<double> circle;
  /// Replanning in flight (scenario `replan`, issue 25 part 5; plant/replanner.hpp): every
  /// replan_period seconds of the measured part until replan_until, a new goal drawn from the
  /// flight's seed uniformly in [goal_lower, goal_upper], planned from the autopilot's
  /// reference there and handed over. 0: no replanning. The measured time is replan_until
  /// plus `duration` (the last trajectory and a hover).
  double replan_period = 0.0;
  double replan_until = 0.0;
  Eigen::Vector3d goal_lower = Eigen::Vector3d::Zero(), goal_upper = Eigen::Vector3d::Zero();

  /// The first wind step or rotor stop (the disturbance the recovery metrics refer to), or
  /// nullptr.
  const ScenarioEvent* disturbance() const;
};

/// Names of the built-in scenarios, in the order of the paper's Sec. V, then the extra ones:
/// hover, diagonal, square-acceleration, square-jerk, square-snap, fast, fast3d, outdoor,
/// rotor-failure, gust, dropout, identify, circle, replan.
const std::vector<std::string>& scenario_names();

/// The folder the scenarios' waypoint files are read from: $FLATRATE_DATA_DIR when set, else
/// the source tree's examples/data (compiled in).
std::string scenario_data_dir();

/// Build a built-in scenario (its waypoints read from scenario_data_dir()). kInvalidArgument
/// for an unknown name; the reader's errors for a missing or bad waypoint file.
Error make_scenario(const std::string& name, Scenario* out);

/// Read a waypoint file: "x, y, z" per line (commas, semicolons, tabs or spaces), '#'
/// comments; at least two finite waypoints. kIoError / kParseError with file:line.
Error read_waypoints(const std::string& path, std::vector<Eigen::Vector3d>* out);

}  // namespace plant
}  // namespace flatrate
