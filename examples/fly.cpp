// flatrate-fly: fly one of the paper's experiments (Sec. V) on the Simbody plant and print
// its metrics as one JSON object on stdout (issue 6, docs/flight.md).
//
//   flatrate-fly --urdf FILE --scenario NAME [--seed S] [--noise paper|none] [--wind SPEED]
//                [--duration S] [--controller inversion|se3|cascade] [--out DIR]
//                [--waypoints FILE] [--gain NAME=VALUE ...] [--truth-state] [--truth-inertial]
//                [--floor Z|none] [--transport direct|lcm] [--url URL] [--prefix P] [--truth FILE]
//                [--model-error SPEC] [--sensor-log FILE] [--k FILE.json]
//
// --sensor-log FILE writes the identification readings of the measured part (bias-corrected IMU,
// quantized rotor speeds, the plant's true k; read by flatrate-identify). --k FILE.json flies
// with identified lumped parameters k (flatrate-identify's output or {"k": [k_wx, k_wy, k_wz, k_T]}).
//
// --model-error SPEC flies a plant whose vehicle differs from the URDF the autopilot knows
// (issue 11; docs/identification.md): "mass=0.2,kn=-0.15,km=0.1,inertia=0.1,tau=0.3,com_x=0.05,
// tilt=0.02" (fractions; tilt in rad; com in arm lengths) or "random:0.2" (drawn from --seed).
// Each quantity must lie in [-0.5, 0.5].
// --gain overrides one field of flatrate::plant::FlightGains (for tuning, see docs/flight.md);
// --truth-state feeds the controller the true state instead of the EKF's, --truth-inertial only
// the true acceleration and body rates (debugging only).
// --floor: the planned reference must stay above Z [m] (default 0, the ground; certified from
// Bernstein bounds on the plan's extrema, a plan that dips below is refused before flight).
// --transport lcm carries sensors and commands as the LCM bridge's messages over --url
// (default memq://, inside this process; docs/lcm.md): the same flight as the default direct
// transport, bit for bit. --truth FILE writes the exact truth trace (truth_trace.hpp).
// --out DIR writes DIR/<scenario>_<controller>.csv (the flight log). Errors: exit 2 with one
// line on stderr.
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <sys/stat.h>

#include "flatrate/k_file.hpp"
#include "flatrate/plant/flight.hpp"

namespace {

int fail(const std::string& msg) {
  std::fprintf(stderr, "flatrate-fly: %s\n", msg.c_str());
  return 2;
}

bool parse_double(const char* s, double* out) {
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s, &end);
  if (errno != 0 || end == s || *end != '\0') return false;
  *out = v;
  return true;
}

const char* kUsage =
    "usage: flatrate-fly --urdf FILE --scenario NAME [--seed S] [--noise paper|none] [--wind SPEED] "
    "[--duration S] [--controller inversion|se3|cascade] [--out DIR] [--waypoints FILE] [--gain NAME=VALUE] "
    "[--truth-state] [--truth-inertial] [--floor Z|none] [--transport direct|lcm] [--url URL] [--prefix P] "
    "[--truth FILE] [--model-error SPEC] [--sensor-log FILE] [--k FILE.json]";

}  // namespace

