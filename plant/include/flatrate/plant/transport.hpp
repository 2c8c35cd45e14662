// flatrate — the transport between the world and the onboard stack (DESIGN.md 1 and 4.7,
// issue 10). Two implementations with one interface:
//   direct  both ends in one process, the messages handed over as values (flatrate-fly's
//           default);
//   LCM     the messages of plant/lcm/*.lcm (docs/lcm.md), over any LCM URL: memq:// inside
//           one process, udpm:// between processes (flatrate-sim, flatrate-autopilot).
// Both carry the same messages, converted by the same code (times as integer microseconds,
// as on the wire), and deliver them to the Autopilot in the same order (each tick: on_imu,
// then the poses and rotor speeds that came with it), so a flight is bit-identical over
// either. Every message received over LCM is validated first (lcm_messages.hpp).
//
// One tick, as fly() runs it:
//   world.send(step output) ─► onboard.receive(autopilot) ─► autopilot.tick(delivery.t)
//   ─► onboard.send(output, delivery) ─► world.receive(command) ─► the world's next step
// Lockstep (flatrate-sim --lockstep): the world waits for the command whose answers_utime
// is the IMU sample it sent, resending the tick's messages every resend period until it
// comes; the onboard side answers a resent IMU sample with its last command again.
// No LCM or Simbody header here.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "flatrate/autopilot/autopilot.hpp"
#include "flatrate/plant/multirotor_plant.hpp"
#include "flatrate/status.hpp"
#include "flatrate/trajectory/problem.hpp"

