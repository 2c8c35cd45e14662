// Tests of include/flatrate/polynomial.hpp: derivatives against closed forms, real roots
// of high-order and badly scaled polynomials, exact extrema against dense sampling.
#include "flatrate/polynomial.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <random>
#include <vector>

namespace {

using flatrate::Polynomial;

int test_cases(int fallback) {
  const char* env = std::getenv("FLATRATE_TEST_CASES");
  return env ? std::max(1, std::atoi(env)) : fallback;
}

// Coefficients of prod (t - r_i), padded to order N.
template <int N>
Polynomial<N> from_roots(const std::vector<double>& roots, double scale = 1.0) {
  typename Polynomial<N>::Coefficients c = Polynomial<N>::Coefficients::Zero();
  c(0) = scale;
  int deg = 0;
  for (double r : roots) {
    for (int i = deg + 1; i >= 1; --i) c(i) = c(i - 1) - r * c(i);
    c(0) = -r * c(0);
    ++deg;
  }
  return Polynomial<N>(c);
}

TEST(Polynomial, DerivativesMatchClosedForm) {
  // p(t) = 1 + 2t + 3t^2 + ... + 8t^7
  Polynomial<7>::Coefficients c;
  for (int i = 0; i <= 7; ++i) c(i) = i + 1;
  const Polynomial<7> p(c);
  const double t = 0.37;
  for (int k = 0; k <= 8; ++k) {
    double expect = 0;
    for (int i = k; i <= 7; ++i) expect += (i + 1) * Polynomial<7>::falling(i, k) * std::pow(t, i - k);
    EXPECT_NEAR(p.evaluate(t, k), expect, 1e-12 * (1 + std::abs(expect))) << "k=" << k;
    EXPECT_NEAR(p.derivative(k)(t), expect, 1e-12 * (1 + std::abs(expect))) << "k=" << k;
  }
  EXPECT_EQ(p.evaluate(t, 8), 0.0);
  // finite difference of the third derivative gives the fourth
  const double h = 1e-5;
  EXPECT_NEAR((p.evaluate(t + h, 3) - p.evaluate(t - h, 3)) / (2 * h), p.evaluate(t, 4), 1e-5);
}

TEST(Polynomial, RootsOfOrder11WithClusteredRoots) {
  const std::vector<double> r = {0.01, 0.02, 0.1, 0.3, 0.31, 0.5, 0.7, 0.71, 0.9, 0.99, 1.5};
  const auto p = from_roots<11>(r);
  const auto roots = p.roots(0.0, 1.0);
  ASSERT_EQ(roots.size, 10);
  for (int i = 0; i < 10; ++i) EXPECT_NEAR(roots[i], r[static_cast<std::size_t>(i)], 1e-9) << i;
}

TEST(Polynomial, RootsOfBadlyScaledPolynomial) {
  // Same roots, scaled by 1e-200 and by 1e+200: the roots do not move.
  const std::vector<double> r = {0.125, 0.25, 0.6, 0.8};
  for (double scale : {1e-200, 1e200}) {
    const auto p = from_roots<9>(r, scale);
    const auto roots = p.roots(0.0, 1.0);
    ASSERT_EQ(roots.size, 4) << scale;
    for (int i = 0; i < 4; ++i) EXPECT_NEAR(roots[i], r[static_cast<std::size_t>(i)], 1e-12);
  }
  // Top coefficient at round-off level relative to the rest: trimmed, roots still found.
  Polynomial<7>::Coefficients c = Polynomial<7>::Coefficients::Zero();
  c(0) = -0.5;
  c(1) = 1.0;
  c(7) = 1e-30;
  const auto roots = Polynomial<7>(c).roots(0.0, 1.0);
  ASSERT_EQ(roots.size, 1);
  EXPECT_NEAR(roots[0], 0.5, 1e-15);
}

TEST(Polynomial, DoubleRootIsReported) {
  const auto p = from_roots<7>({0.25, 0.5, 0.5, 0.75});
  const auto roots = p.roots(0.0, 1.0);
  ASSERT_EQ(roots.size, 3);
  EXPECT_NEAR(roots[1], 0.5, 1e-7);
}

TEST(Polynomial, RandomRootsAreFound) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int cases = test_cases(200);
  for (int n = 0; n < cases; ++n) {
    std::vector<double> r;
    for (int i = 0; i < 11; ++i) r.push_back(u(rng) * 1.4 - 0.2);
    std::sort(r.begin(), r.end());
    std::vector<double> inside;
    for (double x : r)
      if (x >= 0 && x <= 1) inside.push_back(x);
    // Roots closer than 1e-4 may legitimately merge; skip those cases.
    bool separated = true;
    for (std::size_t i = 1; i < r.size(); ++i) separated = separated && r[i] - r[i - 1] > 1e-3;
    if (!separated) continue;
    const auto p = from_roots<11>(r);
    const auto roots = p.roots(0.0, 1.0);
    ASSERT_EQ(roots.size, static_cast<int>(inside.size())) << "case " << n;
    for (int i = 0; i < roots.size; ++i) {
      // Expanding clustered roots into coefficients already moves them (root
      // sensitivity), so compare loosely and require a round-off-level residual.
      EXPECT_NEAR(roots[i], inside[static_cast<std::size_t>(i)], 1e-4);
      double terms = 0;
      for (int q = 0; q <= 11; ++q) terms += std::abs(p.coefficients()(q)) * std::pow(roots[i], q);
      EXPECT_LE(std::abs(p(roots[i])), 1e-13 * terms);
    }
  }
}

