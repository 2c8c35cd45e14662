// math::atan2 for float and double (control/math.hpp, detail::atan2_ieee): the control step's
// one transcendental function, in the library's own arithmetic. Checked against long double
// atan2l (64-bit significand on x86: its own error is ~2^-11 of a double ulp) over random
// arguments in several ranges and every quadrant, and against C99 Annex F on the special
// values (signed zeros, infinities, NaN).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include "flatrate/control/math.hpp"

namespace {

// |got - ref| in units of the ulp of the correctly rounded result.
template <class R>
double ulp_error(R got, long double ref) {
  const R r = static_cast<R>(std::fabs(ref));
  const R up = std::nextafter(r, std::numeric_limits<R>::infinity());
  const long double ulp = static_cast<long double>(up) - static_cast<long double>(r);
  return static_cast<double>(std::fabs(static_cast<long double>(got) - ref) / ulp);
}

template <class R>
bool same_bits(R a, R b) {
  return std::memcmp(&a, &b, sizeof a) == 0;
}

template <class R>
class Atan2Test : public ::testing::Test {};
using Reals = ::testing::Types<float, double>;
TYPED_TEST_SUITE(Atan2Test, Reals);

TYPED_TEST(Atan2Test, WithinThreeUlpOfLongDouble) {
  static_assert(std::numeric_limits<long double>::digits >= 64, "the reference needs x86's long double");
  using R = TypeParam;
  std::mt19937_64 gen(20261224);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_int_distribution<int> e(-40, 40);
  // ranges: unit square; |y| / |x| spread over 2^+-40 (near the axes); tiny x; both scaled
  double worst = 0;
  for (int range = 0; range < 4; ++range) {
    for (int i = 0; i < 400000; ++i) {
      double x = u(gen), y = u(gen);
      if (range == 1) y = std::ldexp(y, e(gen));
      if (range == 2) x = std::ldexp(x, -100);
      if (range == 3) {
        x = std::ldexp(x, e(gen));
        y = std::ldexp(y, e(gen));
      }
      const R xr = static_cast<R>(x), yr = static_cast<R>(y);
      if (xr == R(0) && yr == R(0)) continue;
      const long double ref = atan2l(static_cast<long double>(yr), static_cast<long double>(xr));
      const double err = ulp_error(flatrate::math::atan2(yr, xr), ref);
      ASSERT_LE(err, 3.0) << "range " << range << " y=" << yr << " x=" << xr;
      worst = err > worst ? err : worst;
    }
  }
  // the measured worst case is 2.7 ulp (double) and 2.5 (float), at shallow angles between
  // two tabled points: the bound of 3 is not slack
  EXPECT_GT(worst, 1.5);
}

TYPED_TEST(Atan2Test, ExactAtTheTabledPointsAndOnTheAxes) {
  using R = TypeParam;
  const R pi = R(3.14159265358979323846L), half_pi = R(1.57079632679489661923L);
  const R quarter_pi = R(0.78539816339744830962L);
  EXPECT_TRUE(same_bits(flatrate::math::atan2(R(1), R(1)), quarter_pi));
  EXPECT_TRUE(same_bits(flatrate::math::atan2(R(-2), R(-2)), R(-(pi - quarter_pi))));
  EXPECT_TRUE(same_bits(flatrate::math::atan2(R(3), R(0)), half_pi));
  EXPECT_TRUE(same_bits(flatrate::math::atan2(R(-3), R(0)), R(-half_pi)));
  EXPECT_TRUE(same_bits(flatrate::math::atan2(R(0), R(-5)), pi));
  EXPECT_TRUE(same_bits(flatrate::math::atan2(R(-0.0), R(-5)), R(-pi)));
  EXPECT_TRUE(same_bits(flatrate::math::atan2(R(0), R(5)), R(0)));
  EXPECT_TRUE(same_bits(flatrate::math::atan2(R(-0.0), R(5)), R(-0.0)));
  // 1/8 .. 1: atan of the tabled points, to within one rounding of the correct value
  for (int j = 1; j <= 8; ++j) {
    const R z = R(j) / R(8);
    EXPECT_LE(ulp_error(flatrate::math::atan2(z, R(1)), atanl(static_cast<long double>(z))), 1.0) << j;
  }
}

TYPED_TEST(Atan2Test, SpecialValuesAsC99AnnexF) {
  using R = TypeParam;
  const R inf = std::numeric_limits<R>::infinity(), nan = std::numeric_limits<R>::quiet_NaN();
  const R vals[] = {R(0), R(-0.0), R(1), R(-1), inf, -inf, std::numeric_limits<R>::denorm_min(), R(-1e-30)};
  for (R y : vals)
    for (R x : vals) {
      const R got = flatrate::math::atan2(y, x);
      const long double ref = atan2l(static_cast<long double>(y), static_cast<long double>(x));
      if (ref == 0.0L) {
        EXPECT_TRUE(same_bits(got, static_cast<R>(ref))) << "y=" << y << " x=" << x << " got " << got;  // sign of zero
      } else {
        EXPECT_LE(ulp_error(got, ref), 3.0) << "y=" << y << " x=" << x;
        EXPECT_EQ(std::signbit(got), std::signbit(ref)) << "y=" << y << " x=" << x;
      }
    }
  for (R v : vals) {
    EXPECT_TRUE(std::isnan(flatrate::math::atan2(nan, v)));
    EXPECT_TRUE(std::isnan(flatrate::math::atan2(v, nan)));
  }
}

// The heading the position controller measures, atan2(R_10, R_00), on a full turn of yaw:
// the angle comes back within 3 ulp of 2 pi k / 1000 (sin and cos from long double).
TYPED_TEST(Atan2Test, HeadingOfAFullTurn) {
  using R = TypeParam;
  for (int k = -499; k <= 500; ++k) {
    const long double psi = 3.14159265358979323846264338L * k / 500.0L;
    const R c = static_cast<R>(cosl(psi)), s = static_cast<R>(sinl(psi));
    const long double ref = atan2l(static_cast<long double>(s), static_cast<long double>(c));
    EXPECT_LE(ulp_error(flatrate::math::atan2(s, c), ref), 3.0) << k;
  }
}

}  // namespace
