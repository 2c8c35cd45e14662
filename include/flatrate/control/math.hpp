// flatrate — the few elementary functions the control path uses, in one place.
//
// DESIGN.md section 3 promises exactly one transcendental call per control step (the
// atan2 of the yaw error). Every transcendental function the control, allocation and
// baseline code calls goes through this shim, so that a test build can count the calls:
// define FLATRATE_TRANSCENDENTAL_HOOK() before including any flatrate header (the tests
// increment a counter in it). sqrt is not counted: it is a single instruction on every
// FPU the library targets. The tests also wrap the libm symbols at link time, so a call
// that bypasses this shim is caught as well.
#pragma once

#include <cmath>
#include <cstdint>

#include "flatrate/finite.hpp"

#ifndef FLATRATE_TRANSCENDENTAL_HOOK
/// Called once per transcendental function evaluation; empty unless a test defines it.
#define FLATRATE_TRANSCENDENTAL_HOOK() ((void)0)
#endif

/// Asks the compiler to unroll the loop that follows over the rotors or the axes (a fixed
/// count at compile time, or a small run-time one): the loop overhead of the control step's
/// short loops was a tenth of the step at -O2, which does not unroll by itself.
#if defined(__clang__)
#define FLATRATE_UNROLL _Pragma("unroll 16")
#elif defined(__GNUC__)
#define FLATRATE_UNROLL _Pragma("GCC unroll 16")
#else
#define FLATRATE_UNROLL
#endif

namespace flatrate {
namespace math {

/// Four-quadrant arctangent of y / x [rad], in (-pi, pi]; atan2(0, 0) = 0.
template <class Scalar>
inline Scalar atan2(Scalar y, Scalar x) {
  FLATRATE_TRANSCENDENTAL_HOOK();
  using std::atan2;
  return atan2(y, x);
}

/// Sine [rad in]. Counted like every transcendental call.
template <class Scalar>
inline Scalar sin(Scalar x) {
  FLATRATE_TRANSCENDENTAL_HOOK();
  using std::sin;
  return sin(x);
}

/// Cosine [rad in]. Counted like every transcendental call.
template <class Scalar>
inline Scalar cos(Scalar x) {
  FLATRATE_TRANSCENDENTAL_HOOK();
  using std::cos;
  return cos(x);
}

/// Square root of max(x, 0): never NaN for a finite or +inf argument. Not counted.
template <class Scalar>
inline Scalar safe_sqrt(Scalar x) {
  using std::sqrt;
  return x > Scalar(0) ? sqrt(x) : Scalar(0);
}

/// x clamped to [lo, hi]; a NaN x gives lo (so a clamp is also a NaN guard).
template <class Scalar>
inline Scalar clamp(Scalar x, Scalar lo, Scalar hi) {
  return x > lo ? (x < hi ? x : hi) : lo;
}

/// True when x is finite (not NaN, not +-inf), without a library call (a bit test that
/// survives -ffast-math; flatrate/finite.hpp).
template <class Scalar>
inline bool finite(Scalar x) {
  return ::flatrate::is_finite(x);
}

constexpr double kPi = 3.14159265358979323846;

/// Angle wrapped into [-pi, pi] by arithmetic only (no fmod, no floor). Valid for
/// |x| < 1e15; larger or non-finite inputs give 0. The whole turns are removed in 32-bit
/// integer steps (at most 2^30 turns each, two steps cover 1e15 rad): a 64-bit conversion
/// would be a software helper on a 32-bit core (libgcc's __aeabi_f2lz goes through double).
template <class Scalar>
inline Scalar wrap_angle(Scalar x) {
  const Scalar two_pi = Scalar(2 * kPi);
  const Scalar pi = Scalar(kPi);
  if (!(x < Scalar(1e15) && x > Scalar(-1e15))) return Scalar(0);
  const Scalar max_turns = Scalar(1073741824);  // 2^30
  for (int pass = 0; pass < 3 && (x > pi || x < -pi); ++pass) {
    Scalar t = x / two_pi;  // truncated toward zero below
    if (t > max_turns) t = max_turns;
    if (t < -max_turns) t = -max_turns;
    const std::int32_t turns = static_cast<std::int32_t>(t);
    x -= static_cast<Scalar>(turns) * two_pi;
    if (x > pi) x -= two_pi;
    if (x < -pi) x += two_pi;
  }
  return x;
}

}  // namespace math
}  // namespace flatrate
