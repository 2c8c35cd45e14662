// The logs' number formatting (plant/src/text_buffer.hpp, internal to the flight runner): the
// same characters as printf's "%.6g", "%.5g", "%.9g", "%.4f", "%a" and "%d" for random
// doubles over the whole range (subnormals, zeros, infinities, NaN, halfway cases of the
// rounding), so the logs did not change when they stopped using printf.
#include "../../plant/src/text_buffer.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

namespace {

using flatrate::plant::TextBuffer;

// Everything written to f, from the start.
std::string read_all(std::FILE* f) {
  std::rewind(f);
  std::string s;
  char chunk[4096];
  std::size_t k;
  while ((k = std::fread(chunk, 1, sizeof chunk, f)) > 0) s.append(chunk, k);
  return s;
}

std::string printf_of(const char* format, double x) {
  char b[512];
  std::snprintf(b, sizeof b, format, x);
  return b;
}

int cases() {
  const char* env = std::getenv("FLATRATE_TEST_CASES");
  return env != nullptr ? std::max(1, std::atoi(env)) : 20000;
}

std::vector<double> values() {
  std::vector<double> v = {0.0, -0.0, 1.0, -1.0, 0.5, 1e-5, 1e-4, 9.9999995e-5, 999999.5, 1234565.0, 0.00012345650,
                           2.5, 0.125, 1e300, -1e-300, std::numeric_limits<double>::denorm_min(),
                           -std::numeric_limits<double>::denorm_min(), 2.2250738585072009e-308,
                           std::numeric_limits<double>::min(), std::numeric_limits<double>::max(),
                           -std::numeric_limits<double>::max(), std::numeric_limits<double>::infinity(),
                           -std::numeric_limits<double>::infinity(), std::numeric_limits<double>::quiet_NaN(),
                           -std::numeric_limits<double>::quiet_NaN(), 3600.00005, 0.00005, 12.34565};
  std::mt19937_64 rng(27);
  std::uniform_real_distribution<double> exponent(-30.0, 30.0), mantissa(-1.0, 1.0);
  const int n = cases();
  for (int i = 0; i < n; ++i) {
    v.push_back(mantissa(rng) * std::pow(10.0, exponent(rng)));  // the logs' magnitudes
    std::uint64_t bits = rng();  // any bit pattern: every exponent, subnormals, NaNs
    double d;
    std::memcpy(&d, &bits, sizeof d);
    v.push_back(d);
    v.push_back(std::round(mantissa(rng) * 1e6) / 1e4 + 0.00005);  // near the %.4f rounding point
  }
  return v;
}

}  // namespace

TEST(TextBuffer, MatchesPrintf) {
  const std::vector<double> v = values();
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  TextBuffer b;
  std::vector<std::string> expected;  // one line per item
  for (double x : v) {
    b.general(x, 6);
    b.put('\n');
    expected.push_back(printf_of("%.6g", x));
    b.general(x, 5);
    b.put('\n');
    expected.push_back(printf_of("%.5g", x));
    b.general(x, 9);
    b.put('\n');
    expected.push_back(printf_of("%.9g", x));
    b.hex(x);
    b.put('\n');
    expected.push_back(printf_of("%a", x));
    if (std::abs(x) < 1e6 || !std::isfinite(x)) {  // the logs' times
      b.fixed(x, 4);
      b.put('\n');
      expected.push_back(printf_of("%.4f", x));
    }
    ASSERT_TRUE(b.flush_if_full(f));
  }
  for (long long k : {0LL, 1LL, -1LL, 42LL, 4294967295LL}) {
    b.integer(k);
    b.put('\n');
    char e[32];
    std::snprintf(e, sizeof e, "%lld", k);
    expected.push_back(e);
  }
  ASSERT_TRUE(b.flush(f));
  const std::string got = read_all(f);
  std::fclose(f);
  std::size_t pos = 0, mismatches = 0;
  for (const std::string& e : expected) {
    const std::size_t nl = got.find('\n', pos);
    ASSERT_NE(nl, std::string::npos) << "output ends early";
    const std::string line = got.substr(pos, nl - pos);
    if (line != e && ++mismatches <= 10) ADD_FAILURE() << "got '" << line << "', printf gives '" << e << "'";
    pos = nl + 1;
  }
  EXPECT_EQ(mismatches, 0u);
  EXPECT_EQ(pos, got.size());
  EXPECT_GT(expected.size(), 1000u);
}

// Lines are gathered and written a block at a time; nothing is lost or reordered.
TEST(TextBuffer, BlocksKeepEveryLineInOrder) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  TextBuffer b;
  std::string expected;
  for (int i = 0; i < 20000; ++i) {
    b.integer(i);
    b.put(',');
    b.general(i * 0.1, 6);
    b.put('\n');
    char line[64];
    std::snprintf(line, sizeof line, "%d,%.6g\n", i, i * 0.1);
    expected += line;
    ASSERT_TRUE(b.flush_if_full(f));
  }
  ASSERT_TRUE(b.flush(f));
  EXPECT_GT(expected.size(), 2 * TextBuffer::kBlock);  // several blocks were written
  std::rewind(f);
  std::string got(expected.size() + 1, '\0');
  got.resize(std::fread(&got[0], 1, got.size(), f));
  std::fclose(f);
  EXPECT_EQ(got, expected);
}
