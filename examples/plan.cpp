// flatrate-plan: plan a minimum-derivative trajectory through waypoints (paper Sec. IV)
// and print it as one JSON object.
//
//   flatrate-plan [FILE|-] [--cost velocity|acceleration|jerk|snap] [--order 7|9|11]
//                 [--continuity K] [--rest R] [--vmax V] [--amax A] [--jmax J] [--smax S]
//                 [--per-axis] [--reduce-time] [--times t1,...,tM] [--sample DT FILE]
//
// Waypoints: one per line, "x,y,z" or "x,y,z,yaw", '#' starts a comment; stdin when no
// file (or "-") is given. With --times the segment durations are fixed and no time
// allocation is done; otherwise the limits drive eq (26)-(27). Errors: exit code 2 and
// one line on stderr.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "flatrate/trajectory/planner.hpp"

namespace {

using namespace flatrate;
using namespace flatrate::trajectory;

struct Options {
  const char* input = nullptr;
  Cost cost = Cost::kSnap;
  int order = 11;
  int continuity = 4;
  int rest = -1;
  Limits<double> limits;
  std::vector<double> times;
  double sample_dt = 0;
  const char* sample_file = nullptr;
  bool reduce = false;
};

[[noreturn]] void die(const char* fmt, const char* a = "", const char* b = "") {
  std::fprintf(stderr, "flatrate-plan: ");
  std::fprintf(stderr, fmt, a, b);
  std::fprintf(stderr, "\n");
  std::exit(2);
}

double parse_number(const char* s, const char* what) {
  char* end = nullptr;
  const double v = std::strtod(s, &end);
  if (end == s || *end != '\0') die("%s: not a number: '%s'", what, s);
  return v;
}

int parse_int(const char* s, const char* what) {
  char* end = nullptr;
  const long v = std::strtol(s, &end, 10);
  if (end == s || *end != '\0') die("%s: not an integer: '%s'", what, s);
  return static_cast<int>(v);
}

std::vector<double> split_numbers(const std::string& text, const char* what) {
  std::vector<double> out;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    std::size_t comma = text.find(',', pos);
    if (comma == std::string::npos) comma = text.size();
    std::string field = text.substr(pos, comma - pos);
    const std::size_t a = field.find_first_not_of(" \t\r");
    const std::size_t b = field.find_last_not_of(" \t\r");
    field = (a == std::string::npos) ? std::string() : field.substr(a, b - a + 1);
    out.push_back(parse_number(field.c_str(), what));
    pos = comma + 1;
  }
  return out;
}

Options parse_args(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> const char* {
      if (i + 1 >= argc) die("option %s needs a value", a.c_str());
      return argv[++i];
    };
    if (a == "--cost") {
      const std::string v = value();
      if (v == "velocity") o.cost = Cost::kVelocity;
      else if (v == "acceleration") o.cost = Cost::kAcceleration;
      else if (v == "jerk") o.cost = Cost::kJerk;
      else if (v == "snap") o.cost = Cost::kSnap;
      else die("--cost must be velocity, acceleration, jerk or snap, got '%s'", v.c_str());
    } else if (a == "--order") {
      o.order = parse_int(value(), "--order");
      if (o.order != 7 && o.order != 9 && o.order != 11) die("--order must be 7, 9 or 11, got %s", argv[i]);
    } else if (a == "--continuity") {
      o.continuity = parse_int(value(), "--continuity");
    } else if (a == "--rest") {
      o.rest = parse_int(value(), "--rest");
      if (o.rest < 0) die("--rest must be >= 0, got %s", argv[i]);
    } else if (a == "--vmax" || a == "--amax" || a == "--jmax" || a == "--smax") {
      const double v = parse_number(value(), a.c_str());
      if (!(v > 0) || !std::isfinite(v)) die("%s must be positive and finite, got %s", a.c_str(), argv[i]);
      (a == "--vmax" ? o.limits.velocity : a == "--amax" ? o.limits.acceleration
                                         : a == "--jmax" ? o.limits.jerk
                                                         : o.limits.snap) = v;
    } else if (a == "--per-axis") {
      o.limits.per_axis = true;
    } else if (a == "--reduce-time") {
      o.reduce = true;
    } else if (a == "--times") {
      o.times = split_numbers(value(), "--times");
    } else if (a == "--sample") {
      o.sample_dt = parse_number(value(), "--sample DT");
      o.sample_file = value();
      if (!(o.sample_dt > 0) || !std::isfinite(o.sample_dt)) die("--sample DT must be positive, got %s", argv[i - 1]);
    } else if (a == "-h" || a == "--help") {
      std::printf(
          "usage: flatrate-plan [FILE|-] [--cost velocity|acceleration|jerk|snap] [--order 7|9|11]\n"
          "       [--continuity K] [--rest R] [--vmax V] [--amax A] [--jmax J] [--smax S] [--per-axis]\n"
          "       [--reduce-time] [--times t1,...,tM] [--sample DT FILE]\n");
      std::exit(0);
    } else if (a.size() > 1 && a[0] == '-' && a != "-") {
      die("unknown option %s", a.c_str());
    } else {
      if (o.input) die("more than one input file: %s", a.c_str());
      o.input = argv[i];
    }
  }
  return o;
}

