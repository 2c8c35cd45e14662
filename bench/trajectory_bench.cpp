// Trajectory solver benchmark (issues 3 and 12): time per segment of one fixed-time solve
// (validation, assembly, factorization, solve for x, y, z, extra-precise refinement and
// error estimate, coefficients and cost out) as the number of segments M grows.
//   MinSnapN7K6:    min-snap in 3D, N = 7, continuity 6, ends at rest up to jerk (R = 3):
//                   the classic minimum-snap spline (MINCO's problem); reduced formulation.
//   MinSnapN7K6Kkt: the same through the general banded KKT (solve_kkt), for the ratio.
//   PaperN11K4:     the paper's problem, N = 11, K = 4, snap, R = K; reduced formulation.
//   JerkN11K4:      N = 11, K = 4, jerk cost, R = K; reduced formulation.
// Random waypoints with 1-3 m steps, times = distance / 2 m/s.
//
// Time allocation (issue 12, part 2: certified allocation at solve speed), N = 11, K = 4,
// R = K, v <= 2 m/s, a <= 2.5 m/s^2 (plan(): balancing, uniform scaling, certificate):
//   PlanSnap:        random 1-3 m steps, snap cost, M = 10 .. 1000
//   PlanSquare:      the paper's 1.5 m square (Fig. 7); the argument is the cost order 2..4
//
// For callgrind (instruction counts, independent of the machine load):
//   trajectory_bench --solve-loop CASE M REPS
// runs REPS solves of CASE (n7k6, n7k6kkt, paper, jerk; n7k6ws, n7k6u, n7k6log and n7k6alt with
// one workspace, durations distance / 2 m/s, U[0.5, 2] s, log-uniform [0.01, 100] s and
// 1 ms / 10 s) at M segments and exits; CASE plan
// runs REPS plans of PlanSnap at M, CASE square REPS plans of the square with cost order M;
// plan-firefly, plan-tight, square-firefly, square-tight: the same with vehicle limits;
// (I(REPS2) - I(REPS1)) / ((REPS2 - REPS1) M) is the count per segment (bench/README.md).
//   trajectory_bench --durations u|log|alt M SEEDS [1]   fast path kept, estimate, true error
//   trajectory_bench --faults M REPS                      page faults with and without a workspace
#include <benchmark/benchmark.h>

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>

#include "flatrate/trajectory/planner.hpp"
#include "flatrate/trajectory/solver.hpp"
#include "flatrate/trajectory/vehicle_limits_model.hpp"
#include "../tests/trajectory/qp_reference.hpp"  // the __float128 reference (--durations ... 1)

