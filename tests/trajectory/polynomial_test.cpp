// Tests of include/flatrate/polynomial.hpp: derivatives against closed forms, real roots
// of high-order and badly scaled polynomials, exact extrema against dense sampling.
#include "flatrate/polynomial.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdlib>
#include <limits>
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

// The derivative factors the maximum searches use (by a recurrence) are the integers
// (i + k)! / i!, exactly: compared with products of integers done in 64-bit integers.
TEST(Polynomial, FallingTableIsExact) {
  for (int k = 0; k <= 11; ++k) {
    const std::array<double, 12> f = flatrate::detail::falling_table<11, double>(k);
    for (int i = 0; i + k <= 11; ++i) {
      long long ref = 1;
      for (int j = i + 1; j <= i + k; ++j) ref *= j;
      EXPECT_EQ(f[static_cast<std::size_t>(i)], static_cast<double>(ref)) << "i=" << i << " k=" << k;
      EXPECT_EQ(f[static_cast<std::size_t>(i)], Polynomial<11>::falling(i + k, k)) << "i=" << i << " k=" << k;
    }
  }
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

// ---- Certified maxima from Bernstein bounds (issue 12, part 2) -------------------------

TEST(Bernstein, ConversionMatchesTheBinomialFormula) {
  // b_j = sum_{i <= j} C(j, i) / C(D, i) a_i (here in long double, the binomials by their
  // product formula), within the searches' rounding bound (D + 3) eps sum |a_i|; the end
  // coefficients are p(0) (exactly) and p(1).
  const double eps = std::numeric_limits<double>::epsilon();
  std::mt19937 rng(3);
  std::normal_distribution<double> nd;
  auto C = [](int n, int k) {
    long double c = 1;
    for (int i = 1; i <= k; ++i) c = c * (n - k + i) / i;
    return c;
  };
  for (int D : {0, 1, 2, 5, 11, 20, 23}) {
    for (double spread : {1.0, 1e3}) {  // 1e3: coefficients of mixed sizes and signs that cancel
      std::vector<double> a(static_cast<std::size_t>(D + 1)), b(a.size());
      double size = 0;
      for (double& x : a) {
        x = nd(rng) * std::pow(spread, nd(rng));
        size += std::abs(x);
      }
      flatrate::detail::monomial_to_bernstein<24>(a.data(), D + 1, b.data());
      for (int j = 0; j <= D; ++j) {
        long double ref = 0;
        for (int i = 0; i <= j; ++i) ref += C(j, i) / C(D, i) * a[static_cast<std::size_t>(i)];
        EXPECT_LE(std::abs(b[static_cast<std::size_t>(j)] - static_cast<double>(ref)), (D + 3) * eps * size)
            << "D=" << D << " j=" << j;
      }
      long double p1 = 0;
      for (double x : a) p1 += x;
      EXPECT_EQ(b.front(), a.front());
      EXPECT_LE(std::abs(b.back() - static_cast<double>(p1)), (D + 3) * eps * size);
    }
  }
}

// The certified maxima against the root-based exact ones (an independent method) and a
// dense sampling: never below either, and above the exact one by at most rtol (relative)
// plus the documented rounding margin, a few hundred eps times the sizes of the
// coefficients (sum |c_i| of the derivative; its square for the squared norm).
template <int N>
void expect_bounds_agree(const std::array<Polynomial<N>, 3>& axes, double rtol, const char* what) {
  const double eps = std::numeric_limits<double>::epsilon();
  for (int k = 0; k <= N; ++k) {
    double size2 = 0;  // sum over axes of (sum_i |c_i of the k-th derivative|)^2
    std::array<double, 3> size{};
    for (int d = 0; d < 3; ++d) {
      const auto c = axes[static_cast<std::size_t>(d)].derivative(k).coefficients();
      size[static_cast<std::size_t>(d)] = c.cwiseAbs().sum();
      size2 += size[static_cast<std::size_t>(d)] * size[static_cast<std::size_t>(d)];
    }
    const auto exact = flatrate::max_norm<N, double>(axes.data(), 3, k, 0.0, 1.0);
    const auto bound = flatrate::max_norm_bound<N, double>(axes.data(), 3, k);
    EXPECT_GE(bound.value, exact.value * (1 - 1e-15)) << what << " k=" << k;
    // on the square of the norm, where the search works
    EXPECT_LE(bound.value * bound.value, exact.value * exact.value * (1 + rtol) + 500 * N * eps * size2 + 1e-300)
        << what << " k=" << k;
    double sampled = 0;
    for (int i = 0; i <= 3000; ++i) {
      double s = 0;
      for (int d = 0; d < 3; ++d) s += std::pow(axes[static_cast<std::size_t>(d)].evaluate(i / 3000.0, k), 2);
      sampled = std::max(sampled, std::sqrt(s));
    }
    EXPECT_LE(sampled, bound.value * (1 + 1e-14)) << what << " k=" << k;
    for (int d = 0; d < 3; ++d) {
      const Polynomial<N>& p = axes[static_cast<std::size_t>(d)];
      const double margin = 500 * N * eps * size[static_cast<std::size_t>(d)] + 1e-300;
      const auto ea = p.max_abs(k, 0.0, 1.0);
      const auto ba = flatrate::max_abs_bound(p, k);
      EXPECT_GE(ba.value, ea.value * (1 - 1e-15)) << what << " k=" << k;
      EXPECT_LE(ba.value, ea.value * (1 + rtol) + margin) << what << " k=" << k;
      for (const bool largest : {false, true}) {
        const auto ee = p.extreme(k, 0.0, 1.0, largest);
        const auto be = flatrate::extreme_bound(p, k, largest);
        const double tol = rtol * std::abs(ee.value) + margin;
        if (largest) {
          EXPECT_GE(be.value, ee.value - 1e-15 * std::abs(ee.value)) << what << " k=" << k;
          EXPECT_LE(be.value, ee.value + tol) << what << " k=" << k;
        } else {
          EXPECT_LE(be.value, ee.value + 1e-15 * std::abs(ee.value)) << what << " k=" << k;
          EXPECT_GE(be.value, ee.value - tol) << what << " k=" << k;
        }
        // where the extremum lies: the value there is the extremum (to the tolerance)
        EXPECT_NEAR(p.evaluate(be.t, k), ee.value, tol + 1e-12 * ea.value) << what << " k=" << k;
      }
    }
  }
}

TEST(Bernstein, CertifiedMaximaAgreeWithRootsOnRandomPolynomials) {
  std::mt19937 rng(11);
  std::normal_distribution<double> nd;
  const int cases = test_cases(300);
  for (int c = 0; c < cases; ++c) {
    std::array<Polynomial<11>, 3> a11;
    std::array<Polynomial<7>, 3> a7;
    for (auto& p : a11)
      for (int i = 0; i <= 11; ++i) p.coefficients()(i) = nd(rng) * std::pow(2.0, -0.4 * i) * (c % 3 ? 1.0 : 1e5);
    for (auto& p : a7)
      for (int i = 0; i <= 7; ++i) p.coefficients()(i) = nd(rng);
    expect_bounds_agree(a11, 1e-9, "N=11");
    expect_bounds_agree(a7, 1e-9, "N=7");
  }
}

TEST(Bernstein, EqualRipplesDoubleRootsAndScaling) {
  // The shifted Chebyshev polynomial T_11(2 t - 1): twelve equal maxima of |p| = 1 (the
  // worst case for pruning: no interval can be discarded early), in all three axes.
  std::array<Polynomial<11>, 3> cheb;
  {
    // T_{n+1}(x) = 2 x T_n(x) - T_{n-1}(x), with x = 2 t - 1
    std::vector<std::vector<double>> T(12, std::vector<double>(12, 0.0));
    T[0][0] = 1;
    T[1][0] = -1;
    T[1][1] = 2;
    for (int n = 1; n < 11; ++n)
      for (int i = 0; i <= 11; ++i) {
        double v = -2 * T[n][i] - T[n - 1][i];
        if (i > 0) v += 4 * T[n][i - 1];
        T[n + 1][i] = v;
      }
    for (int i = 0; i <= 11; ++i) cheb[0].coefficients()(i) = T[11][i];
    cheb[1] = cheb[2] = Polynomial<11>();
  }
  // Its monomial coefficients sum (in absolute value) to 1.3e8, so the stored polynomial
  // is known to about 1e-7 only and the certified bound carries a margin of that size.
  EXPECT_EQ(cheb[0].coefficients().cwiseAbs().sum(), 131836323.0);
  EXPECT_NEAR(flatrate::max_abs_bound(cheb[0], 0).value, 1.0, 1e-5);
  EXPECT_GE(flatrate::max_abs_bound(cheb[0], 0).value, 1.0 - 1e-12);
  expect_bounds_agree(cheb, 1e-9, "Chebyshev");
  // (t - 0.3)^2 (t - 0.8)^2 scaled by 1e+-150: touching zeros, maxima at 0, 0.55 and 1.
  for (const double scale : {1e-150, 1.0, 1e150}) {
    const Polynomial<11> p = from_roots<11>({0.3, 0.3, 0.8, 0.8}, scale);
    std::array<Polynomial<11>, 3> axes{p, Polynomial<11>(), Polynomial<11>()};
    expect_bounds_agree(axes, 1e-9, "double roots");
  }
  // A constant, and zero: every derivative's maximum is 0 (and the value's is the constant).
  std::array<Polynomial<11>, 3> flat;
  flat[0].coefficients()(0) = 2.5;
  EXPECT_GE((flatrate::max_norm_bound<11, double>(flat.data(), 3, 0).value), 2.5);
  EXPECT_LE((flatrate::max_norm_bound<11, double>(flat.data(), 3, 0).value), 2.5 * (1 + 1e-13));
  for (int k = 1; k <= 11; ++k) EXPECT_EQ((flatrate::max_norm_bound<11, double>(flat.data(), 3, k).value), 0.0);
}

TEST(Bernstein, NonFiniteCoefficientsGiveNaNNotAMaximum) {
  // A NaN or an infinite coefficient certifies nothing: the bounds are NaN (callers test
  // isfinite), never a number taken from the other axes or segments.
  for (const double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    std::array<Polynomial<7>, 3> axes;
    for (auto& p : axes)
      for (int i = 0; i <= 7; ++i) p.coefficients()(i) = 0.1 * (i + 1);
    axes[1].coefficients()(3) = bad;
    EXPECT_TRUE(std::isnan((flatrate::max_norm_bound<7, double>(axes.data(), 3, 1).value)));
    EXPECT_TRUE(std::isnan(flatrate::max_abs_bound(axes[1], 1).value));
    EXPECT_TRUE(std::isnan(flatrate::extreme_bound(axes[1], 0, true).value));
    // a shared search stays NaN after a good polynomial follows
    flatrate::detail::MaxSearch<double> s;
    flatrate::max_norm_search<7, double>(axes.data(), 3, 1, 1.0, 1e-12, 0, s);
    flatrate::max_norm_search<7, double>(axes.data() + 2, 1, 1, 1.0, 1e-12, 1, s);
    EXPECT_TRUE(std::isnan(std::max(std::max(s.upper, s.best), 0.0)));
  }
}
