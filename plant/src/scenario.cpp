// flatrate — the built-in scenarios (plant/include/flatrate/plant/scenario.hpp, docs/flight.md).
#include "flatrate/plant/scenario.hpp"

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

namespace flatrate {
namespace plant {

namespace {

ScenarioEvent event(ScenarioEvent::Type type, double time) {
  ScenarioEvent e;
  e.type = type;
  e.time = time;
  return e;
}

}  // namespace

const ScenarioEvent* Scenario::disturbance() const {
  for (const ScenarioEvent& e : events)
    if (e.type == ScenarioEvent::Type::kWindStep || e.type == ScenarioEvent::Type::kRotorStop) return &e;
  return nullptr;
}

const std::vector<std::string>& scenario_names() {
  static const std::vector<std::string> names = {
      "hover",   "diagonal", "square-acceleration", "square-jerk", "square-snap", "fast",
      "fast3d",  "outdoor",  "rotor-failure",       "gust",        "dropout",
      "identify", "circle",   "replan"};
  return names;
}

std::string scenario_data_dir() {
  const char* env = std::getenv("FLATRATE_DATA_DIR");
  if (env != nullptr && env[0] != '\0') return env;
  return FLATRATE_EXAMPLES_DATA_DIR;
}

Error read_waypoints(const std::string& path, std::vector<Eigen::Vector3d>* out) {
  std::ifstream in(path);
  if (!in) return make_error(Status::kIoError, "cannot read waypoints file '%s'", path.c_str());
  std::vector<Eigen::Vector3d> w;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    const std::size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    for (char& c : line)
      if (c == ',' || c == ';' || c == '\t' || c == '\r') c = ' ';
    std::istringstream ls(line);
    ls.imbue(std::locale::classic());
    std::vector<double> v;
    double x;
    while (ls >> x) v.push_back(x);
    if (!ls.eof()) return make_error(Status::kParseError, "%s:%d: not a number", path.c_str(), lineno);
    if (v.empty()) continue;
    if (v.size() != 3 || !std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2]))
      return make_error(Status::kParseError, "%s:%d: need three finite numbers x, y, z", path.c_str(), lineno);
    w.emplace_back(v[0], v[1], v[2]);
  }
  if (in.bad()) return make_error(Status::kIoError, "%s: read error", path.c_str());
  if (w.size() < 2) return make_error(Status::kParseError, "%s: need at least two waypoints", path.c_str());
  *out = w;
  return ok_error();
}

Error make_scenario(const std::string& name, Scenario* out) {
  Scenario s;
  s.name = name;
  std::string file;  // waypoints in scenario_data_dir()
  if (name == "hover") {
    s.duration = 60.0;
  } else if (name == "diagonal" || name == "dropout") {
    file = "diagonal.csv";  // Fig. 6
    s.duration = 2.0;
    if (name == "dropout") {
      ScenarioEvent e = event(ScenarioEvent::Type::kPoseDropout, 0.5);
      e.length = 2.0;
      s.events.push_back(e);
    }
  } else if (name == "square-acceleration" || name == "square-jerk" || name == "square-snap") {
    file = "square.csv";  // Fig. 7: the 1.5 m square at 1 m height
    s.cost = name == "square-acceleration" ? trajectory::Cost::kAcceleration
             : name == "square-jerk"       ? trajectory::Cost::kJerk
                                           : trajectory::Cost::kSnap;
    s.duration = 2.0;
  } else if (name == "fast" || name == "fast3d") {
    file = name + ".csv";  // Fig. 9 left / right
    s.vmax = 3.5;
    s.amax = 5.0;
    s.duration = 2.0;
  } else if (name == "outdoor") {
    file = "outdoor.csv";
    s.hover_point = Eigen::Vector3d(0, 0, 4);
    s.vmax = 4.0;
    s.amax = 2.5;
    s.duration = 2.0;
    s.wind_speed = 3.0;
  } else if (name == "rotor-failure") {
    s.hover_point = Eigen::Vector3d(0, 0, 2);
    s.duration = 10.0;
    ScenarioEvent e = event(ScenarioEvent::Type::kRotorStop, 2.0);
    e.rotor = 0;
    s.events.push_back(e);
  } else if (name == "replan") {
    // A local planner's use (issue 25 part 5): a new goal every 0.5 s for 10 s, each planned
    // from the reference in flight, inside a 4 x 4 x 1 m box at 1-2 m; then the last
    // trajectory ends and the vehicle hovers (6 s of measured time after the last goal).
    s.hover_point = Eigen::Vector3d(0, 0, 1.5);
    s.waypoints = {s.hover_point, Eigen::Vector3d(1.0, 0.5, 1.5)};
    s.replan_period = 0.5;
    s.replan_until = 10.0;
    s.goal_lower = Eigen::Vector3d(-2, -2, 1);
    s.goal_upper = Eigen::Vector3d(2, 2, 2);
    s.duration = 6.0;
  } else if (name == "gust") {
    s.duration = 10.0;
    ScenarioEvent e = event(ScenarioEvent::Type::kWindStep, 2.0);
    e.wind_W = Eigen::Vector3d(3.0, 0, 0);
    s.events.push_back(e);
  } else if (name == "identify") {
    // Fig. 5: a manual flight with body rates of about +-2 rad/s and a varying thrust; 20 s
    // at 2 m. Yaw gets what the rotors' moment constant allows without saturating (docs/
    // identification.md). Distinct frequencies keep the axes apart.
    s.hover_point = Eigen::Vector3d(0, 0, 2);
    s.duration = 20.0;
    s.excitation.enabled = true;
    s.excitation.amplitude = Eigen::Vector4d(2.0, 2.0, 0.3, 2.0);  // rad/s x3, m/s^2
    // Hz; no sum or difference of two rate frequencies is the third's (the gyroscopic
    // coupling w x J w then does not land on an axis' own frequency)
    s.excitation.frequency = Eigen::Vector4d(1.3, 0.9, 0.5, 0.5);
    s.excitation.ramp = 1.0;
  } else if (name == "circle") {
    // Issue 11 part 5: 1.5 m radius at 4.3 m/s (a = 12.3 m/s^2, about 51 deg of tilt), constant
    // yaw; 3 s speed ramps around 8 s at full speed, then 2 s of hover at the end.
    s.has_circle = true;
    s.circle.center = Eigen::Vector3d(0, 0, 1.5);
    s.circle.radius = 1.5;
    s.circle.speed = 4.3;
    s.circle.ramp_time = 3.0;
    s.circle.cruise_time = 8.0;
    s.circle.yaw = 0.0;
    s.hover_point = s.circle.start();
    s.vmax = 4.3;
    s.duration = 2.0;
  } else {
    return make_error(Status::kInvalidArgument, "unknown scenario '%s'", name.c_str());
  }
  if (!file.empty()) {
    const Error e = read_waypoints(scenario_data_dir() + "/" + file, &s.waypoints);
    if (!e.ok()) return e;
    s.hover_point = s.waypoints.front();
  }
  *out = s;
  return ok_error();
}

}  // namespace plant
}  // namespace flatrate