namespace flatrate {
namespace plant {

/// The default LCM URL of the bridge (multicast on the local machine only: ttl=0).
constexpr const char* kDefaultLcmUrl = "udpm://239.255.76.67:7667?ttl=0";

/// Seconds -> the wire's integer microseconds (rounded to nearest).
std::int64_t to_utime(double t);
/// The wire's microseconds -> seconds (the clock the onboard side runs on).
double from_utime(std::int64_t utime);

/// A rotor speed command as it crosses the transport.
struct RotorCommand {
  std::int64_t utime = -1;          ///< when it was computed [us]
  std::int64_t answers_utime = -1;  ///< the IMU sample it answers [us]
  int num_rotors = 0;
  std::array<double, kMaxRotors> n{};  ///< [rad/s]
};

/// What OnboardLink::receive handed to the autopilot.
struct SensorDelivery {
  bool imu = false;         ///< an IMU sample was delivered: tick at t
  std::int64_t utime = 0;   ///< its time [us]
  double t = 0.0;           ///< from_utime(utime) [s]
  bool pose_used = false;   ///< a pose was fused with it
};

/// Waypoints that arrived for the autopilot (waypoints_t).
struct WaypointRequest {
  std::vector<Eigen::Vector3d> waypoints;  ///< p_W [m], 1..64
  double max_velocity = 2.0;               ///< [m/s]
  double max_acceleration = 2.5;           ///< [m/s^2]
  trajectory::Cost cost = trajectory::Cost::kSnap;
  /// 0: plan from the estimate now; > 0: replan from the reference at this time [us] and hand
  /// over there (waypoints_t.start_utime, issue 25 part 5).
  std::int64_t start_utime = 0;
};

/// Message counts of one end (for the programs' summaries and the bench).
struct LinkCounters {
  std::uint64_t sent = 0;      ///< messages published
  std::uint64_t received = 0;  ///< messages received and accepted
  std::uint64_t rejected = 0;  ///< messages refused by the validator
  std::uint64_t resent = 0;    ///< lockstep: frames (world) or commands (onboard) sent again
};

/// The world's end: sends the sensors and the truth, receives rotor commands.
class WorldLink {
 public:
  virtual ~WorldLink() = default;
  /// Send one tick's sensor readings (those present) and its truth.
  virtual Error send(const StepOutput& out) = 0;
  /// Send the last tick's messages again (lockstep: the answer did not come).
  virtual Error resend() = 0;
  /// Wait up to timeout_s [s] (0: only what has arrived) for commands; true when one came
  /// (the newest in *cmd). Returns as soon as the command answering the last IMU sample
  /// sent has arrived.
  virtual bool receive(double timeout_s, RotorCommand* cmd) = 0;
  /// utime of the last IMU sample sent (-1: none yet).
  virtual std::int64_t last_imu_utime() const = 0;
  /// The reference the autopilot published for the IMU sample of `utime` (LCM: reference_t,
  /// for flatrate-sim's metrics, issue 24 part 6), if it has arrived (the last 8 are kept);
  /// false otherwise or when the transport carries none. Its follow_heading and snap are not on
  /// the wire (false, 0).
  virtual bool reference_for(std::int64_t utime, FlatReference<double>* ref) const {
    (void)utime;
    (void)ref;
    return false;
  }
  virtual const LinkCounters& counters() const = 0;
  /// The last rejection in words (empty: none).
  virtual std::string last_rejection() const = 0;
};

/// The onboard end: delivers sensors to the Autopilot, sends its output.
class OnboardLink {
 public:
  virtual ~OnboardLink() = default;
  /// Wait up to timeout_s [s] (0: only what has arrived) for the next IMU sample; deliver it
  /// to the autopilot (on_imu), then the poses and rotor speeds that arrived before it.
  virtual SensorDelivery receive(AutopilotD& autopilot, double timeout_s) = 0;
  /// Send the output of the tick that answered `answered`: the rotor command, and (LCM) the
  /// reference and, at 50 Hz or when they change, the status and mode.
  virtual Error send(const AutopilotOutput<double>& out, const SensorDelivery& answered) = 0;
  /// Say that no IMU sample has come for silence_s [s] (FLAG_SENSORS_LOST in the status).
  virtual Error report_sensors_lost(double silence_s) = 0;
  /// Waypoints that arrived since the last call (true: *request filled).
  virtual bool take_waypoints(WaypointRequest* request) = 0;
  /// A message the onboard side refused after the validator had passed it (waypoints the
  /// autopilot cannot fly): counted with the rejected messages, and `why` goes into the
  /// status text on the bus (a status at once, the note in those of the next second).
  virtual Error report_refused(const std::string& why) = 0;
  /// Messages refused so far (the validator's and the autopilot's): autopilot_status_t's
  /// rejected_messages.
  virtual std::uint64_t rejected(const AutopilotD& autopilot) const = 0;
  virtual const LinkCounters& counters() const = 0;
  virtual std::string last_rejection() const = 0;
};

/// Both ends of a transport in one process (flatrate-fly).
class Transport {
 public:
  virtual ~Transport() = default;
  virtual WorldLink& world() = 0;
  virtual OnboardLink& onboard() = 0;
};

/// The in-process direct transport: the messages handed over as values.
Error make_direct_transport(int num_rotors, std::unique_ptr<Transport>* out);

/// Both ends over one LCM instance at `url` (memq:// works inside one process), channels
/// prefixed with `prefix` ("" for FLATRATE_IMU, ...).
Error make_lcm_transport(const std::string& url, const std::string& prefix, int num_rotors,
                         std::unique_ptr<Transport>* out);
/// The world's end alone (flatrate-sim). kIoError when LCM cannot be opened at url.
Error make_lcm_world_link(const std::string& url, const std::string& prefix, int num_rotors,
                          std::unique_ptr<WorldLink>* out);
/// The onboard end alone (flatrate-autopilot).
Error make_lcm_onboard_link(const std::string& url, const std::string& prefix, int num_rotors,
                            std::unique_ptr<OnboardLink>* out);

/// "direct" or "lcm".
Error make_transport(const std::string& kind, const std::string& url, const std::string& prefix, int num_rotors,
                     std::unique_ptr<Transport>* out);

}  // namespace plant
}  // namespace flatrate
