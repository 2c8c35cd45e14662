// Tests of include/flatrate/trajectory/solver.hpp and problem.hpp: the banded KKT solve
// against a dense reference, stationarity, continuity, conditioning over durations from
// 1 ms to 1000 s and mixed over 4 decades, and the bad-input table of issue 3.
#include "flatrate/trajectory/solver.hpp"

#include <gtest/gtest.h>

#include "double_quad.hpp"
#include "qp_reference.hpp"

#include <Eigen/Dense>
#include <cstdlib>
#include <cstring>
#include <random>
#include <type_traits>

namespace {

using namespace flatrate;
using namespace flatrate::trajectory;
using MatX = Eigen::MatrixXd;

int test_cases(int fallback) {
  const char* env = std::getenv("FLATRATE_TEST_CASES");
  return env ? std::max(1, std::atoi(env)) : fallback;
}

MatX random_waypoints(std::mt19937& rng, int dims, int count, double step = 2.0) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  MatX w(dims, count);
  w.col(0).setZero();
  for (int i = 1; i < count; ++i)
    for (int d = 0; d < dims; ++d) w(d, i) = w(d, i - 1) + step * u(rng);
  return w;
}

std::vector<double> random_times(std::mt19937& rng, int M, double lo, double hi) {
  std::uniform_real_distribution<double> u(std::log(lo), std::log(hi));
  std::vector<double> t;
  for (int m = 0; m < M; ++m) t.push_back(std::exp(u(rng)));
  return t;
}

// Worst waypoint and continuity errors over all knots and derivatives 0..K, relative to the size of the
// terms summed when evaluating the derivative from the coefficients on either side.
template <int N>
double continuity_error(const Trajectory<N>& tr, int K) {
  double worst = 0;
  for (int m = 0; m + 1 < tr.num_segments(); ++m) {
    const double Ta = tr.segment_time(m), Tb = tr.segment_time(m + 1);
    for (int d = 0; d < tr.dims(); ++d) {
      const auto& ca = tr.normalized(m, d).coefficients();
      const auto& cb = tr.normalized(m + 1, d).coefficients();
      for (int j = 0; j <= K; ++j) {
        double va = 0, ta = 0;
        for (int i = j; i <= N; ++i) {
          va += ca(i) * Polynomial<N>::falling(i, j);
          ta += std::abs(ca(i) * Polynomial<N>::falling(i, j));
        }
        va /= std::pow(Ta, j);
        ta /= std::pow(Ta, j);
        const double vb = cb(j) * Polynomial<N>::falling(j, j) / std::pow(Tb, j);
        const double scale = ta + std::abs(vb);
        if (scale > 0) worst = std::max(worst, std::abs(va - vb) / scale);
      }
    }
  }
  return worst;
}

template <int N>
double waypoint_error(const Trajectory<N>& tr, const MatX& w) {
  double worst = 0;
  for (int i = 0; i < w.cols(); ++i)
    for (int d = 0; d < w.rows(); ++d) {
      const int m = std::min(i, tr.num_segments() - 1);
      const double tau = (i == tr.num_segments()) ? 1.0 : 0.0;
      const auto& c = tr.normalized(m, d).coefficients();
      const double v = tr.normalized(m, d).evaluate(tau, 0);
      double terms = std::abs(w(d, i));
      for (int q = 0; q <= N; ++q) terms += std::abs(c(q)) * std::pow(tau, q);
      worst = std::max(worst, std::abs(v - w(d, i)) / terms);
    }
  return worst;
}

template <class T>
struct SolverTest : ::testing::Test {};
template <int n>
struct Order {
  static constexpr int N = n;
};
using Orders = ::testing::Types<Order<7>, Order<9>, Order<11>>;
TYPED_TEST_SUITE(SolverTest, Orders);

