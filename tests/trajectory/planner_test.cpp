// Tests of include/flatrate/trajectory/planner.hpp: time allocation (eq 26-27) on the
// paper's square (Fig. 7), the divergence of the literal iteration and the convergence of
// ours, certified limits with one active, random cases, and bad input.
#include "flatrate/trajectory/planner.hpp"

#include <gtest/gtest.h>

#include "qp_reference.hpp"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <utility>
#include <vector>

namespace {

using namespace flatrate;
using namespace flatrate::trajectory;
using MatX = Eigen::MatrixXd;

int test_cases(int fallback) {
  const char* env = std::getenv("FLATRATE_TEST_CASES");
  return env ? std::max(1, std::atoi(env)) : fallback;
}

MatX paper_square() {
  MatX w(3, 5);
  w << 0, 1.5, 1.5, 0, 0,  //
      0, 0, 1.5, 1.5, 0,   //
      0, 0, 0, 0, 0;
  return w;
}

Limits<double> square_limits() {
  Limits<double> lim;
  lim.velocity = 2.0;
  lim.acceleration = 2.5;
  return lim;
}

template <int N>
double path_length(const Trajectory<N>& tr, int samples = 20000) {
  double len = 0;
  Eigen::Vector3d prev = tr.sample(0.0).p;
  for (int i = 1; i <= samples; ++i) {
    const Eigen::Vector3d p = tr.sample(tr.total_time() * i / samples).p;
    len += (p - prev).norm();
    prev = p;
  }
  return len;
}

// Local extrema of the x-jerk along the path: sign changes of the x-snap inside segments
// (snap is continuous for K = 4, so none are lost or doubled at the knots).
template <int N>
int x_jerk_extrema(const Trajectory<N>& tr) {
  // Local extrema of the x-jerk inside the path. At the take-off and the landing the snap
  // is fixed to zero (R = K = 4), so the x-jerk is stationary there by the boundary
  // condition; whether the root finder reports that root at tau = 1 of the last segment
  // depends on the sign of the rounding of snap(1) (measured -6.9e-11 and +9.9e-11 m/s^4
  // for two solutions that agree to 1e-12), so the two ends are not counted.
  int count = 0;
  const int M = tr.num_segments();
  for (int m = 0; m < M; ++m) {
    const auto roots = tr.normalized(m, 0).extrema(3, 0.0, 1.0);
    for (int i = 0; i < roots.size; ++i)
      if (!((m == 0 && roots[i] < 1e-9) || (m == M - 1 && roots[i] > 1 - 1e-9))) ++count;
  }
  return count;
}

template <int N>
void expect_certified(const PlanResult<N>& r, const Limits<double>& lim, double active_band = 0.02) {
  ASSERT_TRUE(r.ok()) << r.message.c_str();
  bool active = false;
  // Every derivative's reported maximum (limited or not: plan() derives them all from the
  // searches before its uniform scaling) against the exact maxima of the final trajectory.
  for (int k = 1; k <= 4; ++k) {
    const double L = lim.of(k);
    // exact maxima from roots (an independent method: the planner certifies with
    // Bernstein bounds), and a dense sampling that must not exceed them
    double exact = 0, sampled = 0;
    const auto& tr = r.trajectory;
    for (int m = 0; m < tr.num_segments(); ++m) {
      double e = 0;
      if (lim.per_axis) {
        for (int d = 0; d < 3; ++d) e = std::max(e, tr.normalized(m, d).max_abs(k, 0.0, 1.0).value);
      } else {
        e = flatrate::max_norm<N, double>(&tr.normalized(m, 0), 3, k, 0.0, 1.0).value;
      }
      exact = std::max(exact, e / std::pow(tr.segment_time(m), k));
    }
    for (int i = 0; i <= 4000; ++i) {
      const auto s = tr.sample(tr.total_time() * i / 4000);
      const Eigen::Vector3d* v[5] = {&s.p, &s.v, &s.a, &s.j, &s.snap};
      sampled = std::max(sampled, lim.per_axis ? v[k]->cwiseAbs().maxCoeff() : v[k]->norm());
    }
    // the reported maximum is a certified upper bound: above the exact one by rtol 1e-10
    // plus its rounding margin (measured up to 1.6e-9 relative on these plans)
    EXPECT_GE(r.max_value[k], exact * (1 - 1e-15)) << "k=" << k;
    EXPECT_LE(r.max_value[k] / exact - 1, 5e-9) << "k=" << k;
    EXPECT_LE(sampled, exact * (1 + 1e-12)) << "k=" << k;
    if (L <= 0) continue;
    EXPECT_LE(exact, L * (1 + 1e-9)) << "k=" << k;
    if (exact >= L * (1 - active_band)) active = true;
  }
  EXPECT_TRUE(active) << "no limit is active within " << active_band;
}

TEST(PaperSquare, CostsOrderPathLengthPeakSpeedAndJerkOscillation) {
  // Fig. 7: four corners of a 1.5 m square, start and end at the origin at rest, N = 11,
  // K = 4, times from the allocator with v <= 2 m/s, a <= 2.5 m/s^2, the paper's end
  // conditions (derivatives 1..K zero at both ends, the default since issue 12).
  const Limits<double> lim = square_limits();
  double len[5] = {0}, vpeak[5] = {0}, total[5] = {0};
  int ext[5] = {0};
  for (int o = 2; o <= 4; ++o) {
    const Problem<double> pb = make_waypoint_problem<double>(paper_square(), static_cast<Cost>(o), 4);
    const PlanResult<11> r = plan<11>(pb, lim);
    expect_certified(r, lim);
    len[o] = path_length(r.trajectory);
    vpeak[o] = r.max_value[1];
    total[o] = r.trajectory.total_time();
    ext[o] = x_jerk_extrema(r.trajectory);
    EXPECT_LT(r.iterations, 20);
    EXPECT_LT(r.kkt_residual, 1e-12);
    // The same solve in __float128 at the allocated times (independent of the double
    // KKT): the plan's trajectory is that optimum to the stated accuracy.
    const auto ref = qp_reference::solve<11, __float128>(pb, r.trajectory.segment_times());
    EXPECT_LE(qp_reference::true_error(r.trajectory, ref, 4), 1e-6) << "o=" << o;
    // No step at take-off or landing: acceleration, jerk and snap start and end at zero.
    for (const double t : {0.0, r.trajectory.total_time()}) {
      const Sample<double> s = r.trajectory.sample(t);
      EXPECT_LE(s.v.norm() + s.a.norm() + s.j.norm() + s.snap.norm(), 1e-9) << "o=" << o << " t=" << t;
    }
  }
  // Path length: acceleration < jerk < snap. Measured 6.417 / 6.990 / 7.598 m (with the
  // pre-issue-12 ends, R = o - 1: 6.419 / 6.889 / 7.529 m).
  EXPECT_LT(len[2], len[3]);
  EXPECT_LT(len[3], len[4]);
  EXPECT_NEAR(len[2], 6.417, 0.01);
  EXPECT_NEAR(len[3], 6.990, 0.01);
  EXPECT_NEAR(len[4], 7.598, 0.01);
  // Total times 6.091 / 6.050 / 7.105 s (the acceleration cost 6.101 s before issue 12's
  // faster balancing: its step grows after each accepted one, 6 solves instead of 10).
  EXPECT_NEAR(total[2], 6.091, 0.005);
  EXPECT_NEAR(total[3], 6.050, 0.005);
  EXPECT_NEAR(total[4], 7.105, 0.005);
  // Peak speed: snap 1.872 m/s against acceleration 1.347 m/s, ratio 1.39. All three are
  // acceleration-limited (2.5 m/s^2 active, speed limit not reached): the min-acceleration
  // path cuts the corners and spreads its acceleration over the whole lap, while the
  // min-snap path swings wide and goes straighter through each side, so with the same
  // acceleration limit it reaches a higher speed. The paper's "twice as high" came with
  // its own limits and times.
  const double ratio = vpeak[4] / vpeak[2];
  EXPECT_GT(ratio, 1.35);
  EXPECT_LT(ratio, 1.43);
  EXPECT_NEAR(vpeak[2], 1.347, 0.005);
  EXPECT_NEAR(vpeak[4], 1.872, 0.005);
  // The x-jerk oscillates more with acceleration cost: 25 local extrema inside the path
  // against 11 (jerk) and 5 (snap).
  // (counted with the landing's boundary root included, as before issue 12's fast path,
  // the counts were 26 / 12 / 5 or 25 / 12 / 5 depending on the rounding of snap at the
  // landing; the banded KKT, 1e-8 for the acceleration cost at N = 11, counted 27, one of
  // them a near-touching extremum)
  EXPECT_EQ(ext[2], 25);
  EXPECT_EQ(ext[3], 11);
  EXPECT_EQ(ext[4], 5);
}

TEST(PaperSquare, RestOrderKeepsTheChoiceAndShowsTheTakeOffStep) {
  // With R = o - 1 (the default before issue 12, still available as rest = o - 1 and
  // flatrate-plan --rest) the acceleration cost starts with a step: 2.50 m/s^2 at t = 0
  // (the acceleration limit itself), which saturated the rotors at take-off in flight.
  const Problem<double> pb = make_waypoint_problem<double>(paper_square(), Cost::kAcceleration, 4, 1);
  EXPECT_FALSE(pb.vertices.front().is_fixed(0, 2));
  const PlanResult<11> r = plan<11>(pb, square_limits());
  expect_certified(r, square_limits());
  EXPECT_NEAR(r.trajectory.sample(0.0).a.norm(), 2.5, 0.01);
  EXPECT_NEAR(r.trajectory.total_time(), 5.649, 0.005);  // 5.665 s before the faster balancing
  EXPECT_NEAR(path_length(r.trajectory), 6.419, 0.01);
}

TEST(PaperSquare, LiteralIterationDivergesOursConverges) {
  const Limits<double> lim = square_limits();
  const Problem<double> pb = make_waypoint_problem<double>(paper_square(), Cost::kSnap, 4);
  // The literal eq (27), T_m <- T_m c^(1/o) per segment, applied 10 times: the middle
  // segments run away (measured: 1535 s after 10 solves, overflow after 13).
  std::vector<double> times;
  ASSERT_TRUE(initial_times(pb, lim, times).ok());
  for (int it = 0; it < 10; ++it) {
    const SolveResult<11> s = solve<11>(pb, times);
    ASSERT_TRUE(s.ok()) << s.message.c_str();
    for (int m = 0; m < 4; ++m) times[m] *= segment_factor(s.trajectory, m, lim);
  }
  EXPECT_GT(times[1], 1000.0);
  EXPECT_LT(times[0], 3.0);
  // Ours: damped descent on the certified total time, then the uniform scaling.
  const PlanResult<11> r = plan<11>(pb, lim);
  expect_certified(r, lim);
  for (int m = 0; m < 4; ++m) {
    EXPECT_GT(r.trajectory.segment_time(m), 1.0);
    EXPECT_LT(r.trajectory.segment_time(m), 2.5);
  }
  EXPECT_NEAR(r.trajectory.total_time(), 7.1052, 1e-3);  // measured (6.9955 with R = o - 1)
  // Literal but damped (beta = 1) still must not diverge: the descent check refuses.
  PlanOptions<double> opt;
  opt.damping = 1.0;
  const PlanResult<11> r1 = plan<11>(pb, lim, opt);
  expect_certified(r1, lim);
  EXPECT_LT(r1.trajectory.total_time(), 8.0);
}

template <class T>
struct PlannerOrders : ::testing::Test {};
template <int n>
struct Order {
  static constexpr int N = n;
};
using Orders = ::testing::Types<Order<7>, Order<9>, Order<11>>;
TYPED_TEST_SUITE(PlannerOrders, Orders);

// M random steps from the origin, up to 2 m per horizontal axis and 0.6 m vertically.
MatX random_steps(std::mt19937& rng, int M) {
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  MatX w(3, M + 1);
  w.col(0).setZero();
  for (int i = 1; i <= M; ++i) w.col(i) = w.col(i - 1) + Eigen::Vector3d(u(rng), u(rng), 0.3 * u(rng));
  return w;
}

// Case n's limits: speed 1.5-3.5 m/s and acceleration 3 m/s^2 always, jerk and snap in
// some cases, on the norm or (every fourth case) per axis.
Limits<double> mixed_limits(int n) {
  Limits<double> lim;
  lim.velocity = 1.5 + n % 3;
  lim.acceleration = 3.0;
  lim.jerk = (n % 2) ? 10.0 : 0.0;
  lim.snap = (n % 3 == 0) ? 60.0 : 0.0;
  lim.per_axis = (n % 4 == 3);
  return lim;
}

TYPED_TEST(PlannerOrders, RandomWaypointsAllLimitsCertified) {
  constexpr int N = TypeParam::N;
  std::mt19937 rng(500 + N);
  for (int n = 0; n < test_cases(4); ++n) {
    const int M = 3 + n % 5;
    const MatX w = random_steps(rng, M);
    const Limits<double> lim = mixed_limits(n);
    const Cost cost = static_cast<Cost>(3 + n % 2);  // jerk or snap
    const Problem<double> pb = make_waypoint_problem<double>(w, cost, 4);
    const PlanResult<N> r = plan<N>(pb, lim);
    expect_certified(r, lim);
  }
}

// The balancing phase steers with sampled estimates (steering_factor), not certificates:
// on every segment of these solves the estimate must lie below the certified factor
// (segment_factor, Bernstein bounds) and close to it, or the balancing would steer wrong.
TYPED_TEST(PlannerOrders, SteeringEstimateIsBelowAndNearTheCertifiedFactor) {
  constexpr int N = TypeParam::N;
  std::mt19937 rng(900 + N);
  std::vector<double> gaps;
  for (int n = 0; n < test_cases(12); ++n) {
    const int M = 3 + n % 5;
    const MatX w = random_steps(rng, M);
    const Limits<double> lim = mixed_limits(n);
    const Problem<double> pb = make_waypoint_problem<double>(w, static_cast<Cost>(2 + n % 3), 4);
    std::vector<double> times;
    ASSERT_TRUE(initial_times(pb, lim, times).ok());
    const SolveResult<N> s = solve<N>(pb, times);
    ASSERT_TRUE(s.ok()) << s.message.c_str();
    for (int m = 0; m < M; ++m) {
      const double est = steering_factor(s.trajectory, m, lim);
      const double cert = segment_factor(s.trajectory, m, lim);
      EXPECT_LE(est, cert * (1 + 1e-12)) << "case " << n << " segment " << m;
      gaps.push_back(1 - est / cert);
    }
  }
  std::sort(gaps.begin(), gaps.end());
  const double median = gaps[gaps.size() / 2], worst = gaps.back();
  std::printf("steering estimate below the certified factor: median %.2e, worst %.2e (%zu segments)\n", median,
              worst, gaps.size());
  EXPECT_LT(median, 1e-6);
  EXPECT_LT(worst, 1e-2);
}

TEST(Planner, NonzeroFixedDerivativesAreCertifiedByReSolving) {
  MatX w = paper_square();
  Problem<double> pb = make_waypoint_problem<double>(w, Cost::kSnap, 4);
  pb.vertices[2].fix(0, 1, -0.5);  // pass the far corner with a prescribed x-velocity
  const PlanResult<11> r = plan<11>(pb, square_limits());
  expect_certified(r, square_limits());
  const double t2 = r.trajectory.segment_start(2);
  EXPECT_NEAR(r.trajectory.evaluate(t2, 0, 1), -0.5, 1e-9);
}

TEST(Planner, TotalTimeReductionKeepsTheCertificate) {
  const Problem<double> pb = make_waypoint_problem<double>(paper_square(), Cost::kAcceleration, 4);
  const PlanResult<11> base = plan<11>(pb, square_limits());
  PlanOptions<double> opt;
  opt.reduce_total_time = true;
  const PlanResult<11> fast = plan<11>(pb, square_limits(), opt);
  expect_certified(fast, square_limits());
  EXPECT_LE(fast.trajectory.total_time(), base.trajectory.total_time() * (1 + 1e-12));
}

// The near-end rule (one rejected step ends the balancing when the last accepted step gained
// under 1 % or the factors are within 10 %) against the three retries it replaces (both options
// 0): on the paper's square with each cost and on random steps, every plan is certified, none
// is more than 2 % longer (the bound on the allocated total time), none takes more
// solves, and together they take fewer.
TEST(Planner, NearEndRuleSavesSolvesWithinTwoPercentOfTheTotal) {
  PlanOptions<double> legacy;
  legacy.near_end_gain = 0;
  legacy.near_end_range = 0;
  std::vector<std::pair<Problem<double>, Limits<double>>> cases;
  for (int o = 2; o <= 4; ++o)
    cases.emplace_back(make_waypoint_problem<double>(paper_square(), static_cast<Cost>(o), 4), square_limits());
  std::mt19937 rng(4242);
  for (int n = 0; n < test_cases(6); ++n)
    cases.emplace_back(make_waypoint_problem<double>(random_steps(rng, 4 + n % 7), static_cast<Cost>(2 + n % 3), 4),
                       mixed_limits(n));
  int solves = 0, solves_legacy = 0;
  for (std::size_t c = 0; c < cases.size(); ++c) {
    SCOPED_TRACE("case " + std::to_string(c));
    const PlanResult<11> r = plan<11>(cases[c].first, cases[c].second);
    const PlanResult<11> old = plan<11>(cases[c].first, cases[c].second, legacy);
    expect_certified(r, cases[c].second);
    ASSERT_TRUE(old.ok()) << old.message.c_str();
    EXPECT_LE(r.trajectory.total_time(), 1.02 * old.trajectory.total_time());
    EXPECT_LE(r.iterations, old.iterations);
    solves += r.iterations;
    solves_legacy += old.iterations;
  }
  EXPECT_LT(solves, solves_legacy);
}

bool mentions(const Message& m, const char* what) { return std::strstr(m.c_str(), what) != nullptr; }

TEST(PlannerBadInput, IdenticalConsecutiveWaypointsNameTheIndex) {
  MatX w = paper_square();
  w.col(3) = w.col(2);
  const auto r = plan<7>(make_waypoint_problem<double>(w), square_limits());
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_TRUE(mentions(r.message, "waypoints 2 and 3 are identical")) << r.message.c_str();
}

TEST(PlannerBadInput, NonPositiveOrMissingLimits) {
  const Problem<double> pb = make_waypoint_problem<double>(paper_square());
  Limits<double> lim = square_limits();
  lim.acceleration = -1;
  auto r = plan<7>(pb, lim);
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_TRUE(mentions(r.message, "limit on derivative 2")) << r.message.c_str();
  lim.acceleration = std::nan("");
  r = plan<7>(pb, lim);
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_TRUE(mentions(r.message, "limit on derivative 2")) << r.message.c_str();
  r = plan<7>(pb, Limits<double>());
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_TRUE(mentions(r.message, "at least one positive limit")) << r.message.c_str();
}

TEST(PlannerBadInput, ProblemErrorsPassThrough) {
  MatX w = paper_square();
  w(2, 4) = INFINITY;
  const auto r = plan<7>(make_waypoint_problem<double>(w), square_limits());
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_TRUE(mentions(r.message, "waypoint 4, dimension 2")) << r.message.c_str();
  const auto r2 = plan<7>(make_waypoint_problem<double>(MatX::Zero(3, 1)), square_limits());
  EXPECT_EQ(r2.status, Status::kInvalidArgument);
  EXPECT_TRUE(mentions(r2.message, "at least 2 waypoints")) << r2.message.c_str();
}

}  // namespace
