// flatrate-fly: fly one of the paper's experiments (Sec. V) on the Simbody plant and print
// its metrics as one JSON object on stdout (issue 6, docs/flight.md).
//
//   flatrate-fly --urdf FILE --scenario NAME [--seed S] [--noise paper|none] [--wind SPEED]
//                [--duration S] [--controller inversion|se3|cascade|indi] [--out DIR]
//                [--waypoints FILE] [--gain NAME=VALUE ...] [--truth-state] [--truth-inertial]
//                [--floor Z|none] [--floor-margin M] [--transport direct|lcm] [--url URL] [--prefix P] [--truth FILE]
//                [--model-error SPEC] [--sensor-log FILE] [--k FILE.json] [--drag-compensation D]
//                [--settle S]
//                [--integrator NAME] [--accuracy A]
//   (--help lists every option with its meaning, range and default: examples/cli.hpp)
//
// --sensor-log FILE writes the identification readings of the measured part (bias-corrected IMU,
// quantized rotor speeds, the plant's true k; read by flatrate-identify). --k FILE.json flies
// with identified lumped parameters k (flatrate-identify's output or {"k": [k_wx, k_wy, k_wz, k_T]});
// --drag-compensation D the outer loop feeds the rotor drag d forward ("d_x,d_y,d_z" [1/s], or
// flatrate-identify's output, whose "drag" the batch fit identified from the same log).
//
// --model-error SPEC flies a plant whose vehicle differs from the URDF the autopilot knows
// (issue 11; docs/identification.md): "mass=0.2,kn=-0.15,km=0.1,inertia=0.1,tau=0.3,com_x=0.05,
// tilt=0.02" (fractions; tilt in rad; com in arm lengths) or "random:0.2" (drawn from --seed).
// Each quantity must lie in [-0.5, 0.5].
// --gain overrides one field of flatrate::plant::FlightGains (for tuning, see docs/flight.md);
// --truth-state feeds the controller the true state instead of the EKF's, --truth-inertial only
// the true acceleration and body rates (debugging only).
// --integrator NAME: how the plant advances (default AdamsBashforth2, fixed 1 ms steps;
// docs/plant.md); --accuracy A: error control for Simbody's integrators (the tight reference:
// --integrator RungeKuttaMerson --accuracy 1e-10).
// --floor: the planned reference must stay above Z [m] (default 0, the ground; certified from
// Bernstein bounds on the plan's extrema, a plan that dips below is refused before flight).
// --transport lcm carries sensors and commands as the LCM bridge's messages over --url
// (default memq://, inside this process; docs/lcm.md): the same flight as the default direct
// transport, bit for bit. --truth FILE writes the exact truth trace (truth_trace.hpp).
// --out DIR writes DIR/<scenario>_<controller>.csv (the flight log). Errors: exit 2 with one
// line on stderr; exit 1 when the JSON could not be written to stdout (a full disk).
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <sys/stat.h>

#include "flatrate/k_file.hpp"
#include "flatrate/plant/flight.hpp"
#include "flight_options.hpp"

int main(int argc, char** argv) {
  namespace fp = flatrate::plant;
  fp::FlightConfig cfg;
  cfg.scenario.clear();
  fp::FlightGains gains;
  std::string out_dir;
  cli::Parser p("flatrate-fly",
                "Fly one of the paper's experiments (Sec. V) with flatrate's Autopilot on the Simbody plant and print "
                "its metrics as one JSON object (docs/flight.md). Errors: exit 2, one line on stderr.");
  flight_options::add(&p, &cfg, &gains, flight_options::kPlant | flight_options::kControl);
  p.text("--out", "DIR", "write DIR/<scenario>_<controller>.csv, the flight log", "none", &out_dir);
  p.add({"--floor", "Z|none", "the planned reference must stay above Z (certified before flight)", "0", "m", "",
         [&cfg](const char* v) -> std::string {
           if (std::strcmp(v, "none") == 0) {
             cfg.floor = -INFINITY;
             return "";
           }
           if (!cli::number(v, &cfg.floor)) return std::string("--floor: a height in m or none, got '") + v + "'";
           return "";
         }});
  p.real("--floor-margin", "M", "the planned reference keeps this far above the floor (certified)", "0.3", "m", 0.0,
         10.0, &cfg.floor_margin);
  p.text("--sensor-log", "FILE", "write the identification readings of the measured part (flatrate-identify)",
         "none", &cfg.sensor_log_path);
  p.add({"--k", "FILE.json", "fly with identified k (flatrate-identify's output or {\"k\": [...]})", "the URDF's",
         "", "", [&cfg](const char* v) -> std::string {
           const flatrate::Error e = flatrate::read_k_json(v, &cfg.lumped_k);
           return e.ok() ? std::string() : std::string(e.message.c_str());
         }});
  p.text("--transport", "direct|lcm", "how sensors and commands travel (docs/lcm.md): the same flight, bit for bit",
         "direct", &cfg.transport);
  flight_options::add_lcm(&p, &cfg.lcm_url, &cfg.lcm_prefix, "memq:// (with --transport lcm)");
  p.text("--truth", "FILE", "write the exact truth trace", "none", &cfg.truth_path);
  p.flag("--truth-state", "debugging: feed the controller the true state instead of the EKF's",
         [&cfg] { cfg.use_truth_state = true; });
  p.flag("--truth-inertial", "debugging: feed the controller the true acceleration and body rates",
         [&cfg] { cfg.use_truth_inertial = true; });
  if (const int rc = p.parse(argc, argv); rc >= 0) return rc;
  if (const std::string err = flight_options::check(cfg); !err.empty()) return p.fail(err);
  if (cfg.scenario.empty()) cfg.scenario = cfg.waypoints_file.empty() ? "" : "diagonal";
  if (cfg.scenario.empty()) return p.fail("--scenario is required (or --waypoints)");
  if (!out_dir.empty()) {
    if (::mkdir(out_dir.c_str(), 0775) != 0 && errno != EEXIST)
      return p.fail("cannot create output directory '" + out_dir + "': " + std::strerror(errno));
    cfg.log_path = out_dir + "/" + cfg.scenario + "_" + fp::controller_name(cfg.controller) + ".csv";
  }
  fp::FlightMetrics m;
  const flatrate::Error e = fp::fly(cfg, gains, &m);
  if (!e.ok()) return p.fail(e.message.c_str());
  std::printf("%s\n", fp::metrics_json(cfg, m).c_str());
  return cli::finish(p);
}
