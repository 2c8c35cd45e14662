// Tests of the bridge's message validation (plant/include/flatrate/plant/lcm_messages.hpp):
// valid messages round-trip exactly; every truncation, a trailing byte, another type's
// fingerprint, a wrong or hostile count, a NaN or infinity in any double field, and random
// garbage are rejected with their reason and counted.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "flatrate/plant/lcm_messages.hpp"

namespace {

using flatrate::bridge::MessageValidator;
using flatrate::bridge::Rejection;

template <class Msg>
std::vector<unsigned char> encode(const Msg& m) {
  std::vector<unsigned char> b(static_cast<std::size_t>(m.getEncodedSize()));
  EXPECT_EQ(m.encode(b.data(), 0, static_cast<int>(b.size())), static_cast<int>(b.size()));
  return b;
}

flatrate::imu_t make_imu() {
  flatrate::imu_t m;
  m.utime = 1234567;
  m.seq = 7;
  for (int i = 0; i < 3; ++i) {
    m.gyro[i] = 0.1 * (i + 1);
    m.accel[i] = -9.81 + i;
  }
  return m;
}

flatrate::rotor_command_t make_command(int n) {
  flatrate::rotor_command_t m;
  m.utime = 5000;
  m.seq = 1;
  m.answers_utime = 5000;
  m.num_rotors = static_cast<std::int8_t>(n);
  for (int i = 0; i < n; ++i) m.speed.push_back(400.0 + i);
  return m;
}

flatrate::waypoints_t make_waypoints() {
  flatrate::waypoints_t m;
  m.utime = 1;
  m.seq = 2;
  m.num = 2;
  m.position = {{0, 0, 1}, {1, 2, 3}};
  m.max_velocity = 1.5;
  m.max_acceleration = 2.0;
  m.cost = 4;
  return m;
}

TEST(LcmMessages, ValidMessagesRoundTripExactly) {
  MessageValidator v(6);
  const flatrate::imu_t a = make_imu();
  const auto b = encode(a);
  flatrate::imu_t d;
  ASSERT_EQ(v.decode(b.data(), b.size(), &d), Rejection::kAccepted) << v.message();
  EXPECT_EQ(d.utime, a.utime);
  EXPECT_EQ(d.seq, a.seq);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(d.gyro[i], a.gyro[i]);
    EXPECT_EQ(d.accel[i], a.accel[i]);
  }
  const auto c = encode(make_command(6));
  flatrate::rotor_command_t dc;
  ASSERT_EQ(v.decode(c.data(), c.size(), &dc), Rejection::kAccepted) << v.message();
  ASSERT_EQ(dc.speed.size(), 6u);
  EXPECT_EQ(dc.speed[5], 405.0);
  const auto w = encode(make_waypoints());
  flatrate::waypoints_t dw;
  ASSERT_EQ(v.decode(w.data(), w.size(), &dw), Rejection::kAccepted) << v.message();
  EXPECT_EQ(dw.position[1][2], 3.0);
  EXPECT_EQ(v.counters().accepted, 3u);
  EXPECT_EQ(v.counters().total(), 0u);
}

TEST(LcmMessages, EveryTruncationIsRejectedAsTruncated) {
  MessageValidator v(6);
  const auto full = encode(make_command(6));
  for (std::size_t n = 0; n < full.size(); ++n) {
    flatrate::rotor_command_t d;
    EXPECT_EQ(v.decode(full.data(), n, &d), Rejection::kTruncated) << n;
  }
  EXPECT_EQ(v.counters().by_reason[static_cast<int>(Rejection::kTruncated)], full.size());
  EXPECT_EQ(v.counters().accepted, 0u);
}

TEST(LcmMessages, TrailingBytesAreMalformed) {
  MessageValidator v(6);
  auto b = encode(make_imu());
  b.push_back(0);
  flatrate::imu_t d;
  EXPECT_EQ(v.decode(b.data(), b.size(), &d), Rejection::kMalformed);
}

