// flatrate-identify: identify the lumped parameters k = [k_wx, k_wy, k_wz, k_T] (paper eq 18)
// from a sensor log (flatrate-fly --sensor-log, e.g. of the `identify` scenario) and print one
// JSON object: ekf (eq 20-21), ml (k_T, ref. [13]), batch (Ceres fit with sigma from
// ceres::Covariance) and truth (when the log comes from the plant). docs/identification.md.
//
//   flatrate-identify LOG.csv --urdf FILE [--initial-scale S] [--trace FILE.csv] [--no-batch]
//
// --initial-scale S starts the estimators from S times the URDF's k (default 1); --trace writes
// the online estimates every 10 ms (t, k and sigma per parameter: the Fig. 5 picture, plotted by
// python/plot_identification.py). Exit 0: every parameter identified; 1: the JSON is printed but
// an axis was not excited (named on stderr, no number given for it); 2: bad input, one line on
// stderr.
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "flatrate/allocation/allocation_matrix.hpp"
#include "flatrate/identify.hpp"
#include "flatrate/urdf.hpp"

namespace {

int fail(const std::string& msg) {
  std::fprintf(stderr, "flatrate-identify: %s\n", msg.c_str());
  return 2;
}

const char* kUsage = "usage: flatrate-identify LOG.csv --urdf FILE [--initial-scale S] [--trace FILE.csv] [--no-batch]";

}  // namespace

int main(int argc, char** argv) {
  std::string log_path, urdf, trace_path;
  double scale = 1.0;
  bool batch = true;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::printf("%s\n", kUsage);
      return 0;
    }
    if (a == "--no-batch") {
      batch = false;
      continue;
    }
    if (a.rfind("--", 0) == 0) {
      if (i + 1 >= argc) return fail("option " + a + " needs a value (" + kUsage + ")");
      const char* v = argv[++i];
      if (a == "--urdf") {
        urdf = v;
      } else if (a == "--trace") {
        trace_path = v;
      } else if (a == "--initial-scale") {
        char* end = nullptr;
        errno = 0;
        scale = std::strtod(v, &end);
        if (errno != 0 || end == v || *end != '\0' || !(scale > 0.0 && scale < 100.0))
          return fail(std::string("bad initial scale '") + v + "' (a number in (0, 100))");
      } else {
        return fail("unknown option " + a + " (" + kUsage + ")");
      }
      continue;
    }
    if (!log_path.empty()) return fail("one log only (" + std::string(kUsage) + ")");
    log_path = a;
  }
  if (log_path.empty()) return fail(std::string("a sensor log is required (") + kUsage + ")");
  if (urdf.empty()) return fail(std::string("--urdf is required (") + kUsage + ")");
  flatrate::RotorGeometryD g;
  flatrate::Error e = flatrate::load_urdf_geometry(urdf, &g);
  if (!e.ok()) return fail(e.message.c_str());
  flatrate::SensorLog log;
  e = flatrate::read_sensor_log(log_path, &log);
  if (!e.ok()) return fail(e.message.c_str());
  flatrate::IdentifyOptions o;
  o.k_initial = scale * flatrate::lumped_parameters(g);
  o.batch = batch;
  o.trace_interval = trace_path.empty() ? 0.0 : 0.01;
  const flatrate::IdentifyResult r = flatrate::identify(log, g, o);
  if (!flatrate::usable(r.status)) return fail(r.message.c_str());
  if (log.skipped_rows > 0)
    std::fprintf(stderr, "flatrate-identify: skipped %ld rows holding NaN or inf (the first on line %ld)\n",
                 log.skipped_rows, log.first_skipped_line);
  if (!trace_path.empty()) {
    std::FILE* f = std::fopen(trace_path.c_str(), "w");
    if (f == nullptr) return fail("cannot write trace '" + trace_path + "'");
    std::fprintf(f, "t,k_wx,sigma_wx,k_wy,sigma_wy,k_wz,sigma_wz,k_T,sigma_T\n");
    for (std::size_t i = 0; i < r.trace.t.size(); ++i) {
      std::fprintf(f, "%.4f", r.trace.t[i]);
      for (int a = 0; a < 4; ++a) std::fprintf(f, ",%.6g,%.6g", r.trace.k[i](a), r.trace.sigma[i](a));
      std::fprintf(f, "\n");
    }
    if (std::fclose(f) != 0) return fail("writing trace '" + trace_path + "' failed");
  }
  std::printf("%s\n", flatrate::identify_json(log, r).c_str());
  if (r.status != flatrate::Status::kOk) {
    std::fprintf(stderr, "flatrate-identify: %s\n", r.message.c_str());
    return 1;
  }
  return 0;
}