Eigen::MatrixXd read_waypoints(const char* path) {
  FILE* f = stdin;
  if (path && std::strcmp(path, "-") != 0) {
    f = std::fopen(path, "r");
    if (!f) die("cannot open %s", path);
  }
  std::vector<std::vector<double>> rows;
  std::string line;
  int lineno = 0;
  char buf[4096];
  while (std::fgets(buf, sizeof(buf), f)) {
    line = buf;
    ++lineno;
    const std::size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    if (line.find_first_not_of(" \t\r\n") == std::string::npos) continue;
    while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.pop_back();
    const std::string where = "line " + std::to_string(lineno);
    std::vector<double> v = split_numbers(line, where.c_str());
    if (v.size() != 3 && v.size() != 4) die("%s: expected x,y,z or x,y,z,yaw", where.c_str());
    if (!rows.empty() && v.size() != rows.front().size())
      die("%s: every waypoint needs the same number of fields", where.c_str());
    rows.push_back(v);
  }
  if (f != stdin) std::fclose(f);
  const int dims = rows.empty() ? 3 : static_cast<int>(rows.front().size());
  Eigen::MatrixXd w(dims, static_cast<int>(rows.size()));
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (int d = 0; d < dims; ++d) w(d, static_cast<int>(i)) = rows[i][static_cast<std::size_t>(d)];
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
  const Problem<double> pb = make_waypoint_problem<double>(w, o.cost, o.continuity, o.rest);
  Trajectory<N> tr;
  double kkt = 0, cost = 0, error_estimate = 0;
  int iterations = 0;
  const auto t0 = std::chrono::steady_clock::now();
  if (!o.times.empty()) {
    const SolveResult<N> r = solve<N>(pb, o.times);
    if (!r.ok()) die("%s: %s", status_name(r.status), r.message.c_str());
    tr = r.trajectory;
    kkt = r.kkt_residual;
    error_estimate = r.error_estimate;
    cost = r.cost;
    iterations = 1;
  } else {
    if (!o.limits.any()) die("give limits (--vmax, --amax, --jmax, --smax) or fixed --times");
    PlanOptions<double> opt;
    opt.reduce_total_time = o.reduce;
    const PlanResult<N> r = plan<N>(pb, o.limits, opt);
    if (!r.ok()) die("%s: %s", status_name(r.status), r.message.c_str());
    tr = r.trajectory;
    kkt = r.kkt_residual;
    error_estimate = r.error_estimate;
    cost = r.cost;
    iterations = r.iterations;
  }
  const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  if (o.sample_file) {
    FILE* f = std::fopen(o.sample_file, "w");
    if (!f) die("cannot write %s", o.sample_file);
    const std::string csv = to_csv(tr, o.sample_dt);
    std::fwrite(csv.data(), 1, csv.size(), f);
    if (std::fclose(f) != 0) die("cannot write %s", o.sample_file);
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
  out += "}, \"kkt_residual\": " + num(kkt);
  out += ", \"error_estimate\": " + num(error_estimate);
  out += ", \"iterations\": " + std::to_string(iterations);
  out += ", \"solve_time_us\": " + num(us) + "}\n";
  std::fwrite(out.data(), 1, out.size(), stdout);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse_args(argc, argv);
  const Eigen::MatrixXd w = read_waypoints(o.input);
  switch (o.order) {
    case 7: return run<7>(o, w);
    case 9: return run<9>(o, w);
    default: return run<11>(o, w);
  }
}
