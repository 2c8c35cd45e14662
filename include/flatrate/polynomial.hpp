// flatrate — polynomials of fixed order: evaluation of any derivative, real roots in an
// interval, and extrema of a derivative per axis and of its Euclidean norm over axes.
//
// Coefficients are ascending: p(t) = c_0 + c_1 t + ... + c_N t^N (paper eq 22). The
// trajectory code keeps every segment in normalized time tau in [0, 1], where these
// routines are best conditioned; they work on any finite interval.
//
// Root finding is recursive derivative-root isolation: the real roots of p' split
// [a, b] into pieces on which p is monotone, so each piece holds at most one root, which
// is bracketed by a sign change and polished by safeguarded Newton (Newton steps that
// leave the bracket fall back to bisection). No companion matrix, no deflation: the
// result is robust for high order and badly scaled coefficients (docs/trajectory.md).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "flatrate/finite.hpp"  // IEEE 754 semantics required (refuses -ffinite-math-only)

namespace flatrate {

/// A set of at most Capacity real numbers held without heap memory (roots, extrema).
template <class Scalar, int Capacity>
struct SmallSet {
  std::array<Scalar, (Capacity > 0 ? Capacity : 1)> values{};  ///< the first size are valid, sorted ascending
  int size = 0;                                                 ///< number of valid values

  void push(Scalar x) {
    if (size < Capacity) values[static_cast<std::size_t>(size++)] = x;
  }
  Scalar operator[](int i) const { return values[static_cast<std::size_t>(i)]; }
};

/// A point of an extremum: where and how large.
template <class Scalar>
struct Extremum {
  Scalar t = Scalar(0);      ///< abscissa of the extremum
  Scalar value = Scalar(0);  ///< value there (|f^(o)| or ||f^(o)||, depending on the call)
};

namespace detail {

/// Horner evaluation of p and p' at x; c ascending with n coefficients.
template <class Scalar>
inline void horner2(const Scalar* c, int n, Scalar x, Scalar& p, Scalar& dp) {
  p = c[n - 1];
  dp = Scalar(0);
  for (int i = n - 2; i >= 0; --i) {
    dp = dp * x + p;
    p = p * x + c[i];
  }
}

template <class Scalar>
inline Scalar horner(const Scalar* c, int n, Scalar x) {
  Scalar p = c[n - 1];
  for (int i = n - 2; i >= 0; --i) p = p * x + c[i];
  return p;
}

/// Bracketed root of a function monotone on [lo, hi] with a sign change: Newton steps
/// kept inside the bracket, bisection otherwise. Converges to full precision.
template <class Scalar>
inline Scalar polish_root(const Scalar* c, int n, Scalar lo, Scalar hi, Scalar p_lo) {
  Scalar x = Scalar(0.5) * (lo + hi);
  for (int it = 0; it < 200; ++it) {
    Scalar p, dp;
    horner2(c, n, x, p, dp);
    if (p == Scalar(0)) return x;
    if ((p < Scalar(0)) == (p_lo < Scalar(0))) {
      lo = x;
    } else {
      hi = x;
    }
    Scalar next = (dp != Scalar(0)) ? x - p / dp : Scalar(0.5) * (lo + hi);
    if (!(next > lo && next < hi)) next = Scalar(0.5) * (lo + hi);
    const Scalar width = hi - lo;
    if (width <= std::numeric_limits<Scalar>::epsilon() * (std::abs(lo) + std::abs(hi)) ||
        next == x) {
      return next;
    }
    x = next;
  }
  return x;
}

/// Real roots of the polynomial c (ascending, n coefficients, n <= Cap) in [a, b],
/// sorted, written to out (capacity Cap - 1). Returns the count. Roots of even
/// multiplicity (touching zero) are reported when |p| there is at round-off level.
template <int Cap, class Scalar>
int real_roots(const Scalar* c_in, int n, Scalar a, Scalar b, Scalar* out) {
  // Trim negligible leading coefficients: their contribution on [a, b] is below
  // round-off of the sum of the other terms.
  const Scalar r = std::max({std::abs(a), std::abs(b), Scalar(1)});
  Scalar terms = Scalar(0);
  {
    Scalar rp = Scalar(1);
    for (int i = 0; i < n; ++i, rp *= r) terms += std::abs(c_in[i]) * rp;
  }
  if (!(terms > Scalar(0)) || !std::isfinite(terms)) return 0;
  const Scalar eps = std::numeric_limits<Scalar>::epsilon();
  while (n > 1 && std::abs(c_in[n - 1]) * std::pow(r, Scalar(n - 1)) <= eps * terms) --n;
  if (n <= 1) return 0;
  if (n == 2) {
    const Scalar x = -c_in[0] / c_in[1];
    if (x >= a && x <= b) {
      out[0] = x;
      return 1;
    }
    return 0;
  }
  // Critical points: roots of p'.
  std::array<Scalar, Cap> d{};
  for (int i = 1; i < n; ++i) d[static_cast<std::size_t>(i - 1)] = c_in[i] * Scalar(i);
  std::array<Scalar, Cap + 1> crit{};
  int nc = real_roots<Cap>(d.data(), n - 1, a, b, crit.data() + 1);
  crit[0] = a;
  crit[static_cast<std::size_t>(nc + 1)] = b;
  const int np = nc + 2;
  const Scalar touch_tol = Scalar(64) * eps * terms;
  int count = 0;
  auto add = [&](Scalar x) {
    if (count > 0 && std::abs(x - out[count - 1]) <= Scalar(8) * eps * (Scalar(1) + std::abs(x))) return;
    if (count < Cap - 1) out[count++] = x;
  };
  Scalar lo = crit[0];
  Scalar p_lo = horner(c_in, n, lo);
  if (std::abs(p_lo) <= touch_tol && p_lo == Scalar(0)) add(lo);
  for (int k = 1; k < np; ++k) {
    const Scalar hi = crit[static_cast<std::size_t>(k)];
    const Scalar p_hi = horner(c_in, n, hi);
    if (p_lo != Scalar(0) && p_hi != Scalar(0) && ((p_lo < Scalar(0)) != (p_hi < Scalar(0)))) {
      add(polish_root(c_in, n, lo, hi, p_lo));
    } else if (p_hi == Scalar(0) || (k < np - 1 && std::abs(p_hi) <= touch_tol)) {
      add(hi);  // exact zero, or a touching (double) root at a critical point
    }
    lo = hi;
    p_lo = p_hi;
  }
  return count;
}

}  // namespace detail

/// A polynomial of order (degree) N with N + 1 ascending coefficients, p(t) = sum c_i t^i.
/// Used per segment and per axis by the trajectory code (eq 22).
template <int N, class Scalar = double>
class Polynomial {
  static_assert(N >= 1, "Polynomial order must be at least 1");

