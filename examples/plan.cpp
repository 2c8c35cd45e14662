// flatrate-plan: plan a minimum-derivative trajectory through waypoints (paper Sec. IV)
// and print it as one JSON object.
//
//   flatrate-plan [FILE|-] [--cost velocity|acceleration|jerk|snap] [--order 7|9|11]
//                 [--continuity K] [--rest R] [--vmax V] [--amax A] [--jmax J] [--smax S]
//                 [--per-axis] [--reduce-time] [--times t1,...,tM] [--sample DT FILE]
//                 [--floor Z] [--box XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX]
//                 [--start-velocity VX,VY,VZ[,YAW]] [--start-acceleration ...] [--start-jerk ...]
//                 [--start-snap ...] [--vehicle URDF [--thrust-margin M] [--rate-margin M]]
//                 [--thrust-min T] [--thrust-max T] [--body-rate W]
//
// Waypoints: one per line, "x,y,z" or "x,y,z,yaw", '#' starts a comment; stdin when no
// file (or "-") is given (flatrate/waypoints.hpp reads them). With --times the segment
// durations are fixed and no time allocation is done; otherwise the limits drive eq
// (26)-(27). --floor / --box: the reference must stay above Z (inside the box), certified
// from Bernstein bounds on the position's extrema (not sampling); a plan that leaves it is refused
// (exit 2, the axis, value and time named). --start-*: replan from a state in flight (issue 25
// part 5): the first waypoint starts with these derivatives (x, y, z and, with a yaw column,
// yaw), the ones not given 0; a start beyond a limit is refused. --vehicle: the limits the
// vehicle has (issue 25 part 6), from its model (trajectory/vehicle_limits_model.hpp): the
// thrust |a + g e_z| in [T_min + M T_max, (1 - M) T_max] and the body rate |j| / |a + g e_z| at
// most M_w w_max, certified; --thrust-min/--thrust-max/--body-rate give them directly (and
// override the vehicle's). --sample writes at most kMaxSampleRows rows (a smaller DT is refused).
// Errors: exit code 2 and one line on stderr, nothing on stdout — also when the plan's
// numbers are not finite or when the output (the JSON or the --sample file) cannot be
// written completely (a full disk, a file-size limit).
#include <cerrno>
#include <algorithm>
#include <chrono>
#include <climits>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "flatrate/trajectory/planner.hpp"
#include "flatrate/trajectory/vehicle_limits_model.hpp"
#include "flatrate/urdf.hpp"
#include "flatrate/waypoints.hpp"
#include "cli.hpp"