TEST(Polynomial, ExtremaAreExactAndBoundDenseSampling) {
  std::mt19937 rng(7);
  std::normal_distribution<double> g(0.0, 1.0);
  const int cases = test_cases(10);
  for (int n = 0; n < cases; ++n) {
    Polynomial<11> axes[3];
    for (auto& a : axes)
      for (int i = 0; i <= 11; ++i) a.coefficients()(i) = g(rng);
    for (int k = 0; k <= 4; ++k) {
      const auto e = flatrate::max_norm<11, double>(axes, 3, k, 0.0, 1.0);
      const auto ex = axes[0].max_abs(k, 0.0, 1.0);
      double sampled = 0, sampled_x = 0;
      for (int s = 0; s <= 4000; ++s) {
        const double t = s / 4000.0;
        double q = 0;
        for (const auto& a : axes) q += a.evaluate(t, k) * a.evaluate(t, k);
        sampled = std::max(sampled, std::sqrt(q));
        sampled_x = std::max(sampled_x, std::abs(axes[0].evaluate(t, k)));
      }
      EXPECT_GE(e.value, sampled * (1 - 1e-12));
      EXPECT_LE(e.value, sampled * (1 + 1e-4));  // sampling misses by O(h^2) only
      EXPECT_GE(ex.value, sampled_x * (1 - 1e-12));
      EXPECT_LE(ex.value, sampled_x * (1 + 1e-4));
    }
  }
}

TEST(Polynomial, LocalExtremaOfADerivative) {
  // p'' = (t - 0.2)(t - 0.6) * 12 -> the first derivative has extrema at 0.2 and 0.6
  const auto pdd = from_roots<7>({0.2, 0.6}, 12.0);
  Polynomial<7>::Coefficients c = Polynomial<7>::Coefficients::Zero();
  for (int i = 0; i <= 5; ++i) c(i + 2) = pdd.coefficients()(i) / ((i + 1) * (i + 2));
  const auto ex = Polynomial<7>(c).extrema(1, 0.0, 1.0);
  ASSERT_EQ(ex.size, 2);
  EXPECT_NEAR(ex[0], 0.2, 1e-12);
  EXPECT_NEAR(ex[1], 0.6, 1e-12);
}

}  // namespace