TYPED_TEST(SolverTest, EqualsDenseReferenceAndIsStationary) {
  constexpr int N = TypeParam::N;
  std::mt19937 rng(1000 + N);
  const int cases = test_cases(6);
  for (int n = 0; n < cases; ++n) {
    // Velocity cost (o = 1) only for N = 7: with N >> 2o-1 the monomial-basis KKT has a
    // condition number near 1/eps and neither solve is meaningful to 1e-6.
    for (int o = (N == 7 ? 1 : 2); o <= 4; ++o) {
      // K up to 2o: beyond that the low-order costs get extremely ill-conditioned in
      // the monomial basis (the optimum tends to a spline of lower order).
      const int K = std::min({N - 1, 2 + n % 4, 2 * o});
      const int M = 2 + n % 5;
      const MatX w = random_waypoints(rng, 3, M + 1);
      // Ends at rest to o - 1 (the default before issue 12; the tolerances against the
      // double dense reference were set for it). The default R = K is checked against the
      // __float128 reference in SolverAccuracy.DefaultEndConditions.
      const Problem<double> pb = make_waypoint_problem<double>(w, static_cast<Cost>(o), K, o - 1);
      const std::vector<double> times = random_times(rng, M, 0.5, 3.0);
      const SolveResult<N> res = solve<N>(pb, times);
      ASSERT_TRUE(res.ok()) << res.message.c_str();
      EXPECT_LT(res.kkt_residual, 1e-12);
      for (int d = 0; d < 3; ++d) {
        MatX Kd;
        Eigen::VectorXd b;
        std::vector<int> off;
        assemble_dense_kkt<N>(pb, times, d, Kd, b, off);
        // Full pivoting with the rank threshold off: Eigen's default threshold declares
        // the N = 11 KKT matrices (condition near 1e16 in the monomial basis) rank
        // deficient and returns a non-solution.
        Eigen::FullPivLU<MatX> flu(Kd);
        flu.setThreshold(1e-300);
        const Eigen::VectorXd x = flu.solve(b);
        ASSERT_LE((Kd * x - b).norm(), 1e-9 * (b.norm() + Kd.norm() * x.norm())) << "dense reference failed";
        // The high coefficients of a high-order polynomial are weakly determined (the
        // cost matrix is Hilbert-like), so compare the functions, not the coefficients:
        // the cost, and every derivative up to K sampled along each segment, relative to
        // its range. Velocity and acceleration costs with N >> 2o-1 are badly conditioned
        // (the optimum tends to a spline of lower order), so the functions are compared
        // loosely for o = 2 and only through the cost for o = 1.
        Trajectory<N> ref_tr(1, times), got_tr(1, times);
        for (int m = 0; m < M; ++m) {
          for (int i = 0; i <= N; ++i) ref_tr.normalized(m, 0).coefficients()(i) = x(off[m] + i);
          got_tr.normalized(m, 0) = res.trajectory.normalized(m, d);
        }
        // Both are approximate at the level of the problem's conditioning; the banded
        // solve must not be worse than the dense one by more than round-off.
        EXPECT_NEAR(got_tr.cost(o), ref_tr.cost(o), (o == 2 ? 1e-6 : 1e-8) * ref_tr.cost(o))
            << "N=" << N << " o=" << o << " K=" << K << " M=" << M << " case " << n << " dim " << d
            << " residual " << res.kkt_residual;
        for (int m = 0; m < M && o >= 2; ++m) {
          const Polynomial<N>& ref = ref_tr.normalized(m, 0);
          const Polynomial<N>& got = got_tr.normalized(m, 0);
          // derivatives up to o are what the cost pins down; above o the cost is flat
          // in near-null directions of the Hilbert-like Q and both solves drift apart
          for (int k = 0; k <= std::min(K, o); ++k) {
            const double range = ref.max_abs(k, 0.0, 1.0).value + 1e-300;
            for (int s = 0; s <= 20; ++s)
              EXPECT_NEAR(got.evaluate(s / 20.0, k), ref.evaluate(s / 20.0, k), (o <= 2 ? 1e-5 : 1e-8) * range)
                  << "m=" << m << " k=" << k << " o=" << o;
          }
        }
        // Stationarity, independent of the KKT scaling: the gradient of the unscaled
        // cost sum_m T_m^(1-2o) c' Q c is orthogonal to every feasible direction.
        std::vector<bool> is_c(Kd.rows(), false);
        for (int m = 0; m < M; ++m)
          for (int i = 0; i <= N; ++i) is_c[off[m] + i] = true;
        std::vector<int> crow;
        for (int r = 0; r < Kd.rows(); ++r)
          if (!is_c[r]) crow.push_back(r);
        MatX A(crow.size(), M * (N + 1));
        for (std::size_t r = 0; r < crow.size(); ++r)
          for (int m = 0; m < M; ++m)
            for (int i = 0; i <= N; ++i) A(r, m * (N + 1) + i) = Kd(crow[r], off[m] + i);
        const MatX Z = A.fullPivLu().kernel();
        Eigen::VectorXd g(M * (N + 1));
        for (int m = 0; m < M; ++m) {
          Eigen::VectorXd c(N + 1);
          for (int i = 0; i <= N; ++i) c(i) = res.trajectory.normalized(m, d).coefficients()(i);
          MatX Q = MatX::Zero(N + 1, N + 1);
          for (int i = o; i <= N; ++i)
            for (int l = o; l <= N; ++l)
              Q(i, l) = Polynomial<N>::falling(i, o) * Polynomial<N>::falling(l, o) / (i + l - 2 * o + 1);
          g.segment(m * (N + 1), N + 1) = 2 * std::pow(times[m], 1 - 2 * o) * Q * c;
        }
        if (Z.cols() > 0 && Z.norm() > 0) {
          const Eigen::VectorXd zg = Z.transpose() * g;
          EXPECT_LE(zg.norm(), 1e-8 * (g.norm() + 1) * Z.norm()) << "N=" << N << " o=" << o << " K=" << K;
        }
      }
      EXPECT_LE(continuity_error(res.trajectory, K), 1e-9);
      EXPECT_LE(waypoint_error(res.trajectory, w), 1e-9);
      // The reported cost is eq (23) of the returned polynomials: against the quadratic form
      // sum T^(1-2o) c' Q c of their coefficients in __float128 (an independent method; in
      // double that form loses up to 1e-7 to cancellation at N = 11, and the reduced form's own
      // k'Ek - y'b differed from it by as much on planned problems).
      __float128 ref_cost = 0;
      for (int m = 0; m < M; ++m) {
        __float128 w = 1;
        for (int j = 0; j < 2 * o - 1; ++j) w /= static_cast<__float128>(times[m]);
        for (int d = 0; d < 3; ++d) {
          const auto& c = res.trajectory.normalized(m, d).coefficients();
          __float128 sum = 0;
          for (int i = o; i <= N; ++i)
            for (int l = o; l <= N; ++l)
              sum += static_cast<__float128>(c(i)) * c(l) * Polynomial<N>::falling(i, o) * Polynomial<N>::falling(l, o) /
                     static_cast<__float128>(i + l - 2 * o + 1);
          ref_cost += w * sum;
        }
      }
      EXPECT_NEAR(res.cost, static_cast<double>(ref_cost), 1e-10 * static_cast<double>(ref_cost))
          << "N=" << N << " o=" << o << " K=" << K;
    }
  }
}

TYPED_TEST(SolverTest, ConditioningOverDurations) {
  constexpr int N = TypeParam::N;
  std::mt19937 rng(77 + N);
  const int K = 4;
  struct Range {
    double lo, hi;
  };
  for (const Range r : {Range{1e-3, 1e-3}, Range{1e3, 1e3}, Range{1e-3, 2e-3}, Range{500.0, 1000.0},
                        Range{1e-2, 1e2}, Range{1e-1, 1e3}, Range{1e-3, 1e1}}) {
    for (int n = 0; n < test_cases(3); ++n) {
      const int M = 12;
      const MatX w = random_waypoints(rng, 3, M + 1);
      const Problem<double> pb = make_waypoint_problem<double>(w, Cost::kSnap, K);
      std::vector<double> times = random_times(rng, M, r.lo, r.hi);
      if (r.hi / r.lo >= 1e4) {  // make sure both ends of the 4 decades occur
        times[1] = r.lo;
        times[2] = r.hi;
        times[5] = r.lo;
        times[6] = r.lo;
        times[7] = r.hi;
      }
      const SolveResult<N> res = solve<N>(pb, times);
      ASSERT_TRUE(res.ok()) << res.message.c_str() << " " << r.lo << ".." << r.hi;
      // (the residual is relative to the terms of each KKT row; mixed decades cost a
      // few digits there, the continuity below is the property that matters)
      EXPECT_LE(res.kkt_residual, 1e-10) << r.lo << ".." << r.hi;
      EXPECT_LE(continuity_error(res.trajectory, K), 1e-9) << r.lo << ".." << r.hi;
      EXPECT_LE(waypoint_error(res.trajectory, w), 1e-9) << r.lo << ".." << r.hi;
    }
  }
}

