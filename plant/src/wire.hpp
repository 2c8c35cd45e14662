// flatrate — the conversions both transports share (transport.hpp): the plant's readings to
// the bridge's messages, the messages to the Autopilot's calls in one order, the autopilot's
// output to a command. Private to plant/src.
#pragma once

#include <cstdint>
#include <vector>

#include "flatrate/autopilot/autopilot.hpp"
#include "flatrate/plant/lcm_messages.hpp"
#include "flatrate/plant/multirotor_plant.hpp"
#include "flatrate/plant/transport.hpp"

namespace flatrate {
namespace plant {
namespace wire {

/// One tick's messages from the world.
struct SensorFrame {
  bool has_imu = false;
  flatrate::imu_t imu;
  bool has_pose = false;
  flatrate::pose_t pose;
  bool has_speeds = false;
  flatrate::rotor_speeds_t speeds;
  flatrate::state_t state;
};

/// The messages of one tick (seq: the sender's tick counter).
void make_frame(const StepOutput& out, std::int64_t seq, SensorFrame* frame);

/// The command message of an autopilot output answering `answered`.
void make_command(const AutopilotOutput<double>& out, const SensorDelivery& answered, std::int64_t seq,
                  flatrate::rotor_command_t* msg);
/// The reference message of an autopilot output.
void make_reference(const AutopilotOutput<double>& out, std::int64_t utime, std::int64_t seq,
                    flatrate::reference_t* msg);
/// A received command message as a RotorCommand.
RotorCommand to_command(const flatrate::rotor_command_t& msg);
/// A received waypoints message as a request.
WaypointRequest to_request(const flatrate::waypoints_t& msg);

/// The onboard side's delivery order: poses and rotor speeds wait for the next IMU sample;
/// on it: on_imu, then the poses, then the rotor speeds (the order of fly()).
class Deliverer {
 public:
  void add(const flatrate::pose_t& m) { poses_.push_back(m); }
  void add(const flatrate::rotor_speeds_t& m) { speeds_.push_back(m); }
  SensorDelivery deliver(AutopilotD& ap, const flatrate::imu_t& imu);

 private:
  std::vector<flatrate::pose_t> poses_;
  std::vector<flatrate::rotor_speeds_t> speeds_;
};

}  // namespace wire
}  // namespace plant
}  // namespace flatrate
