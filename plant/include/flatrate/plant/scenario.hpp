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
  /// has_circle: fly the closed-form `circle` instead of waypoints (trajectory/circle.hpp);
  /// the measured time is the circle's duration plus `duration` of hover at its end.
  bool has_circle = false;
  trajectory::Circle<double> circle;

  /// The first wind step or rotor stop (the disturbance the recovery metrics refer to), or
  /// nullptr.
  const ScenarioEvent* disturbance() const;
};

/// Names of the built-in scenarios, in the order of the paper's Sec. V, then the extra ones:
/// hover, diagonal, square-acceleration, square-jerk, square-snap, fast, fast3d, outdoor,
/// rotor-failure, gust, dropout, circle.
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