TYPED_TEST(SolverTest, YawAxisSharesTheSolveAndIsUnwrapped) {
  constexpr int N = TypeParam::N;
  MatX w(4, 4);
  w << 0, 1, 2, 3,  //
      0, 0, 1, 1,   //
      0, 0, 0, 1,   //
      3.0, -3.0, 3.0, -3.0;  // crosses +-pi: unwrapped to 3, 2pi-3, ...
  const Problem<double> pb = make_waypoint_problem<double>(w, Cost::kSnap, 4);
  const SolveResult<N> res = solve<N>(pb, {1.0, 1.0, 1.0});
  ASSERT_TRUE(res.ok());
  const double two_pi = 2 * 3.14159265358979323846;
  EXPECT_NEAR(res.trajectory.sample(1.0).yaw, -3.0 + two_pi, 1e-9);
  EXPECT_NEAR(res.trajectory.sample(2.0).yaw, 3.0, 1e-9);
  EXPECT_NEAR(res.trajectory.sample(3.0).yaw, -3.0 + two_pi, 1e-9);
  // Every step of the unwrapped yaw is less than pi.
  EXPECT_LT(std::abs(res.trajectory.sample(1.0).yaw - res.trajectory.sample(0.0).yaw), 3.1416);
}

// ---- no silent wrong answers (issue 12) ---------------------------------------------
// The reference solves the same QP in __float128 (qp_reference.hpp). The error measure is
// the one SolveResult::error_estimate promises (issue 25): per derivative j = 0..K, the sup
// over the path of the error relative to the sup over the path of the derivative, in
// physical units, over all dimensions, each sup bounded through Bernstein coefficients;
// positions against the waypoints' span.
using Quad = __float128;
using qp_reference::true_error;

// The error in the measure the result promises: the path's from the fast path and its
// double-double refinement (SolveResult::path_measure), per segment from the fallbacks.
template <int N>
double promised_error(const SolveResult<N>& res, const qp_reference::Solution<N, Quad>& ref, int K) {
  return res.path_measure ? true_error(res.trajectory, ref, K) : qp_reference::segment_error(res.trajectory, ref, K);
}

// Random waypoints, steps of 1-3 m in random directions (the benchmark's problem).
MatX bench_waypoints(int M, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> step(1.0, 3.0), unit(-1.0, 1.0);
  MatX w(3, M + 1);
  w.col(0).setZero();
  for (int i = 1; i <= M; ++i) {
    const Eigen::Vector3d dir(unit(rng), unit(rng), unit(rng));
    w.col(i) = w.col(i - 1) + step(rng) * dir.normalized();
  }
  return w;
}

TEST(SolverAccuracy, ReferenceIsAccurate) {
  // The reference in __float128 against itself in long double on a benign problem:
  // they agree to long double precision, so the reference is not the weak link.
  const int M = 20;
  const Problem<double> pb = make_waypoint_problem<double>(bench_waypoints(M, 3), Cost::kSnap, 6, 3);
  const std::vector<double> times(M, 1.0);
  const auto rq = qp_reference::solve<7, Quad>(pb, times);
  const auto rl = qp_reference::solve<7, long double>(pb, times);
  EXPECT_LT(static_cast<double>(rq.residual), 1e-30);
  double worst = 0;
  for (std::size_t i = 0; i < rq.c.size(); ++i)
    worst = std::max(worst, std::abs(static_cast<double>(rq.c[i] - static_cast<Quad>(rl.c[i]))));
  EXPECT_LT(worst, 1e-15);
}

// The largest miss of a waypoint by the trajectory's end values at tau = 0 and 1 (the stored
// coefficients summed exactly in __float128), relative to the path's position span (its
// extent over the dimensions, sampled at 33 points per segment), as issue 25 states the target.
template <int N>
double waypoint_miss_over_span(const Trajectory<N>& tr, const MatX& w) {
  double span = 0, worst = 0;
  for (int d = 0; d < w.rows(); ++d) {
    double lo = w(d, 0), hi = w(d, 0);
    for (int m = 0; m < tr.num_segments(); ++m)
      for (int k = 0; k <= 32; ++k) {
        const double p = tr.normalized(m, d).evaluate(k / 32.0, 0);
        lo = std::min(lo, p);
        hi = std::max(hi, p);
      }
    span = std::max(span, hi - lo);
  }
  for (int m = 0; m < tr.num_segments(); ++m)
    for (int d = 0; d < w.rows(); ++d) {
      const auto& c = tr.normalized(m, d).coefficients();
      Quad end = 0;
      for (int i = 0; i <= N; ++i) end += static_cast<Quad>(c(i));
      worst = std::max(worst, std::abs(c(0) - w(d, m)));
      worst = std::max(worst, std::abs(static_cast<double>(end - static_cast<Quad>(w(d, m + 1)))));
    }
  return worst / span;
}

std::vector<double> alternating(int M, double a, double b) {
  std::vector<double> times;
  for (int m = 0; m < M; ++m) times.push_back(m % 2 == 0 ? a : b);
  return times;
}

TEST(SolverAccuracy, ReferenceIsAccurateOnAlternatingDurations) {
  // Issue 25, part 2: the __float128 reference against the 68-digit one (double_quad.hpp, the
  // same KKT in another arithmetic) on 1 ms / 10 s, M = 30: they agree to 1e-28 of each
  // segment's coefficients (1e-31 measured), so the __float128 reference may judge the
  // M = 1000 case below.
  const int M = 30;
  const Problem<double> pb = make_waypoint_problem<double>(bench_waypoints(M, 12345), Cost::kSnap, 6, 3);
  const std::vector<double> times = alternating(M, 1e-3, 10.0);
  const auto rq = qp_reference::solve<7, Quad>(pb, times);
  const auto rd = qp_reference::solve<7, qp_reference::DoubleQuad>(pb, times);
  EXPECT_LT(static_cast<double>(rd.residual), 1e-60);
  double worst = 0;
  for (int m = 0; m < M; ++m)
    for (int d = 0; d < 3; ++d) {
      double size = 0, diff = 0;
      for (int i = 0; i <= 7; ++i) {
        const qp_reference::DoubleQuad c = rd.at(m, d, i, 3);
        size = std::max(size, std::abs(static_cast<double>(c)));
        diff = std::max(diff, std::abs(static_cast<double>(c - qp_reference::DoubleQuad(rq.at(m, d, i, 3), 0))));
      }
      worst = std::max(worst, diff / size);
    }
  EXPECT_LT(worst, 1e-28);
  std::printf("__float128 reference against the 68-digit one, 1 ms / 10 s, M = %d: %.2e\n", M, worst);
}

