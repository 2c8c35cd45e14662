// flatrate — what the core needs of floating point, in one place: IEEE 754 NaN and
// infinity semantics, and a finiteness test no optimization flag can fold away.
//
// Every guard of the core against bad input (a NaN waypoint, an infinite state) relies
// on NaN and Inf behaving as IEEE 754 says: std::isfinite, Eigen's allFinite, NaN
// comparisons being false. -ffinite-math-only (part of -ffast-math, which autopilot
// builds often use) lets the compiler assume there is no NaN or Inf and delete those
// guards, so that bad input passes silently. Every core header includes this one and
// refuses to compile in that mode; the rest of -ffast-math is fine (compile with
// `-ffast-math -fno-finite-math-only`). flatrate::is_finite tests the bit pattern, so it
// holds under any flag.
#pragma once

#include <cstdint>
#include <cstring>

#if defined(__FINITE_MATH_ONLY__) && __FINITE_MATH_ONLY__
#error "flatrate: -ffinite-math-only (part of -ffast-math) would delete the library's NaN/Inf guards, so bad input would pass silently; add -fno-finite-math-only after -ffast-math (see flatrate/finite.hpp)"
#endif

namespace flatrate {

/// True when x is neither NaN nor +-inf: its IEEE 754 binary64 exponent is not all ones.
/// A bit test, so no compiler flag (-ffast-math) can fold it away; no library call.
inline bool is_finite(double x) noexcept {
  static_assert(sizeof(double) == 8, "IEEE 754 binary64 double");
  std::uint64_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  return (bits & 0x7FF0000000000000ull) != 0x7FF0000000000000ull;
}

/// The same for IEEE 754 binary32 float.
inline bool is_finite(float x) noexcept {
  static_assert(sizeof(float) == 4, "IEEE 754 binary32 float");
  std::uint32_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  return (bits & 0x7F800000u) != 0x7F800000u;
}

/// Other scalar types (long double, ceres::Jet: its value part): x - x is 0 exactly when
/// x is finite (NaN for NaN and +-inf).
template <class Scalar>
inline bool is_finite(const Scalar& x) {
  return (x - x) == Scalar(0);
}

}  // namespace flatrate