int main(int argc, char** argv) {
  namespace fp = flatrate::plant;
  fp::FlightConfig cfg;
  cfg.scenario.clear();
  fp::FlightGains gains;
  std::string out_dir;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::printf("%s\nscenarios:", kUsage);
      for (const std::string& s : fp::scenario_names()) std::printf(" %s", s.c_str());
      std::printf("\n");
      return 0;
    }
    if (a == "--truth-state") {
      cfg.use_truth_state = true;
      continue;
    }
    if (a == "--truth-inertial") {
      cfg.use_truth_inertial = true;
      continue;
    }
    if (i + 1 >= argc) return fail("option " + a + " needs a value (" + kUsage + ")");
    const char* v = argv[++i];
    if (a == "--urdf") {
      cfg.urdf_path = v;
    } else if (a == "--scenario") {
      cfg.scenario = v;
    } else if (a == "--seed") {
      char* end = nullptr;
      errno = 0;
      const unsigned long long s = std::strtoull(v, &end, 10);
      if (errno != 0 || end == v || *end != '\0' || v[0] == '-') return fail(std::string("bad seed '") + v + "'");
      cfg.seed = s;
    } else if (a == "--noise") {
      if (std::strcmp(v, "paper") == 0)
        cfg.noise = true;
      else if (std::strcmp(v, "none") == 0)
        cfg.noise = false;
      else
        return fail(std::string("bad noise '") + v + "' (paper or none)");
    } else if (a == "--wind") {
      if (!parse_double(v, &cfg.wind_speed) || !(cfg.wind_speed >= 0.0 && cfg.wind_speed <= 30.0))
        return fail(std::string("bad wind speed '") + v + "' (0..30 m/s)");
    } else if (a == "--duration") {
      if (!parse_double(v, &cfg.duration) || !(cfg.duration > 0.0 && cfg.duration <= 3600.0))
        return fail(std::string("bad duration '") + v + "' (0..3600 s)");
    } else if (a == "--controller") {
      const flatrate::Error e = fp::parse_controller(v, &cfg.controller);
      if (!e.ok()) return fail(e.message.c_str());
    } else if (a == "--out") {
      out_dir = v;
    } else if (a == "--gain") {
      const std::string kv = v;
      const std::size_t eq = kv.find('=');
      double x = 0.0;
      if (eq == std::string::npos || !parse_double(kv.c_str() + eq + 1, &x))
        return fail("bad --gain '" + kv + "' (NAME=VALUE)");
      const flatrate::Error e = gains.set(kv.substr(0, eq).c_str(), x);
      if (!e.ok()) return fail(e.message.c_str());
    } else if (a == "--model-error") {
      cfg.model_error = v;
    } else if (a == "--sensor-log") {
      cfg.sensor_log_path = v;
    } else if (a == "--k") {
      const flatrate::Error e = flatrate::read_k_json(v, &cfg.lumped_k);
      if (!e.ok()) return fail(e.message.c_str());
    } else if (a == "--waypoints") {
      cfg.waypoints_file = v;
    } else if (a == "--floor") {
      if (std::strcmp(v, "none") == 0)
        cfg.floor = -INFINITY;
      else if (!parse_double(v, &cfg.floor) || !std::isfinite(cfg.floor))
        return fail(std::string("bad floor '") + v + "' (a height in m, or none)");
    } else if (a == "--transport") {
      cfg.transport = v;
    } else if (a == "--url") {
      cfg.lcm_url = v;
    } else if (a == "--prefix") {
      cfg.lcm_prefix = v;
    } else if (a == "--truth") {
      cfg.truth_path = v;
    } else {
      return fail("unknown option " + a + " (" + kUsage + ")");
    }
  }
  if (!cfg.model_error.empty()) {  // checked before flying: --seed may come after it
    fp::ModelError me;
    const flatrate::Error e = fp::parse_model_error(cfg.model_error, cfg.seed, &me);
    if (!e.ok()) return fail(e.message.c_str());
  }
  if (cfg.urdf_path.empty()) return fail(std::string("--urdf is required (") + kUsage + ")");
  if (cfg.scenario.empty()) cfg.scenario = cfg.waypoints_file.empty() ? "" : "diagonal";
  if (cfg.scenario.empty()) return fail(std::string("--scenario is required (") + kUsage + ")");
  if (!out_dir.empty()) {
    if (::mkdir(out_dir.c_str(), 0775) != 0 && errno != EEXIST)
      return fail("cannot create output directory '" + out_dir + "'");
    cfg.log_path = out_dir + "/" + cfg.scenario + "_" + fp::controller_name(cfg.controller) + ".csv";
  }
  fp::FlightMetrics m;
  const flatrate::Error e = fp::fly(cfg, gains, &m);
  if (!e.ok()) return fail(e.message.c_str());
  std::printf("%s\n", fp::metrics_json(cfg, m).c_str());
  return 0;
}