TEST(SolverAccuracy, AlternatingMillisecondAndTenSecondSegmentsAreAccurate) {
  // Issues 12 and 25: minimum snap, N = 7, K = 6, rest to jerk, durations alternating 0.001 s
  // and 10 s. Issue 12 made it kNumericalError instead of a silent 84 % error; with the
  // double-double refinement (reduced.hpp, part 2) it is ok: the path within 1e-9 of the
  // references (68 digits at M = 30, __float128 at M = 1000) in the path measure, the estimate
  // at or above that error, the waypoints hit to 1e-12 of the path's position span.
  for (const int M : {30, 1000}) {
    const MatX w = bench_waypoints(M, 12345);
    const Problem<double> pb = make_waypoint_problem<double>(w, Cost::kSnap, 6, 3);
    const std::vector<double> times = alternating(M, 1e-3, 10.0);
    const SolveResult<7> res = solve<7>(pb, times);
    ASSERT_TRUE(res.ok()) << res.message.c_str();
    EXPECT_EQ(res.formulation, Formulation::kReduced);
    EXPECT_TRUE(res.path_measure);
    double err;
    if (M <= 30) {
      err = true_error(res.trajectory, qp_reference::solve<7, qp_reference::DoubleQuad>(pb, times), 6);
    } else {
      const auto ref = qp_reference::solve<7, Quad>(pb, times);
      ASSERT_LT(static_cast<double>(ref.residual), 1e-28);
      err = true_error(res.trajectory, ref, 6);
    }
    EXPECT_LE(err, 1e-9) << "M = " << M;
    EXPECT_LE(err, res.error_estimate) << "M = " << M << ": the estimate is below the error";
    EXPECT_LE(waypoint_miss_over_span(res.trajectory, w), 1e-12) << "M = " << M;
    std::printf("alternating 1 ms / 10 s, M = %d: %d refinement steps, estimate %.2e, error %.2e, waypoints %.1e\n", M,
                res.refinement_steps, res.error_estimate, err, waypoint_miss_over_span(res.trajectory, w));
  }
}

TEST(SolverAccuracy, LogUniformDurationsAreAccurate) {
  // Issue 25: durations log-uniform in [0.01, 100] s, M = 1000 (main: kNumericalError with
  // an estimate of 1.75 where the error was 8e-6). Now ok through the double-double
  // refinement, within 1e-9 of the __float128 reference in the path measure, the estimate at
  // or above the error, the waypoints hit to 1e-12 of the position span. Seeds: FLATRATE_TEST_CASES
  // (default 2); bench/ runs 20 at M = 100 .. 1e5.
  const int M = 1000;
  for (int seed = 0; seed < test_cases(2); ++seed) {
    const MatX w = bench_waypoints(M, 1000 + seed);
    const Problem<double> pb = make_waypoint_problem<double>(w, Cost::kSnap, 6, 3);
    std::mt19937 rng(static_cast<unsigned>(seed) * 7919u + 17u);
    std::uniform_real_distribution<double> lu(std::log(0.01), std::log(100.0));
    std::vector<double> times;
    for (int m = 0; m < M; ++m) times.push_back(std::exp(lu(rng)));
    const SolveResult<7> res = solve<7>(pb, times);
    ASSERT_TRUE(res.ok()) << res.message.c_str();
    EXPECT_TRUE(res.path_measure);
    const double err = true_error(res.trajectory, qp_reference::solve<7, Quad>(pb, times), 6);
    EXPECT_LE(err, 1e-9) << "seed " << seed;
    EXPECT_LE(err, res.error_estimate) << "seed " << seed << ": the estimate is below the error";
    EXPECT_LE(res.error_estimate, 1e-8) << "seed " << seed;
    EXPECT_LE(waypoint_miss_over_span(res.trajectory, w), 1e-12) << "seed " << seed;
    std::printf("log-uniform, M = %d, seed %d: %d refinement steps, estimate %.2e, error %.2e, waypoints %.1e\n", M,
                seed, res.refinement_steps, res.error_estimate, err, waypoint_miss_over_span(res.trajectory, w));
  }
}

TEST(SolverAccuracy, FarApartDurationsWithMovingEndsAndTheJerkCost) {
  // Issue 25, the refinement's residual from W's structure (reduced.hpp, residual_dev): the
  // fixed end derivatives enter it (a start in motion, N = 7 snap), and S = 2 (N = 5, jerk,
  // K = 4, rest to acceleration) takes the same path. 1 ms / 10 s and log-uniform [0.01, 100] s,
  // M = 100: ok (in the paired basis on 1 ms / 10 s, ReducedPairedSolve), within 1e-9 of the
  // __float128 reference in the path measure, the estimate at or above the error.
  struct Case {
    int N;
    const char* durations;
  };
  for (const Case c : {Case{7, "alt"}, Case{7, "log"}, Case{5, "alt"}, Case{5, "log"}}) {
    const int M = 100;
    const MatX w = bench_waypoints(M, 4242);
    Problem<double> pb = c.N == 7 ? make_waypoint_problem<double>(w, Cost::kSnap, 6, 3)
                                  : make_waypoint_problem<double>(w, Cost::kJerk, 4, 2);
    for (int d = 0; d < 3; ++d) {
      pb.vertices.front().value(d, 1) = 0.5 * (d + 1);  // start velocity [m/s]
      pb.vertices.front().value(d, 2) = -0.25 * d;      // start acceleration [m/s^2]
    }
    std::vector<double> times;
    std::mt19937 rng(99);
    std::uniform_real_distribution<double> lu(std::log(0.01), std::log(100.0));
    for (int m = 0; m < M; ++m)
      times.push_back(std::string(c.durations) == "alt" ? (m % 2 ? 10.0 : 1e-3) : std::exp(lu(rng)));
    double err = 0, est = 0;
    int steps = -1;
    auto check = [&](auto order) {  // N = order (7 or 5), the reference up to derivative N - 1
      constexpr int N = decltype(order)::value;
      const SolveResult<N> res = solve<N>(pb, times);
      ASSERT_TRUE(res.ok()) << res.message.c_str() << " N = " << N << " " << c.durations;
      EXPECT_EQ(res.formulation, Formulation::kReduced);
      EXPECT_TRUE(res.path_measure);
      err = true_error(res.trajectory, qp_reference::solve<N, Quad>(pb, times), N - 1);
      est = res.error_estimate;
      steps = res.refinement_steps;
    };
    if (c.N == 7) {
      check(std::integral_constant<int, 7>{});
    } else {
      check(std::integral_constant<int, 5>{});
    }
    ASSERT_GE(steps, 0) << "N = " << c.N << " " << c.durations;  // the solve above failed
    if (std::string(c.durations) == "alt") {  // the paired basis (ReducedPairedSolve): one double step
      EXPECT_EQ(steps, 1) << "N = " << c.N << " " << c.durations << ": not answered in the paired basis";
    }
    EXPECT_LE(err, 1e-9) << "N = " << c.N << " " << c.durations;
    EXPECT_LE(err, est) << "N = " << c.N << " " << c.durations << ": the estimate is below the error";
    std::printf("N = %d, %s, M = %d, moving start: %d refinement steps, estimate %.2e, error %.2e\n", c.N,
                c.durations, M, steps, est, err);
  }
}

