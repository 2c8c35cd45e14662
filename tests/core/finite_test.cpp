// flatrate::is_finite (include/flatrate/finite.hpp): the bit test against std::isfinite
// (this file is compiled with IEEE semantics, so std::isfinite is the reference), on the
// special values and on random bit patterns, for double and float; and the control
// path's helpers math::finite / detail::all_finite, which use it.
#include "flatrate/finite.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <random>

#include "flatrate/control/math.hpp"
#include "flatrate/control/types.hpp"

namespace flatrate {
namespace {

int cases() {
  const char* e = std::getenv("FLATRATE_TEST_CASES");
  return e ? std::max(1, std::atoi(e)) : 200000;
}

template <class T>
void check_specials() {
  using L = std::numeric_limits<T>;
  const T finite[] = {T(0), -T(0), T(1), -T(1), L::max(), L::lowest(), L::min(), L::denorm_min(), -L::denorm_min(),
                      L::epsilon()};
  for (T x : finite) {
    EXPECT_TRUE(is_finite(x)) << x;
    EXPECT_TRUE(math::finite(x)) << x;
  }
  const T not_finite[] = {L::infinity(), -L::infinity(), L::quiet_NaN(), -L::quiet_NaN(), L::signaling_NaN(),
                          std::nan("0x1234") * T(1)};
  for (T x : not_finite) {
    EXPECT_FALSE(is_finite(x)) << x;
    EXPECT_FALSE(math::finite(x)) << x;
  }
}

TEST(Finite, SpecialValues) {
  check_specials<double>();
  check_specials<float>();
  // The generic overload (x - x == 0) for a type without a bit test.
  EXPECT_TRUE(is_finite(1.0L));
  EXPECT_FALSE(is_finite(std::numeric_limits<long double>::infinity()));
  EXPECT_FALSE(is_finite(std::numeric_limits<long double>::quiet_NaN()));
}

TEST(Finite, AgreesWithStdIsfiniteOnRandomBitPatterns) {
  std::mt19937_64 rng(13);
  const int n = cases();
  int non_finite = 0;
  for (int i = 0; i < n; ++i) {
    std::uint64_t b = rng();
    // Half the cases with the exponent forced to all ones: NaN and inf are then common.
    if (i % 2) b |= 0x7FF0000000000000ull;
    double d;
    std::memcpy(&d, &b, sizeof d);
    ASSERT_EQ(is_finite(d), static_cast<bool>(std::isfinite(d))) << std::hex << b;
    non_finite += !std::isfinite(d);
    const std::uint32_t b32 = static_cast<std::uint32_t>(b >> 32) | (i % 2 ? 0x7F800000u : 0u);
    float f;
    std::memcpy(&f, &b32, sizeof f);
    ASSERT_EQ(is_finite(f), static_cast<bool>(std::isfinite(f))) << std::hex << b32;
  }
  EXPECT_GT(non_finite, n / 4);  // both branches exercised
}

TEST(Finite, AllFiniteOfEigenExpressions) {
  Eigen::Vector3d v(1, 2, 3);
  EXPECT_TRUE(detail::all_finite(v));
  EXPECT_TRUE(detail::all_finite(2 * v));
  for (int i = 0; i < 3; ++i) {
    Eigen::Vector3d w = v;
    w(i) = std::numeric_limits<double>::quiet_NaN();
    EXPECT_FALSE(detail::all_finite(w));
    w(i) = -std::numeric_limits<double>::infinity();
    EXPECT_FALSE(detail::all_finite(w));
  }
  Eigen::Matrix<float, 4, 1> f = Eigen::Matrix<float, 4, 1>::Ones();
  f(3) = std::numeric_limits<float>::infinity();
  EXPECT_FALSE(detail::all_finite(f));
  EXPECT_TRUE(detail::all_finite(f.head<3>()));
}

}  // namespace
}  // namespace flatrate