namespace {

using namespace flatrate;
using namespace flatrate::trajectory;

struct Options {
  std::string input = "-";
  Cost cost = Cost::kSnap;
  int order = 11;
  int continuity = 4;
  int rest = -1;
  Limits<double> limits;
  StartState<double> start;  // --start-*: derivatives 1..4 of the first waypoint
  bool has_start = false;
  bool start_has_yaw = false;
  std::vector<double> times;
  double sample_dt = 0;
  std::string sample_file;
  bool reduce = false;
  std::string vehicle;                    // --vehicle URDF
  VehicleMargins<double> margins;         // --thrust-margin, --rate-margin
  double thrust_min = -1, thrust_max = -1, body_rate = -1;  // given directly (-1: not given)
};

// Most rows --sample writes (about 350 bytes each: a 1000 s trajectory at 1 ms).
constexpr double kMaxSampleRows = 1e6;

[[noreturn]] void die(const char* fmt, const char* a = "", const char* b = "") {
  std::fprintf(stderr, "flatrate-plan: ");
  std::fprintf(stderr, fmt, a, b);
  std::fprintf(stderr, "\n");
  std::exit(2);
}

// Write all of `data` to f and flush it; false on any error (short write, ENOSPC, EFBIG).
bool write_all(FILE* f, const std::string& data) {
  if (!data.empty() && std::fwrite(data.data(), 1, data.size(), f) != data.size()) return false;
  return std::fflush(f) == 0 && !std::ferror(f);
}

// A comma-separated list of finite numbers (C locale, cli::number).
bool split_numbers(const std::string& text, std::vector<double>* out) {
  out->clear();
  std::size_t pos = 0;
  while (pos <= text.size()) {
    std::size_t comma = text.find(',', pos);
    if (comma == std::string::npos) comma = text.size();
    double v = 0;
    if (!cli::number(text.substr(pos, comma - pos).c_str(), &v)) return false;
    out->push_back(v);
    pos = comma + 1;
  }
  return true;
}

Options parse_args(int argc, char** argv) {
  Options o;
  cli::Parser p("flatrate-plan",
                "Plan a minimum-derivative trajectory through waypoints (paper Sec. IV) and print it as one JSON "
                "object. Waypoints: x,y,z or x,y,z,yaw per line, '#' comments; stdin without FILE. Errors: exit 2, "
                "one line on stderr, nothing on stdout.",
                "[FILE|-]");
  p.choice("--cost", "the derivative whose integral is minimized (eq 23)", "snap",
           {"velocity", "acceleration", "jerk", "snap"}, [&o](int i) {
             const Cost c[4] = {Cost::kVelocity, Cost::kAcceleration, Cost::kJerk, Cost::kSnap};
             o.cost = c[i];
           });
  p.add({"--order", "7|9|11", "polynomial order N (eq 22)", "11", "", "", [&o](const char* v) -> std::string {
           long long x = 0;
           if (!cli::integer(v, 7, 11, &x) || x % 2 == 0) return std::string("--order must be 7, 9 or 11, got '") + v + "'";
           o.order = static_cast<int>(x);
           return "";
         }});
  p.integer("--continuity", "K", "derivatives continuous at the waypoints", "4 (snap)", 0, kMaxVertexDerivative,
            [&o](long long x) { o.continuity = static_cast<int>(x); });
  p.integer("--rest", "R", "derivatives fixed to 0 at the start and the end", "all up to the continuity", 0,
            kMaxVertexDerivative, [&o](long long x) { o.rest = static_cast<int>(x); });
  const double inf = std::numeric_limits<double>::infinity();
  p.real("--vmax", "V", "speed limit (time allocation, eq 26-27)", "none", "m/s", 0.0, inf, &o.limits.velocity, true);
  p.real("--amax", "A", "acceleration limit", "none", "m/s^2", 0.0, inf, &o.limits.acceleration, true);
  p.real("--jmax", "J", "jerk limit", "none", "m/s^3", 0.0, inf, &o.limits.jerk, true);
  p.real("--smax", "S", "snap limit", "none", "m/s^4", 0.0, inf, &o.limits.snap, true);
  p.flag("--per-axis", "limits per axis, not on the Euclidean norm", [&o] { o.limits.per_axis = true; });
  p.flag("--reduce-time", "then shorten segments one by one while the certified limits still hold",
         [&o] { o.reduce = true; });
  p.add({"--times", "t1,...,tM", "fixed segment durations (no time allocation)", "", "s", "",
         [&o](const char* v) -> std::string {
           if (!split_numbers(v, &o.times)) return std::string("--times: a list of finite numbers, got '") + v + "'";
           return "";
         }});
  cli::Option sample{"--sample", "DT FILE", "write the trajectory sampled every DT seconds to FILE (CSV)", "", "s",
                     "(0, inf)", nullptr};
  sample.set2 = [&o](const char* dt, const char* file) -> std::string {
    if (!cli::number(dt, &o.sample_dt) || !(o.sample_dt > 0))
      return std::string("--sample DT must be a positive number of seconds, got '") + dt + "'";
    o.sample_file = file;
    return "";
  };
  p.add(sample);
  p.real("--floor", "Z", "the position must stay above Z (certified, Bernstein bounds)", "none", "m", -inf, inf,
         &o.limits.box.lower[2]);
  p.add({"--box", "XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX", "the position must stay inside (certified)", "none", "m", "",
         [&o](const char* v) -> std::string {
           std::vector<double> b;
           if (!split_numbers(v, &b) || b.size() != 6)
             return std::string("--box needs 6 numbers XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX, got '") + v + "'";
           for (int d = 0; d < 3; ++d) {
             o.limits.box.lower[d] = b[static_cast<std::size_t>(d)];
             o.limits.box.upper[d] = b[static_cast<std::size_t>(d + 3)];
           }
           const Error e = o.limits.box.validate();
           return e.ok() ? std::string() : "--box: " + std::string(e.message.c_str());
         }});
  static const char* const kStartNames[4] = {"velocity", "acceleration", "jerk", "snap"};
  static const char* const kStartUnits[4] = {"m/s", "m/s^2", "m/s^3", "m/s^4"};
  for (int k = 1; k <= 4; ++k)
    p.add({std::string("--start-") + kStartNames[k - 1], "X,Y,Z[,YAW]",
           std::string("replan from a state: the first waypoint's ") + kStartNames[k - 1] + " (yaw's with a yaw column)",
           "0 (from rest)", kStartUnits[k - 1], "", [&o, k](const char* v) -> std::string {
             std::vector<double> x;
             if (!split_numbers(v, &x) || (x.size() != 3 && x.size() != 4))
               return std::string("--start-") + kStartNames[k - 1] + " needs 3 or 4 finite numbers, got '" + v + "'";
             for (std::size_t d = 0; d < x.size(); ++d) o.start.derivative(static_cast<int>(d), k - 1) = x[d];
             o.has_start = true;
             o.start_has_yaw = o.start_has_yaw || x.size() == 4;
             return "";
           }});
  p.add({"--vehicle", "URDF", "plan within the thrust range and body rate of this vehicle (certified)", "none", "", "",
         [&o](const char* v) -> std::string {
           o.vehicle = v;
           return "";
         }});
  p.real("--thrust-margin", "M", "share of T_max kept for control at both ends of the thrust range (--vehicle)", "0.2",
         "", 0.0, 0.999, &o.margins.thrust);
  p.real("--rate-margin", "M", "share of the vehicle's rate bound the reference may use (--vehicle)", "0.5", "", 0.0,
         1.0, &o.margins.body_rate, true);
  p.real("--thrust-min", "T", "minimum mass-normalized thrust |a + g e_z|, below g", "none (or the vehicle's)", "m/s^2",
         0.0, inf, &o.thrust_min);
  p.real("--thrust-max", "T", "maximum mass-normalized thrust, above g", "none (or the vehicle's)", "m/s^2", 0.0, inf,
         &o.thrust_max);
  p.real("--body-rate", "W", "body-rate limit |j| / |a + g e_z|", "none (or the vehicle's)", "rad/s", 0.0, inf,
         &o.body_rate);
  std::vector<std::string> inputs;
  if (const int rc = p.parse(argc, argv, &inputs); rc >= 0) std::exit(rc);
  if (!o.vehicle.empty()) {
    RotorGeometryD geometry;
    Error e = load_urdf_geometry(o.vehicle, &geometry);
    VehicleModelD model;
    if (e.ok()) e = model.build(geometry);
    if (e.ok()) e = vehicle_limits(model, o.margins, &o.limits.vehicle);
    if (!e.ok()) die("--vehicle %s: %s", o.vehicle.c_str(), e.message.c_str());
  }
  if (o.thrust_min >= 0) o.limits.vehicle.thrust_min = o.thrust_min;
  if (o.thrust_max >= 0) o.limits.vehicle.thrust_max = o.thrust_max;
  if (o.body_rate >= 0) o.limits.vehicle.body_rate = o.body_rate;
  if (inputs.size() > 1) die("more than one input file: %s", inputs[1].c_str());
  if (!inputs.empty()) o.input = inputs.front();
  return o;
}

Eigen::MatrixXd read_waypoints(const std::string& path) {
  Eigen::MatrixXd w;
  const Error e = read_waypoints_csv(path, &w);
  if (!e.ok()) die("%s", e.message.c_str());
  return w;
}

std::string num(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

template <int N>
int run(const Options& o, const Eigen::MatrixXd& w) {
  Problem<double> pb = make_waypoint_problem<double>(w, o.cost, o.continuity, o.rest);
  if (o.has_start) {
    if (o.start_has_yaw && pb.dims < 4) die("--start-*: a yaw derivative was given but the waypoints have no yaw column");
    const Error e = fix_start_state(pb, o.start);
    if (!e.ok()) die("%s: %s", status_name(e.status), e.message.c_str());
  }
  Trajectory<N> tr;
  double kkt = 0, cost = 0, error_estimate = 0;
  int iterations = 0;
  double thrust_range[2] = {0, 0};
  const auto t0 = std::chrono::steady_clock::now();
  if (!o.times.empty()) {
    if (o.limits.vehicle.any()) die("--vehicle, --thrust-*, --body-rate need the time allocation (no --times)");
    const SolveResult<N> r = solve<N>(pb, o.times);
    if (!r.ok()) die("%s: %s", status_name(r.status), r.message.c_str());
    tr = r.trajectory;
    kkt = r.kkt_residual;
    error_estimate = r.error_estimate;
    cost = r.cost;
    iterations = 1;
    const Error e = certify_position_box(tr, o.limits.box);
    if (!e.ok()) die("%s: %s", status_name(e.status), e.message.c_str());
  } else {
    if (!o.limits.any()) die("give limits (--vmax, --amax, --jmax, --smax, --vehicle) or fixed --times");
    PlanOptions<double> opt;
    opt.reduce_total_time = o.reduce;
    const PlanResult<N> r = plan<N>(pb, o.limits, opt);
    if (!r.ok()) die("%s: %s", status_name(r.status), r.message.c_str());
    tr = r.trajectory;
    kkt = r.kkt_residual;
    error_estimate = r.error_estimate;
    cost = r.cost;
    iterations = r.iterations;
    thrust_range[0] = r.thrust_range[0];
    thrust_range[1] = r.thrust_range[1];
  }
  const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  // Every number printed must be finite: a null in the JSON is a wrong answer, not a plan.
  {
    bool finite = std::isfinite(tr.total_time()) && std::isfinite(cost) && std::isfinite(kkt);
    for (int m = 0; m < tr.num_segments(); ++m) {
      finite = finite && std::isfinite(tr.segment_time(m));
      for (int d = 0; d < tr.dims(); ++d) finite = finite && tr.coefficients_seconds(m, d).allFinite();
    }
    for (int k = 1; k <= 4; ++k) finite = finite && std::isfinite(tr.max_norm_all(k).value);
    if (!finite)
      die("numerical error: the plan's numbers are not finite (total time %s s; limits too large or too "
          "small for double precision?)", num(tr.total_time()).c_str());
  }
  // The JSON's coefficients are in seconds (c_i = c_hat_i / T^i). With segments of very
  // different lengths that representation can lose what the solver got right: evaluated as
  // printed (in long double), every segment must meet its waypoints, else the output would
  // be a wrong answer (issue 13, finding 6). The tolerance is 1e-6 of the path's extent.
  {
    double extent = 1.0;
    for (int i = 0; i < w.cols(); ++i) extent = std::max(extent, w.col(i).head(std::min<Eigen::Index>(3, w.rows())).cwiseAbs().maxCoeff());
    double worst = 0;
    int worst_m = 0;
    for (int m = 0; m < tr.num_segments(); ++m)
      for (int d = 0; d < std::min(tr.dims(), 3); ++d) {
        const auto c = tr.coefficients_seconds(m, d);
        const long double T = tr.segment_time(m);
        long double end = 0;
        for (int i = N; i >= 0; --i) end = end * T + static_cast<long double>(c(i));  // Horner, as printed
        const double e0 = std::abs(static_cast<double>(c(0)) - w(d, m));
        const double e1 = std::abs(static_cast<double>(end - static_cast<long double>(w(d, m + 1))));
        if (std::max(e0, e1) > worst) {
          worst = std::max(e0, e1);
          worst_m = m;
        }
      }
    if (!(worst <= 1e-6 * extent)) {
      char why[320];
      std::snprintf(why, sizeof why,
                    "numerical error: the coefficients in seconds of segment %d miss its waypoints by %.3g m (segment durations "
                    "%.3g to %.3g s are too different for a monomial in seconds; the solve's own error estimate is "
                    "%.3g)",
                    worst_m + 1, worst, *std::min_element(tr.segment_times().begin(), tr.segment_times().end()),
                    *std::max_element(tr.segment_times().begin(), tr.segment_times().end()), error_estimate);
      die("%s", why);
    }
  }
  if (!o.sample_file.empty()) {
    const double rows = std::floor(tr.total_time() / o.sample_dt) + 2;
    if (!(rows <= kMaxSampleRows)) {
      std::fprintf(stderr,
                   "flatrate-plan: --sample %g over %.6g s gives %.3g rows, more than the %.0f allowed; use DT >= %.3g\n",
                   o.sample_dt, tr.total_time(), rows, kMaxSampleRows, tr.total_time() / (kMaxSampleRows - 2));
      std::exit(2);
    }
    FILE* f = std::fopen(o.sample_file.c_str(), "w");
    if (!f) die("cannot write %s: %s", o.sample_file.c_str(), std::strerror(errno));
    const std::string csv = to_csv(tr, o.sample_dt);
    const bool written = write_all(f, csv);
    const int saved = errno;
    if (std::fclose(f) != 0 || !written)
      die("cannot write %s: %s (the file is incomplete)", o.sample_file.c_str(), std::strerror(written ? errno : saved));
  }
  std::string out = "{\"segment_times\": [";
  for (int m = 0; m < tr.num_segments(); ++m) out += (m ? ", " : "") + num(tr.segment_time(m));
  out += "], \"total_time\": " + num(tr.total_time());
  out += ", \"cost\": " + num(cost);
  out += ", \"coefficients\": [";
  for (int m = 0; m < tr.num_segments(); ++m) {
    out += m ? ", [" : "[";
    for (int d = 0; d < tr.dims(); ++d) {
      out += d ? ", [" : "[";
      const auto c = tr.coefficients_seconds(m, d);
      for (int i = 0; i <= N; ++i) out += (i ? ", " : "") + num(c(i));
      out += "]";
    }
    out += "]";
  }
  out += "], \"max_norm\": {";
  const char* names[5] = {"", "velocity", "acceleration", "jerk", "snap"};
  for (int k = 1; k <= 4; ++k)
    out += std::string(k > 1 ? ", " : "") + "\"" + names[k] + "\": " + num(tr.max_norm_all(k).value);
  const PositionRange<double> range = position_range(tr);
  out += "}, \"position_min\": [";
  for (int d = 0; d < 3; ++d) out += (d ? ", " : "") + num(range.min[d].value);
  out += "], \"position_max\": [";
  for (int d = 0; d < 3; ++d) out += (d ? ", " : "") + num(range.max[d].value);
  if (o.limits.vehicle.any())  // the certified thrust range (only with vehicle limits)
    out += "], \"thrust_range\": [" + num(thrust_range[0]) + ", " + num(thrust_range[1]);
  out += "], \"kkt_residual\": " + num(kkt);
  out += ", \"error_estimate\": " + num(error_estimate);
  out += ", \"iterations\": " + std::to_string(iterations);
  out += ", \"solve_time_us\": " + num(us) + "}\n";
  if (!write_all(stdout, out)) die("cannot write the JSON to standard output: %s", std::strerror(errno));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  // A file-size limit (ulimit -f) must give a short write and a message, not SIGXFSZ.
  std::signal(SIGXFSZ, SIG_IGN);
  const Options o = parse_args(argc, argv);
  const Eigen::MatrixXd w = read_waypoints(o.input);
  switch (o.order) {
    case 7: return run<7>(o, w);
    case 9: return run<9>(o, w);
    default: return run<11>(o, w);
  }
}
