// Tests of include/flatrate/trajectory/double_double.hpp (issue 25): the error-free
// transformations are exact and the double-double operations accurate to a few 2^-106,
// judged in __float128 (113 bits: a double-double value and its error are exact there up to
// 2^-113 of the result, below what is asserted).
#include "flatrate/trajectory/double_double.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace {

using flatrate::trajectory::detail::DoubleDouble;
using Quad = __float128;

Quad q(const DoubleDouble& a) { return Quad(a.hi) + Quad(a.lo); }
double rel(Quad got, Quad want) {
  const Quad e = got - want;
  const Quad s = want < 0 ? -want : want;
  return static_cast<double>((e < 0 ? -e : e) / s);
}

TEST(DoubleDouble, ErrorFreeTransformationsAreExact) {
  std::mt19937_64 rng(25);
  std::uniform_real_distribution<double> m(-1.0, 1.0), e(-60.0, 60.0);
  for (int n = 0; n < 100000; ++n) {
    const double a = m(rng) * std::exp2(e(rng)), b = m(rng) * std::exp2(e(rng));
    const DoubleDouble s = flatrate::trajectory::detail::two_sum(a, b);
    const DoubleDouble p = flatrate::trajectory::detail::two_prod(a, b);
    ASSERT_TRUE(q(s) == Quad(a) + Quad(b)) << a << " + " << b;  // both exact in 113 bits
    ASSERT_TRUE(q(p) == Quad(a) * Quad(b)) << a << " * " << b;
    ASSERT_EQ(s.hi, a + b);
    ASSERT_EQ(p.hi, a * b);
  }
}

TEST(DoubleDouble, OperationsAreAccurateToAFewUnitsOf2ToTheMinus106) {
  std::mt19937_64 rng(26);
  std::uniform_real_distribution<double> m(-1.0, 1.0), e(-30.0, 30.0);
  auto random_dd = [&]() {
    const double hi = m(rng) * std::exp2(e(rng));
    return flatrate::trajectory::detail::fast_two_sum(hi, hi * m(rng) * 0x1p-53);
  };
  const double bound = 8 * std::exp2(-106.0);
  double worst[6] = {};
  for (int n = 0; n < 100000; ++n) {
    const DoubleDouble a = random_dd(), b = random_dd();
    const double c = m(rng) * std::exp2(e(rng));
    worst[0] = std::max(worst[0], rel(q(a + b), q(a) + q(b)));
    worst[1] = std::max(worst[1], rel(q(a * b), q(a) * q(b)));
    worst[2] = std::max(worst[2], rel(q(a / b), q(a) / q(b)));
    worst[3] = std::max(worst[3], rel(q(a * c), q(a) * Quad(c)));
    worst[4] = std::max(worst[4], rel(q(a + c), q(a) + Quad(c)));
    // mul_add's error is relative to |acc| + |a b| (a dot product's bound)
    const DoubleDouble bb = random_dd();
    const Quad want = q(a) + q(b) * q(bb);
    const Quad err = q(flatrate::trajectory::detail::mul_add(a, b, bb)) - want;
    const Quad mag = (q(a) < 0 ? -q(a) : q(a)) + ((q(b) * q(bb)) < 0 ? -(q(b) * q(bb)) : q(b) * q(bb));
    worst[5] = std::max(worst[5], static_cast<double>((err < 0 ? -err : err) / mag));
  }
  for (int k = 0; k < 6; ++k) EXPECT_LE(worst[k], bound) << "operation " << k;
  std::printf("relative errors / 2^-106: + %.2f, * %.2f, / %.2f, *double %.2f, +double %.2f, mul_add %.2f\n",
              worst[0] / std::exp2(-106.0), worst[1] / std::exp2(-106.0), worst[2] / std::exp2(-106.0),
              worst[3] / std::exp2(-106.0), worst[4] / std::exp2(-106.0), worst[5] / std::exp2(-106.0));
}

}  // namespace
