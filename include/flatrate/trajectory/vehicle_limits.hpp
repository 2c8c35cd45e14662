// flatrate — limits the vehicle has (issue 25 part 6): the mass-normalized thrust
// c(t) = |a(t) + g e_z| within [thrust_min, thrust_max] and the body rate perpendicular to the
// thrust, bounded by |j(t)| / c(t) (eq 14: w_x = -y_B.j / T, w_y = x_B.j / T, so
// |(w_x, w_y)| <= |j| / c), at most body_rate. Certified like the derivative limits (upper
// bounds from Bernstein forms and branch and bound, not sampling) and found for a uniform time
// scale f (t -> f t, derivative k divided by f^k), which is not a power law here:
// c_f^2 = |a|^2 / f^4 + 2 g a_z / f^2 + g^2. docs/trajectory.md ("Limits the vehicle has")
// derives the per-point factors below and explains the search.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

#include "flatrate/control/types.hpp"  // kGravity
#include "flatrate/polynomial.hpp"
#include "flatrate/status.hpp"
#include "flatrate/trajectory/trajectory.hpp"

namespace flatrate {
namespace trajectory {

/// Limits of the vehicle on a trajectory (zero: none). Thrust is mass-normalized [m/s^2] as
/// everywhere in flatrate; the margins for control are already taken off (vehicle_limits() in
/// trajectory/vehicle_limits_model.hpp derives them from a VehicleModel).
template <class Scalar = double>
struct VehicleLimits {
  Scalar thrust_min = Scalar(0);  ///< c(t) >= thrust_min [m/s^2], below g; 0 = none
  Scalar thrust_max = Scalar(0);  ///< c(t) <= thrust_max [m/s^2], above g; 0 = none
  Scalar body_rate = Scalar(0);   ///< |j(t)| / c(t) <= body_rate [rad/s]; 0 = none

  bool any() const { return thrust_min > Scalar(0) || thrust_max > Scalar(0) || body_rate > Scalar(0); }

