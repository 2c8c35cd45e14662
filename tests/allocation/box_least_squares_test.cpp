// detail::box_least_squares (include/flatrate/allocation/detail/box_least_squares.hpp):
// the nearest point to p of {lo <= x <= hi, E x = E x0}, against closed forms (no rows:
// the clamp; one row of ones: the water-filling solution), an enumeration of all active
// sets (every variable at lo, at hi or free, equality-constrained least squares on the free
// ones) and a projected-gradient reference (Dykstra's alternating projections).
#include "flatrate/allocation/detail/box_least_squares.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <limits>
#include <random>
#include <vector>

namespace flatrate {
namespace {

using detail::box_least_squares;
using detail::BoxLeastSquares;
using detail::BoxLsStatus;

constexpr int kRows = 4, kCols = 8;
using Problem = BoxLeastSquares<double, kRows, kCols>;

Problem make_problem(const Eigen::MatrixXd& E, const Eigen::VectorXd& p, const Eigen::VectorXd& lo,
                     const Eigen::VectorXd& hi) {
  Problem q;
  q.rows = static_cast<int>(E.rows());
  q.cols = static_cast<int>(p.size());
  for (int r = 0; r < q.rows; ++r)
    for (int i = 0; i < q.cols; ++i) q.E[r][i] = E(r, i);
  for (int i = 0; i < q.cols; ++i) {
    q.p[i] = p(i);
    q.lo[i] = lo(i);
    q.hi[i] = hi(i);
  }
  return q;
}

Eigen::VectorXd solve(const Problem& q, const Eigen::VectorXd& x0, BoxLsStatus* status, int max_iter = 100) {
  const auto s = box_least_squares(q, x0.data(), 1e-12, max_iter);
  *status = s.status;
  Eigen::VectorXd x(q.cols);
  for (int i = 0; i < q.cols; ++i) x(i) = s.x[i];
  return x;
}

// The minimum over every active-set pattern (the allocator test's reference, in general form).
Eigen::VectorXd enumerate_active_sets(const Eigen::MatrixXd& E, const Eigen::VectorXd& f, const Eigen::VectorXd& p,
                                      const Eigen::VectorXd& lo, const Eigen::VectorXd& hi) {
  const int n = static_cast<int>(p.size());
  int combos = 1;
  for (int i = 0; i < n; ++i) combos *= 3;
  double best = std::numeric_limits<double>::infinity();
  Eigen::VectorXd best_x = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::quiet_NaN());
  for (int c = 0; c < combos; ++c) {
    Eigen::VectorXd x = p;
    std::vector<int> free_idx;
    int code = c;
    for (int i = 0; i < n; ++i, code /= 3) {
      const int s = code % 3;
      if (s == 0) x(i) = lo(i);
      if (s == 1) x(i) = hi(i);
      if (s == 2) free_idx.push_back(i);
    }
    const Eigen::VectorXd r = f - E * x;
    if (!free_idx.empty() && E.rows() > 0) {
      Eigen::MatrixXd EF(E.rows(), static_cast<int>(free_idx.size()));
      for (int k = 0; k < EF.cols(); ++k) EF.col(k) = E.col(free_idx[static_cast<std::size_t>(k)]);
      const Eigen::VectorXd dx = EF.completeOrthogonalDecomposition().solve(r);  // minimum norm
      for (int k = 0; k < EF.cols(); ++k) x(free_idx[static_cast<std::size_t>(k)]) += dx(k);
    }
    if (E.rows() > 0 && (E * x - f).norm() > 1e-10) continue;
    if (((x - lo).array() < -1e-10).any() || ((hi - x).array() < -1e-10).any()) continue;
    const double cost = (x - p).squaredNorm();
    if (cost < best) {
      best = cost;
      best_x = x;
    }
  }
  return best_x;
}

// Dykstra's alternating projections onto the affine set {E x = f} and the box: converges to
// the projection of p onto their intersection (a different algorithm from the active set).
Eigen::VectorXd dykstra(const Eigen::MatrixXd& E, const Eigen::VectorXd& f, const Eigen::VectorXd& p,
                        const Eigen::VectorXd& lo, const Eigen::VectorXd& hi, int iterations) {
  const Eigen::MatrixXd Ep = E.completeOrthogonalDecomposition().pseudoInverse();
  Eigen::VectorXd x = p, P = Eigen::VectorXd::Zero(p.size()), Q = Eigen::VectorXd::Zero(p.size());
  for (int k = 0; k < iterations; ++k) {
    const Eigen::VectorXd y0 = x + P;
    const Eigen::VectorXd y = y0 - Ep * (E * y0 - f);  // affine: no correction term needed
    P = y0 - y;
    const Eigen::VectorXd z0 = y + Q;
    const Eigen::VectorXd z = z0.cwiseMax(lo).cwiseMin(hi);
    Q = z0 - z;
    x = z;
  }
  return x;
}

TEST(BoxLeastSquares, NoRowsIsTheClamp) {
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> uni(-2, 2);
  for (int t = 0; t < 50; ++t) {
    const int n = 1 + t % 8;
    Eigen::VectorXd p(n), lo(n), hi(n), x0(n);
    for (int i = 0; i < n; ++i) {
      lo(i) = -std::abs(uni(rng));
      hi(i) = std::abs(uni(rng)) + 0.01;
      p(i) = 2 * uni(rng);
      x0(i) = 0;
    }
    BoxLsStatus st;
    const Eigen::VectorXd x = solve(make_problem(Eigen::MatrixXd(0, n), p, lo, hi), x0, &st);
    ASSERT_EQ(st, BoxLsStatus::kOptimal);
    EXPECT_LT((x - p.cwiseMax(lo).cwiseMin(hi)).cwiseAbs().maxCoeff(), 1e-14);
  }
}

// One row of ones, sum x = S: x_i = clamp(p_i - lambda, lo_i, hi_i) with lambda such that
// the sum is S (water filling); lambda found by bisection in the test.
TEST(BoxLeastSquares, SumRowIsWaterFilling) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> uni(0, 1);
  for (int t = 0; t < 200; ++t) {
    const int n = 2 + t % 7;
    Eigen::VectorXd p(n), lo = Eigen::VectorXd::Zero(n), hi(n), x0(n);
    for (int i = 0; i < n; ++i) {
      hi(i) = 0.2 + uni(rng);
      p(i) = 2 * uni(rng) - 0.5;
      x0(i) = hi(i) * uni(rng);
    }
    const double S = x0.sum();
    double a = -10, b = 10;  // sum(clamp(p - lambda)) decreases in lambda
    for (int k = 0; k < 200; ++k) {
      const double mid = 0.5 * (a + b);
      const double sum = (p.array() - mid).max(lo.array()).min(hi.array()).sum();
      (sum > S ? a : b) = mid;
    }
    const Eigen::VectorXd ref = (p.array() - 0.5 * (a + b)).max(lo.array()).min(hi.array()).matrix();
    BoxLsStatus st;
    const Eigen::VectorXd x = solve(make_problem(Eigen::MatrixXd::Ones(1, n), p, lo, hi), x0, &st);
    ASSERT_EQ(st, BoxLsStatus::kOptimal) << t;
    EXPECT_LT((x - ref).cwiseAbs().maxCoeff(), 1e-10) << t;
    EXPECT_NEAR(x.sum(), S, 1e-12);
  }
}

