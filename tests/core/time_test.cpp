#include "flatrate/time.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <limits>

namespace flatrate {
namespace {

// detail::int64_to_float (span_seconds<float> without libgcc's 64-bit conversion) rounds as
// static_cast<float> does: the same bits on a sweep over every magnitude, on the ties and their
// neighbours at each power of two, and on the extremes.
TEST(Time, Int64ToFloatRoundsAsTheConversion) {
  auto same = [](std::int64_t v) {
    const float a = detail::int64_to_float(v), b = static_cast<float>(v);
    return std::memcmp(&a, &b, sizeof(float)) == 0;
  };
  std::uint64_t state = 88172645463325252ull;
  for (int i = 0; i < 200000; ++i) {
    state ^= state << 13;
    state ^= state >> 7;
    state ^= state << 17;
    std::int64_t v = static_cast<std::int64_t>(state >> (state % 64u));
    if (i % 2) v = -v;
    ASSERT_TRUE(same(v)) << v;
  }
  for (int e = 24; e < 63; ++e) {
    const std::int64_t p = std::int64_t(1) << e, half = p >> 24, ulp = p >> 23;
    for (std::int64_t d = -2; d <= 2; ++d) {
      for (std::int64_t v : {p + d, p + half + d, p + ulp + half + d, p + 3 * ulp + d}) {
        EXPECT_TRUE(same(v)) << v;
        EXPECT_TRUE(same(-v)) << -v;
      }
    }
  }
  EXPECT_TRUE(same(std::numeric_limits<std::int64_t>::max()));
  EXPECT_TRUE(same(std::numeric_limits<std::int64_t>::min()));
  EXPECT_EQ(span_seconds<float>(Time(5000000000000), Time(0)), static_cast<float>(5000000000000) / 1e6f);
  EXPECT_EQ(span_seconds<double>(Time(-3), Time(0)), -3e-6);
}

}  // namespace
}  // namespace flatrate
