// flatrate — time on the onboard clock: integer microseconds (issue 23).
//
// A flight controller counts time in integer ticks. A float offset in seconds loses its 1 ms
// resolution after about 1e4 s of uptime (float has 24 bits of mantissa), and a double is a
// software library call on a Cortex-M4F. So the onboard stack (Autopilot, PoseEkf) keeps
// every time stamp as a signed 64-bit count of microseconds: exact differences, and only
// integer operations in the hot path. Durations handed to the
// filters are the difference of two stamps converted once to the Scalar type (diff_seconds).
//
// Host code that thinks in seconds converts at the boundary with Time::from_seconds (which
// rounds to the nearest microsecond and uses double: keep it out of firmware hot paths). The
// integer stamps themselves are the caller's: the Autopilot and the EKF take differences of
// them, so a firmware clock should stay within +-1e17 us (kMaxSeconds) as from_seconds does.
#pragma once

#include <cstdint>
#include <type_traits>

#include "flatrate/finite.hpp"

namespace flatrate {

/// A time stamp or a duration on the onboard clock, in integer microseconds.
struct Time {
  std::int64_t us = 0;  ///< microseconds

  constexpr Time() = default;
  constexpr explicit Time(std::int64_t microseconds) : us(microseconds) {}

  /// Largest magnitude from_seconds accepts [s] (about 3 000 years: an LCM utime since 1970 is
  /// 1.8e9 s; beyond it, or NaN, it fails). Stamps within it are at most 2e17 us apart, so every
  /// difference the onboard code forms stays far from int64 overflow (9.2e18).
  static constexpr double kMaxSeconds = 1e11;

  /// From seconds, rounded to the nearest microsecond. False (and *out unchanged) for a
  /// non-finite value or one beyond kMaxSeconds. Host helper: uses double arithmetic.
  static bool from_seconds(double seconds, Time* out) {
    if (!(is_finite(seconds) && seconds <= kMaxSeconds && seconds >= -kMaxSeconds)) return false;
    const double x = seconds * 1e6;
    out->us = static_cast<std::int64_t>(x < 0 ? x - 0.5 : x + 0.5);
    return true;
  }
  /// In seconds (host helper: double).
  constexpr double seconds() const { return static_cast<double>(us) * 1e-6; }

  friend constexpr bool operator<(Time a, Time b) { return a.us < b.us; }
  friend constexpr bool operator>(Time a, Time b) { return a.us > b.us; }
  friend constexpr bool operator<=(Time a, Time b) { return a.us <= b.us; }
  friend constexpr bool operator>=(Time a, Time b) { return a.us >= b.us; }
  friend constexpr bool operator==(Time a, Time b) { return a.us == b.us; }
  friend constexpr bool operator!=(Time a, Time b) { return a.us != b.us; }
  friend constexpr Time operator+(Time a, Time b) { return Time(a.us + b.us); }
  friend constexpr Time operator-(Time a, Time b) { return Time(a.us - b.us); }
};

/// Microseconds as a Time (reads better at call sites: micros(1000)).
constexpr Time micros(std::int64_t us) { return Time(us); }

/// (a - b) in seconds as Scalar, computed from the integer difference. The difference is
/// clamped to +-2^31 - 1 us (about 35 minutes) before the conversion, so that a float build
/// converts a 32-bit integer (one instruction on an FPU) rather than a 64-bit one; callers
/// use it for short intervals (sample periods, ages) and check longer spans in integers.
template <class Scalar>
inline Scalar diff_seconds(Time a, Time b) {
  std::int64_t d = a.us - b.us;
  constexpr std::int64_t kMax = 2147483647;
  if (d > kMax) d = kMax;
  if (d < -kMax) d = -kMax;
  return static_cast<Scalar>(static_cast<std::int32_t>(d)) / Scalar(1000000);
}

namespace detail {

/// static_cast<float>(v), rounded to nearest even as that conversion is, with 32-bit integer
/// conversions only: a value within int32 converts in one FPU instruction; a larger one is
/// reduced to its top 24 bits (rounded, with the bits shifted out as sticky) times a power of
/// two. On a Cortex-M4F the 64-bit conversion is libgcc's __aeabi_l2f, which brings its whole
/// software single-precision module (1.3 KB of code) into the program.
inline float int64_to_float(std::int64_t v) {
  if (v >= -2147483647 - 1 && v <= 2147483647) return static_cast<float>(static_cast<std::int32_t>(v));
  const bool negative = v < 0;
  std::uint64_t m = negative ? 0ull - static_cast<std::uint64_t>(v) : static_cast<std::uint64_t>(v);
  int shift = 0;
  bool sticky = false;
  while (m >= (1ull << 25)) {
    sticky = sticky || (m & 1u) != 0u;
    m >>= 1;
    ++shift;
  }
  // m in [2^24, 2^25): drop one more bit, rounding to nearest, ties to even
  const bool half = (m & 1u) != 0u;
  m >>= 1;
  ++shift;
  if (half && (sticky || (m & 1u) != 0u)) ++m;  // m <= 2^24: exact in float
  float scale = 1.0f;
  for (int i = 0; i < shift; ++i) scale *= 2.0f;  // exact (shift <= 40)
  const float r = static_cast<float>(static_cast<std::int32_t>(m)) * scale;
  return negative ? -r : r;
}

}  // namespace detail

/// (a - b) in seconds as Scalar for spans longer than diff_seconds covers (a trajectory's
/// time since its start): a 64-bit conversion (in float without a software helper:
/// detail::int64_to_float; no double-precision arithmetic).
template <class Scalar>
inline Scalar span_seconds(Time a, Time b) {
  const std::int64_t d = a.us - b.us;
  if constexpr (std::is_same<Scalar, float>::value) {
    return detail::int64_to_float(d) / Scalar(1000000);
  } else {
    return static_cast<Scalar>(d) / Scalar(1000000);
  }
}

}  // namespace flatrate