  /// kInvalidArgument for a negative, NaN or infinite field; kInfeasible for a thrust_max not
  /// above g or a thrust_min not below it (a trajectory starts and ends at hover, c = g, and
  /// slowing down brings c towards g, never past it).
  Error validate() const {
    const Scalar v[3] = {thrust_min, thrust_max, body_rate};
    static const char* const kNames[3] = {"thrust_min", "thrust_max", "body_rate"};
    static const char* const kUnits[3] = {"m/s^2", "m/s^2", "rad/s"};
    for (int i = 0; i < 3; ++i)
      if (!(v[i] >= Scalar(0) && std::isfinite(v[i])))
        return make_error(Status::kInvalidArgument, "vehicle limit %s must be >= 0 and finite (0: none), got %g %s",
                          kNames[i], static_cast<double>(v[i]), kUnits[i]);
    const Scalar g = Scalar(kGravity);
    if (thrust_max > Scalar(0) && !(thrust_max > g))
      return make_error(Status::kInfeasible,
                        "thrust limit %g m/s^2 (with its margin) is not above gravity %g m/s^2: the vehicle cannot "
                        "hover, no time allocation satisfies it",
                        static_cast<double>(thrust_max), static_cast<double>(g));
    if (thrust_min > Scalar(0) && !(thrust_min < g))
      return make_error(Status::kInfeasible,
                        "minimum thrust %g m/s^2 (with its margin) is not below gravity %g m/s^2: the vehicle cannot "
                        "hover, no time allocation satisfies it",
                        static_cast<double>(thrust_min), static_cast<double>(g));
    return ok_error();
  }
};

/// Certified values of the vehicle limits' functions over a trajectory at a time scale f.
template <class Scalar>
struct VehicleCheck {
  bool ok = true;   ///< every given limit holds (within the slack)
  int failed = -1;  ///< which failed first: 0 thrust_max, 1 thrust_min, 2 body_rate
  /// Where each search found its largest value (segment, tau in [0, 1]; -1: below the limit).
  int segment[3] = {-1, -1, -1};
  Scalar tau[3] = {0, 0, 0};
  Scalar thrust_max = Scalar(0);  ///< certified upper bound of max c [m/s^2] (searched without a floor)
  Scalar thrust_min = Scalar(0);  ///< certified lower bound of min c [m/s^2]
  bool nan = false;               ///< a coefficient was not finite: nothing certified
};

namespace detail {

/// Coefficients in tau of segment m's acceleration (k = 2) or jerk (k = 3), x, y, z (missing
/// axes zero), at time scale f: derivative k of the normalized polynomial / (f T)^k.
template <int N, class Scalar>
void vehicle_derivative(const Trajectory<N, Scalar>& tr, int m, int k, Scalar f,
                        std::array<std::array<Scalar, N + 1>, 3>& out) {
  const int n3 = std::min(tr.dims(), 3);
  const Scalar scale = Scalar(1) / ::flatrate::detail::power(f * tr.segment_time(m), k);
  const std::array<Scalar, N + 1>& fall = ::flatrate::detail::falling_row<N, Scalar>(k);
  for (int d = 0; d < 3; ++d) {
    out[static_cast<std::size_t>(d)].fill(Scalar(0));
    if (d >= n3 || k > N) continue;
    const auto& c = tr.normalized(m, d).coefficients();
    for (int i = 0; i + k <= N; ++i)
      out[static_cast<std::size_t>(d)][static_cast<std::size_t>(i)] = c(i + k) * fall[static_cast<std::size_t>(i)] * scale;
  }
}

/// The factor of one point: the smallest f such that the point's thrust and body rate, at time
/// scale f' >= f, stay within the limits (the branch of slow enough scales, which contains
/// f = infinity: hover). A = |a|^2, B = a_z, J = |j|^2 of the unscaled trajectory there; w_lo:
/// a known infeasible f^2 (0 if none) that brackets the body rate's root from below. w_known:
/// an f^2 the caller takes the maximum with anyway (the segment's kinematic factor squared; 0:
/// none): where the body rate is feasible there and its psi rises monotonically, the root is
/// below it and is not searched (the result is then w_known for that limit, and the caller's
/// maximum the same as with the root). docs/trajectory.md derives the closed forms.
template <class Scalar>
Scalar point_factor(const VehicleLimits<Scalar>& vl, Scalar A, Scalar B, Scalar J, Scalar w_lo = Scalar(0),
                    Scalar w_known = Scalar(0)) {
  const Scalar g = Scalar(kGravity);
  Scalar w = Scalar(0);  // f^2
  if (vl.thrust_max > Scalar(0)) {
    // c^2 = A u^2 + 2 g B u + g^2 <= T^2, u = 1 / f^2: u <= (T^2 - g^2) / (g B + sqrt(g^2 B^2 + A (T^2 - g^2)))
    const Scalar D = vl.thrust_max * vl.thrust_max - g * g;
    w = std::max(w, (g * B + std::sqrt(g * g * B * B + A * D)) / D);
  }
  if (vl.thrust_min > Scalar(0) && B < Scalar(0)) {
    // c^2 >= T^2: the smallest positive root u = (g^2 - T^2) / (-g B + sqrt(disc)), if real
    const Scalar D = g * g - vl.thrust_min * vl.thrust_min;
    const Scalar disc = g * g * B * B - A * D;
    if (disc >= Scalar(0)) w = std::max(w, (-g * B + std::sqrt(disc)) / D);
  }
  if (vl.body_rate > Scalar(0) && J > Scalar(0)) {
    // |j|^2 / f^6 <= r^2 c_f^2  <=>  psi(w) = w (A + 2 g B w + g^2 w^2) >= K = J / r^2, w = f^2:
    // the largest root of psi(w) = K, bracketed by [lo, hi] with psi(lo) < K <= psi(hi) on
    // [hi, inf) (|a + g w e_z| >= g w / 2 once w >= 2 |a| / g).
    const Scalar K = J / (vl.body_rate * vl.body_rate);
    // q(w) = psi(w) - K: q(0) = -K < 0, q >= 0 from hi on. q' = A + 4 g B w + 3 g^2 w^2 has
    // real roots w- <= w+ (both positive) only when B < 0 and 4 B^2 >= 3 A; then q rises to w-,
    // falls to w+, rises again. The largest root lies where q rises: in [w+, hi] when q(w+) < 0,
    // else in [0, w-] (or [0, hi] without critical points), where it is the only one.
    auto q = [&](Scalar x) { return x * (A + Scalar(2) * g * B * x + g * g * x * x) - K; };
    const Scalar disc = Scalar(16) * g * g * B * B - Scalar(12) * g * g * A;
    // q rises monotonically unless B < 0 and disc >= 0: then q(w_known) >= 0 puts the root at or
    // below w_known, which the caller's maximum covers (the steering's common case: the kinematic
    // limits bind, the vehicle's do not)
    if (w_known > Scalar(0) && !(B < Scalar(0) && disc >= Scalar(0)) && q(w_known) >= Scalar(0))
      return std::sqrt(std::max(w, w_known));
    Scalar hi = std::max(Scalar(2) * std::sqrt(A) / g, std::cbrt(Scalar(4) * K / (g * g)));
    Scalar lo = Scalar(0);
    if (B < Scalar(0) && disc >= Scalar(0)) {
      const Scalar sq = std::sqrt(disc);
      const Scalar w_plus = (-Scalar(4) * g * B + sq) / (Scalar(6) * g * g);
      const Scalar w_minus = A / (Scalar(3) * g * g * w_plus);  // product of the roots: A / (3 g^2)
      if (q(w_plus) < Scalar(0)) lo = std::min(w_plus, hi); else hi = std::min(w_minus, hi);
    }
    if (w_lo > lo && w_lo < hi) lo = w_lo;  // known infeasible (q(w_lo) < 0): the root is above
    // Safeguarded Newton on the rising q in [lo, hi]: hi stays on the feasible side. It ends
    // when a step is below 1e-13 of w (the next would be of its square); an end on the
    // infeasible side (a concave rise is approached from the left) steps 1e-12 past it.
    // Start at the root of the dominant term, min(K / A, (K / g^2)^(1/3)): an upper bound of the
    // root when B >= 0 (psi >= A w and >= g^2 w^3 then), a guess otherwise.
    const Scalar guess = std::min(A > Scalar(0) ? K / A : Scalar(INFINITY), std::cbrt(K / (g * g)));
    if (B >= Scalar(0) && guess < hi && q(guess) >= Scalar(0)) hi = guess;
    Scalar x = guess > lo && guess < hi ? guess : hi;
    for (int it = 0; it < 60 && hi - lo > Scalar(4) * std::numeric_limits<Scalar>::epsilon() * hi; ++it) {
      const Scalar v = q(x);
      if (v >= Scalar(0)) hi = x; else lo = x;
      const Scalar dv = A + Scalar(4) * g * B * x + Scalar(3) * g * g * x * x;
      if (dv > Scalar(0) && std::abs(v) <= Scalar(1e-13) * x * dv) {  // the Newton step is below 1e-13 x
        if (v < Scalar(0)) {
          const Scalar c = x * (Scalar(1) + Scalar(1e-12));
          if (c < hi && q(c) >= Scalar(0)) hi = c;
        }
        break;
      }
      Scalar next = dv > Scalar(0) ? x - v / dv : Scalar(0.5) * (lo + hi);
      if (!(next > lo && next < hi)) next = Scalar(0.5) * (lo + hi);
      x = next;
    }
    w = std::max(w, hi);
  }
  return std::sqrt(w);
}

/// A, B, J of point tau of segment m (unscaled), from its coefficients in tau.
template <int N, class Scalar>
void point_values(const std::array<std::array<Scalar, N + 1>, 3>& acc, const std::array<std::array<Scalar, N + 1>, 3>& jerk,
                  Scalar tau, Scalar& A, Scalar& B, Scalar& J) {
  A = B = J = Scalar(0);
  for (int d = 0; d < 3; ++d) {
    const Scalar a = ::flatrate::detail::horner(acc[static_cast<std::size_t>(d)].data(), N - 1, tau);
    const Scalar j = ::flatrate::detail::horner(jerk[static_cast<std::size_t>(d)].data(), N - 2, tau);
    A += a * a;
    J += j * j;
    if (d == 2) B = a;
  }
}

}  // namespace detail

/// An estimate (not a certificate) of the vehicle factor of segment m, for steering: the
/// largest point_factor of 16 points of [0, 1] (a lower bound of the certified one). f_known:
/// a factor the caller takes the maximum with (point_factor's w_known = f_known^2; 0: none):
/// max(f_known, result) is the same as without it, and cheaper.
template <int N, class Scalar>
Scalar vehicle_steering_factor(const Trajectory<N, Scalar>& tr, int m, const VehicleLimits<Scalar>& vl,
                               Scalar f_known = Scalar(0)) {
  std::array<std::array<Scalar, N + 1>, 3> acc, jerk;
  detail::vehicle_derivative(tr, m, 2, Scalar(1), acc);
  detail::vehicle_derivative(tr, m, 3, Scalar(1), jerk);
  constexpr int kSamples = 16;
  Scalar f = Scalar(0);
  for (int s = 0; s < kSamples; ++s) {
    Scalar A, B, J;
    detail::point_values<N>(acc, jerk, Scalar(s) / Scalar(kSamples - 1), A, B, J);
    f = std::max(f, detail::point_factor(vl, A, B, J, Scalar(0), f_known * f_known));
    if (std::isnan(A + J)) return Scalar(NAN);
  }
  return f;
}

namespace detail {

/// g(tau) = w_j sum_d j_d(tau)^2 - w_a sum_d a_d(tau)^2 + k0 on [0, 1] (a: na coefficients per
/// axis, j: nj), evaluated with bounds on its rounding like FlatFunction's squared norm: the
/// function the certified searches of the thrust's lower end and of the body rate maximize.
template <int N, class Scalar>
struct SignedSquares {
  int na = 0, nj = 0;
  Scalar w_a = Scalar(1), w_j = Scalar(0), k0 = Scalar(0);
  std::array<std::array<Scalar, N + 1>, 3> a{}, j{};
  std::array<Scalar, 3> a_abs{}, da_abs{}, j_abs{}, dj_abs{};

