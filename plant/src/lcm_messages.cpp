// flatrate — decoding and validation of the LCM bridge's messages (lcm_messages.hpp).
#include "flatrate/plant/lcm_messages.hpp"

#include <cmath>
#include <cstring>
#include <string>

namespace flatrate {
namespace bridge {

namespace {

// LCM's wire format is big-endian: an 8-byte fingerprint, then the fields in order.
constexpr std::size_t kHashBytes = 8;

std::int64_t read_be(const unsigned char* p, int bytes) {
  std::uint64_t v = 0;
  for (int i = 0; i < bytes; ++i) v = (v << 8) | p[i];
  if (bytes < 8 && (v >> (8 * bytes - 1)) != 0u) v |= ~std::uint64_t(0) << (8 * bytes);  // sign-extend
  return static_cast<std::int64_t>(v);
}

bool finite_all(const double* x, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isfinite(x[i])) return false;
  return true;
}
template <std::size_t N>
bool finite_all(const double (&x)[N]) {
  return finite_all(x, N);
}
bool finite_all(const std::vector<double>& x) { return finite_all(x.data(), x.size()); }

bool quaternion_ok(const double (&q)[4]) {
  const double n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
  return n2 > 0.25 && n2 < 4.0;  // |q| in (0.5, 2): a rotation, renormalized by the user
}

bool speeds_ok(const std::vector<double>& n) {
  for (double x : n)
    if (!(x >= 0.0)) return false;
  return true;
}

// Per type: where a count sits (checked before the generated decoder resizes anything),
// which fields must be finite and what their domain is. Offsets count from the start of the
// payload (fingerprint included).
struct CountField {
  std::size_t offset = 0;
  int bytes = 0;  // 0: no count field
  std::int64_t lo = 0, hi = 0;
  const char* what = "";
};

CountField count_field(const imu_t*, int) { return {}; }
CountField count_field(const pose_t*, int) { return {}; }
CountField count_field(const state_t*, int) { return {}; }
CountField count_field(const reference_t*, int) { return {}; }
// num_rotors: the vehicle's count, or 1..kMaxRotors when the validator was given none.
CountField rotor_count(std::size_t offset, int n) {
  return {offset, 1, n > 0 ? n : 1, n > 0 ? n : 16, "num_rotors"};
}
CountField count_field(const rotor_speeds_t*, int n) { return rotor_count(kHashBytes + 16, n); }
CountField count_field(const rotor_command_t*, int n) { return rotor_count(kHashBytes + 24, n); }
CountField count_field(const waypoints_t*, int) { return {kHashBytes + 16, 4, 1, kMaxWaypoints, "num"}; }
CountField count_field(const autopilot_status_t*, int) {
  return {kHashBytes + 16 + 1 + 4 + 4, 4, 1, kMaxStringBytes, "text length"};
}

bool finite_fields(const imu_t& m) { return finite_all(m.gyro) && finite_all(m.accel); }
bool finite_fields(const pose_t& m) { return finite_all(m.position) && finite_all(m.orientation); }
bool finite_fields(const rotor_speeds_t& m) { return finite_all(m.speed); }
bool finite_fields(const rotor_command_t& m) { return finite_all(m.speed); }
bool finite_fields(const state_t& m) {
  return finite_all(m.position) && finite_all(m.velocity) && finite_all(m.orientation) &&
         finite_all(m.angular_velocity) && finite_all(m.acceleration) && finite_all(m.wind);
}
bool finite_fields(const reference_t& m) {
  return finite_all(m.position) && finite_all(m.velocity) && finite_all(m.acceleration) && finite_all(m.jerk) &&
         std::isfinite(m.yaw) && std::isfinite(m.yaw_rate);
}
bool finite_fields(const autopilot_status_t&) { return true; }
bool finite_fields(const waypoints_t& m) {
  for (const std::vector<double>& p : m.position)
    if (!finite_all(p)) return false;
  return std::isfinite(m.max_velocity) && std::isfinite(m.max_acceleration);
}

bool in_domain(const imu_t& m) { return m.utime >= 0; }
bool in_domain(const pose_t& m) {
  return m.utime >= 0 && m.sample_utime >= 0 && m.sample_utime <= m.utime && quaternion_ok(m.orientation);
}
bool in_domain(const rotor_speeds_t& m) { return m.utime >= 0 && speeds_ok(m.speed); }
bool in_domain(const rotor_command_t& m) { return m.utime >= 0 && m.answers_utime >= 0 && speeds_ok(m.speed); }
bool in_domain(const state_t& m) { return m.utime >= 0 && quaternion_ok(m.orientation); }
bool in_domain(const reference_t& m) { return m.utime >= 0; }
// The text: no NUL inside (a C reader, and the encoder, would cut it there).
bool in_domain(const autopilot_status_t& m) {
  return m.utime >= 0 && m.rejected_messages >= 0 && m.text.find('\0') == std::string::npos;
}

// Raw checks the decoder leaves out: a string's terminating NUL (the text is the last field of
// autopilot_status_t, so its terminator is the last byte).
bool raw_ok(const void*, const unsigned char*, std::size_t) { return true; }
bool raw_ok(const autopilot_status_t*, const unsigned char* p, std::size_t n) { return n > 0 && p[n - 1] == 0; }
bool in_domain(const waypoints_t& m) {
  return m.max_velocity > 0.0 && m.max_acceleration > 0.0 && m.cost >= 1 && m.cost <= 4 && m.start_utime >= 0;
}

const char* type_name(const imu_t*) { return "imu_t"; }
const char* type_name(const pose_t*) { return "pose_t"; }
const char* type_name(const rotor_speeds_t*) { return "rotor_speeds_t"; }
const char* type_name(const rotor_command_t*) { return "rotor_command_t"; }
const char* type_name(const state_t*) { return "state_t"; }
const char* type_name(const reference_t*) { return "reference_t"; }
const char* type_name(const autopilot_status_t*) { return "autopilot_status_t"; }
const char* type_name(const waypoints_t*) { return "waypoints_t"; }

}  // namespace

const char* rejection_name(Rejection r) {
  switch (r) {
    case Rejection::kAccepted: return "accepted";
    case Rejection::kTruncated: return "truncated";
    case Rejection::kMalformed: return "malformed (bytes after the fields)";
    case Rejection::kFingerprint: return "wrong fingerprint (another type or version, or garbage)";
    case Rejection::kCount: return "count out of range";
    case Rejection::kNonFinite: return "NaN or infinity in a field";
    case Rejection::kOutOfDomain: return "value out of its domain";
    case Rejection::kNumReasons: break;
  }
  return "unknown";
}

Rejection MessageValidator::count(Rejection r, const char* type) {
  if (r == Rejection::kAccepted) {
    ++counters_.accepted;
  } else {
    ++counters_.by_reason[static_cast<int>(r)];
    message_.set("%s: %s", type, rejection_name(r));
  }
  return r;
}

template <class Msg>
Rejection MessageValidator::decode_checked(const void* data, std::size_t size, Msg* out) {
  const char* type = type_name(out);
  const unsigned char* p = static_cast<const unsigned char*>(data);
  if (data == nullptr || size < kHashBytes) return count(Rejection::kTruncated, type);
  if (size > 1u << 24) return count(Rejection::kMalformed, type);  // far beyond any message
  if (read_be(p, 8) != Msg::getHash()) return count(Rejection::kFingerprint, type);
  const CountField c = count_field(out, num_rotors_);
  if (c.bytes > 0) {
    if (size < c.offset + static_cast<std::size_t>(c.bytes)) return count(Rejection::kTruncated, type);
    const std::int64_t v = read_be(p + c.offset, c.bytes);
    if (v < c.lo || v > c.hi) {
      const Rejection r = count(Rejection::kCount, type);
      message_.set("%s: %s = %lld, expected %lld..%lld", type, c.what, static_cast<long long>(v),
                   static_cast<long long>(c.lo), static_cast<long long>(c.hi));
      return r;
    }
  }
  const int used = out->decode(data, 0, static_cast<int>(size));
  if (used < 0) return count(Rejection::kTruncated, type);
  if (static_cast<std::size_t>(used) != size) return count(Rejection::kMalformed, type);
  if (!raw_ok(out, p, size)) return count(Rejection::kMalformed, type);
  if (!finite_fields(*out)) return count(Rejection::kNonFinite, type);
  if (!in_domain(*out)) return count(Rejection::kOutOfDomain, type);
  return count(Rejection::kAccepted, type);
}

Rejection MessageValidator::decode(const void* d, std::size_t n, imu_t* o) { return decode_checked(d, n, o); }
Rejection MessageValidator::decode(const void* d, std::size_t n, pose_t* o) { return decode_checked(d, n, o); }
Rejection MessageValidator::decode(const void* d, std::size_t n, rotor_speeds_t* o) { return decode_checked(d, n, o); }
Rejection MessageValidator::decode(const void* d, std::size_t n, rotor_command_t* o) { return decode_checked(d, n, o); }
Rejection MessageValidator::decode(const void* d, std::size_t n, state_t* o) { return decode_checked(d, n, o); }
Rejection MessageValidator::decode(const void* d, std::size_t n, reference_t* o) { return decode_checked(d, n, o); }
Rejection MessageValidator::decode(const void* d, std::size_t n, autopilot_status_t* o) {
  return decode_checked(d, n, o);
}
Rejection MessageValidator::decode(const void* d, std::size_t n, waypoints_t* o) { return decode_checked(d, n, o); }

}  // namespace bridge
}  // namespace flatrate