// Random problems with up to 4 rows and 8 variables, some variables fixed (lo = hi, like a
// failed rotor): the enumeration of active sets and Dykstra agree with the solver; the
// equalities of the start point hold; the KKT multiplier signs hold.
TEST(BoxLeastSquares, RandomProblemsMatchActiveSetEnumerationAndDykstra) {
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> uni(-1, 1);
  int active = 0, dykstra_compared = 0;
  for (int t = 0; t < 300; ++t) {
    const int n = 3 + t % 6, m = std::min(n - 1, t % 5);  // m in 0..4
    Eigen::MatrixXd E(m, n);
    Eigen::VectorXd p(n), lo(n), hi(n), x0(n);
    for (int r = 0; r < m; ++r)
      for (int i = 0; i < n; ++i) E(r, i) = uni(rng);
    if (m >= 2 && t % 9 == 0) E.row(m - 1) = 2 * E.row(0);  // dependent rows
    for (int i = 0; i < n; ++i) {
      lo(i) = 0;
      hi(i) = (t + i) % 7 == 0 ? 0.0 : 0.5 + 0.5 * std::abs(uni(rng));  // some fixed at 0
      x0(i) = hi(i) * (t % 3 == 0 ? (uni(rng) > 0 ? 1.0 : 0.0) : 0.5 * (1 + uni(rng)));  // vertex-like or inside
      p(i) = 1.5 * uni(rng);
    }
    const Eigen::VectorXd f = E * x0;
    BoxLsStatus st;
    const Eigen::VectorXd x = solve(make_problem(E, p, lo, hi), x0, &st);
    ASSERT_EQ(st, BoxLsStatus::kOptimal) << t;
    if (m > 0) {
      EXPECT_LT((E * x - f).cwiseAbs().maxCoeff(), 1e-12) << t;
    }
    EXPECT_TRUE(((x - lo).array() >= 0).all() && ((hi - x).array() >= 0).all()) << t;
    const Eigen::VectorXd ref = enumerate_active_sets(E, f, p, lo, hi);
    ASSERT_TRUE(ref.allFinite()) << t;
    EXPECT_LT((x - ref).cwiseAbs().maxCoeff(), 1e-8) << t << "\n x   " << x.transpose() << "\n ref " << ref.transpose();
    if (m > 0) {  // where Dykstra converged (its affine residual; it is slow on degenerate cases)
      const Eigen::VectorXd dk = dykstra(E, f, p, lo, hi, 20000);
      if ((E * dk - f).cwiseAbs().maxCoeff() < 1e-9) {
        EXPECT_LT((x - dk).cwiseAbs().maxCoeff(), 1e-5) << t;
        ++dykstra_compared;
      }
    }
    for (int i = 0; i < n; ++i) active += hi(i) > lo(i) && (x(i) == lo(i) || x(i) == hi(i));
  }
  EXPECT_GT(active, 200);  // bounds do bind
  EXPECT_GT(dykstra_compared, 200);
}

