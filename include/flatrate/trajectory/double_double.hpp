// flatrate — double-double arithmetic for the reduced solve's extra-precise refinement
// (issue 25, parts 1 and 2): an unevaluated sum hi + lo of two doubles, |lo| <= ulp(hi) / 2,
// about 106 bits (32 digits), from the four IEEE operations alone (plus std::fma where the
// target has a fast one). Portable, unlike `long double` (x86: 64 bits; aarch64: binary128 in
// software; ARMv7 and MSVC: plain double).
//
// The error-free transformations are Knuth's TwoSum (TAOCP vol. 2, 4.2.2, Theorem B) and
// Dekker's product with Veltkamp's splitting (Dekker, "A floating-point technique for
// extending the available precision", Numer. Math. 18, 1971); the double-double operations
// follow the algorithms described by Hida, Li and Bailey ("Algorithms for quad-double
// precision floating point arithmetic", ARITH 15, 2001) and Joldes, Muller and Popescu
// ("Tight and rigorous error bounds for basic building blocks of double-word arithmetic",
// ACM TOMS 44, 2017): relative errors of a few units of 2^-106 per operation. They need
// round-to-nearest binary64 without extended intermediates (SSE2, ARM VFP/NEON) and no
// -ffast-math; a contraction of a * b + c into an fma is harmless here (every product that
// could be contracted is exact or only part of an error term).
#pragma once

#include <cmath>

namespace flatrate {
namespace trajectory {
namespace detail {

/// hi + lo, the sum of two doubles with |lo| <= ulp(hi) / 2.
struct DoubleDouble {
  double hi = 0, lo = 0;
  DoubleDouble() = default;
  constexpr DoubleDouble(double h) : hi(h), lo(0) {}  // NOLINT: a double is exactly a double-double
  constexpr DoubleDouble(double h, double l) : hi(h), lo(l) {}
  explicit operator double() const { return hi + lo; }
};

/// s + e = a + b exactly (Knuth's TwoSum, no condition on |a|, |b|).
inline DoubleDouble two_sum(double a, double b) {
  const double s = a + b;
  const double bb = s - a;
  const double e = (a - (s - bb)) + (b - bb);
  return {s, e};
}
/// s + e = a + b exactly, for |a| >= |b| or a = 0 (Dekker's FastTwoSum).
inline DoubleDouble fast_two_sum(double a, double b) {
  const double s = a + b;
  return {s, b - (s - a)};
}
/// p + e = a * b exactly (no overflow, no underflow of the parts).
inline DoubleDouble two_prod(double a, double b) {
  const double p = a * b;
#if defined(FP_FAST_FMA)
  return {p, std::fma(a, b, -p)};
#else
  // Veltkamp's splitting into 26-bit halves (C = 2^27 + 1), then Dekker's exact product.
  constexpr double C = 134217729.0;
  const double ca = C * a, cb = C * b;
  const double ah = ca - (ca - a), al = a - ah;
  const double bh = cb - (cb - b), bl = b - bh;
  return {p, ((ah * bh - p) + ah * bl + al * bh) + al * bl};
#endif
}

inline DoubleDouble operator-(const DoubleDouble& a) { return {-a.hi, -a.lo}; }

/// The accurate sum (Joldes et al. Algorithm 6: relative error <= 3 u^2).
inline DoubleDouble operator+(const DoubleDouble& a, const DoubleDouble& b) {
  const DoubleDouble s = two_sum(a.hi, b.hi), t = two_sum(a.lo, b.lo);
  const DoubleDouble u = fast_two_sum(s.hi, s.lo + t.hi);
  return fast_two_sum(u.hi, u.lo + t.lo);
}
inline DoubleDouble operator-(const DoubleDouble& a, const DoubleDouble& b) { return a + (-b); }
/// Double-double plus double (Joldes et al. Algorithm 4: relative error <= 2 u^2).
inline DoubleDouble operator+(const DoubleDouble& a, double b) {
  const DoubleDouble s = two_sum(a.hi, b);
  return fast_two_sum(s.hi, a.lo + s.lo);
}
inline DoubleDouble operator-(const DoubleDouble& a, double b) { return a + (-b); }
/// Double-double times double (Joldes et al. Algorithm 9: relative error <= 2 u^2).
inline DoubleDouble operator*(const DoubleDouble& a, double b) {
  const DoubleDouble p = two_prod(a.hi, b);
  return fast_two_sum(p.hi, p.lo + a.lo * b);
}
/// Double-double product (as Joldes et al.'s Algorithms 11-12, the product of the two low
/// parts left out: a relative error of a few u^2).
inline DoubleDouble operator*(const DoubleDouble& a, const DoubleDouble& b) {
  const DoubleDouble p = two_prod(a.hi, b.hi);
  return fast_two_sum(p.hi, p.lo + (a.hi * b.lo + a.lo * b.hi));
}
/// Quotient by long division: three double quotients, each from the exact remainder's
/// leading part (relative error a few u^2).
inline DoubleDouble operator/(const DoubleDouble& a, const DoubleDouble& b) {
  const double q1 = a.hi / b.hi;
  DoubleDouble r = a - b * q1;
  const double q2 = r.hi / b.hi;
  r = r - b * q2;
  const double q3 = r.hi / b.hi;
  const DoubleDouble q = fast_two_sum(q1, q2);
  return q + q3;
}
/// acc + a * b for sums of products (dot products, residuals): the product as above, then
/// the sloppy sum of Hida, Li and Bailey (one TwoSum of the leading parts, the low parts added
/// in double): its error is a few u^2 (|acc| + |a b|), not relative to the result, which is
/// what a dot product's error bound has anyway.
inline DoubleDouble mul_add(const DoubleDouble& acc, const DoubleDouble& a, const DoubleDouble& b) {
  const DoubleDouble p = two_prod(a.hi, b.hi);
  const DoubleDouble s = two_sum(acc.hi, p.hi);
  return fast_two_sum(s.hi, s.lo + (acc.lo + (p.lo + (a.hi * b.lo + a.lo * b.hi))));
}
/// acc + a * b with b a double.
inline DoubleDouble mul_add(const DoubleDouble& acc, const DoubleDouble& a, double b) {
  const DoubleDouble p = two_prod(a.hi, b);
  const DoubleDouble s = two_sum(acc.hi, p.hi);
  return fast_two_sum(s.hi, s.lo + (acc.lo + (p.lo + a.lo * b)));
}
inline DoubleDouble& operator+=(DoubleDouble& a, const DoubleDouble& b) { return a = a + b; }
inline DoubleDouble& operator-=(DoubleDouble& a, const DoubleDouble& b) { return a = a - b; }
inline DoubleDouble& operator+=(DoubleDouble& a, double b) { return a = a + b; }
inline DoubleDouble& operator-=(DoubleDouble& a, double b) { return a = a - b; }
inline DoubleDouble& operator*=(DoubleDouble& a, const DoubleDouble& b) { return a = a * b; }
inline bool operator<(const DoubleDouble& a, const DoubleDouble& b) { return a.hi < b.hi || (a.hi == b.hi && a.lo < b.lo); }
inline DoubleDouble abs(const DoubleDouble& a) { return a.hi < 0 || (a.hi == 0 && a.lo < 0) ? -a : a; }

}  // namespace detail
}  // namespace trajectory
}  // namespace flatrate