TEST(LcmMessages, AnotherTypesFingerprintIsRejected) {
  MessageValidator v(6);
  const auto b = encode(make_imu());  // an imu_t offered as a pose_t and as a state_t
  flatrate::pose_t p;
  flatrate::state_t s;
  EXPECT_EQ(v.decode(b.data(), b.size(), &p), Rejection::kFingerprint);
  EXPECT_EQ(v.decode(b.data(), b.size(), &s), Rejection::kFingerprint);
  EXPECT_NE(std::string(v.message()).find("state_t"), std::string::npos) << v.message();
}

TEST(LcmMessages, RotorCountMustBeTheVehicles) {
  MessageValidator v(6);
  for (int n : {4, 8, 1}) {
    const auto b = encode(make_command(n));
    flatrate::rotor_command_t d;
    EXPECT_EQ(v.decode(b.data(), b.size(), &d), Rejection::kCount) << n;
  }
  EXPECT_NE(std::string(v.message()).find("num_rotors = 1, expected 6..6"), std::string::npos) << v.message();
  // A negative count in the bytes (the generated decoder would resize to 2^64 - 1).
  auto b = encode(make_command(6));
  b[8 + 24] = 0xff;
  flatrate::rotor_command_t d;
  EXPECT_EQ(v.decode(b.data(), b.size(), &d), Rejection::kCount);
  // A validator that does not know the vehicle accepts 1..16.
  MessageValidator any;
  const auto b4 = encode(make_command(4));
  EXPECT_EQ(any.decode(b4.data(), b4.size(), &d), Rejection::kAccepted);
}

TEST(LcmMessages, HostileWaypointCountAndStringLengthAreRejectedBeforeDecoding) {
  MessageValidator v(6);
  auto b = encode(make_waypoints());
  for (std::uint32_t num : {0u, 65u, 0x7fffffffu, 0x80000000u}) {
    for (int i = 0; i < 4; ++i) b[8 + 16 + i] = static_cast<unsigned char>(num >> (24 - 8 * i));
    flatrate::waypoints_t d;
    EXPECT_EQ(v.decode(b.data(), b.size(), &d), Rejection::kCount) << num;
  }
  flatrate::autopilot_status_t s;
  s.utime = 1;
  s.seq = 1;
  s.mode = 1;
  s.flags = 0;
  s.rejected_messages = 0;
  s.text = "tracking";
  auto bs = encode(s);
  flatrate::autopilot_status_t ds;
  ASSERT_EQ(v.decode(bs.data(), bs.size(), &ds), Rejection::kAccepted) << v.message();
  EXPECT_EQ(ds.text, "tracking");
  bs[8 + 25] = 0x80;  // string length negative
  EXPECT_EQ(v.decode(bs.data(), bs.size(), &ds), Rejection::kCount);
}

TEST(LcmMessages, NanOrInfinityInAnyDoubleFieldIsRejected) {
  MessageValidator v(6);
  const double bad[2] = {std::numeric_limits<double>::quiet_NaN(), -std::numeric_limits<double>::infinity()};
  int cases = 0;
  for (double x : bad) {
    for (int f = 0; f < 6; ++f) {
      flatrate::imu_t m = make_imu();
      (f < 3 ? m.gyro[f] : m.accel[f - 3]) = x;
      const auto b = encode(m);
      flatrate::imu_t d;
      EXPECT_EQ(v.decode(b.data(), b.size(), &d), Rejection::kNonFinite) << f;
      ++cases;
    }
    for (int i = 0; i < 6; ++i) {
      flatrate::rotor_command_t m = make_command(6);
      m.speed[static_cast<std::size_t>(i)] = x;
      const auto b = encode(m);
      flatrate::rotor_command_t d;
      EXPECT_EQ(v.decode(b.data(), b.size(), &d), Rejection::kNonFinite) << i;
      ++cases;
    }
    flatrate::state_t s;
    s.utime = 0;
    s.seq = 0;
    std::memset(s.position, 0, sizeof s.position);
    std::memset(s.velocity, 0, sizeof s.velocity);
    s.orientation[0] = 1;
    s.orientation[1] = s.orientation[2] = s.orientation[3] = 0;
    std::memset(s.angular_velocity, 0, sizeof s.angular_velocity);
    std::memset(s.acceleration, 0, sizeof s.acceleration);
    std::memset(s.wind, 0, sizeof s.wind);
    flatrate::state_t d;
    auto ok = encode(s);
    EXPECT_EQ(v.decode(ok.data(), ok.size(), &d), Rejection::kAccepted);
    s.wind[2] = x;
    auto b = encode(s);
    EXPECT_EQ(v.decode(b.data(), b.size(), &d), Rejection::kNonFinite);
    ++cases;
  }
  EXPECT_EQ(v.counters().by_reason[static_cast<int>(Rejection::kNonFinite)], static_cast<std::uint64_t>(cases));
}