namespace {

using namespace flatrate;
using namespace flatrate::trajectory;

struct Case {
  Problem<double> problem;
  std::vector<double> times;
};

Case make_case(int M, Cost cost, int continuity, int rest) {
  std::mt19937 rng(12345);
  std::uniform_real_distribution<double> step(1.0, 3.0), unit(-1.0, 1.0);
  Eigen::MatrixXd w(3, M + 1);
  w.col(0).setZero();
  std::vector<double> times;
  for (int i = 1; i <= M; ++i) {
    Eigen::Vector3d dir(unit(rng), unit(rng), unit(rng));
    if (dir.norm() < 1e-3) dir = Eigen::Vector3d::UnitX();
    const double d = step(rng);
    w.col(i) = w.col(i - 1) + d * dir.normalized();
    times.push_back(d / 2.0);
  }
  return Case{make_waypoint_problem<double>(w, cost, continuity, rest), times};
}

template <int N, bool kKkt>
void run(benchmark::State& state, Cost cost, int continuity, int rest) {
  const int M = static_cast<int>(state.range(0));
  const Case c = make_case(M, cost, continuity, rest);
  double residual = 0, estimate = 0;
  int formulation = -1;
  for (auto _ : state) {
    SolveResult<N> r = kKkt ? solve_kkt<N>(c.problem, c.times) : solve<N>(c.problem, c.times);
    if (!r.ok()) {
      state.SkipWithError(r.message.c_str());
      break;
    }
    residual = r.kkt_residual;
    estimate = r.error_estimate;
    formulation = static_cast<int>(r.formulation);
    benchmark::DoNotOptimize(r.trajectory);
  }
  state.SetComplexityN(M);
  state.counters["us_per_segment"] =
      benchmark::Counter(static_cast<double>(M) * 1e-6, benchmark::Counter::kIsIterationInvariantRate |
                                                            benchmark::Counter::kInvert);
  state.counters["residual"] = residual;
  state.counters["error_estimate"] = estimate;
  state.counters["reduced"] = formulation;
}

void BM_MinSnapN7K6(benchmark::State& state) { run<7, false>(state, Cost::kSnap, 6, 3); }
void BM_MinSnapN7K6Kkt(benchmark::State& state) { run<7, true>(state, Cost::kSnap, 6, 3); }
void BM_PaperN11K4(benchmark::State& state) { run<11, false>(state, Cost::kSnap, 4, -1); }
void BM_JerkN11K4(benchmark::State& state) { run<11, false>(state, Cost::kJerk, 4, -1); }

BENCHMARK(BM_MinSnapN7K6)->RangeMultiplier(10)->Range(10, 100000)->Unit(benchmark::kMicrosecond)->Complexity();
BENCHMARK(BM_MinSnapN7K6Kkt)->RangeMultiplier(10)->Range(10, 100000)->Unit(benchmark::kMicrosecond)->Complexity();
BENCHMARK(BM_PaperN11K4)->RangeMultiplier(10)->Range(10, 100000)->Unit(benchmark::kMicrosecond)->Complexity();
BENCHMARK(BM_JerkN11K4)->RangeMultiplier(10)->Range(10, 100000)->Unit(benchmark::kMicrosecond)->Complexity();

Limits<double> plan_limits() {
  Limits<double> lim;
  lim.velocity = 2.0;
  lim.acceleration = 2.5;
  return lim;
}

Problem<double> square_problem(int order) {
  Eigen::MatrixXd w(3, 5);
  w << 0, 1.5, 1.5, 0, 0,  //
      0, 0, 1.5, 1.5, 0,   //
      0, 0, 0, 0, 0;
  return make_waypoint_problem<double>(w, static_cast<Cost>(order), 4);
}

void run_plan(benchmark::State& state, const Problem<double>& pb) {
  const Limits<double> lim = plan_limits();
  PlanResult<11> r;
  for (auto _ : state) {
    r = plan<11>(pb, lim);
    if (!r.ok()) {
      state.SkipWithError(r.message.c_str());
      break;
    }
    benchmark::DoNotOptimize(r.trajectory);
  }
  state.counters["iterations"] = r.iterations;
  state.counters["total_time"] = r.trajectory.total_time();
  state.counters["v_max"] = r.max_value[1];
  state.counters["a_max"] = r.max_value[2];
}

void BM_PlanSnap(benchmark::State& state) {
  const int M = static_cast<int>(state.range(0));
  run_plan(state, make_case(M, Cost::kSnap, 4, -1).problem);
}
void BM_PlanSquare(benchmark::State& state) { run_plan(state, square_problem(static_cast<int>(state.range(0)))); }

BENCHMARK(BM_PlanSnap)->Arg(10)->Arg(100)->Arg(1000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_PlanSquare)->DenseRange(2, 4)->Unit(benchmark::kMicrosecond);

// plan_limits() with the limits the vehicle has (issue 25 part 6): "firefly" the FireFly's
// model with the default margins (thrust in [0.2, 0.8] T_max, body rate 0.5 w_max), "tight"
// limits that bind (thrust <= 1.15 g, >= 0.85 g, body rate <= 0.8 rad/s).
Limits<double> vehicle_plan_limits(const std::string& which) {
  Limits<double> lim = plan_limits();
  if (which == "firefly") {
    VehicleModelD model;
    if (!model.build(make_firefly<double>()).ok() ||
        !vehicle_limits(model, VehicleMargins<double>(), &lim.vehicle).ok())
      std::abort();
  } else {
    lim.vehicle.thrust_max = 1.15 * kGravity;
    lim.vehicle.thrust_min = 0.85 * kGravity;
    lim.vehicle.body_rate = 0.8;
  }
  return lim;
}

int plan_loop(const Problem<double>& pb, int reps, const Limits<double>& lim = plan_limits()) {
  double sink = 0;
  for (int i = 0; i < reps; ++i) {
    const PlanResult<11> r = plan<11>(pb, lim);
    if (!r.ok()) {
      std::fprintf(stderr, "plan failed: %s\n", r.message.c_str());
      return 1;
    }
    sink += r.trajectory.total_time();
    if (i == 0)
      std::printf("iterations %d total %.9f s v_max %.12g a_max %.12g\n", r.iterations, r.trajectory.total_time(),
                  r.max_value[1], r.max_value[2]);
  }
  std::printf("%.17g\n", sink);
  return 0;
}

template <int N>
int solve_loop(const Case& c, int reps, bool kkt) {
  double sink = 0;
  for (int i = 0; i < reps; ++i) {
    const SolveResult<N> r = kkt ? solve_kkt<N>(c.problem, c.times) : solve<N>(c.problem, c.times);
    if (!r.ok()) {
      std::fprintf(stderr, "solve failed: %s\n", r.message.c_str());
      return 1;
    }
    sink += r.cost;
  }
  std::printf("%.17g\n", sink);
  return 0;
}

// Issue 25, parts 1 and 3. MINCO's problem (N = 7, K = 6, rest to jerk), random 1-3 m steps
// (waypoint seed 1000 + seed, as tests/trajectory/solver_test.cpp), durations of a kind:
// "u" uniform in [0.5, 2] s, "log" log-uniform in [0.01, 100] s, "alt" alternating 1 ms / 10 s.
Case seeded_case(int M, unsigned seed, const std::string& kind) {
  std::mt19937 rng(1000 + seed);
  std::uniform_real_distribution<double> step(1.0, 3.0), unit(-1.0, 1.0);
  Eigen::MatrixXd w(3, M + 1);
  w.col(0).setZero();
  for (int i = 1; i <= M; ++i) {
    const Eigen::Vector3d dir(unit(rng), unit(rng), unit(rng));
    w.col(i) = w.col(i - 1) + step(rng) * dir.normalized();
  }
  std::mt19937 trng(seed * 7919u + 17u);
  std::uniform_real_distribution<double> u(0.5, 2.0), lu(std::log(0.01), std::log(100.0));
  std::vector<double> times;
  for (int m = 0; m < M; ++m)
    times.push_back(kind == "u" ? u(trng) : kind == "log" ? std::exp(lu(trng)) : (m % 2 ? 10.0 : 1e-3));
  return Case{make_waypoint_problem<double>(w, Cost::kSnap, 6, 3), times};
}

// --durations KIND M SEEDS [REF]: per seed the status, whether the fast path answered (one
// refinement step, reduced), the estimate, and with REF = 1 the true error against the
// __float128 reference of the tests (slow: seconds per 1000 segments). Then the summary.
int durations(const std::string& kind, int M, int seeds, bool ref) {
  int kept = 0, dd = 0, ok = 0, dd_steps = 0;
  double est_max = 0, err_max = 0, under = 0, ratio_min = 1e300;
  SolveWorkspace ws;
  SolveResult<7> r;
  for (int seed = 0; seed < seeds; ++seed) {
    const Case c = seeded_case(M, static_cast<unsigned>(seed), kind);
    solve<7>(c.problem, c.times, ws, r);
    const bool fast = r.formulation == Formulation::kReduced && r.refinement_steps == 1;
    const bool refined = r.formulation == Formulation::kReduced && r.path_measure && r.refinement_steps > 1;
    kept += fast;
    dd += refined;
    if (refined) dd_steps = std::max(dd_steps, r.refinement_steps - 1);
    ok += r.ok();
    est_max = std::max(est_max, r.error_estimate);
    std::printf("%s M %d seed %d: %s, %s, estimate %.2e", kind.c_str(), M, seed, status_name(r.status),
                fast ? "fast" : refined ? "double-double refinement" : "fallback", r.error_estimate);
    if (refined) std::printf(" (%d steps)", r.refinement_steps - 1);
    if (ref) {
      const auto q = qp_reference::solve<7, __float128>(c.problem, c.times);
      // in the measure the result promises: the path's from the fast path and its double-double
      // refinement, per segment from the fallbacks
      const double err = r.path_measure ? qp_reference::true_error(r.trajectory, q, 6) : qp_reference::segment_error(r.trajectory, q, 6);
      err_max = std::max(err_max, err);
      if (err > r.error_estimate) ++under;
      if (err > 0) ratio_min = std::min(ratio_min, r.error_estimate / err);
      std::printf(", true error %.2e%s", err, err > r.error_estimate ? " ABOVE THE ESTIMATE" : "");
    }
    std::printf("\n");
  }
  std::printf("%s M %d: fast path %d/%d, double-double refinement %d/%d (at most %d steps), ok %d/%d, estimate <= %.2e",
              kind.c_str(), M, kept, seeds, dd, seeds, dd_steps, ok, seeds, est_max);
  if (ref)
    std::printf(", true error <= %.2e, estimate below the error %g times, estimate / error >= %.2g", err_max, under,
                ratio_min);
  std::printf("\n");
  return 0;
}

// --faults M REPS: minor page faults (getrusage) and the median time per segment of REPS solves
// after a first one, with a SolveWorkspace and without (MINCO's problem, durations distance / 2).
int faults(int M, int reps) {
  const Case c = make_case(M, Cost::kSnap, 6, 3);
  auto minor = []() {
    rusage u;
    getrusage(RUSAGE_SELF, &u);
    return static_cast<long>(u.ru_minflt);
  };
  for (const bool with_ws : {true, false}) {
    SolveWorkspace ws;
    SolveResult<7> r;
    solve<7>(c.problem, c.times, ws, r);
    std::vector<double> us;
    us.reserve(static_cast<std::size_t>(reps));  // no fault of the bench's own in the loop
    const long f0 = minor();
    for (int i = 0; i < reps; ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      if (with_ws) {
        solve<7>(c.problem, c.times, ws, r);
      } else {
        r = solve<7>(c.problem, c.times);
      }
      us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() / M);
      if (!r.ok()) return 1;
    }
    const long f1 = minor();
    std::nth_element(us.begin(), us.begin() + reps / 2, us.end());
    std::printf("M %d %s: %ld minor faults in %d solves after the first, median %.3f us/segment, fast %d\n", M,
                with_ws ? "with a workspace" : "without", f1 - f0, reps, us[static_cast<std::size_t>(reps / 2)],
                r.refinement_steps == 1);
  }
  return 0;
}

