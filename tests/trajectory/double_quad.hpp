// Test-local 68-digit arithmetic for the reference (qp_reference.hpp): an unevaluated sum
// hi + lo of two __float128 (2 x 113 = 226 bits), from Knuth's TwoSum and Dekker's product
// with Veltkamp's splitting at 2^57 + 1 (Dekker, Numer. Math. 18, 1971), which hold in any
// binary floating-point format with round-to-nearest. Independent of the library's
// double-double (include/flatrate/trajectory/double_double.hpp): written for the tests only,
// slow (every operation a few dozen software __float128 operations) and used on small M.
#pragma once

namespace qp_reference {

struct DoubleQuad {
  using Q = __float128;
  Q hi = 0, lo = 0;
  DoubleQuad() = default;
  DoubleQuad(Q h, Q l) : hi(h), lo(l) {}
  DoubleQuad(double v) : hi(v), lo(0) {}  // NOLINT: the reference converts doubles and ints
  DoubleQuad(int v) : hi(v), lo(0) {}     // NOLINT
  explicit operator double() const { return static_cast<double>(hi + lo); }
  explicit operator Q() const { return hi + lo; }

  static DoubleQuad two_sum(Q a, Q b) {
    const Q s = a + b, bb = s - a;
    return {s, (a - (s - bb)) + (b - bb)};
  }
  static DoubleQuad fast(Q a, Q b) {
    const Q s = a + b;
    return {s, b - (s - a)};
  }
  static DoubleQuad two_prod(Q a, Q b) {
    const Q c = Q(134217728.0) * Q(1073741824.0) + Q(1);  // 2^57 + 1, exact
    const Q p = a * b, ca = c * a, cb = c * b;
    const Q ah = ca - (ca - a), al = a - ah, bh = cb - (cb - b), bl = b - bh;
    return {p, ((ah * bh - p) + ah * bl + al * bh) + al * bl};
  }
  friend DoubleQuad operator-(const DoubleQuad& a) { return {-a.hi, -a.lo}; }
  friend DoubleQuad operator+(const DoubleQuad& a, const DoubleQuad& b) {
    const DoubleQuad s = two_sum(a.hi, b.hi), t = two_sum(a.lo, b.lo);
    const DoubleQuad u = fast(s.hi, s.lo + t.hi);
    return fast(u.hi, u.lo + t.lo);
  }
  friend DoubleQuad operator-(const DoubleQuad& a, const DoubleQuad& b) { return a + (-b); }
  friend DoubleQuad operator*(const DoubleQuad& a, const DoubleQuad& b) {
    const DoubleQuad p = two_prod(a.hi, b.hi);
    return fast(p.hi, p.lo + (a.hi * b.lo + a.lo * b.hi));
  }
  friend DoubleQuad operator/(const DoubleQuad& a, const DoubleQuad& b) {
    const Q q1 = a.hi / b.hi;
    DoubleQuad r = a - b * DoubleQuad(q1, 0);
    const Q q2 = r.hi / b.hi;
    r = r - b * DoubleQuad(q2, 0);
    const Q q3 = r.hi / b.hi;
    return fast(q1, q2) + DoubleQuad(q3, 0);
  }
  DoubleQuad& operator+=(const DoubleQuad& b) { return *this = *this + b; }
  DoubleQuad& operator-=(const DoubleQuad& b) { return *this = *this - b; }
  DoubleQuad& operator*=(const DoubleQuad& b) { return *this = *this * b; }
  DoubleQuad& operator/=(const DoubleQuad& b) { return *this = *this / b; }
  friend bool operator<(const DoubleQuad& a, const DoubleQuad& b) { return a.hi < b.hi || (a.hi == b.hi && a.lo < b.lo); }
  friend bool operator>(const DoubleQuad& a, const DoubleQuad& b) { return b < a; }
  friend bool operator==(const DoubleQuad& a, const DoubleQuad& b) { return a.hi == b.hi && a.lo == b.lo; }
  friend bool operator!=(const DoubleQuad& a, const DoubleQuad& b) { return !(a == b); }
};

}  // namespace qp_reference
