#include "flatrate/status.hpp"

#include <gtest/gtest.h>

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

TEST(Error, ErrorTextIsTakenLiterally) {
  // error_text copies: no formatting, so "%" and "%%" stay as written
  const Error e = error_text(Status::kInvalidArgument, "100% sure, 50%% off");
  EXPECT_EQ(e.status, Status::kInvalidArgument);
  EXPECT_STREQ(e.message.c_str(), "100% sure, 50%% off");
  EXPECT_STREQ(error_text(Status::kLimited, nullptr).message.c_str(), "");
}

}  // namespace
}  // namespace flatrate