TEST(SolverAccuracy, PairedBasisAgainstTheQuadReference) {
  // Issue 25, the cost target: the paired basis (reduced.hpp, ReducedPairedSolve) run directly,
  // whatever its estimate, against the __float128 reference. Its error estimate is never below
  // the true error, in the path measure; where the estimate is at most kFastAccept the error is
  // within 1e-9 and the end waypoints are hit to 1e-12 of the span. 1 ms / 10 s (M = 100 and
  // 1000, where every short segment is paired and the estimate is accepted) and log-uniform
  // [0.01, 100] s (M = 100, seeds: FLATRATE_TEST_CASES, default 4), N = 7 snap rest to jerk.
  namespace td = flatrate::trajectory::detail;
  using Paired = td::ReducedPairedSolve<7, 3>;
  const auto& basis = td::reduced_basis<7, 3>(4);
  struct Case {
    int M;
    bool alt;
    unsigned seed;
  };
  std::vector<Case> cases = {{100, true, 0}, {1000, true, 1}};
  for (int s = 0; s < test_cases(4); ++s) cases.push_back({100, false, static_cast<unsigned>(s)});
  for (const Case& c : cases) {
    const MatX w = bench_waypoints(c.M, 1000 + c.seed);
    const Problem<double> pb = make_waypoint_problem<double>(w, Cost::kSnap, 6, 3);
    std::vector<double> times = alternating(c.M, 1e-3, 10.0);
    if (!c.alt) {
      std::mt19937 rng(c.seed * 7919u + 17u);
      std::uniform_real_distribution<double> lu(std::log(0.01), std::log(100.0));
      for (double& t : times) t = std::exp(lu(rng));
    }
    const td::ReducedPattern pat = td::reduced_pattern<7>(pb);
    ASSERT_TRUE(Paired::applies(pb, times, pat));
    SolveWorkspace ws;
    SolveResult<7> res;
    Paired paired(pb, times, basis, ws);
    const bool factored = paired.run(std::numeric_limits<double>::infinity(), res);  // false: not positive definite
    if (c.alt) {
      ASSERT_TRUE(factored) << "1 ms / 10 s, M = " << c.M;
    }
    if (!factored) continue;
    const auto ref = qp_reference::solve<7, Quad>(pb, times);
    const double err = true_error(res.trajectory, ref, 6);
    EXPECT_LE(err, res.error_estimate) << "M = " << c.M << (c.alt ? " alternating" : " log-uniform") << " seed "
                                       << c.seed << ": the estimate is below the error";
    if (c.alt) {
      EXPECT_LE(res.error_estimate, td::kFastAccept) << "M = " << c.M;
    }
    if (res.error_estimate <= td::kFastAccept) {
      EXPECT_LE(err, 1e-9) << "M = " << c.M << " seed " << c.seed;
      EXPECT_LE(waypoint_miss_over_span(res.trajectory, w), 1e-12) << "M = " << c.M << " seed " << c.seed;
    }
    std::printf("paired basis, %s, M = %d, seed %u: estimate %.2e, error %.2e, waypoints %.1e\n",
                c.alt ? "1 ms / 10 s" : "log-uniform", c.M, c.seed, res.error_estimate, err,
                waypoint_miss_over_span(res.trajectory, w));
  }
}

TEST(SolverAccuracy, ContinuityOverFourDecadesAtOrder11) {
  // Issue 25: the paper's problem (N = 11, K = 4, snap), M = 8, durations log-uniform in
  // [0.01, 100] s with both ends next to each other twice; main reached 5.0e-9 term-relative
  // at the knots, the KKT solve of issue 12 kept it at 1e-9. 20 seeds (FLATRATE_TEST_CASES
  // more).
  for (int seed = 0; seed < std::max(20, test_cases(20)); ++seed) {
    std::mt19937 rng(static_cast<unsigned>(seed));
    const int M = 8;
    const MatX w = random_waypoints(rng, 3, M + 1);
    std::vector<double> times = random_times(rng, M, 0.01, 100.0);
    times[1] = 0.01;
    times[2] = 100.0;
    times[5] = 0.01;
    times[6] = 100.0;
    const Problem<double> pb = make_waypoint_problem<double>(w, Cost::kSnap, 4);
    const SolveResult<11> res = solve<11>(pb, times);
    ASSERT_TRUE(res.ok()) << res.message.c_str() << " seed " << seed;
    EXPECT_LE(continuity_error(res.trajectory, 4), 1e-9) << "seed " << seed;
    EXPECT_LE(waypoint_error(res.trajectory, w), 1e-9) << "seed " << seed;
  }
}

