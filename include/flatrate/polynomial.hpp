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

/// Horner evaluation of p, p' and p'' at x; c ascending with n coefficients.
template <class Scalar>
inline void horner3(const Scalar* c, int n, Scalar x, Scalar& p, Scalar& dp, Scalar& ddp) {
  p = c[n - 1];
  dp = Scalar(0);
  ddp = Scalar(0);
  for (int i = n - 2; i >= 0; --i) {
    ddp = ddp * x + dp;
    dp = dp * x + p;
    p = p * x + c[i];
  }
  ddp *= Scalar(2);
}

/// x^k for k >= 0 by products (k is small wherever it is used: std::pow cost as much as a
/// search closed by its first bound).
template <class Scalar>
inline Scalar power(Scalar x, int k) {
  Scalar p = Scalar(1);
  for (int j = 0; j < k; ++j) p *= x;
  return p;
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


// ---------------------------------------------------------------------------------------
// Certified maxima on [0, 1] without root finding (issue 12, part 2): the Bernstein form
// and branch and bound. The Bernstein coefficients of g on an interval enclose g there
// (their max is an upper bound, the end coefficients are values of g). An interval is
// discarded when its bound cannot beat the best value found (within rtol), and closed in
// one step when its coefficients prove g concave (a Newton search for the top, then a
// Taylor bound) or convex (the top is at an end); otherwise it is halved (de Casteljau).
// Every bound carries a bound on its rounding error, so the upper bound returned is
// >= the true maximum of the polynomial the coefficients represent. docs/trajectory.md,
// section 4.

namespace detail {

/// The monomial-to-Bernstein factors on [0, 1] for the degrees D = 0..Cap - 1, and the
/// binomials C(n, l) for n < 2 Cap, made once per Cap and Scalar (bernstein_tables()):
/// to_b[D](j, i) = C(j, i) / C(D, i) for i <= j <= D and 0 elsewhere, so that the Bernstein
/// coefficients of degree D of c_0 + c_1 t + ... + c_D t^D are b = to_b[D] c (c zero beyond
/// D): one fixed-size product, for all axes at once, instead of D Pascal sweeps and a
/// division per coefficient. The binomials are exact (integers below 2^24 up to n = 23, the
/// largest a squared norm of N = 11 needs); each factor is one correctly rounded quotient of
/// two of them and is <= 1, so each b_j is within (D + 2) eps / 2 sum_i |c_i| (relative
/// rounding of the factors, the products and D + 1 sums), which the searches' bound
/// (D + 3) eps sum_i |c_i| covers.
template <int Cap, class Scalar>
struct BernsteinTables {
  std::array<Eigen::Matrix<Scalar, Cap, Cap>, Cap> to_b;
  std::array<std::array<Scalar, 2 * Cap>, 2 * Cap> binom{};
  BernsteinTables() {
    for (std::size_t n = 0; n < 2 * Cap; ++n) {
      binom[n][0] = Scalar(1);
      for (std::size_t l = 1; l <= n; ++l) binom[n][l] = binom[n][l - 1] * Scalar(n - l + 1) / Scalar(l);
    }
    for (int D = 0; D < Cap; ++D) {
      Eigen::Matrix<Scalar, Cap, Cap>& t = to_b[static_cast<std::size_t>(D)];
      t.setZero();
      for (int j = 0; j <= D; ++j)
        for (int i = 0; i <= j; ++i)
          t(j, i) = binom[static_cast<std::size_t>(j)][static_cast<std::size_t>(i)] /
                    binom[static_cast<std::size_t>(D)][static_cast<std::size_t>(i)];
    }
  }
};

template <int Cap, class Scalar>
const BernsteinTables<Cap, Scalar>& bernstein_tables() {
  static const BernsteinTables<Cap, Scalar> tables;
  return tables;
}

/// Ascending monomial coefficients c_0..c_(n-1) on [0, 1] (n <= Cap) to the Bernstein
/// coefficients b_0..b_(n-1) of degree n - 1 (BernsteinTables, with its rounding bound).
template <int Cap, class Scalar>
inline void monomial_to_bernstein(const Scalar* c, int n, Scalar* b) {
  Eigen::Matrix<Scalar, Cap, 1> v = Eigen::Matrix<Scalar, Cap, 1>::Zero();
  for (int i = 0; i < n; ++i) v(i) = c[i];
  const Eigen::Matrix<Scalar, Cap, 1> r =
      bernstein_tables<Cap, Scalar>().to_b[static_cast<std::size_t>(n - 1)].lazyProduct(v);
  for (int i = 0; i < n; ++i) b[i] = r(i);
}

/// g and its first two derivatives at a point, with bounds on the rounding errors of g, g'.
template <class Scalar>
struct Jet {
  Scalar g = Scalar(0), dg = Scalar(0), ddg = Scalar(0);
  Scalar eg = Scalar(0), edg = Scalar(0);
};

/// Polynomials f_0..f_{dims-1} (ascending monomial coefficients on [0, 1], n each, n <= Cap)
/// and the evaluation of g = sign f_0 (dims = 1, signed) or g = sum_d f_d^2 (squared norm).
template <int Cap, class Scalar>
struct FlatFunction {
  int dims = 0;
  int n = 0;
  bool squared = false;
  Scalar sign = Scalar(1);
  std::array<std::array<Scalar, Cap>, 3> f{};
  std::array<Scalar, 3> f_abs{}, df_abs{};  ///< sum |f_i|, sum i |f_i| (bounds on [0, 1])

  /// f_abs (what sum_bound_closes needs); finish() adds df_abs.
  void finish_sums() {
    for (int d = 0; d < dims; ++d) {
      f_abs[static_cast<std::size_t>(d)] = Scalar(0);
      for (int i = 0; i < n; ++i) f_abs[static_cast<std::size_t>(d)] += std::abs(f[static_cast<std::size_t>(d)][static_cast<std::size_t>(i)]);
    }
  }
  void finish() {
    for (int d = 0; d < dims; ++d) {
      df_abs[static_cast<std::size_t>(d)] = Scalar(0);
      for (int i = 0; i < n; ++i)
        df_abs[static_cast<std::size_t>(d)] += Scalar(i) * std::abs(f[static_cast<std::size_t>(d)][static_cast<std::size_t>(i)]);
    }
  }

  Jet<Scalar> operator()(Scalar t) const {
    const Scalar eps = std::numeric_limits<Scalar>::epsilon();
    const Scalar rho = Scalar(2 * n + 2) * eps;  // Horner on [0, 1], plus the input rounding
    Jet<Scalar> j;
    for (int d = 0; d < dims; ++d) {
      Scalar p, dp, ddp;
      horner3(f[static_cast<std::size_t>(d)].data(), n, t, p, dp, ddp);
      const Scalar ep = rho * f_abs[static_cast<std::size_t>(d)];
      const Scalar edp = rho * df_abs[static_cast<std::size_t>(d)];
      if (squared) {
        j.g += p * p;
        j.dg += Scalar(2) * p * dp;
        j.ddg += Scalar(2) * (dp * dp + p * ddp);
        j.eg += Scalar(2) * std::abs(p) * ep + ep * ep;
        j.edg += Scalar(2) * (std::abs(dp) * ep + std::abs(p) * edp + ep * edp);
      } else {
        j.g = sign * p;
        j.dg = sign * dp;
        j.ddg = sign * ddp;
        j.eg = ep;
        j.edg = edp;
      }
    }
    j.eg += Scalar(4) * eps * std::abs(j.g);
    j.edg += Scalar(4) * eps * std::abs(j.dg);
    return j;
  }
};

/// Running result of a certified maximum search over one or several polynomials. upper and
/// best are NaN once an input was not finite (then nothing is certified), and stay NaN.
template <class Scalar>
struct MaxSearch {
  Scalar best = -Scalar(INFINITY);   ///< largest value of g found (attained, up to round-off)
  Scalar best_t = Scalar(0);         ///< where (in [0, 1] of the call that found it)
  int best_id = -1;                  ///< which call found it
  Scalar upper = -Scalar(INFINITY);  ///< certified bound: g <= upper wherever searched
};

/// The bound before the Bernstein form: |f| <= sum_i |f_i| on [0, 1] (signed: f_0 + sum_(i>=1)
/// |f_i|; squared norm: sum_d (sum_i |f_di|)^2), with its rounding. A polynomial that cannot
/// beat the best value so far is closed here (true: s.upper updated, nothing else to do), before
/// its Bernstein form is built or its jet bounds are summed: most segments of a search over a
/// long trajectory. Also true when the search already met a non-finite input (it certifies
/// nothing more). NaN or infinite coefficients fail the comparison and go on to bernstein_max,
/// which reports them. Needs fn.finish_sums() (bernstein_max calls both).
template <int Cap, class Scalar>
bool sum_bound_closes(const FlatFunction<Cap, Scalar>& fn, MaxSearch<Scalar>& s) {
  const Scalar eps = std::numeric_limits<Scalar>::epsilon();
  if (std::isnan(s.upper) || std::isnan(s.best)) return true;
  Scalar pre;
  if (fn.squared) {
    pre = Scalar(0);
    for (int d = 0; d < fn.dims; ++d) pre += fn.f_abs[static_cast<std::size_t>(d)] * fn.f_abs[static_cast<std::size_t>(d)];
    pre *= Scalar(1) + Scalar(2 * fn.n + 8) * eps;
  } else {
    const Scalar f0 = fn.sign * fn.f[0][0];
    Scalar tail = Scalar(0);
    for (int i = 1; i < fn.n; ++i) tail += std::abs(fn.f[0][static_cast<std::size_t>(i)]);
    pre = f0 + tail + Scalar(fn.n + 2) * eps * (std::abs(f0) + tail);
  }
  if (pre <= s.best) {
    s.upper = std::max(s.upper, pre);
    return true;
  }
  return false;
}

// The branch and bound itself (defined below; bernstein_extremes and bernstein_max share it).
// Fn: FlatFunction<Cap, Scalar>, or any function object with its operator() (a Jet with rounding bounds).
template <int Cap, int BCap, class Scalar, class Fn>
void bernstein_search(const Fn& fn, const Scalar* g0, int D, Scalar m0, Scalar rtol, int id, MaxSearch<Scalar>& s);

/// The signed extremes over [0, 1] of fn's polynomial (dims = 1, not squared; fn.sign is set
/// here): the certified max of f into *s_max and of -f into *s_min, either side skipped when
/// null. One Bernstein form serves both (the negation is exact), so the values are those of
/// two one-sided searches. Completes fn's sums.
template <int Cap, class Scalar>
void bernstein_extremes(FlatFunction<Cap, Scalar>& fn, Scalar rtol, int id, MaxSearch<Scalar>* s_max,
                        MaxSearch<Scalar>* s_min) {
  const Scalar eps = std::numeric_limits<Scalar>::epsilon();
  // A search that met a non-finite input certifies nothing (sum_bound_closes stops it: NaN
  // would also keep every interval from being closed, and the halving would run to the depth
  // limit everywhere). The jet's derivative bounds only when a search goes on.
  fn.finish_sums();
  fn.sign = Scalar(1);
  const bool max_closed = !s_max || sum_bound_closes(fn, *s_max);
  fn.sign = Scalar(-1);
  const bool min_closed = !s_min || sum_bound_closes(fn, *s_min);
  if (max_closed && min_closed) return;
  fn.finish();
  std::array<Scalar, Cap> b;
  monomial_to_bernstein<Cap>(fn.f[0].data(), fn.n, b.data());
  const Scalar m0 = Scalar(fn.n + 2) * eps * fn.f_abs[0];  // (D + 3) eps sum |f_i| (BernsteinTables)
  if (!max_closed) {
    fn.sign = Scalar(1);
    bernstein_search<Cap, Cap>(fn, b.data(), fn.n - 1, m0, rtol, id, *s_max);
  }
  if (!min_closed) {
    for (int i = 0; i < fn.n; ++i) b[static_cast<std::size_t>(i)] = -b[static_cast<std::size_t>(i)];
    fn.sign = Scalar(-1);
    bernstein_search<Cap, Cap>(fn, b.data(), fn.n - 1, m0, rtol, id, *s_min);
  }
}

/// Certified maximum over [0, 1] of the function of fn (FlatFunction, its f filled): first
/// the coefficient-sum bound (sum_bound_closes), then the Bernstein coefficients, built with a
/// bound on their rounding error and searched by branch and bound. Intervals whose bound is
/// within rtol * |best| of the best value so far are not refined. Completes fn's sums. Updates
/// s (best, best_t, best_id = id when this call beats it, upper).
template <int Cap, int BCap, class Scalar>
void bernstein_max(FlatFunction<Cap, Scalar>& fn, Scalar rtol, int id, MaxSearch<Scalar>& s) {
  if (!fn.squared) {  // sign f: one side of bernstein_extremes
    const bool largest = fn.sign > Scalar(0);
    bernstein_extremes(fn, rtol, id, largest ? &s : nullptr, largest ? nullptr : &s);
    return;
  }
  const Scalar eps = std::numeric_limits<Scalar>::epsilon();
  // As in bernstein_extremes: the coefficient sums first, the jet's derivative bounds only when
  // the search goes on.
  fn.finish_sums();
  if (sum_bound_closes(fn, s)) return;
  fn.finish();
  // The Bernstein coefficients of g on [0, 1] and the bound m0 on their rounding error.
  const int q = fn.n - 1;  // degree of each f
  const int D = 2 * q;     // degree of g = |f|^2
  Scalar m0 = Scalar(0);
  std::array<Scalar, BCap> g0;
  Scalar* g = g0.data();
  const BernsteinTables<Cap, Scalar>& tab = bernstein_tables<Cap, Scalar>();
  // Each f_d to Bernstein (degree q), then the product in Bernstein form:
  // g_l = sum_{i + j = l} C(q, i) C(q, j) / C(2q, l) b_i b_j (the weights sum to 1).
  for (int l = 0; l <= D; ++l) g[l] = Scalar(0);
  // Each f_d in Bernstein form first: |f_d| <= max_i |b_di| on [0, 1] (plus the rounding ef_d
  // of the b_di), so g <= sum_d (max_i |b_di| + ef_d)^2. A polynomial that cannot beat the best
  // value so far by that bound is closed before the product (most segments of a search for a
  // derivative that is not the critical one). NaN propagates into bm (and fails the test).
  // All axes in one product with the degree-q table (the rows and columns beyond q are zero).
  Eigen::Matrix<Scalar, Cap, 3> fa = Eigen::Matrix<Scalar, Cap, 3>::Zero();
  for (int d = 0; d < fn.dims; ++d)
    for (int i = 0; i <= q; ++i) fa(i, d) = fn.f[static_cast<std::size_t>(d)][static_cast<std::size_t>(i)];
  Eigen::Matrix<Scalar, Cap, 3> bd = tab.to_b[static_cast<std::size_t>(q)].lazyProduct(fa);
  std::array<Scalar, 3> bm{}, ef{};
  Scalar per_axis = Scalar(0);
  for (int d = 0; d < fn.dims; ++d) {
    const std::size_t du = static_cast<std::size_t>(d);
    for (int i = 0; i <= q; ++i) {
      const Scalar x = std::abs(bd(i, d));
      if (!(x <= bm[du])) bm[du] = x;
    }
    ef[du] = Scalar(q + 3) * eps * fn.f_abs[du];
    per_axis += (bm[du] + ef[du]) * (bm[du] + ef[du]);
  }
  per_axis *= Scalar(1) + Scalar(8) * eps;
  if (per_axis <= s.best) {
    s.upper = std::max(s.upper, per_axis);
    return;
  }
  const std::array<Scalar, 2 * Cap>& cq = tab.binom[static_cast<std::size_t>(q)];  // C(q, i)
  for (int d = 0; d < fn.dims; ++d) {
    const std::size_t du = static_cast<std::size_t>(d);
    Scalar* b = bd.col(d).data();
    for (int i = 0; i <= q; ++i) b[i] *= cq[static_cast<std::size_t>(i)];
    for (int i = 0; i <= q; ++i) {
      const Scalar bi = b[i];
      g[2 * i] += bi * bi;
      for (int j = i + 1; j <= q; ++j) g[i + j] += Scalar(2) * bi * b[j];
    }
    m0 += Scalar(2) * bm[du] * ef[du] + ef[du] * ef[du] + Scalar(q + 4) * eps * bm[du] * bm[du];
  }
  const std::array<Scalar, 2 * Cap>& cd = tab.binom[static_cast<std::size_t>(D)];  // C(D, l)
  for (int l = 1; l <= D; ++l) g[l] /= cd[static_cast<std::size_t>(l)];
  m0 *= Scalar(1) + Scalar(4) * eps;
  bernstein_search<Cap, BCap>(fn, g, D, m0, rtol, id, s);
}

/// The branch and bound of bernstein_max on g's Bernstein coefficients g0[0..D] on [0, 1] (g
/// as fn evaluates it, its sums complete), whose rounding errors are at most m0.
template <int Cap, int BCap, class Scalar, class Fn>
void bernstein_search(const Fn& fn, const Scalar* g0, int D, Scalar m0, Scalar rtol, int id, MaxSearch<Scalar>& s) {
  constexpr int kMaxDepth = 40;
  constexpr int kStack = kMaxDepth + 2;
  const Scalar eps = std::numeric_limits<Scalar>::epsilon();
  struct Node {
    Scalar a, h;
    int depth;
    std::array<Scalar, BCap> b;
  };
  std::array<Node, kStack> stack;
  Scalar* g = stack[0].b.data();
  for (int l = 0; l <= D; ++l) g[l] = g0[l];
  Scalar bmax_abs = Scalar(0);
  Scalar finite_check = m0;
  for (int l = 0; l <= D; ++l) {
    bmax_abs = std::max(bmax_abs, std::abs(g[l]));
    finite_check += std::abs(g[l]);
  }
  if (!std::isfinite(finite_check)) {
    // A coefficient is NaN or infinite (or the bound overflows): no maximum can be certified;
    // NaN sticks in upper (std::max keeps its first argument when a comparison fails).
    s.upper = s.best = std::numeric_limits<Scalar>::quiet_NaN();
    return;
  }
  m0 += Scalar(2) * eps * bmax_abs;
  // Each halving averages coefficients bounded by bmax_abs + m0: D roundings at most.
  const Scalar m_level = Scalar(D + 1) * eps * (bmax_abs + m0);
  const Scalar curv = Scalar(D) * Scalar(D > 0 ? D - 1 : 0);
  auto note = [&](Scalar v, Scalar t) {
    if (v > s.best) {
      s.best = v;
      s.best_t = t;
      s.best_id = id;
    }
  };
  note(g[0], Scalar(0));
  note(g[D], Scalar(1));
  if (D == 0) {  // a constant
    s.upper = std::max(s.upper, g[0] + m0);
    return;
  }
  stack[0].a = Scalar(0);
  stack[0].h = Scalar(1);
  stack[0].depth = 0;
  int top = 1;
  while (top > 0) {
    Node& nd = stack[static_cast<std::size_t>(top - 1)];
    const Scalar* b = nd.b.data();
    const Scalar m = m0 + m_level * Scalar(nd.depth);
    Scalar bmax = b[0];
    for (int i = 1; i <= D; ++i) bmax = std::max(bmax, b[i]);
    const Scalar hull = bmax + m;
    // Good enough: within rtol of the best value, or within a few rounding margins (the
    // margins do not shrink with the interval, so a tighter bound cannot be certified).
    auto enough = [&]() { return s.best + std::max(rtol * std::abs(s.best), Scalar(8) * m); };
    const bool can_split = nd.depth < kMaxDepth && top < kStack;
    if (hull <= enough() || !can_split) {
      s.upper = std::max(s.upper, hull);
      --top;
      continue;
    }
    Scalar d2max = Scalar(0), d2min = Scalar(0);
    if (D >= 2) {
      d2max = -Scalar(INFINITY);
      d2min = Scalar(INFINITY);
      for (int i = 0; i + 2 <= D; ++i) {
        const Scalar d2 = b[i + 2] - Scalar(2) * b[i + 1] + b[i];
        d2max = std::max(d2max, d2);
        d2min = std::min(d2min, d2);
      }
    }
    const Scalar a = nd.a, h = nd.h;
    if (d2max <= Scalar(0)) {
      // Concave (up to round-off): the top is where g' = 0, or at an end. For any tau* in
      // the interval, g(t) <= g(tau*) + g'(tau*) (t - tau*) + (1/2) max g'' (t - tau*)^2,
      // and max g'' <= D (D - 1) / h^2 * (max second difference + 4 m).
      // The slopes at the ends have the signs of the end differences of the coefficients.
      Scalar t = a;
      Jet<Scalar> jt;
      if (!(b[1] > b[0])) {
        jt = fn(t);
      } else if (!(b[D] < b[D - 1])) {
        t = a + h;
        jt = fn(t);
      } else {
        // Safeguarded Newton on g' (decreasing here), bisection when a step leaves the
        // bracket; it starts where the control polygon turns.
        Scalar lo = a, hi = a + h;
        int turn = 1;
        while (turn < D && b[turn + 1] > b[turn]) ++turn;
        t = a + h * Scalar(turn) / Scalar(D);
        // Stops when the slope's share of the bound below is within rtol / 4 of g (or at
        // round-off): the bound holds wherever the search stops, it is only tighter later.
        Scalar tj = t;
        for (int it = 0; it < 60; ++it) {
          jt = fn(t);
          tj = t;
          if (std::abs(jt.dg) * h <= Scalar(0.25) * rtol * std::abs(jt.g) || jt.dg == Scalar(0)) break;
          if (jt.dg > Scalar(0)) {
            lo = t;
          } else {
            hi = t;
          }
          Scalar next = (jt.ddg < Scalar(0)) ? t - jt.dg / jt.ddg : Scalar(0.5) * (lo + hi);
          if (!(next > lo && next < hi)) next = Scalar(0.5) * (lo + hi);
          if (std::abs(next - t) <= Scalar(2) * eps || hi - lo <= Scalar(4) * eps) break;
          t = next;
        }
        t = tj;  // where jt was evaluated
      }
      note(jt.g, t);
      const Scalar rise = std::max(jt.dg * (a - t), jt.dg * (a + h - t));
      const Scalar bound = jt.g + jt.eg + std::max(rise, Scalar(0)) + jt.edg * h +
                           Scalar(0.5) * curv * std::max(Scalar(0), d2max + Scalar(4) * m);
      if (bound <= enough()) {
        s.upper = std::max(s.upper, std::min(hull, bound));
        --top;
        continue;
      }
      // The curvature term's rounding margin is too coarse here: halve, the hull tightens.
    } else if (d2min >= Scalar(0)) {
      // Convex (up to round-off): g lies below its chord, whose top is an end value.
      const Scalar bound =
          std::max(b[0], b[D]) + m + Scalar(0.125) * curv * std::max(Scalar(0), Scalar(4) * m - d2min);
      if (bound <= enough()) {
        s.upper = std::max(s.upper, std::min(hull, bound));
        --top;
        continue;
      }
    }
    // Halve by de Casteljau: the left half replaces this node, the right half is pushed.
    // The sweeps w_i <- (w_i + w_(i+1)) / 2 run in the right half's coefficients: after sweep r,
    // entry D - r is final there (later sweeps stop below it) and entry 0 is the left half's
    // coefficient r. Two sweeps at a time: with a_i = w_i + w_(i+1), sweep r gives a_i / 2 and
    // sweep r + 1 gives (a_i + a_(i+1)) / 4, the same roundings (halving is exact), half the
    // loads, stores and loop steps.
    Node& right = stack[static_cast<std::size_t>(top)];
    Scalar* w = right.b.data();
    for (int i = 0; i <= D; ++i) w[i] = b[i];
    int r = 1;
    for (; r < D; r += 2) {
      const int n = D - r;  // entries 0..n-1 take sweep r + 1's values, entry n keeps sweep r's
      Scalar a = w[0] + w[1];
      nd.b[static_cast<std::size_t>(r)] = Scalar(0.5) * a;
      for (int i = 0; i < n; ++i) {
        const Scalar a_next = w[i + 1] + w[i + 2];
        w[i] = Scalar(0.25) * (a + a_next);
        a = a_next;
      }
      w[n] = Scalar(0.5) * a;
      nd.b[static_cast<std::size_t>(r + 1)] = w[0];
    }
    if (r == D) {  // D odd: the last sweep alone
      w[0] = Scalar(0.5) * (w[0] + w[1]);
      nd.b[static_cast<std::size_t>(D)] = w[0];
    }
    nd.h = right.h = Scalar(0.5) * h;
    right.a = a + Scalar(0.5) * h;
    nd.depth = right.depth = nd.depth + 1;
    note(right.b[0], right.a);
    ++top;
  }
}

/// falling(i + k, k) = (i + k)! / i! for i = 0..N - k (the factors of the k-th derivative's
/// coefficients), by the recurrence f_i = f_{i-1} (i + k) / i: every product and quotient
/// is an integer well below 2^53 (in double), so each entry equals Polynomial::falling exactly, at one
/// multiply and divide instead of k multiplies (it was an eighth of a maximum search).
template <int N, class Scalar>
inline std::array<Scalar, N + 1> falling_table(int k) {
  std::array<Scalar, N + 1> f{};
  f[0] = Polynomial<N, Scalar>::falling(k, k);
  for (int i = 1; i + k <= N; ++i)
    f[static_cast<std::size_t>(i)] = f[static_cast<std::size_t>(i - 1)] * Scalar(i + k) / Scalar(i);
  return f;
}

/// falling_table(k) made once per N and Scalar (a function-local static): the searches and
/// the steering estimate take it per call. Rows for k = 0..N; for k > N (no derivative left)
/// a row of zeros, which no caller reads (their loops run over the N - k + 1 <= 0 coefficients).
template <int N, class Scalar>
inline const std::array<Scalar, N + 1>& falling_row(int k) {
  static const std::array<std::array<Scalar, N + 1>, N + 1> rows = [] {
    std::array<std::array<Scalar, N + 1>, N + 1> r{};
    for (int j = 0; j <= N; ++j) r[static_cast<std::size_t>(j)] = falling_table<N, Scalar>(j);
    return r;
  }();
  static const std::array<Scalar, N + 1> none{};
  return (k >= 0 && k <= N) ? rows[static_cast<std::size_t>(k)] : none;
}

/// Gauss-Legendre rules on [0, 1] with n = 1..Cap points (row n: nodes x and weights w in
/// 0..n-1), made once per Cap and Scalar: Newton on the Legendre recurrence from the usual
/// cosine guesses, to round-off. An n-point rule integrates polynomials of degree 2n - 1
/// exactly.
template <int Cap, class Scalar>
struct GaussLegendre {
  std::array<std::array<Scalar, Cap>, Cap + 1> x{}, w{};
  GaussLegendre() {
    using std::abs;
    using std::cos;
    const Scalar pi = Scalar(3.14159265358979323846264338327950288L);
    for (int n = 1; n <= Cap; ++n) {
      for (int i = 0; i < n; ++i) {
        Scalar z = cos(pi * (Scalar(i) + Scalar(0.75)) / (Scalar(n) + Scalar(0.5)));
        // P_n(z) and P_n'(z) by the three-term recurrence
        auto legendre = [n](Scalar zz, Scalar& pn, Scalar& dpn) {
          Scalar p0 = Scalar(1), p1 = zz;  // P_0, P_1 -> P_(n-1), P_n
          for (int j = 2; j <= n; ++j) {
            const Scalar p2 = (Scalar(2 * j - 1) * zz * p1 - Scalar(j - 1) * p0) / Scalar(j);
            p0 = p1;
            p1 = p2;
          }
          pn = p1;
          dpn = Scalar(n) * (zz * p1 - p0) / (zz * zz - Scalar(1));
        };
        Scalar pn, dp;
        for (int it = 0; it < 100; ++it) {
          legendre(z, pn, dp);
          const Scalar dz = pn / dp;
          z -= dz;
          if (abs(dz) <= Scalar(4) * std::numeric_limits<Scalar>::epsilon()) break;
        }
        legendre(z, pn, dp);  // the slope at the node itself (the weight is sensitive to it)
        x[static_cast<std::size_t>(n)][static_cast<std::size_t>(i)] = (Scalar(1) - z) / Scalar(2);
        w[static_cast<std::size_t>(n)][static_cast<std::size_t>(i)] = Scalar(1) / ((Scalar(1) - z * z) * dp * dp);
      }
    }
  }
};

template <int Cap, class Scalar>
const GaussLegendre<Cap, Scalar>& gauss_legendre() {
  static const GaussLegendre<Cap, Scalar> rule;
  return rule;
}

}  // namespace detail

/// Adds to `search` the certified max over tau in [0, 1] of the squared Euclidean norm of
/// the k-th derivatives of axes[0..dims) (dims <= 3), each multiplied by `scale` first.
/// With a search shared across calls, a call whose bound cannot beat the best so far stops
/// after one bound: the maximum over many segments costs little more than the worst one.
template <int N, class Scalar>
void max_norm_search(const Polynomial<N, Scalar>* axes, int dims, int k, Scalar scale, Scalar rtol, int id,
                     detail::MaxSearch<Scalar>& search) {
  detail::FlatFunction<N + 1, Scalar> fn;
  fn.dims = std::min(dims, 3);
  fn.n = N - k + 1;
  fn.squared = true;
  const std::array<Scalar, N + 1>& fall = detail::falling_row<N, Scalar>(k);
  for (int d = 0; d < fn.dims; ++d)
    for (int i = 0; i < fn.n; ++i)
      fn.f[static_cast<std::size_t>(d)][static_cast<std::size_t>(i)] =
          axes[d].coefficients()(i + k) * fall[static_cast<std::size_t>(i)] * scale;
  detail::bernstein_max<N + 1, 2 * N + 1>(fn, rtol, id, search);
}

/// Adds to `search` the certified max over tau in [0, 1] of sign * p^(k) * scale.
template <int N, class Scalar>
void extreme_search(const Polynomial<N, Scalar>& p, int k, Scalar sign, Scalar scale, Scalar rtol, int id,
                    detail::MaxSearch<Scalar>& search) {
  detail::FlatFunction<N + 1, Scalar> fn;
  fn.dims = 1;
  fn.n = N - k + 1;
  fn.sign = sign;
  const std::array<Scalar, N + 1>& fall = detail::falling_row<N, Scalar>(k);
  for (int i = 0; i < fn.n; ++i)
    fn.f[0][static_cast<std::size_t>(i)] = p.coefficients()(i + k) * fall[static_cast<std::size_t>(i)] * scale;
  detail::bernstein_max<N + 1, N + 1>(fn, rtol, id, search);
}

/// extreme_search both ways at once: the certified max of p^(k) * scale into s_max and of
/// -p^(k) * scale into s_min (the same values as the two calls), one Bernstein form for both.
template <int N, class Scalar>
void extremes_search(const Polynomial<N, Scalar>& p, int k, Scalar scale, Scalar rtol, int id,
                     detail::MaxSearch<Scalar>& s_max, detail::MaxSearch<Scalar>& s_min) {
  detail::FlatFunction<N + 1, Scalar> fn;
  fn.dims = 1;
  fn.n = N - k + 1;
  const std::array<Scalar, N + 1>& fall = detail::falling_row<N, Scalar>(k);
  for (int i = 0; i < fn.n; ++i)
    fn.f[0][static_cast<std::size_t>(i)] =
        p.coefficients()(i + k) * fall[static_cast<std::size_t>(i)] * scale;
  detail::bernstein_extremes(fn, rtol, id, &s_max, &s_min);
}

/// Certified max over tau in [0, 1] of the Euclidean norm of the k-th derivatives of
/// axes[0..dims): value is an upper bound of the true maximum, above it by at most rtol
/// (relative, on the square) plus round-off; t is where the largest value found lies.
/// Bernstein bounds and branch and bound, no roots (max_norm() is the root-based one).
template <int N, class Scalar>
Extremum<Scalar> max_norm_bound(const Polynomial<N, Scalar>* axes, int dims, int k, Scalar rtol = Scalar(1e-12)) {
  if (k > N || dims < 1) return Extremum<Scalar>{Scalar(0), Scalar(0)};
  detail::MaxSearch<Scalar> s;
  max_norm_search(axes, dims, k, Scalar(1), rtol, 0, s);
  return Extremum<Scalar>{s.best_t, std::sqrt(std::max(std::max(s.upper, s.best), Scalar(0)))};
}

/// Certified max |p^(k)| over tau in [0, 1] (value >= the true maximum, within rtol plus
/// round-off; t where the largest value found lies). Polynomial::max_abs is root-based.
template <int N, class Scalar>
Extremum<Scalar> max_abs_bound(const Polynomial<N, Scalar>& p, int k, Scalar rtol = Scalar(1e-12)) {
  if (k > N) return Extremum<Scalar>{Scalar(0), Scalar(0)};
  detail::MaxSearch<Scalar> s;
  extreme_search(p, k, Scalar(1), Scalar(1), rtol, 0, s);
  extreme_search(p, k, Scalar(-1), Scalar(1), rtol, 1, s);
  return Extremum<Scalar>{s.best_t, std::max(std::max(s.upper, s.best), Scalar(0))};
}

/// Certified signed maximum (largest) or minimum of p^(k) over tau in [0, 1]: on the safe
/// side (>= the maximum, <= the minimum), within rtol plus round-off.
template <int N, class Scalar>
Extremum<Scalar> extreme_bound(const Polynomial<N, Scalar>& p, int k, bool largest, Scalar rtol = Scalar(1e-12)) {
  if (k > N) return Extremum<Scalar>{Scalar(0), Scalar(0)};
  detail::MaxSearch<Scalar> s;
  const Scalar sign = largest ? Scalar(1) : Scalar(-1);
  extreme_search(p, k, sign, Scalar(1), rtol, 0, s);
  return Extremum<Scalar>{s.best_t, sign * std::max(s.upper, s.best)};
}

}  // namespace flatrate