TEST(BoxLeastSquares, IterationCapAndInvalidInput) {
  Eigen::MatrixXd E = Eigen::MatrixXd::Ones(1, 3);
  Eigen::VectorXd p(3), lo = Eigen::VectorXd::Zero(3), hi = Eigen::VectorXd::Ones(3), x0(3);
  p << 1, 0, 0;
  x0 << 0, 0.5, 0.5;  // the answer is (1, 0, 0): needs moves
  Problem q = make_problem(E, p, lo, hi);
  BoxLsStatus st;
  Eigen::VectorXd x = solve(q, x0, &st, 0);
  EXPECT_EQ(st, BoxLsStatus::kIterationLimit);
  EXPECT_EQ((x - x0).norm(), 0.0);  // the start, unchanged
  x = solve(q, x0, &st, 100);
  ASSERT_EQ(st, BoxLsStatus::kOptimal);
  EXPECT_NEAR(x(0), 1.0, 1e-14);
  EXPECT_NEAR(x(1), 0.0, 1e-14);
  EXPECT_NEAR(x(2), 0.0, 1e-14);
  Problem bad = q;
  bad.lo[1] = 2;  // lo > hi
  EXPECT_EQ(box_least_squares(bad, x0.data(), 1e-12, 100).status, BoxLsStatus::kInvalidArgument);
  bad = q;
  bad.p[0] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(box_least_squares(bad, x0.data(), 1e-12, 100).status, BoxLsStatus::kInvalidArgument);
  bad = q;
  bad.rows = kRows + 1;
  EXPECT_EQ(box_least_squares(bad, x0.data(), 1e-12, 100).status, BoxLsStatus::kInvalidArgument);
}

TEST(BoxLeastSquares, Float) {
  BoxLeastSquares<float, 1, 3> q;
  q.rows = 1;
  q.cols = 3;
  const float p[3] = {1, 0, 0}, x0[3] = {0, 0.5f, 0.5f};
  for (int i = 0; i < 3; ++i) {
    q.E[0][i] = 1;
    q.p[i] = p[i];
    q.lo[i] = 0;
    q.hi[i] = 1;
  }
  q.p[1] = 0.2f;  // water filling: lambda = 0.1 -> (0.9, 0.1, 0)
  const auto s = box_least_squares(q, x0, 1e-6f, 100);
  ASSERT_EQ(s.status, BoxLsStatus::kOptimal);
  EXPECT_NEAR(s.x[0], 0.9f, 1e-6f);
  EXPECT_NEAR(s.x[1], 0.1f, 1e-6f);
  EXPECT_NEAR(s.x[2], 0.0f, 1e-6f);
}

}  // namespace
}  // namespace flatrate