 public:
  static constexpr int kOrder = N;       ///< degree N
  static constexpr int kCoeffs = N + 1;  ///< number of coefficients
  using Coefficients = Eigen::Matrix<Scalar, N + 1, 1>;
  /// Roots of a polynomial of this order: at most N.
  using Roots = SmallSet<Scalar, N>;

  /// The zero polynomial.
  Polynomial() : c_(Coefficients::Zero()) {}
  /// From ascending coefficients c_0..c_N.
  explicit Polynomial(const Coefficients& c) : c_(c) {}

  const Coefficients& coefficients() const { return c_; }
  Coefficients& coefficients() { return c_; }

  /// p(t).
  Scalar operator()(Scalar t) const { return detail::horner(c_.data(), kCoeffs, t); }

  /// The k-th derivative at t (k >= 0; zero for k > N).
  Scalar evaluate(Scalar t, int k = 0) const {
    if (k > N) return Scalar(0);
    Scalar p = Scalar(0);
    for (int i = N; i >= k; --i) p = p * t + c_(i) * falling(i, k);
    return p;
  }

  /// The k-th derivative polynomial (same storage order N, top coefficients zero).
  Polynomial derivative(int k = 1) const {
    Polynomial d;
    for (int i = k; i <= N; ++i) d.c_(i - k) = c_(i) * falling(i, k);
    return d;
  }

