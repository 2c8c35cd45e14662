// Fuzz target: the Autopilot's C events (flatrate.h, "Autopilot"): a fresh autopilot per
// input (the first byte picks its outer loop), then a sequence of up to 400 IMU, pose,
// position and rotor-speed events, follow, hold, failure masks, initialize and ticks, at any
// values and times. Properties: no crash, no sanitizer report; every status is a known one
// and a non-zero status has a message; whenever a tick's output is written (also on a
// negative status) it names the status, 6 rotors and a known mode, and its command is finite
// with rotor speeds in [0, n_max]. (It was the fourth entry point of fuzz_c_api.cpp: an old
// c_api input starting with a byte b, b % 4 == 3, is this target's input without that byte.)
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>

#include "flatrate/flatrate.h"
#include "fuzz_c_util.hpp"

namespace {

using flatrate::fuzz::Bytes;
using flatrate::fuzz::check_status;
using flatrate::fuzz::size_for;
using flatrate::fuzz::vehicle;

// A trajectory for follow(): planned once, 1 m along x at 1 m height.
flatrate_trajectory* line() {
  static flatrate_trajectory* t = [] {
    const double w[6] = {0, 0, 1, 1, 0, 1};
    flatrate_plan_options o;
    flatrate_plan_options_init(&o);
    o.max_velocity = 1.0;
    o.max_acceleration = 1.0;
    flatrate_trajectory* p = nullptr;
    const int rc = flatrate_trajectory_plan(w, 2, 3, &o, &p);
    if (rc < 0) std::fprintf(stderr, "fuzz_autopilot: planning the line failed: %s\n", flatrate_last_error());
    FLATRATE_FUZZ_CHECK(rc >= 0);
    return p;
  }();
  return t;
}

void vec(Bytes& in, double* v, int n, const double* around) {
  for (int i = 0; i < n; ++i) v[i] = (around ? around[i] : 0.0) + in.number() / 64.0;
}

// A fresh Autopilot per input (inputs stay independent), then up to 400 events. Time mostly
// moves forward by 0-15 ms; sometimes it is any number (backwards, repeated, NaN).
void fuzz_autopilot(Bytes& in) {
  flatrate_autopilot_options o;
  flatrate_autopilot_options_init(&o);
  o.outer_loop = in.byte() % 4;  // FLATRATE_OUTER_LOOP_*: inversion, SE(3), cascade, INDI
  flatrate_autopilot* ap = nullptr;
  FLATRATE_FUZZ_CHECK(flatrate_autopilot_create(vehicle(), &o, &ap) == FLATRATE_OK);
  static const double kHoverF[3] = {0, 0, 9.81}, kUp[3] = {0, 0, 1}, kLevel[4] = {1, 0, 0, 0};
  static const double kHoverN[6] = {550, 550, 550, 550, 550, 550};
  double t = 0;
  for (int e = 0; e < 400 && in.left() > 0; ++e) {
    const std::uint8_t k = in.byte();
    const std::uint8_t dt = in.byte();
    t = (dt == 255) ? in.number() : t + 1e-3 * (dt % 16);
    double a[4], b[4], n[FLATRATE_MAX_ROTORS];  // room for any count the ABI may read
    switch (k % 9) {
      case 0: vec(in, a, 3, nullptr); vec(in, b, 3, kHoverF); check_status(flatrate_autopilot_imu(ap, t, a, b)); break;
      case 1: vec(in, a, 3, kUp); vec(in, b, 4, kLevel); check_status(flatrate_autopilot_pose(ap, t, a, b)); break;
      case 2: vec(in, a, 3, kUp); check_status(flatrate_autopilot_position(ap, t, a)); break;
      case 3: {
        for (int i = 0; i < FLATRATE_MAX_ROTORS; ++i) n[i] = kHoverN[i % 6] + 8 * in.number();
        const int64_t count = (in.byte() < 240) ? 6 : in.raw<int64_t>();
        check_status(flatrate_autopilot_rotor_speeds(ap, t, (in.byte() == 255) ? nullptr : n, count));
        break;
      }
      case 4: vec(in, a, 3, kUp); check_status(flatrate_autopilot_hold(ap, a, in.number())); break;
      case 5: check_status(flatrate_autopilot_follow(ap, line(), t + in.number())); break;
      case 6: {
        const uint32_t mask = (in.byte() < 200) ? (in.byte() & 0x3F) : in.raw<uint32_t>();
        check_status(flatrate_autopilot_set_failure_mask(ap, mask));
        break;
      }
      case 7: vec(in, a, 3, kUp); vec(in, b, 4, kLevel); check_status(flatrate_autopilot_initialize(ap, t, a, b, nullptr)); break;
      default: {
        flatrate_autopilot_output out;
        std::memset(&out, 0xff, sizeof out);
        out.struct_size = size_for(in, sizeof out);
        const int rc = flatrate_autopilot_tick(ap, t, &out);
        check_status(rc);
        if (out.struct_size == sizeof out) {  // written, also on a negative status
          FLATRATE_FUZZ_CHECK(out.status == rc && out.num_rotors == 6);
          FLATRATE_FUZZ_CHECK(out.mode >= FLATRATE_MODE_WAITING && out.mode <= FLATRATE_MODE_ROTOR_FAILURE);
          FLATRATE_FUZZ_CHECK(std::isfinite(out.thrust) && std::memchr(out.reason, 0, sizeof out.reason) != nullptr);
          for (int i = 0; i < 3; ++i) FLATRATE_FUZZ_CHECK(std::isfinite(out.w_B[i]));
          for (int i = 0; i < 6; ++i)
            FLATRATE_FUZZ_CHECK(std::isfinite(out.n[i]) && out.n[i] >= 0 && out.n[i] <= 838 * (1 + 1e-9));
        }
      }
    }
  }
  FLATRATE_FUZZ_CHECK(flatrate_autopilot_destroy(ap) == FLATRATE_OK);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Bytes in(data, size);
  fuzz_autopilot(in);
  return 0;
}
