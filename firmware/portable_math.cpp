// flatrate firmware replay — sinf, cosf, sincosf and atan2f in plain float arithmetic, linked
// into both builds (FW_PORTABLE_MATH, on by default) in place of the C library's.
//
// Why: the core calls std::sin, std::cos (the EKF's rotation-vector exponential) and std::atan2
// (its logarithm; the yaw error, position_controller.hpp) on float. newlib's float versions and
// glibc's differ in the last bit for some arguments, so the target and the host cannot print the
// same bits with their own libraries, whatever the compiler does. With one implementation made only of float +, -, *, / (every one rounded the same
// on the M4F's FPU and on x86's SSE when contraction is off), both builds compute the same bits.
// With FW_PORTABLE_MATH=OFF the libraries' are used and scripts/firmware-compare reports the
// difference in ulps.
//
// Accuracy: a few ulp (Taylor polynomials on reduced ranges, derived below); arguments beyond
// |x| = 1e5 rad are reduced with a growing error (sin/cos of such angles are not used onboard).
#include <cmath>
#include <cstdint>

namespace {

// pi/2 in three floats (Cody & Waite's reduction): P1 and P2 have few significant bits, so
// k * P1 and k * P2 are exact for the k that |x| <= 1e5 gives; the sum is pi/2 to ~1e-15.
constexpr float kP1 = 1.5703125f;
constexpr float kP2 = 4.8375129699707031e-4f;
constexpr float kP3 = 7.5497899548918822e-8f;
constexpr float kTwoOverPi = 0.636619772367581343f;

// sin and cos of r, |r| <= pi/4: Taylor series to r^11 and r^12 (the first omitted terms,
// (pi/4)^13 / 13! and (pi/4)^14 / 14!, are below 1e-11, far under float's 6e-8).
float sin_poly(float r) {
  const float r2 = r * r;
  float p = -1.0f / 39916800.0f;  // -1/11!
  p = p * r2 + 1.0f / 362880.0f;  // 1/9!
  p = p * r2 - 1.0f / 5040.0f;    // -1/7!
  p = p * r2 + 1.0f / 120.0f;     // 1/5!
  p = p * r2 - 1.0f / 6.0f;       // -1/3!
  return r + r * (r2 * p);
}
float cos_poly(float r) {
  const float r2 = r * r;
  float p = -1.0f / 479001600.0f;  // -1/12!
  p = p * r2 + 1.0f / 3628800.0f;  // 1/10!
  p = p * r2 - 1.0f / 40320.0f;    // -1/8!
  p = p * r2 + 1.0f / 720.0f;      // 1/6!
  p = p * r2 - 1.0f / 24.0f;       // -1/4!
  p = p * r2 + 0.5f;               // 1/2! (subtracted below)
  return 1.0f - r2 * p;
}

// x = k pi/2 + r with |r| <= ~pi/4; returns k mod 4.
int reduce(float x, float* r) {
  if (std::fabs(x) <= 0.785398163f) {
    *r = x;
    return 0;
  }
  float kf = x * kTwoOverPi;
  kf = kf < 0.0f ? kf - 0.5f : kf + 0.5f;
  const std::int32_t k = static_cast<std::int32_t>(kf);  // |x| <= 1e5: |k| < 2^17
  const float fk = static_cast<float>(k);
  *r = ((x - fk * kP1) - fk * kP2) - fk * kP3;
  return static_cast<int>(static_cast<std::uint32_t>(k) & 3u);
}

void sin_cos(float x, float* s, float* c) {
  if (!(std::fabs(x) < INFINITY)) {  // NaN or infinite: NaN, as the C library gives
    *s = *c = x - x;
    return;
  }
  float r;
  int q;
  if (std::fabs(x) > 1e5f) {  // coarse: reduce in two steps (error grows with |x|)
    const float turns = std::floor(x / 6.28318548f);
    x = x - turns * 6.28318548f;
  }
  q = reduce(x, &r);
  const float sr = sin_poly(r), cr = cos_poly(r);
  switch (q) {
    case 0: *s = sr; *c = cr; break;
    case 1: *s = cr; *c = -sr; break;
    case 2: *s = -sr; *c = -cr; break;
    default: *s = -cr; *c = sr; break;
  }
}

// atan(u) for |u| <= tan(pi/24) = 0.1317: Taylor series to u^13 (next term u^15 / 15 < 4e-15).
float atan_poly(float u) {
  const float u2 = u * u;
  float p = 1.0f / 13.0f;
  p = p * u2 - 1.0f / 11.0f;
  p = p * u2 + 1.0f / 9.0f;
  p = p * u2 - 1.0f / 7.0f;
  p = p * u2 + 1.0f / 5.0f;
  p = p * u2 - 1.0f / 3.0f;
  return u + u * (u2 * p);
}

// atan(z) for 0 <= z <= 1: z = tan(a + c_j) with c_j = j pi/12 (j = 0..3) brings the argument
// into |u| <= tan(pi/24): atan z = c_j + atan((z - t_j) / (1 + z t_j)), t_j = tan(c_j).
float atan_unit(float z) {
  constexpr float kT[4] = {0.0f, 0.267949194f, 0.577350269f, 1.0f};          // tan(j pi/12)
  constexpr float kC[4] = {0.0f, 0.261799388f, 0.523598776f, 0.785398163f};  // j pi/12
  int j = 3;
  if (z <= 0.131652497f) {         // tan(pi/24)
    j = 0;
  } else if (z <= 0.414213562f) {  // tan(3 pi/24)
    j = 1;
  } else if (z <= 0.767326988f) {  // tan(5 pi/24)
    j = 2;
  }
  const float u = j == 0 ? z : (z - kT[j]) / (1.0f + z * kT[j]);
  return kC[j] + atan_poly(u);
}

}  // namespace

extern "C" {

float sinf(float x) {
  float s, c;
  sin_cos(x, &s, &c);
  return s;
}

float cosf(float x) {
  float s, c;
  sin_cos(x, &s, &c);
  return c;
}

void sincosf(float x, float* s, float* c) { sin_cos(x, s, c); }

float atan2f(float y, float x) {
  constexpr float kPi = 3.14159265f, kHalfPi = 1.57079633f;
  if (x != x || y != y) return x + y;  // NaN
  const float ax = std::fabs(x), ay = std::fabs(y);
  float a;
  if (ax == 0.0f && ay == 0.0f) {
    a = std::signbit(x) ? kPi : 0.0f;
  } else if (ax == INFINITY && ay == INFINITY) {
    a = std::signbit(x) ? 3.0f * kPi / 4.0f : kPi / 4.0f;
  } else if (ay <= ax) {
    a = atan_unit(ay / ax);  // ax > 0 here
    if (std::signbit(x)) a = kPi - a;
  } else {
    a = kHalfPi - atan_unit(ax / ay);
    if (std::signbit(x)) a = kPi - a;
  }
  return std::signbit(y) ? -a : a;
}

}  // extern "C"
