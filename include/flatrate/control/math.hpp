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
#include <limits>
#include <type_traits>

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

/// A branch the control step almost never takes (a fault, an option off by default): laid out
/// off the straight path. Measured on the control step (bench/README.md), not sprinkled.
#if defined(__GNUC__)
#define FLATRATE_UNLIKELY(x) __builtin_expect(!!(x), 0)
#else
#define FLATRATE_UNLIKELY(x) (x)
#endif

namespace flatrate {
namespace math {

namespace detail {

// atan2 in plain IEEE arithmetic for float and double (no library call, no table search): the
// control step's one transcendental function, about 35 instructions where glibc's atan2 with
// its errno wrapper takes 137 (bench/README.md, "Controller step cost"). The same bits on every IEEE 754 target with the same contraction
// setting, so the M4F and the host agree without a portable libm.
//
// Reduction: z = min(|x|, |y|) / max(|x|, |y|) in [0, 1]; t = j / 8 the nearest of nine
// points (j = round(8 z), exact in binary), and
//   atan z = atan t + atan u,   u = (z - t) / (1 + z t),   |u| <= 1/16,
// so the Taylor series of atan u converges fast: the first term left out, u^17/17 (double) or
// u^7/7 (float), is below 2^-68 and 2^-26 of u. atan(j / 8) is tabled, rounded to nearest
// from a 50-digit value. Then atan2 = atan z, pi/2 - atan z (|y| > |x|), pi minus that
// (x < 0 or x = -0), with y's sign. Special values as C99 F.9.1.4: NaN in, NaN out; atan2(+-0,
// +0) = +-0, atan2(+-0, -0) = +-pi; infinities by their quadrant. Measured error against
// long double atan2l over 1.6 million arguments in four ranges: within 3 ulp, 2.7 at worst (a
// shallow angle between two tabled points; tests/control/math_atan2_test.cpp).
template <class Real>
struct AtanTable {
  static constexpr Real c[9] = {Real(0.0L),
                                Real(0.12435499454676143503L),
                                Real(0.24497866312686415417L),
                                Real(0.35877067027057222040L),
                                Real(0.46364760900080611621L),
                                Real(0.55859931534356243597L),
                                Real(0.64350110879328438680L),
                                Real(0.71882999962162450542L),
                                Real(0.78539816339744830962L)};
};

// atan u, |u| <= 1/16: u - u^3/3 + u^5/5 - ..., Horner in u^2 from the last kept term.
inline double atan_small(double u) {
  const double u2 = u * u;
  double p = -1.0 / 15.0;
  p = p * u2 + 1.0 / 13.0;
  p = p * u2 - 1.0 / 11.0;
  p = p * u2 + 1.0 / 9.0;
  p = p * u2 - 1.0 / 7.0;
  p = p * u2 + 1.0 / 5.0;
  p = p * u2 - 1.0 / 3.0;
  return u + u * (u2 * p);
}
inline float atan_small(float u) {
  const float u2 = u * u;
  float p = 1.0f / 5.0f;
  p = p * u2 - 1.0f / 3.0f;
  return u + u * (u2 * p);
}

template <class Real>
inline Real atan2_ieee(Real y, Real x) {
  const Real pi = Real(3.14159265358979323846L), half_pi = Real(1.57079632679489661923L);
  const Real ax = std::fabs(x), ay = std::fabs(y);  // a bit mask, inlined (no library call)
  const Real inf = std::numeric_limits<Real>::infinity();
  const bool neg_x = std::signbit(x), neg_y = std::signbit(y);
  Real a;
  if (ax < inf && ay < inf && (ax > Real(0) || ay > Real(0))) {  // finite, not both zero
    const bool steep = ay > ax;
    const Real z = steep ? ax / ay : ay / ax;  // in [0, 1]
    const int j = static_cast<int>(z * Real(8) + Real(0.5));  // 0..8, round to nearest
    const Real t = static_cast<Real>(j) * Real(0.125);
    a = AtanTable<Real>::c[j] + atan_small((z - t) / (Real(1) + z * t));
    if (steep) a = half_pi - a;
  } else if (!(ax == ax) || !(ay == ay)) {  // NaN
    return x + y;
  } else if (ax == inf && ay == inf) {
    a = Real(0.78539816339744830962L);
  } else if (ay == inf) {
    a = half_pi;
  } else {  // x infinite and y finite, or both zero
    a = Real(0);
  }
  if (neg_x) a = pi - a;
  return neg_y ? -a : a;
}

}  // namespace detail

/// Four-quadrant arctangent of y / x [rad], in [-pi, pi], with C99's signed zeros (atan2(+0,
/// +0) = +0, atan2(+0, -0) = pi). float and double: detail::atan2_ieee (no library call,
/// within 3 ulp); other scalar types (long double, ceres::Jet) their own atan2 found by ADL.
template <class Scalar>
inline Scalar atan2(Scalar y, Scalar x) {
  FLATRATE_TRANSCENDENTAL_HOOK();
  if constexpr (std::is_same_v<Scalar, double> || std::is_same_v<Scalar, float>) {
    return detail::atan2_ieee(y, x);
  } else {
    using std::atan2;
    return atan2(y, x);
  }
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
