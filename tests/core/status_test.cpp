#include "flatrate/status.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>

namespace flatrate {
namespace {

TEST(Status, UsableSeparatesErrorsFromWarnings) {
  EXPECT_TRUE(usable(Status::kOk));
  EXPECT_TRUE(usable(Status::kLimited));
  EXPECT_FALSE(usable(Status::kInvalidArgument));
  EXPECT_FALSE(usable(Status::kInternalError));
}

TEST(Status, EveryStatusHasADistinctName) {
  const Status all[] = {Status::kOk,          Status::kLimited,        Status::kInvalidArgument,
                        Status::kInfeasible,  Status::kNotConverged,   Status::kNumericalError,
                        Status::kIoError,     Status::kParseError,     Status::kNotAvailable,
                        Status::kInternalError};
  for (Status a : all) {
    EXPECT_STRNE(status_name(a), "unknown status");
    for (Status b : all)
      if (a != b) {
        EXPECT_STRNE(status_name(a), status_name(b));
      }
  }
}

TEST(Message, FormatsAndTruncatesWithoutOverflow) {
  Message m;
  EXPECT_TRUE(m.empty());
  m.set("waypoint %d is %s", 3, "not finite");
  EXPECT_STREQ(m.c_str(), "waypoint 3 is not finite");
  const std::string longer(1000, 'x');
  m.set("%s", longer.c_str());
  EXPECT_EQ(std::strlen(m.c_str()), static_cast<std::size_t>(Message::kCapacity - 1));
  m.clear();
  EXPECT_TRUE(m.empty());
}

TEST(Error, MakeErrorCarriesStatusAndText) {
  const Error e = make_error(Status::kInfeasible, "limit %.1f below %d", 2.5, 3);
  EXPECT_EQ(e.status, Status::kInfeasible);
  EXPECT_FALSE(e.ok());
  EXPECT_FALSE(static_cast<bool>(e));
  EXPECT_STREQ(e.message.c_str(), "limit 2.5 below 3");
  EXPECT_TRUE(ok_error().ok());
}


// The heap-free appenders print what printf prints (the reference): %d, %#x-like "0x%x" and
// %.Nf, on edge values and a sweep.
TEST(Message, AppendersPrintWhatPrintfPrints) {
  char ref[64];
  const int ints[] = {0, 7, -7, 10, 65535, 2147483647, -2147483647 - 1};
  for (int v : ints) {
    Message m;
    m.append("n=").append_int(v);
    std::snprintf(ref, sizeof(ref), "n=%d", v);
    EXPECT_STREQ(m.c_str(), ref);
  }
  const unsigned hexes[] = {0u, 1u, 0x2au, 0xdeadbeefu, 0xffffffffu};
  for (unsigned v : hexes) {
    Message m;
    m.append_hex(v);
    std::snprintf(ref, sizeof(ref), "0x%x", v);
    EXPECT_STREQ(m.c_str(), ref);
  }
  // values with no decimal tie (printf rounds an exact tie to even, the appender away from 0)
  const double fixed[] = {0.0, 0.3, -0.61, 0.042, -0.042, 1.9996, 0.0004, -0.0004, 123456.789, -3.0, 999999999.0};
  for (double v : fixed)
    for (int d = 0; d <= 6; ++d) {
      Message m;
      m.append_fixed(v, d);
      std::snprintf(ref, sizeof(ref), "%.*f", d, v);
      if (std::strcmp(ref, "-0") == 0 || std::strncmp(ref, "-0.000", 2 + d + (d > 0)) == 0) {
        // printf keeps the sign of a negative value that rounds to zero; the appender drops it
        EXPECT_EQ(std::string(m.c_str()), std::string(ref + 1)) << v << " " << d;
        continue;
      }
      EXPECT_STREQ(m.c_str(), ref) << v << " " << d;
    }
  for (int i = -2000; i <= 2000; ++i) {  // margins as the allocator prints them, in float
    const float v = static_cast<float>(i) * 0.000917f;
    Message m;
    m.append_fixed(v, 3);
    std::snprintf(ref, sizeof(ref), "%.3f", static_cast<double>(v));
    const double back = std::strtod(m.c_str(), nullptr);
    // half a unit of the last digit, plus the float product's own rounding (458.49999 -> 458.5)
    EXPECT_NEAR(back, static_cast<double>(v), 0.0005 + 1e-6) << m.c_str() << " vs " << ref;
  }
  Message m;
  m.append_fixed(std::numeric_limits<double>::quiet_NaN(), 3).append(" ").append_fixed(1e300, 3);
  m.append(" ").append_fixed(-std::numeric_limits<float>::infinity(), 3).append(" ").append_fixed(-2e9f, 1);
  EXPECT_STREQ(m.c_str(), "nan 1e9+ -inf -1e9+");
}

TEST(Message, AppendTruncatesAtCapacity) {
  Message m;
  const std::string longer(400, 'y');
  m.append(longer.c_str()).append_int(12345);
  EXPECT_EQ(m.length(), Message::kCapacity - 1);
  EXPECT_EQ(std::strlen(m.c_str()), static_cast<std::size_t>(Message::kCapacity - 1));
}

// message_arg(float): the exact widening done on the bits (no __aeabi_f2d on a Cortex-M4F)
// against the language's own conversion, bit for bit: normals, both zeros, subnormals down to
// the smallest, the extremes, infinities, NaN (a NaN stays a NaN with its sign), and a sweep of
// bit patterns over every exponent.
TEST(Message, MessageArgWidensAFloatExactly) {
  auto bits = [](double d) {
    std::uint64_t u;
    std::memcpy(&u, &d, sizeof u);
    return u;
  };
  const float lim_min = std::numeric_limits<float>::min(), denorm = std::numeric_limits<float>::denorm_min();
  const float cases[] = {0.0f, -0.0f, 1.0f, -1.5f, 0.1f, 3.0e38f, -std::numeric_limits<float>::max(), lim_min,
                         denorm, -denorm, lim_min / 3.0f, lim_min - denorm, 7.0f * denorm,
                         std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity()};
  for (float f : cases) EXPECT_EQ(bits(message_arg(f)), bits(static_cast<double>(f))) << f;
  for (std::uint32_t u = 1; u < 0x7f800000u; u += 0x00012345u) {
    for (std::uint32_t s : {0u, 0x80000000u}) {
      float f;
      const std::uint32_t v = u | s;
      std::memcpy(&f, &v, sizeof f);
      ASSERT_EQ(bits(message_arg(f)), bits(static_cast<double>(f))) << std::hex << v;
    }
  }
  const double nan = message_arg(-std::numeric_limits<float>::quiet_NaN());
  EXPECT_TRUE(std::isnan(nan));
  EXPECT_TRUE(std::signbit(nan));
  EXPECT_EQ(message_arg(2.5), 2.5);  // a double passes through
}

TEST(Error, ErrorTextIsTakenLiterally) {
  // error_text copies: no formatting, so "%" and "%%" stay as written
  const Error e = error_text(Status::kInvalidArgument, "100% sure, 50%% off");
  EXPECT_EQ(e.status, Status::kInvalidArgument);
  EXPECT_STREQ(e.message.c_str(), "100% sure, 50%% off");
  EXPECT_STREQ(error_text(Status::kLimited, nullptr).message.c_str(), "");
}

// detail::Formatter (make_error and Message::set with FLATRATE_NO_PRINTF, the firmware build):
// integers and texts exactly as printf, e f g within one unit of the last digit (it computes in
// float), exact ties and short decimals as printf prints them, truncation at the capacity.
void own_format(char* out, int capacity, const char* format, ...) {
  va_list args;
  va_start(args, format);
  detail::Formatter(out, capacity).run(format, args);
  va_end(args);
}

TEST(Formatter, IntegersAndTextsAsPrintf) {
  char own[256], ref[256];
  own_format(own, 256, "%d %i %u %x %ld %lld %llu %zu %c %% %.*s|%s|%s", -12, 7, 4000000000u, 0xdeadbeefu, -5L,
             -9000000000000LL, 18446744073709551615ULL, static_cast<std::size_t>(42), 'q', 3, "abcdef", "", "end");
  std::snprintf(ref, 256, "%d %i %u %x %ld %lld %llu %zu %c %% %.*s|%s|%s", -12, 7, 4000000000u, 0xdeadbeefu, -5L,
                -9000000000000LL, 18446744073709551615ULL, static_cast<std::size_t>(42), 'q', 3, "abcdef", "", "end");
  EXPECT_STREQ(own, ref);
  const int ints[] = {0, 1, -1, 9, 10, 99, 100, 65535, 2147483647, -2147483647 - 1};
  for (int v : ints) {
    own_format(own, 256, "rotor %d of %x", v, static_cast<unsigned>(v));
    std::snprintf(ref, 256, "rotor %d of %x", v, static_cast<unsigned>(v));
    EXPECT_STREQ(own, ref);
  }
  const std::string longer(400, 'z');
  own_format(own, 16, "%s%d", longer.c_str(), 5);
  EXPECT_EQ(std::string(own), std::string(15, 'z'));
  own_format(own, 256, "%k");  // an unknown conversion stays as written
  EXPECT_STREQ(own, "%k");
}

TEST(Formatter, RealsWithinTheLastDigit) {
  char own[256], ref[256];
  // short decimals, ties, powers of ten and the special values: exactly printf's
  const double exact[] = {0.0, 1.0, -1.0, 0.5, 2.5, 0.25, 16.5, 0.1, 0.001, 0.05, 9.81, 10000.0, 1e-4, 123456.0, 1e6, 42.0};
  for (double d : exact) {
    const double v = static_cast<double>(static_cast<float>(d));
    for (const char* f : {"%g", "%.3g", "%.4g", "%.6g", "%.1e", "%.0e", "%.1f", "%.3f", "%f"}) {
      own_format(own, 256, f, v);
      std::snprintf(ref, 256, f, v);
      EXPECT_STREQ(own, ref) << f << " " << v;
    }
  }
  own_format(own, 256, "%g %g %g %f %e", std::numeric_limits<double>::infinity(),
             -std::numeric_limits<double>::infinity(), std::numeric_limits<double>::quiet_NaN(), 1e-10, 0.0);
  EXPECT_STREQ(own, "inf -inf nan 0.000000 0.000000e+00");
  // beyond float's range: inf and 0 (the firmware prints what its float holds)
  own_format(own, 256, "%g %g", 1e200, 5e-300);
  EXPECT_STREQ(own, "inf 0");
  // a sweep over float's range: the same form (printf's choice of %g style, digits, exponent),
  // the value within one unit of the last digit for up to 6 significant digits, within three
  // for %e's 7 (float's 24 bits hold about 7.2 decimal digits)
  std::uint32_t state = 12345u;
  for (int i = 0; i < 20000; ++i) {
    state = state * 1664525u + 1013904223u;
    const double mantissa = 1.0 + static_cast<double>(state >> 8) / 16777216.0 * 9.0;
    const int exponent = static_cast<int>(state % 61u) - 30;
    const double v = static_cast<double>(static_cast<float>((i % 2 ? -1.0 : 1.0) * mantissa * std::pow(10.0, exponent)));
    const char* formats[] = {"%g", "%.4g", "%.6g", "%.3g", "%.1e", "%e"};
    const int significant[] = {6, 4, 6, 3, 2, 7};
    const char* f = formats[i % 6];
    own_format(own, 256, f, v);
    std::snprintf(ref, 256, f, v);
    const std::string a(own), b(ref);
    EXPECT_EQ(a.find('e') == std::string::npos, b.find('e') == std::string::npos) << f << " " << a << " " << b;
    const double x = std::strtod(own, nullptr), y = std::strtod(ref, nullptr);
    const double unit = std::pow(10.0, std::floor(std::log10(std::fabs(y))) - significant[i % 6] + 1);
    EXPECT_LE(std::fabs(x - y), (significant[i % 6] > 6 ? 3.01 : 1.01) * unit) << f << " " << a << " " << b;
  }
}

}  // namespace
}  // namespace flatrate