  void finish() {
    for (int d = 0; d < 3; ++d) {
      const std::size_t du = static_cast<std::size_t>(d);
      a_abs[du] = da_abs[du] = j_abs[du] = dj_abs[du] = Scalar(0);
      for (int i = 0; i < na; ++i) {
        a_abs[du] += std::abs(a[du][static_cast<std::size_t>(i)]);
        da_abs[du] += Scalar(i) * std::abs(a[du][static_cast<std::size_t>(i)]);
      }
      for (int i = 0; i < nj; ++i) {
        j_abs[du] += std::abs(j[du][static_cast<std::size_t>(i)]);
        dj_abs[du] += Scalar(i) * std::abs(j[du][static_cast<std::size_t>(i)]);
      }
    }
  }

  ::flatrate::detail::Jet<Scalar> operator()(Scalar t) const {
    const Scalar eps = std::numeric_limits<Scalar>::epsilon();
    ::flatrate::detail::Jet<Scalar> out;
    Scalar mag = std::abs(k0), dmag = Scalar(0);
    auto add = [&](const std::array<Scalar, N + 1>& c, int n, Scalar w, Scalar c_abs, Scalar dc_abs) {
      if (n <= 0 || w == Scalar(0)) return;
      Scalar p, dp, ddp;
      ::flatrate::detail::horner3(c.data(), n, t, p, dp, ddp);
      const Scalar rho = Scalar(2 * n + 2) * eps;
      const Scalar ep = rho * c_abs, edp = rho * dc_abs, aw = std::abs(w);
      out.g += w * p * p;
      out.dg += w * Scalar(2) * p * dp;
      out.ddg += w * Scalar(2) * (dp * dp + p * ddp);
      out.eg += aw * (Scalar(2) * std::abs(p) * ep + ep * ep);
      out.edg += aw * Scalar(2) * (std::abs(dp) * ep + std::abs(p) * edp + ep * edp);
      mag += aw * p * p;
      dmag += aw * Scalar(2) * std::abs(p * dp);
    };
    for (std::size_t d = 0; d < 3; ++d) {
      add(a[d], na, -w_a, a_abs[d], da_abs[d]);
      add(j[d], nj, w_j, j_abs[d], dj_abs[d]);
    }
    out.g += k0;
    out.eg += Scalar(4) * eps * mag;
    out.edg += Scalar(4) * eps * dmag;
    return out;
  }
};

/// Bernstein coefficients (degree D >= 2 (n - 1)) of sum_d x_d(tau)^2, x_d with n coefficients
/// (ascending, on [0, 1]), and a bound on their rounding error (*err): each axis to Bernstein
/// form (BernsteinTables' bound), the product in Bernstein form (weights C(q, i) C(q, k) / C(2q, l),
/// as bernstein_max), then degree elevation to D (convex combinations).
template <int N, class Scalar>
void bernstein_squares(const std::array<std::array<Scalar, N + 1>, 3>& x, int n, int D, Scalar* out, Scalar* err) {
  constexpr int Cap = N + 1;
  const Scalar eps = std::numeric_limits<Scalar>::epsilon();
  const ::flatrate::detail::BernsteinTables<Cap, Scalar>& tab = ::flatrate::detail::bernstein_tables<Cap, Scalar>();
  const int q = n - 1;
  Eigen::Matrix<Scalar, Cap, 3> fa = Eigen::Matrix<Scalar, Cap, 3>::Zero();
  for (int d = 0; d < 3; ++d)
    for (int i = 0; i <= q; ++i) fa(i, d) = x[static_cast<std::size_t>(d)][static_cast<std::size_t>(i)];
  Eigen::Matrix<Scalar, Cap, 3> bd = tab.to_b[static_cast<std::size_t>(q)].lazyProduct(fa);
  for (int l = 0; l <= D; ++l) out[l] = Scalar(0);
  Scalar e = Scalar(0), mag = Scalar(0);
  const std::array<Scalar, 2 * Cap>& cq = tab.binom[static_cast<std::size_t>(q)];
  for (int d = 0; d < 3; ++d) {
    Scalar f_abs = Scalar(0), bm = Scalar(0);
    for (int i = 0; i <= q; ++i) {
      f_abs += std::abs(fa(i, d));
      bm = std::max(bm, std::abs(bd(i, d)));
    }
    const Scalar ef = Scalar(q + 3) * eps * f_abs;
    e += Scalar(2) * bm * ef + ef * ef + Scalar(q + 4) * eps * bm * bm;
    mag += (bm + ef) * (bm + ef);
    Scalar b[Cap];
    for (int i = 0; i <= q; ++i) b[i] = bd(i, d) * cq[static_cast<std::size_t>(i)];
    for (int i = 0; i <= q; ++i) {
      out[2 * i] += b[i] * b[i];
      for (int k = i + 1; k <= q; ++k) out[i + k] += Scalar(2) * b[i] * b[k];
    }
  }
  const std::array<Scalar, 2 * Cap>& c2 = tab.binom[static_cast<std::size_t>(2 * q)];
  for (int l = 1; l <= 2 * q; ++l) out[l] /= c2[static_cast<std::size_t>(l)];
  for (int deg = 2 * q; deg < D; ++deg) {  // elevate deg -> deg + 1
    out[deg + 1] = out[deg];
    for (int i = deg; i >= 1; --i) {
      const Scalar r = Scalar(i) / Scalar(deg + 1);
      out[i] = r * out[i - 1] + (Scalar(1) - r) * out[i];
    }
    e += Scalar(4) * eps * mag;
  }
  *err = (e + Scalar(4) * eps * mag) * (Scalar(1) + Scalar(8) * eps);
}

/// Adds segment m's certified max of fn (SignedSquares, its a and j filled) to s: Bernstein
/// coefficients of degree 2 (na - 1), a segment whose hull cannot beat s.best closed at once.
template <int N, class Scalar>
void signed_squares_search(SignedSquares<N, Scalar>& fn, Scalar rtol, int m, ::flatrate::detail::MaxSearch<Scalar>& s) {
  constexpr int BCap = 2 * N + 1;
  const Scalar eps = std::numeric_limits<Scalar>::epsilon();
  if (std::isnan(s.upper) || std::isnan(s.best)) return;  // nothing more is certified
  const int D = 2 * (fn.na - 1);
  std::array<Scalar, BCap> ga{}, gj{}, r{};
  Scalar ea = Scalar(0), ej = Scalar(0);
  bernstein_squares<N>(fn.a, fn.na, D, ga.data(), &ea);
  if (fn.w_j != Scalar(0) && fn.nj > 0) bernstein_squares<N>(fn.j, fn.nj, D, gj.data(), &ej);
  Scalar top = -Scalar(INFINITY), mag = std::abs(fn.k0);
  for (int l = 0; l <= D; ++l) {
    const std::size_t lu = static_cast<std::size_t>(l);
    r[lu] = fn.w_j * gj[lu] - fn.w_a * ga[lu] + fn.k0;
    mag = std::max(mag, std::abs(fn.w_j * gj[lu]) + std::abs(fn.w_a * ga[lu]) + std::abs(fn.k0));
    if (!(r[lu] <= top)) top = r[lu];
  }
  const Scalar m0 = std::abs(fn.w_j) * ej + std::abs(fn.w_a) * ea + Scalar(4) * eps * mag;
  if (top + m0 <= s.best) {  // the hull of the whole segment is below the best so far
    s.upper = std::max(s.upper, top + m0);
    return;
  }
  fn.finish();
  ::flatrate::detail::bernstein_search<N + 1, BCap>(fn, r.data(), D, m0, rtol, m, s);
}

}  // namespace detail

/// Certify the vehicle limits on trajectory tr scaled in time by f: c <= thrust_max (1 + slack),
/// c >= thrust_min (1 - slack), |j|^2 <= body_rate^2 (c^2 + 2 slack g^2). Certified maxima from
/// Bernstein bounds: the thrust's upper end is the squared norm of a + g e_z (max_norm's search),
/// its lower end the max of -|a + g e_z|^2 and the body rate the max of |j|^2 - r^2 c^2 + r^2 g^2
/// (detail::SignedSquares, their Bernstein coefficients from the axes' Bernstein forms). With
/// `floors` the searches start at the limits, so a segment below them closes after its first
/// bound (what the factor search needs; the reported thrust range is then only bounded by the
/// limits); without, the range is the certified one (the body rate's search always starts at
/// its limit). `order`: segments to visit first (as in
/// limited_max_all), or null.
template <int N, class Scalar>
VehicleCheck<Scalar> check_vehicle(const Trajectory<N, Scalar>& tr, const VehicleLimits<Scalar>& vl, Scalar f,
                                   Scalar rtol, Scalar slack, bool floors, const std::vector<int>* order = nullptr) {
  using ::flatrate::detail::MaxSearch;
  const Scalar eps = std::numeric_limits<Scalar>::epsilon();
  const Scalar g = Scalar(kGravity);
  const Scalar r2 = vl.body_rate * vl.body_rate;
  VehicleCheck<Scalar> out;
  MaxSearch<Scalar> s_hi, s_lo, s_rate;
  if (floors) {
    s_hi.best = vl.thrust_max * vl.thrust_max;
    s_lo.best = -vl.thrust_min * vl.thrust_min;
  }
  s_rate.best = r2 * g * g;  // its value is not reported: always started at the limit
  const bool want_hi = vl.thrust_max > Scalar(0) || !floors, want_lo = vl.thrust_min > Scalar(0) || !floors,
             want_rate = vl.body_rate > Scalar(0);
  detail::SignedSquares<N, Scalar> fn;
  fn.na = N - 1;  // coefficients of a
  fn.nj = N - 2;  // of j
  for (int i = 0; i < tr.num_segments(); ++i) {
    const int m = order ? (*order)[static_cast<std::size_t>(i)] : i;
    detail::vehicle_derivative(tr, m, 2, f, fn.a);
    fn.a[2][0] += g;  // a + g e_z
    if (want_hi) {
      ::flatrate::detail::FlatFunction<N + 1, Scalar> ff;
      ff.dims = 3;
      ff.n = fn.na;
      ff.squared = true;
      for (std::size_t d = 0; d < 3; ++d)
        for (int k = 0; k < fn.na; ++k) ff.f[d][static_cast<std::size_t>(k)] = fn.a[d][static_cast<std::size_t>(k)];
      ::flatrate::detail::bernstein_max<N + 1, 2 * N + 1>(ff, rtol, m, s_hi);
    }
    if (want_lo) {  // max of -c^2
      fn.w_a = Scalar(1);
      fn.w_j = Scalar(0);
      fn.k0 = Scalar(0);
      detail::signed_squares_search(fn, rtol, m, s_lo);
    }
    if (want_rate) {  // max of |j|^2 - r^2 c^2 + r^2 g^2
      detail::vehicle_derivative(tr, m, 3, f, fn.j);
      fn.w_a = r2;
      fn.w_j = Scalar(1);
      fn.k0 = r2 * g * g;
      detail::signed_squares_search(fn, rtol, m, s_rate);
    }
  }
  const Scalar margin = Scalar(1) + Scalar(32) * eps;  // the inputs a / (f T)^2 are rounded too
  auto top = [](const MaxSearch<Scalar>& s) { return std::max(s.upper, s.best); };
  out.nan = std::isnan(s_hi.upper) || std::isnan(s_lo.upper) || std::isnan(s_rate.upper) ||
            std::isnan(s_hi.best) || std::isnan(s_lo.best) || std::isnan(s_rate.best);
  const Scalar hi2 = tr.empty() ? g * g : top(s_hi) * margin;
  const Scalar lo2 = tr.empty() ? g * g : -top(s_lo) * (Scalar(2) - margin);
  out.thrust_max = std::sqrt(std::max(hi2, Scalar(0)));
  out.thrust_min = std::sqrt(std::max(lo2, Scalar(0)));
  const MaxSearch<Scalar>* s3[3] = {&s_hi, &s_lo, &s_rate};
  for (int q = 0; q < 3; ++q) {
    out.segment[q] = s3[q]->best_id;
    out.tau[q] = s3[q]->best_t;
  }
  bool fail[3] = {false, false, false};
  fail[0] = vl.thrust_max > Scalar(0) && !(out.thrust_max <= vl.thrust_max * (Scalar(1) + slack));
  fail[1] = vl.thrust_min > Scalar(0) && !(out.thrust_min >= vl.thrust_min * (Scalar(1) - slack));
  fail[2] = vl.body_rate > Scalar(0) && !tr.empty() &&
            !(top(s_rate) * margin <= r2 * g * g * (Scalar(1) + Scalar(2) * slack));
  for (int q = 0; q < 3; ++q)
    if (fail[q] || out.nan) {
      out.ok = false;
      if (out.failed < 0) out.failed = q;
    }
  return out;
}

/// The smallest uniform time scale f >= f_lo at which trajectory tr meets the vehicle limits,
/// certified by check_vehicle (slack 4 rtol): the largest point factor of 16 points per segment,
/// then, while the certificate fails, the point factor where the failing search found its largest
/// value (so f ends at the certified maximum of the point factors, not above it). f_lo when no
/// vehicle limit is given; NaN when a coefficient is not finite or 60 rounds do not certify.
template <int N, class Scalar>
Scalar vehicle_factor(const Trajectory<N, Scalar>& tr, const VehicleLimits<Scalar>& vl, Scalar f_lo, Scalar rtol,
                      const std::vector<int>* order = nullptr) {
  if (!vl.any() || tr.empty()) return f_lo;
  Scalar f = f_lo;
  for (int m = 0; m < tr.num_segments(); ++m) f = std::max(f, vehicle_steering_factor(tr, m, vl, f));
  if (!(f > Scalar(0)) || !std::isfinite(f)) return std::isnan(f) ? f : (f > Scalar(0) ? f : Scalar(NAN));
  const Scalar slack = Scalar(4) * rtol;
  std::array<std::array<Scalar, N + 1>, 3> acc, jerk;
  Scalar bump = slack;
  for (int round = 0; round < 60; ++round) {
    const VehicleCheck<Scalar> c = check_vehicle(tr, vl, f, rtol, slack, true, order);
    if (c.ok) return f;
    if (c.nan) return Scalar(NAN);
    Scalar next = f;
    for (int q = 0; q < 3; ++q) {
      if (c.segment[q] < 0) continue;
      detail::vehicle_derivative(tr, c.segment[q], 2, Scalar(1), acc);
      detail::vehicle_derivative(tr, c.segment[q], 3, Scalar(1), jerk);
      Scalar A, B, J;
      detail::point_values<N>(acc, jerk, c.tau[q], A, B, J);
      next = std::max(next, detail::point_factor(vl, A, B, J, f * f));
    }
    // Progress at least by the slack, doubling while the found points do not move f (a bound
    // that stays above the limit within the search's tolerance).
    if (next <= f * (Scalar(1) + slack)) {
      next = f * (Scalar(1) + bump);
      bump *= Scalar(2);
    }
    f = next;
  }
  return Scalar(NAN);
}

}  // namespace trajectory
}  // namespace flatrate
