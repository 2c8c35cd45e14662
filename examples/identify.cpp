// flatrate-identify: identify the lumped parameters k = [k_wx, k_wy, k_wz, k_T] (paper eq 18)
// from a sensor log (flatrate-fly --sensor-log, e.g. of the `identify` scenario) and print one
// JSON object: ekf (eq 20-21), ml (k_T, ref. [13]), batch (Ceres fit with sigma from
// ceres::Covariance) and truth (when the log comes from the plant). docs/identification.md.
//
//   flatrate-identify LOG.csv --urdf FILE [--initial-scale S] [--trace FILE.csv] [--no-batch]
//   (--help lists the options with their meaning, range and default: examples/cli.hpp)
//
// --initial-scale S starts the estimators from S times the URDF's k (default 1); --trace writes
// the online estimates every 10 ms (t, k and sigma per parameter: the Fig. 5 picture, plotted by
// python/plot_identification.py). Exit 0: every parameter identified; 1: the JSON is printed but
// some parameter has no number (not excited, no thrust, an estimate more than a factor 2 from
// its start: the URDF does not fit the log) or the batch fit failed, named on stderr; 2: bad
// input (a start more than a factor 2 from the URDF's k among it), one line on stderr.
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "flatrate/allocation/allocation_matrix.hpp"
#include "flatrate/identify.hpp"
#include "flatrate/urdf.hpp"
#include "cli.hpp"

int main(int argc, char** argv) {
  std::string urdf, trace_path;
  double scale = 1.0;
  bool batch = true;
  cli::Parser p("flatrate-identify",
                "Identify k = [k_wx, k_wy, k_wz, k_T] (eq 18) from a sensor log (flatrate-fly --sensor-log) and "
                "print one JSON object.\nExit 0: all identified; 1: some parameter not identified or the batch fit "
                "failed (named on stderr); 2: bad input.",
                "LOG.csv");
  p.text("--urdf", "FILE", "the vehicle the log was flown with (required)", "", &urdf);
  // the range is the factor identify() checks the estimators to reach (IdentifyOptions::max_factor)
  const double factor = flatrate::IdentifyOptions{}.max_factor;
  p.real("--initial-scale", "S", "start the estimators from S times the URDF's k", "1", "", 1.0 / factor, factor,
         &scale);
  p.text("--trace", "FILE.csv", "write the online estimates every 10 ms (Fig. 5)", "none", &trace_path);
  p.flag("--no-batch", "skip the batch (Ceres) fit", [&] { batch = false; });
  std::vector<std::string> logs;
  if (const int rc = p.parse(argc, argv, &logs); rc >= 0) return rc;
  if (logs.size() != 1) return p.fail(logs.empty() ? "a sensor log is required (LOG.csv)" : "one log only");
  const std::string& log_path = logs.front();
  if (urdf.empty()) return p.fail("--urdf is required");
  flatrate::RotorGeometryD g;
  flatrate::Error e = flatrate::load_urdf_geometry(urdf, &g);
  if (!e.ok()) return p.fail(e.message.c_str());
  flatrate::SensorLog log;
  e = flatrate::read_sensor_log(log_path, &log);
  if (!e.ok()) return p.fail(e.message.c_str());
  flatrate::IdentifyOptions o;
  o.k_initial = scale * flatrate::lumped_parameters(g);
  o.batch = batch;
  o.trace_interval = trace_path.empty() ? 0.0 : 0.01;
  const flatrate::IdentifyResult r = flatrate::identify(log, g, o);
  if (!flatrate::usable(r.status)) return p.fail(r.message.c_str());
  if (log.skipped_rows > 0)
    std::fprintf(stderr, "flatrate-identify: skipped %ld rows holding NaN or inf (the first on line %ld)\n",
                 log.skipped_rows, log.first_skipped_line);
  if (!trace_path.empty()) {
    std::FILE* f = std::fopen(trace_path.c_str(), "w");
    if (f == nullptr) return p.fail("cannot write trace '" + trace_path + "': " + std::strerror(errno));
    std::fprintf(f, "t,k_wx,sigma_wx,k_wy,sigma_wy,k_wz,sigma_wz,k_T,sigma_T\n");
    for (std::size_t i = 0; i < r.trace.t.size(); ++i) {
      std::fprintf(f, "%.4f", r.trace.t[i]);
      for (int a = 0; a < 4; ++a) std::fprintf(f, ",%.6g,%.6g", r.trace.k[i](a), r.trace.sigma[i](a));
      std::fprintf(f, "\n");
    }
    const bool written = !std::ferror(f);
    if (std::fclose(f) != 0 || !written) return p.fail("writing trace '" + trace_path + "' failed: " + std::strerror(errno));
  }
  std::printf("%s\n", flatrate::identify_json(log, r).c_str());
  if (p.finish_stdout(0) != 0) return 1;
  // the drag's axes without a number: named, the exit status is k's (docs/identification.md, "Rotor drag")
  if (!r.drag_message.empty()) std::fprintf(stderr, "flatrate-identify: %s\n", r.drag_message.c_str());
  if (r.status != flatrate::Status::kOk) {
    std::fprintf(stderr, "flatrate-identify: %s\n", r.message.c_str());
    return 1;
  }
  return 0;
}
