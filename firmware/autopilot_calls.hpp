// flatrate firmware replay — every call into flatrate::Autopilot, behind plain entry points
// (autopilot_calls.cpp). The hot ones (on_imu, on_pose, on_rotor_speeds, tick) are extern "C"
// and never inlined, so that the linked program has one symbol per call for the cost counter
// and for the static checks (scripts/firmware-static-check walks the call graph from them).
//
// The onboard clock is integer microseconds (std::int64_t) in the replay; ApiTime is what the
// Autopilot's API takes and api_time() converts, in the caller, outside the entry points.
#pragma once

#include <cstdint>

namespace fw {

/// What the replay keeps of a tick.
struct TickResult {
  float n[6];                 // rotor speed commands [rad/s]
  int status;                 // flatrate::Status
  int mode;                   // flatrate::AutopilotMode
  std::uint32_t saturated;    // AxisBit
  std::uint32_t failure_mask;
  std::uint32_t autopilot_flags;
};

/// Vehicle description for configure (FireFly: the library's make_firefly<float>()).
struct VehicleRecord;

}  // namespace fw

#include "api_time.hpp"

extern "C" {
// 6 rotors (FireFly)
int fw_configure6(int pose_latency_us);  // 0: the EKF's default latency handling
int fw_hold6(const float p_W[3], float yaw);
int fw_follow6(const void* trajectory, float duration, fw::ApiTime t_start);
int fw_on_imu6(fw::ApiTime t, const float w_B[3], const float f_B[3]);
int fw_on_pose6(fw::ApiTime t_sample, const float p_W[3], const float q_WB[4]);
int fw_on_rotor_speeds6(fw::ApiTime t, const float* n, int num);
void fw_tick6(fw::ApiTime t, fw::TickResult* out);
// 4 rotors (quadrotor_x.urdf)
int fw_configure4(int pose_latency_us);
int fw_hold4(const float p_W[3], float yaw);
int fw_follow4(const void* trajectory, float duration, fw::ApiTime t_start);
int fw_on_imu4(fw::ApiTime t, const float w_B[3], const float f_B[3]);
int fw_on_pose4(fw::ApiTime t_sample, const float p_W[3], const float q_WB[4]);
int fw_on_rotor_speeds4(fw::ApiTime t, const float* n, int num);
void fw_tick4(fw::ApiTime t, fw::TickResult* out);
// Both autopilots live in one static buffer (a flight controller flies one vehicle; the replay
// flies them one after the other): its size, and the sizes of the two types.
unsigned fw_autopilot_storage_bytes();
unsigned fw_sizeof_autopilot6();
unsigned fw_sizeof_autopilot4();
/// Sizes of the parts of Autopilot<float, 6>: 0 the EKF, 1 the allocator, 2 the options, 3 the
/// geometry, 4 a tick's Output, 5 the replay's fixed-size trajectory (8 segments, order 11).
unsigned fw_sizeof_part(int part);
}