TEST(SolverAccuracy, MixedDurationsWithinDoublePrecisionAreAccurate) {
  // Ratios up to 1e3 between neighbours and uniform 1 ms / 1000 s: ok, accurate, and the
  // estimate is not optimistic by more than a factor 100.
  struct Case {
    double a, b;
  };
  for (const Case c : {Case{1e-2, 10.0}, Case{0.1, 10.0}, Case{1e-3, 1e-3}, Case{1e3, 1e3}, Case{0.5, 2.0}}) {
    const int M = 100;
    const Problem<double> pb = make_waypoint_problem<double>(bench_waypoints(M, 7), Cost::kSnap, 6, 3);
    std::vector<double> times;
    for (int m = 0; m < M; ++m) times.push_back(m % 2 == 0 ? c.a : c.b);
    const SolveResult<7> res = solve<7>(pb, times);
    ASSERT_TRUE(res.ok()) << res.message.c_str() << " " << c.a << "/" << c.b;
    const auto ref = qp_reference::solve<7, Quad>(pb, times);
    const double err = promised_error(res, ref, 6);
    EXPECT_LE(err, 1e-12) << c.a << "/" << c.b;
    EXPECT_LE(err, 100 * res.error_estimate) << c.a << "/" << c.b;
  }
}

TEST(SolverAccuracy, RandomDurationsKeepTheFastPathWithAnEstimateAboveTheError) {
  // Issue 25, part 1: MINCO's problem (N = 7, K = 6, rest to jerk) with durations uniform in
  // [0.5, 2] s. On main the per-segment estimate (0.1-7.5e-9 at M = 1000 against true errors
  // near 1e-13) refused the fast path for 2 of 6 seeds at M = 1000, 12 of 20 at M = 10 000
  // (bench/README.md). Now every seed keeps it (one refinement step, reduced), the estimate
  // covers the true error against the __float128 reference, and both are far inside 1e-9.
  // Seeds: FLATRATE_TEST_CASES at M = 1000 (default 3), 20 at M = 100; bench/ runs 20 seeds
  // at M = 1e3, 1e4 and 1e5.
  struct Size {
    int M, seeds;
  };
  for (const Size sz : {Size{100, 20}, Size{1000, test_cases(3)}}) {
    for (int seed = 0; seed < sz.seeds; ++seed) {
      const int M = sz.M;
      const Problem<double> pb = make_waypoint_problem<double>(bench_waypoints(M, 1000 + seed), Cost::kSnap, 6, 3);
      std::mt19937 rng(static_cast<unsigned>(seed) * 7919u + 17u);
      std::uniform_real_distribution<double> u(0.5, 2.0);
      std::vector<double> times;
      for (int m = 0; m < M; ++m) times.push_back(u(rng));
      const SolveResult<7> res = solve<7>(pb, times);
      ASSERT_TRUE(res.ok()) << res.message.c_str();
      EXPECT_EQ(res.formulation, Formulation::kReduced);
      EXPECT_EQ(res.refinement_steps, 1) << "M = " << M << " seed " << seed << ": the fast path was refused, estimate "
                                         << res.error_estimate;
      const auto ref = qp_reference::solve<7, Quad>(pb, times);
      const double err = true_error(res.trajectory, ref, 6);
      EXPECT_LE(err, res.error_estimate) << "M = " << M << " seed " << seed << ": the estimate is below the error";
      EXPECT_LE(err, 1e-11) << "M = " << M << " seed " << seed;
      EXPECT_LE(res.error_estimate, 1e-8) << "M = " << M << " seed " << seed;
    }
  }
}

TEST(SolverAccuracy, AccelerationCostAtOrder11AgainstTheReference) {
  // Before issue 12 the monomial KKT determined the N = 11 acceleration-cost optimum to
  // about 1e-5 in its derivatives; with the extra-precise refinement it must stay within
  // the stated bound and its estimate must cover the true error.
  std::mt19937 rng(11);
  for (int n = 0; n < test_cases(4); ++n) {
    const int M = 2 + n % 5, K = 4;
    const MatX w = random_waypoints(rng, 3, M + 1);
    const Problem<double> pb = make_waypoint_problem<double>(w, Cost::kAcceleration, K);
    const std::vector<double> times = random_times(rng, M, 0.5, 3.0);
    const SolveResult<11> res = solve<11>(pb, times);
    ASSERT_TRUE(res.ok()) << res.message.c_str();
    const auto ref = qp_reference::solve<11, Quad>(pb, times);
    const double err = promised_error(res, ref, K);
    // Issue 12's target is 1e-9 here; the banded monomial KKT reaches 5e-9 .. 4e-8
    // (measured, printed below), which the estimate reports and the bound covers.
    EXPECT_LE(err, kAccuracyBound) << "case " << n;
    EXPECT_LE(err, 100 * res.error_estimate) << "case " << n;
    std::printf("N = 11 acceleration, M = %d: estimate %.2e, error %.2e\n", M, res.error_estimate, err);
  }
}

TYPED_TEST(SolverTest, DefaultEndConditionsAreThePapers) {
  // Issue 12, scope 3: by default every derivative up to the continuity order K is zero
  // at the start and the end (paper Sec. IV, eq 24), checked on the solution, which is
  // compared with the __float128 reference.
  constexpr int N = TypeParam::N;
  std::mt19937 rng(4200 + N);
  for (int n = 0; n < test_cases(6); ++n) {
    for (int o = 2; o <= 4; ++o) {
      const int K = std::min(N - 1, 2 + (n + o) % 4);
      const int M = 2 + n % 4;
      if (2 * (K + 1) > (N + 1) + (M - 1) * (N - K - 1)) continue;  // more end conditions than unknowns
      const MatX w = random_waypoints(rng, 3, M + 1);
      const Problem<double> pb = make_waypoint_problem<double>(w, static_cast<Cost>(o), K);
      for (int d = 0; d < 3; ++d)
        for (int k = 0; k <= K; ++k) {
          EXPECT_TRUE(pb.vertices.front().is_fixed(d, k));
          EXPECT_TRUE(pb.vertices.back().is_fixed(d, k));
        }
      const std::vector<double> times = random_times(rng, M, 0.5, 3.0);
      const SolveResult<N> res = solve<N>(pb, times);
      ASSERT_TRUE(res.ok()) << res.message.c_str();
      const auto ref = qp_reference::solve<N, __float128>(pb, times);
      const double err = qp_reference::true_error(res.trajectory, ref, K);
      EXPECT_LE(err, kAccuracyBound) << "N=" << N << " o=" << o << " K=" << K << " M=" << M;
      EXPECT_LE(err, 100 * res.error_estimate + 1e-14) << "N=" << N << " o=" << o << " K=" << K << " M=" << M;
      const double T = res.trajectory.total_time();
      for (int k = 1; k <= K; ++k) {
        const double scale = res.trajectory.max_norm_all(k).value;
        for (int d = 0; d < 3; ++d) {
          EXPECT_LE(std::abs(res.trajectory.evaluate(0.0, d, k)), 1e-9 * scale) << "k=" << k;
          EXPECT_LE(std::abs(res.trajectory.evaluate(T, d, k)), 1e-9 * scale) << "k=" << k;
        }
      }
    }
  }
}

