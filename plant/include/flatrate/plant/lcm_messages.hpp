// flatrate — decoding and validation of the LCM bridge's messages (issue 10, DESIGN.md 4.7,
// docs/lcm.md), in one place: every message a flatrate process receives goes through
// MessageValidator::decode before any field is used. A message is rejected, and counted by
// reason, when
//   - it is shorter than its fields (truncated), or has bytes after them, or a string without
//     its terminating NUL (malformed);
//   - its fingerprint is not the type's (another type, another version of it, garbage);
//   - a count is out of range (num_rotors not the vehicle's, waypoints not in 1..64, a
//     string longer than 4 KiB) -- checked before the generated decoder sees it, so a
//     negative or huge count never reaches a resize();
//   - any double is NaN or infinite;
//   - a value is out of its domain (a zero quaternion, negative rotor speeds, planner limits
//     not positive, cost not 1..4, a negative time, a NUL inside a string).
// Header of the generated types (lcm-gen, plant/lcm/*.lcm); needs lcm/lcm_coretypes.h only.
#pragma once

#include <cstddef>
#include <cstdint>

#include "flatrate/autopilot_status_t.hpp"
#include "flatrate/imu_t.hpp"
#include "flatrate/pose_t.hpp"
#include "flatrate/reference_t.hpp"
#include "flatrate/rotor_command_t.hpp"
#include "flatrate/rotor_speeds_t.hpp"
#include "flatrate/state_t.hpp"
#include "flatrate/status.hpp"
#include "flatrate/waypoints_t.hpp"

namespace flatrate {
namespace bridge {

/// Why a message was rejected (kAccepted: it was not).
enum class Rejection : int {
  kAccepted = 0,
  kTruncated,     ///< shorter than its fields
  kMalformed,     ///< bytes after the fields
  kFingerprint,   ///< not this type (or another version of it)
  kCount,         ///< num_rotors not the vehicle's, num or a string length out of range
  kNonFinite,     ///< a NaN or an infinity in a double field
  kOutOfDomain,   ///< a value outside its domain (see the file comment)
  kNumReasons,
};

/// Short static name of a rejection reason ("truncated", ...).
const char* rejection_name(Rejection r);

/// Largest number of waypoints a waypoints_t may carry.
constexpr int kMaxWaypoints = 64;
/// Largest string (status text) a message may carry, with its NUL [bytes].
constexpr int kMaxStringBytes = 4096;

/// Counts of rejected messages.
struct RejectionCounters {
  std::uint64_t by_reason[static_cast<int>(Rejection::kNumReasons)] = {};
  std::uint64_t accepted = 0;
  /// All rejected messages.
  std::uint64_t total() const {
    std::uint64_t s = 0;
    for (int i = 1; i < static_cast<int>(Rejection::kNumReasons); ++i) s += by_reason[i];
    return s;
  }
};

/// Decodes raw LCM payloads into the generated types, validates them and counts the
/// outcome. num_rotors: the vehicle's rotor count (1..16) that rotor messages must carry.
class MessageValidator {
 public:
  explicit MessageValidator(int num_rotors = 0) : num_rotors_(num_rotors) {}

  /// Decode `size` bytes at `data` into *out. kAccepted: *out holds a valid message; any
  /// other value: *out is unspecified, the rejection is counted and message() says why.
  Rejection decode(const void* data, std::size_t size, imu_t* out);
  Rejection decode(const void* data, std::size_t size, pose_t* out);
  Rejection decode(const void* data, std::size_t size, rotor_speeds_t* out);
  Rejection decode(const void* data, std::size_t size, rotor_command_t* out);
  Rejection decode(const void* data, std::size_t size, state_t* out);
  Rejection decode(const void* data, std::size_t size, reference_t* out);
  Rejection decode(const void* data, std::size_t size, autopilot_status_t* out);
  Rejection decode(const void* data, std::size_t size, waypoints_t* out);

  const RejectionCounters& counters() const { return counters_; }
  /// The last rejection, in words ("pose_t: NaN or infinity in a field").
  const char* message() const { return message_.c_str(); }
  int num_rotors() const { return num_rotors_; }

 private:
  template <class Msg>
  Rejection decode_checked(const void* data, std::size_t size, Msg* out);
  Rejection count(Rejection r, const char* type);

  int num_rotors_;
  RejectionCounters counters_;
  Message message_;
};

}  // namespace bridge
}  // namespace flatrate
