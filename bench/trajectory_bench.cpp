// Trajectory solver benchmark (issue 3): time per segment of the fixed-time KKT solve
// (assembly, banded factorization, solve for x, y, z, refinement, residual) as the number
// of segments M grows. Min-snap in 3D, N = 7, continuity 6, ends at rest up to jerk
// (R = 3): the classic minimum-snap spline. Also N = 11, continuity 4, cost jerk.
// Random waypoints with 1-3 m steps, times = distance / 2 m/s.
#include <benchmark/benchmark.h>

#include <random>

#include "flatrate/trajectory/solver.hpp"

namespace {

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

template <int N>
void run(benchmark::State& state, Cost cost, int continuity, int rest) {
  const int M = static_cast<int>(state.range(0));
  const Case c = make_case(M, cost, continuity, rest);
  double residual = 0;
  for (auto _ : state) {
    SolveResult<N> r = solve<N>(c.problem, c.times);
    if (!r.ok()) {
      state.SkipWithError(r.message.c_str());
      break;
    }
    residual = r.kkt_residual;
    benchmark::DoNotOptimize(r.trajectory);
  }
  state.SetComplexityN(M);
  state.counters["us_per_segment"] =
      benchmark::Counter(static_cast<double>(M) * 1e-6, benchmark::Counter::kIsIterationInvariantRate |
                                                            benchmark::Counter::kInvert);
  state.counters["kkt_residual"] = residual;
}

void BM_MinSnapN7K6(benchmark::State& state) { run<7>(state, Cost::kSnap, 6, 3); }
void BM_JerkN11K4(benchmark::State& state) { run<11>(state, Cost::kJerk, 4, -1); }

BENCHMARK(BM_MinSnapN7K6)->RangeMultiplier(10)->Range(10, 100000)->Unit(benchmark::kMicrosecond)->Complexity();
BENCHMARK(BM_JerkN11K4)->RangeMultiplier(10)->Range(10, 100000)->Unit(benchmark::kMicrosecond)->Complexity();

}  // namespace

BENCHMARK_MAIN();