// ---- reduced formulation (issue 12, scope 1) ----------------------------------------
TEST(ReducedFormulation, CoversThePapersAndMincosPatternsOnly) {
  std::mt19937 rng(5);
  const MatX w = random_waypoints(rng, 3, 6);
  using flatrate::trajectory::detail::reduced_pattern;
  // The paper's: N = 11, K = 4, snap, ends R = K.
  EXPECT_TRUE(reduced_pattern<11>(make_waypoint_problem<double>(w, Cost::kSnap, 4)).covered);
  EXPECT_EQ(reduced_pattern<11>(make_waypoint_problem<double>(w, Cost::kSnap, 4)).S, 4);
  // MINCO's: N = 7, K = 6, snap, rest to jerk: shared derivatives 1..3 (C6 by itself).
  EXPECT_TRUE(reduced_pattern<7>(make_waypoint_problem<double>(w, Cost::kSnap, 6, 3)).covered);
  EXPECT_EQ(reduced_pattern<7>(make_waypoint_problem<double>(w, Cost::kSnap, 6, 3)).S, 3);
  for (int o = 1; o <= 4; ++o)
    EXPECT_TRUE(reduced_pattern<11>(make_waypoint_problem<double>(w, static_cast<Cost>(o), 4)).covered) << o;
  // Not covered: an interior velocity, ends above S, 2(K + 1) > N + 1, dimensions differing.
  Problem<double> p1 = make_waypoint_problem<double>(w, Cost::kSnap, 4);
  p1.vertices[2].fix(0, 1, 0.5);
  EXPECT_FALSE(reduced_pattern<11>(p1).covered);
  EXPECT_FALSE(reduced_pattern<7>(make_waypoint_problem<double>(w, Cost::kSnap, 4, 4)).covered);
  EXPECT_FALSE(reduced_pattern<7>(make_waypoint_problem<double>(w, Cost::kJerk, 4, 2)).covered);
  Problem<double> p2 = make_waypoint_problem<double>(w, Cost::kSnap, 4);
  p2.vertices[0].release(1, 4);
  EXPECT_FALSE(reduced_pattern<11>(p2).covered);
}

TYPED_TEST(SolverTest, ReducedEqualsKktAndTheReference) {
  // Every covered pattern: solve() takes the reduced formulation; it agrees with the
  // general banded KKT (solve_kkt) and with the __float128 reference to the stated
  // accuracy, and its estimate covers its true error.
  constexpr int N = TypeParam::N;
  std::mt19937 rng(900 + N);
  int reduced = 0;
  for (int n = 0; n < test_cases(8); ++n) {
    for (int o = 1; o <= 4; ++o) {
      if (N < 2 * o - 1) continue;
      const int K = (N == 2 * o - 1) ? 2 * o - 2 : std::min((N - 1) / 2, 2 + n % 3);
      const int M = 1 + n % 7;
      const int S = (N == 2 * o - 1) ? o - 1 : K;
      const int rest = (n % 2) ? S : std::max(1, o - 1 - (n % 3 == 0));
      if (2 * (K + 1) > N + 1 && S == K) continue;
      const MatX w = random_waypoints(rng, 3, M + 1);
      Problem<double> pb = make_waypoint_problem<double>(w, static_cast<Cost>(o), K, std::min(rest, S));
      if (n % 4 == 1) pb.vertices.back().fix(0, 1, 0.3);  // a given end velocity in x (all dims share it below)
      if (n % 4 == 1)
        for (int d = 1; d < 3; ++d) pb.vertices.back().fix(d, 1, -0.2);
      if (!validate<N>(pb).ok()) continue;
      const std::vector<double> times = random_times(rng, M, 0.3, 3.0);
      const SolveResult<N> r = solve<N>(pb, times);
      const SolveResult<N> k = solve_kkt<N>(pb, times);
      ASSERT_TRUE(r.ok()) << r.message.c_str() << " N=" << N << " o=" << o << " K=" << K << " M=" << M;
      ASSERT_TRUE(k.ok()) << k.message.c_str();
      if (r.formulation == Formulation::kReduced) ++reduced;
      const auto ref = qp_reference::solve<N, __float128>(pb, times);
      const double er = promised_error(r, ref, K);
      const double ek = qp_reference::segment_error(k.trajectory, ref, K);  // solve_kkt: per segment
      EXPECT_LE(er, kAccuracyBound) << "N=" << N << " o=" << o << " K=" << K << " M=" << M;
      EXPECT_LE(er, 100 * r.error_estimate + 1e-15) << "N=" << N << " o=" << o << " K=" << K << " M=" << M;
      EXPECT_LE(ek, kAccuracyBound);
      // both are within kAccuracyBound in their derivatives; the costs then agree to
      // about 10 times that (measured: up to 3e-6 relative for o = 1 at N = 11, where
      // the KKT's monomial cost matrix is the less accurate of the two)
      EXPECT_NEAR(r.cost, k.cost, 10 * kAccuracyBound * k.cost + 1e-12);
      for (int m = 0; m < M; ++m)
        for (int d = 0; d < 3; ++d)
          for (int s = 0; s <= 8; ++s) {
            const double t = r.trajectory.segment_start(m) + times[m] * s / 8.0;
            EXPECT_NEAR(r.trajectory.evaluate(t, d, 0), k.trajectory.evaluate(t, d, 0),
                        1e-7 * (1 + std::abs(k.trajectory.evaluate(t, d, 0))));
          }
    }
  }
  EXPECT_GT(reduced, 0) << "the reduced formulation was never selected";
}

// ---- bad input ----------------------------------------------------------------------
bool mentions(const Message& m, const char* what) { return std::strstr(m.c_str(), what) != nullptr; }

TEST(SolverBadInput, FewerThanTwoWaypoints) {
  const Problem<double> pb = make_waypoint_problem<double>(MatX::Zero(3, 1));
  const auto res = solve<7>(pb, {});
  EXPECT_EQ(res.status, Status::kInvalidArgument);
  EXPECT_TRUE(mentions(res.message, "at least 2 waypoints")) << res.message.c_str();
}