// REPS solves with one workspace into one result (issue 25, part 3).
int solve_loop_ws(const Case& c, int reps) {
  double sink = 0;
  SolveWorkspace ws;
  SolveResult<7> r;
  for (int i = 0; i < reps; ++i) {
    solve<7>(c.problem, c.times, ws, r);
    if (!r.ok()) {
      std::fprintf(stderr, "solve failed: %s\n", r.message.c_str());
      return 1;
    }
    sink += r.cost;
  }
  std::printf("%.17g\n", sink);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if ((argc == 5 || argc == 6) && std::strcmp(argv[1], "--durations") == 0)
    return durations(argv[2], std::atoi(argv[3]), std::atoi(argv[4]), argc == 6 && std::atoi(argv[5]) != 0);
  if (argc == 4 && std::strcmp(argv[1], "--faults") == 0) return faults(std::atoi(argv[2]), std::atoi(argv[3]));
  if (argc == 5 && std::strcmp(argv[1], "--solve-loop") == 0) {
    const std::string which = argv[2];
    const int M = std::atoi(argv[3]), reps = std::atoi(argv[4]);
    if (which == "n7k6") return solve_loop<7>(make_case(M, Cost::kSnap, 6, 3), reps, false);
    if (which == "n7k6ws") return solve_loop_ws(make_case(M, Cost::kSnap, 6, 3), reps);
    if (which == "n7k6u") return solve_loop_ws(seeded_case(M, 0, "u"), reps);  // U[0.5, 2] s, seed 0
    if (which == "n7k6log") return solve_loop_ws(seeded_case(M, 0, "log"), reps);  // log-uniform, seed 0
    if (which == "n7k6alt") return solve_loop_ws(seeded_case(M, 0, "alt"), reps);  // 1 ms / 10 s
    if (which == "n7k6kkt") return solve_loop<7>(make_case(M, Cost::kSnap, 6, 3), reps, true);
    if (which == "paper") return solve_loop<11>(make_case(M, Cost::kSnap, 4, -1), reps, false);
    if (which == "jerk") return solve_loop<11>(make_case(M, Cost::kJerk, 4, -1), reps, false);
    if (which == "plan") return plan_loop(make_case(M, Cost::kSnap, 4, -1).problem, reps);
    if (which == "square") return plan_loop(square_problem(M), reps);  // M is the cost order here
    for (const char* v : {"firefly", "tight"}) {  // plan-firefly, square-tight, ...
      if (which == std::string("plan-") + v) return plan_loop(make_case(M, Cost::kSnap, 4, -1).problem, reps, vehicle_plan_limits(v));
      if (which == std::string("square-") + v) return plan_loop(square_problem(M), reps, vehicle_plan_limits(v));
    }
    std::fprintf(stderr, "unknown case %s\n", which.c_str());
    return 2;
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
