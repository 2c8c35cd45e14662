// detail::lp_solve (include/flatrate/allocation/detail/lp.hpp) against LPs with known
// optima: closed-form vertices, a classic cycling example, infeasible, unbounded, free and
// one-sided variables, redundant rows, and random boxed LPs against an enumeration of all
// basic solutions (the optimum of a bounded LP is at one of them).
#include "flatrate/allocation/detail/lp.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>
#include <vector>

namespace flatrate {
namespace {

using detail::LinearProgram;
using detail::lp_infinity;
using detail::lp_solve;
using detail::LpStatus;

constexpr double kInf = lp_infinity<double>();

template <int R, int C>
LinearProgram<double, R, C> make_lp(const std::vector<std::vector<double>>& E, const std::vector<double>& f,
                                    const std::vector<double>& lo, const std::vector<double>& hi,
                                    const std::vector<double>& c) {
  LinearProgram<double, R, C> lp;
  lp.rows = static_cast<int>(E.size());
  lp.cols = static_cast<int>(c.size());
  for (int i = 0; i < lp.rows; ++i) {
    lp.f[i] = f[static_cast<std::size_t>(i)];
    for (int j = 0; j < lp.cols; ++j) lp.E[i][j] = E[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)];
  }
  for (int j = 0; j < lp.cols; ++j) {
    lp.lo[j] = lo[static_cast<std::size_t>(j)];
    lp.hi[j] = hi[static_cast<std::size_t>(j)];
    lp.c[j] = c[static_cast<std::size_t>(j)];
  }
  return lp;
}

// max 3x + 2y  s.t.  x + y <= 4,  x + 3y <= 6,  x, y >= 0  (slacks s1, s2). Vertices
// (0,0) 0, (4,0) 12, (3,1) 11, (0,2) 4: the optimum is (4, 0). With c = (1, 4) the vertex
// (0, 2) wins (8 against 7 and 4), with c = (1, 1.5) the vertex (3, 1) (4.5 against 4, 3).
TEST(Lp, TwoVariableVertices) {
  auto lp = make_lp<2, 4>({{1, 1, 1, 0}, {1, 3, 0, 1}}, {4, 6}, {0, 0, 0, 0}, {kInf, kInf, kInf, kInf}, {3, 2, 0, 0});
  auto s = lp_solve(lp);
  ASSERT_EQ(s.status, LpStatus::kOptimal);
  EXPECT_NEAR(s.x[0], 4.0, 1e-12);
  EXPECT_NEAR(s.x[1], 0.0, 1e-12);
  EXPECT_NEAR(s.objective, 12.0, 1e-12);
  lp.c[0] = 1;
  lp.c[1] = 4;
  s = lp_solve(lp);
  ASSERT_EQ(s.status, LpStatus::kOptimal);
  EXPECT_NEAR(s.x[0], 0.0, 1e-12);
  EXPECT_NEAR(s.x[1], 2.0, 1e-12);
  EXPECT_NEAR(s.objective, 8.0, 1e-12);
  lp.c[0] = 1;
  lp.c[1] = 1.5;  // (3,1): 4.5 > (4,0): 4 and (0,2): 3
  s = lp_solve(lp);
  ASSERT_EQ(s.status, LpStatus::kOptimal);
  EXPECT_NEAR(s.x[0], 3.0, 1e-12);
  EXPECT_NEAR(s.x[1], 1.0, 1e-12);
  // the same with finite boxes only (bounded variables, no slack bounds at infinity)
  auto boxed = make_lp<1, 2>({{1, 1}}, {1.5}, {0, 0}, {1, 1}, {1, 2});  // x + y = 1.5 in [0,1]^2
  const auto sb = lp_solve(boxed);
  ASSERT_EQ(sb.status, LpStatus::kOptimal);
  EXPECT_NEAR(sb.x[0], 0.5, 1e-12);
  EXPECT_NEAR(sb.x[1], 1.0, 1e-12);
  EXPECT_NEAR(sb.objective, 2.5, 1e-12);
}

// Beale's example (1955): Dantzig's largest-coefficient rule cycles on it. Optimum 5/4 at
// x = (1, 0, 1, 0) (slacks 3/4, 0, 0). Highly degenerate: two rows have f = 0.
TEST(Lp, DegenerateBealeCyclingExampleTerminates) {
  auto lp = make_lp<3, 7>({{0.25, -8, -1, 9, 1, 0, 0}, {0.5, -12, -0.5, 3, 0, 1, 0}, {0, 0, 1, 0, 0, 0, 1}}, {0, 0, 1},
                          std::vector<double>(7, 0.0), std::vector<double>(7, kInf), {0.75, -20, 0.5, -6, 0, 0, 0});
  const auto s = lp_solve(lp);
  ASSERT_EQ(s.status, LpStatus::kOptimal);
  EXPECT_NEAR(s.objective, 1.25, 1e-12);
  EXPECT_NEAR(s.x[0], 1.0, 1e-12);
  EXPECT_NEAR(s.x[1], 0.0, 1e-12);
  EXPECT_NEAR(s.x[2], 1.0, 1e-12);
  EXPECT_NEAR(s.x[3], 0.0, 1e-12);
  EXPECT_LT(s.iterations, 50);
}

TEST(Lp, InfeasibleProblems) {
  // x + y = 3 in [0, 1]^2
  auto a = make_lp<1, 2>({{1, 1}}, {3}, {0, 0}, {1, 1}, {1, 0});
  EXPECT_EQ(lp_solve(a).status, LpStatus::kInfeasible);
  // inconsistent rows x + y = 1, x + y = 2 with free variables
  auto b = make_lp<2, 2>({{1, 1}, {1, 1}}, {1, 2}, {-kInf, -kInf}, {kInf, kInf}, {0, 0});
  EXPECT_EQ(lp_solve(b).status, LpStatus::kInfeasible);
  // a row with no variables: 0 = 1
  auto c = make_lp<1, 1>({{0}}, {1}, {0}, {1}, {1});
  EXPECT_EQ(lp_solve(c).status, LpStatus::kInfeasible);
  // just feasible (a single point): x + y = 2 in [0, 1]^2
  auto d = make_lp<1, 2>({{1, 1}}, {2}, {0, 0}, {1, 1}, {-1, 1});
  const auto s = lp_solve(d);
  ASSERT_EQ(s.status, LpStatus::kOptimal);
  EXPECT_NEAR(s.x[0], 1.0, 1e-12);
  EXPECT_NEAR(s.x[1], 1.0, 1e-12);
}

TEST(Lp, UnboundedProblems) {
  // max x  s.t.  x - y = 0,  x, y >= 0
  auto a = make_lp<1, 2>({{1, -1}}, {0}, {0, 0}, {kInf, kInf}, {1, 0});
  EXPECT_EQ(lp_solve(a).status, LpStatus::kUnbounded);
  // no rows, a free variable with c != 0
  auto b = make_lp<1, 1>({}, {}, {-kInf}, {kInf}, {-1});
  EXPECT_EQ(lp_solve(b).status, LpStatus::kUnbounded);
  // bounded in the objective's direction although the set is not: max -x, x >= 0, x - y = 0
  auto c = make_lp<1, 2>({{1, -1}}, {0}, {0, 0}, {kInf, kInf}, {-1, 0});
  const auto s = lp_solve(c);
  ASSERT_EQ(s.status, LpStatus::kOptimal);
  EXPECT_EQ(s.objective, 0.0);
}

// Free and one-sided variables: closed forms.
TEST(Lp, FreeAndOneSidedVariables) {
  // x free, y in [0, 2]:  x + y = 5,  max -x  ->  y = 2, x = 3
  auto a = make_lp<1, 2>({{1, 1}}, {5}, {-kInf, 0}, {kInf, 2}, {-1, 0});
  auto s = lp_solve(a);
  ASSERT_EQ(s.status, LpStatus::kOptimal);
  EXPECT_NEAR(s.x[0], 3.0, 1e-12);
  EXPECT_NEAR(s.x[1], 2.0, 1e-12);
  // x <= 4 only, y in [0, 10]:  x + y = 1,  max -x  ->  x = -9
  auto b = make_lp<1, 2>({{1, 1}}, {1}, {-kInf, 0}, {4, 10}, {-1, 0});
  s = lp_solve(b);
  ASSERT_EQ(s.status, LpStatus::kOptimal);
  EXPECT_NEAR(s.x[0], -9.0, 1e-12);
  EXPECT_NEAR(s.x[1], 10.0, 1e-12);
  // same, max +x -> x = 1 (y = 0); then x <= 4 binds with f = 6: x = 4, y = 2
  b.c[0] = 1;
  s = lp_solve(b);
  ASSERT_EQ(s.status, LpStatus::kOptimal);
  EXPECT_NEAR(s.x[0], 1.0, 1e-12);
  b.f[0] = 6;
  s = lp_solve(b);
  ASSERT_EQ(s.status, LpStatus::kOptimal);
  EXPECT_NEAR(s.x[0], 4.0, 1e-12);
  EXPECT_NEAR(s.x[1], 2.0, 1e-12);
  // no rows: every variable at the bound its cost points to (bound flips only)
  auto c = make_lp<1, 3>({}, {}, {-1, -2, -3}, {1, 2, 3}, {1, -1, 0});
  const auto sc = lp_solve(c);
  ASSERT_EQ(sc.status, LpStatus::kOptimal);
  EXPECT_EQ(sc.x[0], 1.0);
  EXPECT_EQ(sc.x[1], -2.0);
  EXPECT_EQ(sc.x[2], -3.0);  // c = 0: stays at its start, the lower bound
  EXPECT_EQ(sc.objective, 3.0);
}

// A repeated row (rank-deficient E): an artificial stays basic at zero; the optimum is found.
TEST(Lp, RedundantRows) {
  auto a = make_lp<3, 3>({{1, 1, 1}, {1, 1, 1}, {2, 2, 2}}, {1, 1, 2}, {0, 0, 0}, {1, 1, 1}, {1, 2, 3});
  const auto s = lp_solve(a);
  ASSERT_EQ(s.status, LpStatus::kOptimal);
  EXPECT_NEAR(s.x[2], 1.0, 1e-12);
  EXPECT_NEAR(s.objective, 3.0, 1e-12);
}

TEST(Lp, InvalidArguments) {
  auto a = make_lp<1, 2>({{1, 1}}, {1}, {0, 2}, {1, 1}, {1, 0});  // lo > hi
  EXPECT_EQ(lp_solve(a).status, LpStatus::kInvalidArgument);
  auto b = make_lp<1, 2>({{1, 1}}, {std::numeric_limits<double>::quiet_NaN()}, {0, 0}, {1, 1}, {1, 0});
  EXPECT_EQ(lp_solve(b).status, LpStatus::kInvalidArgument);
  auto c = make_lp<1, 2>({{1, 1}}, {1}, {0, 0}, {1, 1}, {1, 0});
  c.rows = 2;  // above capacity
  EXPECT_EQ(lp_solve(c).status, LpStatus::kInvalidArgument);
  c.rows = 1;
  c.cols = -1;
  EXPECT_EQ(lp_solve(c).status, LpStatus::kInvalidArgument);
  c.cols = 2;
  c.E[0][1] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(lp_solve(c).status, LpStatus::kInvalidArgument);
}

// The reference: every basic solution of a boxed LP (choose m basic columns whose
// submatrix is regular, every other variable at its lower or upper bound), the best
// feasible objective. Bounded, so the optimum is attained at one of them; infeasible iff
// none is feasible (E of full row rank).
struct Enumerated {
  bool feasible = false;
  double best = -std::numeric_limits<double>::infinity();
};

Enumerated enumerate_vertices(const Eigen::MatrixXd& E, const Eigen::VectorXd& f, const Eigen::VectorXd& lo,
                              const Eigen::VectorXd& hi, const Eigen::VectorXd& c) {
  const int m = static_cast<int>(E.rows()), n = static_cast<int>(E.cols());
  Enumerated out;
  for (int basis = 0; basis < (1 << n); ++basis) {
    if (__builtin_popcount(static_cast<unsigned>(basis)) != m) continue;
    std::vector<int> B, N;
    for (int j = 0; j < n; ++j) ((basis >> j) & 1) ? B.push_back(j) : N.push_back(j);
    Eigen::MatrixXd EB(m, m);
    for (int k = 0; k < m; ++k) EB.col(k) = E.col(B[static_cast<std::size_t>(k)]);
    Eigen::FullPivLU<Eigen::MatrixXd> lu(EB);
    if (lu.rank() < m) continue;
    const int nn = static_cast<int>(N.size());
    for (int pattern = 0; pattern < (1 << nn); ++pattern) {
      Eigen::VectorXd x(n);
      for (int k = 0; k < nn; ++k) {
        const int j = N[static_cast<std::size_t>(k)];
        x(j) = ((pattern >> k) & 1) ? hi(j) : lo(j);
      }
      Eigen::VectorXd r = f;
      for (int j : N) r -= E.col(j) * x(j);
      const Eigen::VectorXd xb = lu.solve(r);
      bool in = true;
      for (int k = 0; k < m; ++k) {
        const int j = B[static_cast<std::size_t>(k)];
        x(j) = xb(k);
        in = in && x(j) >= lo(j) - 1e-9 && x(j) <= hi(j) + 1e-9;
      }
      if (!in) continue;
      out.feasible = true;
      out.best = std::max(out.best, c.dot(x));
    }
  }
  return out;
}

TEST(Lp, RandomBoxedProblemsMatchVertexEnumeration) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> uni(-1, 1);
  int feasible = 0, infeasible = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const int m = 1 + trial % 3, n = m + 1 + (trial / 3) % 5;  // up to 3 rows, 8 columns
    Eigen::MatrixXd E(m, n);
    Eigen::VectorXd lo(n), hi(n), c(n), x0(n);
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < n; ++j) E(i, j) = uni(rng);
    for (int j = 0; j < n; ++j) {
      lo(j) = uni(rng);
      hi(j) = lo(j) + 0.1 + std::abs(uni(rng));
      c(j) = trial % 7 == 0 ? std::round(2 * uni(rng)) : uni(rng);  // integer costs: ties
      x0(j) = lo(j) + (hi(j) - lo(j)) * 0.5 * (1 + uni(rng));
    }
    // f from a point in the box (feasible) or shifted away from it (often infeasible)
    Eigen::VectorXd f = E * x0;
    if (trial % 4 == 3) f += Eigen::VectorXd::Constant(m, 3.0);
    LinearProgram<double, 3, 8> lp;
    lp.rows = m;
    lp.cols = n;
    for (int i = 0; i < m; ++i) {
      lp.f[i] = f(i);
      for (int j = 0; j < n; ++j) lp.E[i][j] = E(i, j);
    }
    for (int j = 0; j < n; ++j) {
      lp.lo[j] = lo(j);
      lp.hi[j] = hi(j);
      lp.c[j] = c(j);
    }
    const auto s = lp_solve(lp);
    const Enumerated ref = enumerate_vertices(E, f, lo, hi, c);
    if (!ref.feasible) {
      EXPECT_EQ(s.status, LpStatus::kInfeasible) << "trial " << trial;
      ++infeasible;
      continue;
    }
    ++feasible;
    ASSERT_EQ(s.status, LpStatus::kOptimal) << "trial " << trial;
    Eigen::VectorXd x(n);
    for (int j = 0; j < n; ++j) {
      x(j) = s.x[j];
      EXPECT_GE(x(j), lo(j));
      EXPECT_LE(x(j), hi(j));
    }
    EXPECT_LT((E * x - f).cwiseAbs().maxCoeff(), 1e-10) << "trial " << trial;
    EXPECT_NEAR(s.objective, ref.best, 1e-10) << "trial " << trial;
    EXPECT_NEAR(c.dot(x), s.objective, 1e-12);
  }
  EXPECT_GT(feasible, 250);
  EXPECT_GT(infeasible, 20);
}

// float: the same small problems, to float accuracy.
TEST(Lp, Float) {
  detail::LinearProgram<float, 2, 4> lp;
  lp.rows = 2;
  lp.cols = 4;
  const float E[2][4] = {{1, 1, 1, 0}, {1, 3, 0, 1}};
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 4; ++j) lp.E[i][j] = E[i][j];
  lp.f[0] = 4;
  lp.f[1] = 6;
  for (int j = 0; j < 4; ++j) {
    lp.lo[j] = 0;
    lp.hi[j] = lp_infinity<float>();
    lp.c[j] = 0;
  }
  lp.c[0] = 1;
  lp.c[1] = 1.5f;
  const auto s = lp_solve(lp);
  ASSERT_EQ(s.status, LpStatus::kOptimal);
  EXPECT_NEAR(s.x[0], 3.0f, 1e-5f);
  EXPECT_NEAR(s.x[1], 1.0f, 1e-5f);
  lp.hi[0] = lp.hi[1] = 0.5f;
  lp.hi[2] = lp.hi[3] = 0.5f;  // x + y + s1 <= 1.5 < 4: infeasible
  EXPECT_EQ(lp_solve(lp).status, LpStatus::kInfeasible);
}

}  // namespace
}  // namespace flatrate
