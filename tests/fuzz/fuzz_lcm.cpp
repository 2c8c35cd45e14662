// Fuzz target: the LCM bridge's decoders and their validation (plant/include/flatrate/plant/
// lcm_messages.hpp). The first byte picks the message type and the vehicle's rotor count, the
// rest is the payload. Properties: no crash, no sanitizer report, no huge allocation (counts
// are checked before decoding); an accepted message has the vehicle's rotor count, only finite
// doubles, and encodes back to exactly the input bytes; every outcome is counted once.
#include <cmath>
#include <cstdint>
#include <vector>

#include "flatrate/plant/lcm_messages.hpp"
#include "fuzz_util.hpp"

namespace {

using flatrate::bridge::MessageValidator;
using flatrate::bridge::Rejection;

bool finite(const std::vector<double>& v) {
  for (double x : v)
    if (!std::isfinite(x)) return false;
  return true;
}

template <class Msg, class Check>
void run(MessageValidator& v, const std::uint8_t* p, std::size_t n, Check check) {
  Msg m;
  const Rejection r = v.decode(p, n, &m);
  FLATRATE_FUZZ_CHECK(v.counters().accepted + v.counters().total() == 1);
  if (r != Rejection::kAccepted) return;
  check(m);
  std::vector<std::uint8_t> again(static_cast<std::size_t>(m.getEncodedSize()));
  FLATRATE_FUZZ_CHECK(again.size() == n);
  FLATRATE_FUZZ_CHECK(m.encode(again.data(), 0, static_cast<int>(again.size())) == static_cast<int>(n));
  FLATRATE_FUZZ_CHECK(std::equal(again.begin(), again.end(), p));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const int type = data[0] & 7;
  const int rotors = (data[0] >> 3) & 15;  // 0: any 1..16
  MessageValidator v(rotors);
  const std::uint8_t* p = data + 1;
  const std::size_t n = size - 1;
  auto rotor_ok = [rotors](int k, const std::vector<double>& s) {
    FLATRATE_FUZZ_CHECK(k >= 1 && k <= 16 && (rotors == 0 || k == rotors));
    FLATRATE_FUZZ_CHECK(static_cast<int>(s.size()) == k && finite(s));
    for (double x : s) FLATRATE_FUZZ_CHECK(x >= 0.0);
  };
  switch (type) {
    case 0: run<flatrate::imu_t>(v, p, n, [](const flatrate::imu_t& m) {
        for (int i = 0; i < 3; ++i) FLATRATE_FUZZ_CHECK(std::isfinite(m.gyro[i]) && std::isfinite(m.accel[i]));
      });
      break;
    case 1: run<flatrate::pose_t>(v, p, n, [](const flatrate::pose_t& m) {
        FLATRATE_FUZZ_CHECK(m.sample_utime <= m.utime);
        double q2 = 0;
        for (double q : m.orientation) q2 += q * q;
        FLATRATE_FUZZ_CHECK(q2 > 0.25 && q2 < 4.0);
      });
      break;
    case 2: run<flatrate::rotor_speeds_t>(v, p, n, [&](const flatrate::rotor_speeds_t& m) { rotor_ok(m.num_rotors, m.speed); });
      break;
    case 3: run<flatrate::rotor_command_t>(v, p, n, [&](const flatrate::rotor_command_t& m) { rotor_ok(m.num_rotors, m.speed); });
      break;
    case 4: run<flatrate::state_t>(v, p, n, [](const flatrate::state_t& m) {
        for (int i = 0; i < 3; ++i) FLATRATE_FUZZ_CHECK(std::isfinite(m.wind[i]) && std::isfinite(m.position[i]));
      });
      break;
    case 5: run<flatrate::reference_t>(v, p, n, [](const flatrate::reference_t& m) {
        FLATRATE_FUZZ_CHECK(std::isfinite(m.yaw) && std::isfinite(m.yaw_rate));
      });
      break;
    case 6: run<flatrate::autopilot_status_t>(v, p, n, [](const flatrate::autopilot_status_t& m) {
        FLATRATE_FUZZ_CHECK(m.text.size() < static_cast<std::size_t>(flatrate::bridge::kMaxStringBytes));
        FLATRATE_FUZZ_CHECK(m.rejected_messages >= 0);
      });
      break;
    default: run<flatrate::waypoints_t>(v, p, n, [](const flatrate::waypoints_t& m) {
        FLATRATE_FUZZ_CHECK(m.num >= 1 && m.num <= flatrate::bridge::kMaxWaypoints);
        FLATRATE_FUZZ_CHECK(static_cast<int>(m.position.size()) == m.num);
        for (const std::vector<double>& w : m.position) FLATRATE_FUZZ_CHECK(w.size() == 3 && finite(w));
        FLATRATE_FUZZ_CHECK(m.max_velocity > 0 && m.max_acceleration > 0 && m.cost >= 1 && m.cost <= 4);
      });
      break;
  }
  return 0;
}