  /// Real roots in [a, b], sorted ascending.
  Roots roots(Scalar a, Scalar b) const {
    Roots r;
    std::array<Scalar, N + 1> buf{};
    r.size = detail::real_roots<N + 1>(c_.data(), kCoeffs, a, b, buf.data());
    for (int i = 0; i < r.size; ++i) r.values[static_cast<std::size_t>(i)] = buf[static_cast<std::size_t>(i)];
    return r;
  }

  /// Local extrema of the k-th derivative in the open interval (a, b): roots of the
  /// (k+1)-th derivative where it changes sign or touches zero.
  Roots extrema(int k, Scalar a, Scalar b) const {
    Roots r = derivative(k + 1).roots(a, b);
    Roots inner;
    for (int i = 0; i < r.size; ++i)
      if (r[i] > a && r[i] < b) inner.push(r[i]);
    return inner;
  }

  /// max |p^(k)(t)| over [a, b], exact: the endpoints and the roots of p^(k+1).
  Extremum<Scalar> max_abs(int k, Scalar a, Scalar b) const {
    Extremum<Scalar> e{a, std::abs(evaluate(a, k))};
    auto consider = [&](Scalar t) {
      const Scalar v = std::abs(evaluate(t, k));
      if (v > e.value) e = Extremum<Scalar>{t, v};
    };
    consider(b);
    const Roots r = derivative(k + 1).roots(a, b);
    for (int i = 0; i < r.size; ++i) consider(r[i]);
    return e;
  }

  /// The signed minimum (largest = false) or maximum (largest = true) of p^(k) over
  /// [a, b], exact: the endpoints and the roots of p^(k+1).
  Extremum<Scalar> extreme(int k, Scalar a, Scalar b, bool largest) const {
    Extremum<Scalar> e{a, evaluate(a, k)};
    auto consider = [&](Scalar t) {
      const Scalar v = evaluate(t, k);
      if (largest ? v > e.value : v < e.value) e = Extremum<Scalar>{t, v};
    };
    consider(b);
    const Roots r = derivative(k + 1).roots(a, b);
    for (int i = 0; i < r.size; ++i) consider(r[i]);
    return e;
  }

  /// i (i-1) ... (i-k+1): the factor of t^(i-k) in the k-th derivative of t^i.
  static Scalar falling(int i, int k) {
    Scalar f = Scalar(1);
    for (int j = 0; j < k; ++j) f *= Scalar(i - j);
    return f;
  }

 private:
  Coefficients c_;
};

/// max over [a, b] of the Euclidean norm ||(p_1^(k), ..., p_dims^(k))||, exact: the
/// endpoints and the real roots of d/dt ||f^(k)||^2 / 2 = sum_axes f^(k) f^(k+1)
/// (a polynomial of order up to 2N - 2k - 1).
template <int N, class Scalar>
Extremum<Scalar> max_norm(const Polynomial<N, Scalar>* axes, int dims, int k, Scalar a, Scalar b) {
  auto norm_at = [&](Scalar t) {
    Scalar s = Scalar(0);
    for (int d = 0; d < dims; ++d) {
      const Scalar v = axes[d].evaluate(t, k);
      s += v * v;
    }
    return std::sqrt(s);
  };
  Extremum<Scalar> e{a, norm_at(a)};
  const Scalar vb = norm_at(b);
  if (vb > e.value) e = Extremum<Scalar>{b, vb};
  if (k >= N) return e;
  constexpr int kCap = 2 * N + 1;
  std::array<Scalar, kCap> g{};
  for (int d = 0; d < dims; ++d) {
    const auto fk = axes[d].derivative(k).coefficients();
    const auto fk1 = axes[d].derivative(k + 1).coefficients();
    for (int i = 0; i <= N - k; ++i)
      for (int j = 0; j <= N - k - 1; ++j) g[static_cast<std::size_t>(i + j)] += fk(i) * fk1(j);
  }
  std::array<Scalar, kCap> roots{};
  const int nr = detail::real_roots<kCap>(g.data(), kCap, a, b, roots.data());
  for (int i = 0; i < nr; ++i) {
    const Scalar v = norm_at(roots[static_cast<std::size_t>(i)]);
    if (v > e.value) e = Extremum<Scalar>{roots[static_cast<std::size_t>(i)], v};
  }
  return e;
}

}  // namespace flatrate