TEST(LcmMessages, ValuesOutOfTheirDomainAreRejected) {
  MessageValidator v(6);
  flatrate::pose_t p;
  p.utime = 100;
  p.seq = 0;
  p.sample_utime = 90;
  p.position[0] = p.position[1] = p.position[2] = 0;
  p.orientation[0] = p.orientation[1] = p.orientation[2] = p.orientation[3] = 0;  // not a rotation
  auto b = encode(p);
  flatrate::pose_t d;
  EXPECT_EQ(v.decode(b.data(), b.size(), &d), Rejection::kOutOfDomain);
  p.orientation[0] = 1;
  p.sample_utime = 110;  // measured after it was sent
  b = encode(p);
  EXPECT_EQ(v.decode(b.data(), b.size(), &d), Rejection::kOutOfDomain);
  flatrate::rotor_command_t c = make_command(6);
  c.speed[0] = -1;
  auto bc = encode(c);
  flatrate::rotor_command_t dc;
  EXPECT_EQ(v.decode(bc.data(), bc.size(), &dc), Rejection::kOutOfDomain);
  flatrate::waypoints_t w = make_waypoints();
  w.cost = 5;
  auto bw = encode(w);
  flatrate::waypoints_t dw;
  EXPECT_EQ(v.decode(bw.data(), bw.size(), &dw), Rejection::kOutOfDomain);
}

TEST(LcmMessages, RandomGarbageIsRejectedAndCounted) {
  MessageValidator v(6);
  std::mt19937 rng(11);
  const int n = 2000;
  for (int k = 0; k < n; ++k) {
    std::vector<unsigned char> b(rng() % 200);
    for (unsigned char& c : b) c = static_cast<unsigned char>(rng());
    flatrate::rotor_command_t d;
    EXPECT_NE(v.decode(b.data(), b.size(), &d), Rejection::kAccepted);
  }
  EXPECT_EQ(v.counters().total(), static_cast<std::uint64_t>(n));
  flatrate::imu_t d;
  EXPECT_EQ(v.decode(nullptr, 0, &d), Rejection::kTruncated);
}

}  // namespace

namespace {

// Found by fuzz_lcm: a status text with a NUL inside, or without its terminating NUL, was
// accepted (and re-encoded shorter: the encoder stops at the first NUL).
TEST(LcmMessages, StatusTextWithANulInsideOrWithoutItsTerminatorIsRejected) {
  MessageValidator v(6);
  flatrate::autopilot_status_t s;
  s.utime = 1;
  s.seq = 1;
  s.mode = 1;
  s.flags = 0;
  s.rejected_messages = 0;
  s.text = "abcd";
  auto b = encode(s);
  flatrate::autopilot_status_t d;
  ASSERT_EQ(v.decode(b.data(), b.size(), &d), Rejection::kAccepted);
  auto inside = b;
  inside[inside.size() - 3] = 0;  // "ab\0d"
  EXPECT_EQ(v.decode(inside.data(), inside.size(), &d), Rejection::kOutOfDomain);
  auto unterminated = b;
  unterminated.back() = 'x';
  EXPECT_EQ(v.decode(unterminated.data(), unterminated.size(), &d), Rejection::kMalformed);
}

}  // namespace