TEST(SolverBadInput, NanAndInfNameTheWaypoint) {
  for (double bad : {std::nan(""), double(INFINITY), -double(INFINITY)}) {
    MatX w = MatX::Zero(3, 4);
    w(0, 1) = 1;
    w(0, 3) = 3;
    w(1, 2) = bad;
    const auto res = solve<7>(make_waypoint_problem<double>(w), {1.0, 1.0, 1.0});
    EXPECT_EQ(res.status, Status::kInvalidArgument);
    EXPECT_TRUE(mentions(res.message, "waypoint 2, dimension 1")) << res.message.c_str();
    EXPECT_TRUE(mentions(res.message, "not finite"));
  }
}

TEST(SolverBadInput, NonPositiveOrNonFiniteTimesNameTheSegment) {
  MatX w = MatX::Zero(3, 4);
  w(0, 1) = 1;
  w(0, 2) = 2;
  for (double bad : {0.0, -1.0, std::nan(""), double(INFINITY)}) {
    const auto res = solve<7>(make_waypoint_problem<double>(w), {1.0, bad, 1.0});
    EXPECT_EQ(res.status, Status::kInvalidArgument);
    EXPECT_TRUE(mentions(res.message, "segment time 1")) << res.message.c_str();
  }
  const auto res = solve<7>(make_waypoint_problem<double>(w), {1.0, 1.0});
  EXPECT_EQ(res.status, Status::kInvalidArgument);
  EXPECT_TRUE(mentions(res.message, "need 3 segment times")) << res.message.c_str();
}

TEST(SolverBadInput, OrderTooSmallForTheConstraints) {
  MatX w = MatX::Zero(3, 3);
  w(0, 1) = 1;
  // snap cost needs N >= 7
  auto r1 = solve<5>(make_waypoint_problem<double>(w, Cost::kSnap, 4), {1.0, 1.0});
  EXPECT_EQ(r1.status, Status::kInvalidArgument);
  EXPECT_TRUE(mentions(r1.message, "N=5 too small for cost")) << r1.message.c_str();
  // continuity K = 7 needs N > 7
  auto r2 = solve<7>(make_waypoint_problem<double>(w, Cost::kSnap, 7), {1.0, 1.0});
  EXPECT_EQ(r2.status, Status::kInvalidArgument);
  EXPECT_TRUE(mentions(r2.message, "too small for continuity K=7")) << r2.message.c_str();
  // a vertex fixing derivative 9 of an order-7 polynomial
  Problem<double> pb = make_waypoint_problem<double>(w, Cost::kSnap, 4);
  pb.vertices[0].fix(0, 9, 0.0);
  auto r3 = solve<7>(pb, {1.0, 1.0});
  EXPECT_EQ(r3.status, Status::kInvalidArgument);
  EXPECT_TRUE(mentions(r3.message, "waypoint 0 fixes derivative 9")) << r3.message.c_str();
}

TEST(SolverBadInput, MoreFixedValuesThanUnknowns) {
  MatX w = MatX::Zero(3, 3);
  w(0, 1) = 1;
  w(0, 2) = 2;
  Problem<double> pb = make_waypoint_problem<double>(w, Cost::kSnap, 6, 6);  // rest up to derivative 6
  pb.vertices[1].fix(0, 1, 0.5);
  pb.vertices[1].fix(0, 2, 0.0);
  auto res = solve<7>(pb, {1.0, 1.0});
  EXPECT_EQ(res.status, Status::kInfeasible);
  EXPECT_TRUE(mentions(res.message, "more constraints")) << res.message.c_str();
  EXPECT_TRUE(mentions(res.message, "dimension 0"));
}

TEST(SolverBadInput, ContradictingConstraints) {
  // An interior vertex fixing a derivative above the continuity order.
  MatX w = MatX::Zero(1, 3);
  w(0, 1) = 1;
  w(0, 2) = 2;
  Problem<double> pb = make_waypoint_problem<double>(w, Cost::kJerk, 2);
  pb.vertices[1].fix(0, 4, 1.0);
  auto r1 = solve<7>(pb, {1.0, 1.0});
  EXPECT_EQ(r1.status, Status::kInvalidArgument);
  EXPECT_TRUE(mentions(r1.message, "waypoint 1 fixes derivative 4 above the continuity")) << r1.message.c_str();
  // The 7th derivative of an order-7 polynomial is constant: fixing it to different
  // values at both ends of one segment contradicts (the KKT is singular).
  MatX w1(1, 2);
  w1 << 0, 1;
  Problem<double> p2 = make_waypoint_problem<double>(w1, Cost::kSnap, 4, 0);
  p2.vertices[0].fix(0, 7, 1.0);
  p2.vertices[1].fix(0, 7, 2.0);
  auto r2 = solve<7>(p2, {1.0});
  EXPECT_EQ(r2.status, Status::kInfeasible);
  EXPECT_TRUE(mentions(r2.message, "singular near segment 0")) << r2.message.c_str();
  EXPECT_TRUE(mentions(r2.message, "contradicting"));
  // No position fixed anywhere: the cost leaves a free direction.
  Problem<double> p3 = make_waypoint_problem<double>(w, Cost::kSnap, 4);
  for (auto& v : p3.vertices) v.release(0, 0);
  auto r3 = solve<7>(p3, {1.0, 1.0});
  EXPECT_EQ(r3.status, Status::kInfeasible);
  EXPECT_TRUE(mentions(r3.message, "singular")) << r3.message.c_str();
}

TEST(SolverBadInput, IdenticalWaypointsWithFixedTimesAreFine) {
  // With given times, a repeated waypoint is a legitimate stop-and-go; time allocation
  // rejects it instead (planner_test).
  MatX w = MatX::Zero(3, 4);
  w(0, 1) = 1;
  w(0, 2) = 1;
  w(0, 3) = 2;
  const auto res = solve<7>(make_waypoint_problem<double>(w), {1.0, 1.0, 1.0});
  ASSERT_TRUE(res.ok()) << res.message.c_str();
  EXPECT_NEAR(res.trajectory.evaluate(1.0, 0, 0), 1.0, 1e-12);
  EXPECT_NEAR(res.trajectory.evaluate(2.0, 0, 0), 1.0, 1e-12);
  EXPECT_LE(continuity_error(res.trajectory, 4), 1e-12);
}

}  // namespace
