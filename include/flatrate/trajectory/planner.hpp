// flatrate — time allocation (paper eq 26-27) around the fixed-time solve: initial
// times from the straight-line distance, the paper's per-segment rescaling (the same
// factor for all axes of a segment), damped so that it cannot run away, then one
// uniform scaling of all segments that makes the limits hold by construction, then a
// certificate from certified maxima (Bernstein bounds, not sampling). docs/trajectory.md explains why
// the literal iteration diverges and why this one converges.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

#include "flatrate/status.hpp"
#include "flatrate/trajectory/problem.hpp"
#include "flatrate/trajectory/solver.hpp"
#include "flatrate/trajectory/trajectory.hpp"
#include "flatrate/trajectory/vehicle_limits.hpp"

namespace flatrate {
namespace trajectory {

/// An axis-aligned box the position must stay in: a floor (lower z), and walls or a ceiling
/// when wanted. Unbounded (infinite) by default; NaN is rejected, lower <= upper per axis.
template <class Scalar = double>
struct PositionBox {
  Scalar lower[3] = {-Scalar(INFINITY), -Scalar(INFINITY), -Scalar(INFINITY)};  ///< [m]
  Scalar upper[3] = {Scalar(INFINITY), Scalar(INFINITY), Scalar(INFINITY)};     ///< [m]

  /// Only a floor: z >= z_min.
  static PositionBox floor(Scalar z_min) {
    PositionBox b;
    b.lower[2] = z_min;
    return b;
  }
  /// True when some side is finite.
  bool any() const {
    for (int d = 0; d < 3; ++d)
      if (std::isfinite(lower[d]) || std::isfinite(upper[d])) return true;
    return false;
  }
  /// kInvalidArgument for NaN, +inf lower, -inf upper or lower > upper.
  Error validate() const {
    for (int d = 0; d < 3; ++d)
      if (std::isnan(lower[d]) || std::isnan(upper[d]) || lower[d] > upper[d] || lower[d] == Scalar(INFINITY) ||
          upper[d] == -Scalar(INFINITY))
        return make_error(Status::kInvalidArgument, "position box: axis %c needs lower <= upper, got [%g, %g]",
                          "xyz"[d], static_cast<double>(lower[d]), static_cast<double>(upper[d]));
    return ok_error();
  }
};

/// Certified range of the position of a trajectory (x, y, z: the first min(dims, 3) dimensions)
/// from Bernstein bounds on the position polynomials (on the safe side), not sampling.
template <class Scalar>
struct PositionRange {
  Extremum<Scalar> min[3];  ///< signed minimum per axis and when [s] (unused axes 0)
  Extremum<Scalar> max[3];  ///< signed maximum per axis and when [s]
};

template <int N, class Scalar>
PositionRange<Scalar> position_range(const Trajectory<N, Scalar>& tr) {
  PositionRange<Scalar> r;
  for (int d = 0; d < std::min(tr.dims(), 3); ++d) tr.extremes_all(d, r.min[d], r.max[d]);
  return r;
}

/// Certify that a trajectory stays in `box` (certified extrema, position_range, with `tolerance` [m] of slack
/// for round-off). kInfeasible naming the axis, the side, how far and when when it leaves
/// the box; kInvalidArgument for a bad box. Uniform time scaling does not change the path,
/// so a plan that leaves the box needs other waypoints (or intermediate ones), not limits.
/// This form checks a range already certified (`dims` axes of it), as plan() does with its
/// PlanResult::position; the next one searches the trajectory for it (unless the box is bad
/// or unbounded).
template <class Scalar>
Error certify_position_box(const PositionRange<Scalar>& r, int dims, const PositionBox<Scalar>& box,
                           Scalar tolerance = Scalar(1e-9)) {
  {
    Error e = box.validate();
    if (!e.ok()) return e;
  }
  if (!box.any()) return ok_error();
  for (int d = 0; d < std::min(dims, 3); ++d) {
    const char axis = "xyz"[d];
    if (r.min[d].value < box.lower[d] - tolerance)
      return make_error(Status::kInfeasible,
                        "the reference leaves the position box: %c = %.4g m at t = %.4g s, below the %s %.4g m; add "
                        "or move waypoints there",
                        axis, static_cast<double>(r.min[d].value), static_cast<double>(r.min[d].t),
                        d == 2 ? "floor" : "lower bound", static_cast<double>(box.lower[d]));
    if (r.max[d].value > box.upper[d] + tolerance)
      return make_error(Status::kInfeasible,
                        "the reference leaves the position box: %c = %.4g m at t = %.4g s, above the %s %.4g m; add "
                        "or move waypoints there",
                        axis, static_cast<double>(r.max[d].value), static_cast<double>(r.max[d].t),
                        d == 2 ? "ceiling" : "upper bound", static_cast<double>(box.upper[d]));
  }
  return ok_error();
}

template <int N, class Scalar>
Error certify_position_box(const Trajectory<N, Scalar>& tr, const PositionBox<Scalar>& box,
                           Scalar tolerance = Scalar(1e-9)) {
  {
    Error e = box.validate();
    if (!e.ok() || !box.any()) return e;
  }
  return certify_position_box(position_range(tr), tr.dims(), box, tolerance);
}

/// Limits on the derivatives of position; zero means none, negative or NaN is rejected.
/// By default they bound the Euclidean norm over x, y, z; per_axis bounds each axis.
template <class Scalar = double>
struct Limits {
  Scalar velocity = Scalar(0);      ///< [m/s], 0 = unlimited
  Scalar acceleration = Scalar(0);  ///< [m/s^2]
  Scalar jerk = Scalar(0);          ///< [m/s^3]
  Scalar snap = Scalar(0);          ///< [m/s^4]
  bool per_axis = false;            ///< limit |x|, |y|, |z| separately instead of the norm
  /// Where the position must stay (a floor, a room): certified from Bernstein bounds after the
  /// time allocation; unbounded by default. Every waypoint must lie inside it.
  PositionBox<Scalar> box;
  /// What the vehicle has (issue 25 part 6): the thrust range and the body rate, certified
  /// like the derivative limits (trajectory/vehicle_limits.hpp). None by default.
  VehicleLimits<Scalar> vehicle;

  /// Limit of derivative k = 1..4 (0 when unlimited).
  Scalar of(int k) const {
    switch (k) {
      case 1: return velocity;
      case 2: return acceleration;
      case 3: return jerk;
      case 4: return snap;
    }
    return Scalar(0);
  }
  /// True when some limit bounds the time scale (a derivative or a vehicle limit).
  bool any() const { return velocity > 0 || acceleration > 0 || jerk > 0 || snap > 0 || vehicle.any(); }
};

/// Options of the time allocation.
template <class Scalar = double>
struct PlanOptions {
  int max_iterations = 12;             ///< per-segment rescaling iterations (eq 27), before the uniform step
  Scalar damping = Scalar(0.5);        ///< exponent beta of the per-segment factor, T <- T s^beta (1 = literal eq 27)
  Scalar damping_growth = Scalar(1.5); ///< beta grows by this after an accepted step (capped at 1), halves after a rejected one
  int max_rejections = 3;              ///< stop balancing after this many rejected steps in a row
  /// Near the end of the balancing one rejected step ends it (instead of max_rejections): when
  /// the last accepted step shortened the total by less than near_end_gain (relative), or when
  /// all factors are within near_end_range of each other. 0 and 0: always max_rejections.
  Scalar near_end_gain = Scalar(0.01);
  Scalar near_end_range = Scalar(0.1);
  Scalar balance_tol = Scalar(0.02);   ///< stop the per-segment phase when all factors are within this of each other
  Scalar tolerance = Scalar(1e-9);     ///< certificate: max <= limit (1 + tolerance)
  bool reduce_total_time = false;      ///< shorten segments one by one while the certified limits still hold
  int reduce_sweeps = 3;               ///< sweeps of the total-time reduction
};

/// Result of planning: the trajectory and what was achieved.
template <int N, class Scalar = double>
struct PlanResult {
  Status status = Status::kOk;       ///< kOk, or why not
  Message message;                   ///< what went wrong (empty on success)
  Trajectory<N, Scalar> trajectory;  ///< the certified trajectory (valid when usable(status))
  Scalar kkt_residual = Scalar(0);   ///< of the final solve (relative)
  Scalar error_estimate = Scalar(0); ///< of the final solve (SolveResult::error_estimate)
  Scalar cost = Scalar(0);           ///< eq (23) of the trajectory, all dimensions (Trajectory::cost)
  int iterations = 0;                ///< solves performed by the time allocation
  /// Certified maxima (upper bounds, within 1e-10 relative) of the norm (or per-axis max) of derivatives 1..4 (index 0 unused).
  Scalar max_value[5] = {0, 0, 0, 0, 0};
  /// Certified range of the position (always computed; checked against Limits::box).
  PositionRange<Scalar> position;
  /// Certified range [min, max] of the mass-normalized thrust |a + g e_z| [m/s^2], computed
  /// when Limits::vehicle has a limit (else 0, 0).
  Scalar thrust_range[2] = {0, 0};
  bool ok() const { return status == Status::kOk; }
};

/// Max of derivative k over segment m under the limit's metric (norm or per axis),
/// certified: an upper bound of the true maximum, above it by at most about rtol / 2
/// (relative) plus round-off (Bernstein bounds, Trajectory::max_norm_segment).
template <int N, class Scalar>
Scalar limited_max(const Trajectory<N, Scalar>& tr, int m, int k, bool per_axis, Scalar rtol = Scalar(1e-12)) {
  if (!per_axis) return tr.max_norm_segment(m, k, rtol).value;
  Scalar best = Scalar(0);
  for (int d = 0; d < std::min(tr.dims(), 3); ++d) best = std::max(best, tr.max_abs_segment(m, d, k, rtol).value);
  return best;
}

/// Adds segment m's derivative k under the limit's metric to a certified search: the
/// squared norm, or each axis's signed values both ways (per_axis), in seconds.
template <int N, class Scalar>
void limited_search(const Trajectory<N, Scalar>& tr, int m, int k, bool per_axis, Scalar rtol,
                    ::flatrate::detail::MaxSearch<Scalar>& search) {
  const int n3 = std::min(tr.dims(), 3);
  const Scalar scale = Scalar(1) / ::flatrate::detail::power(tr.segment_time(m), k);
  if (per_axis) {
    for (int d = 0; d < n3; ++d)
      for (const Scalar sign : {Scalar(1), Scalar(-1)}) extreme_search(tr.normalized(m, d), k, sign, scale, rtol, m, search);
  } else {
    max_norm_search<N, Scalar>(&tr.normalized(m, 0), n3, k, scale, rtol, m, search);
  }
}

/// The maximum a search certified, under the limit's metric (undoing the square of the norm).
template <class Scalar>
Scalar limited_top(const ::flatrate::detail::MaxSearch<Scalar>& search, bool per_axis) {
  const Scalar top = std::max(std::max(search.upper, search.best), Scalar(0));
  return per_axis ? top : std::sqrt(top);
}

/// Max of derivative k over the whole trajectory under the limit's metric, certified like
/// limited_max. Segments (and axes) that cannot beat the best value so far are discarded
/// after one Bernstein bound, so this costs little more than the worst segment.
/// `order`, when given, is the order to visit the segments in (a permutation of 0..M-1,
/// the likely largest first: the result is the same, the others are closed sooner).
template <int N, class Scalar>
Scalar limited_max_all(const Trajectory<N, Scalar>& tr, int k, bool per_axis, Scalar rtol = Scalar(1e-12),
                       const std::vector<int>* order = nullptr) {
  ::flatrate::detail::MaxSearch<Scalar> search;
  for (int i = 0; i < tr.num_segments(); ++i)
    limited_search(tr, order ? (*order)[static_cast<std::size_t>(i)] : i, k, per_axis, rtol, search);
  return tr.empty() ? Scalar(0) : limited_top(search, per_axis);
}

/// Time factor of eq (26)-(27) over segments [m0, m1): max over limited k of
/// (max_k / limit_k)^(1/k), certified like limited_max; NaN when a coefficient is not
/// finite. One search per derivative over the segments, started at the factor found so
/// far, so a segment or derivative that cannot raise it is discarded after its first bounds.
/// `order` (optional) visits the segments m0 + order[i - m0] instead, as in limited_max_all.
template <int N, class Scalar>
Scalar factor_over(const Trajectory<N, Scalar>& tr, int m0, int m1, const Limits<Scalar>& lim, Scalar rtol,
                   const std::vector<int>* order = nullptr) {
  Scalar s = Scalar(0);
  for (int k = 1; k <= 4; ++k) {
    const Scalar L = lim.of(k);
    if (!(L > Scalar(0))) continue;
    // Below max_k = L s^k derivative k does not matter: start the search's best there.
    ::flatrate::detail::MaxSearch<Scalar> search;
    const Scalar floor = L * std::pow(s, Scalar(k));
    search.best = lim.per_axis ? floor : floor * floor;
    for (int i = m0; i < m1; ++i)
      limited_search(tr, order ? m0 + (*order)[static_cast<std::size_t>(i - m0)] : i, k, lim.per_axis, rtol, search);
    const Scalar f = std::pow(limited_top(search, lim.per_axis) / L, Scalar(1) / Scalar(k));  // eq (26)-(27)
    if (std::isnan(f)) return f;  // a non-finite coefficient: nothing certified (plan() refuses it)
    s = std::max(s, f);
  }
  return s;
}

/// Per-segment time factor of eq (26)-(27); a segment with this factor applied has its
/// most critical derivative exactly at its limit.
template <int N, class Scalar>
Scalar segment_factor(const Trajectory<N, Scalar>& tr, int m, const Limits<Scalar>& lim, Scalar rtol = Scalar(1e-12)) {
  return factor_over(tr, m, m + 1, lim, rtol);
}

namespace detail {

/// The sample matrices of steering_factor: row j of V[k] holds the factors of the
/// normalized coefficients c_0..c_N in p^(k)(t_j), t_j = j / (kSamples - 1), so that the
/// samples of derivative k on all axes are one fixed-size product V[k] C (k = 1..4).
template <int N, class Scalar>
struct SteeringTable {
  static constexpr int kSamples = 16;
  Eigen::Matrix<Scalar, kSamples, N + 1> V[5];
  SteeringTable() {
    for (int k = 0; k <= 4; ++k) {
      V[k].setZero();
      for (int j = 0; j < kSamples; ++j) {
        const Scalar t = Scalar(j) / Scalar(kSamples - 1);
        Scalar tp = Scalar(1);  // t^(i - k)
        for (int i = k; i <= N; ++i) {
          V[k](j, i) = Polynomial<N, Scalar>::falling(i, k) * tp;
          tp *= t;
        }
      }
    }
  }
};

template <int N, class Scalar>
const SteeringTable<N, Scalar>& steering_table() {
  static const SteeringTable<N, Scalar> table;
  return table;
}

}  // namespace detail

/// An estimate (not a certificate) of segment m's factor, for steering only: each limited
/// derivative's metric sampled at 16 points of [0, 1] (one small matrix product for all
/// axes), the best refined by up to three Newton steps. A lower bound of segment_factor, close to
/// it unless a peak is narrower than a sixteenth of the segment; plan() certifies the
/// result with trajectory_factor anyway. No rounding bounds are carried (unlike the
/// certified searches): every value it returns is attained, which is all steering needs.
template <int N, class Scalar>
Scalar steering_factor(const Trajectory<N, Scalar>& tr, int m, const Limits<Scalar>& lim) {
  using Table = detail::SteeringTable<N, Scalar>;
  constexpr int kSamples = Table::kSamples;
  const Table& table = detail::steering_table<N, Scalar>();
  const int n3 = std::min(tr.dims(), 3);
  Eigen::Matrix<Scalar, N + 1, 3> coef = Eigen::Matrix<Scalar, N + 1, 3>::Zero();
  for (int d = 0; d < n3; ++d) coef.col(d) = tr.normalized(m, d).coefficients();
  const Scalar T = tr.segment_time(m);
  Scalar Tk = Scalar(1);  // T^k, by products (k <= 4)
  Scalar s = Scalar(0);
  for (int k = 1; k <= 4; ++k) {
    Tk *= T;
    const Scalar L = lim.of(k);
    if (!(L > Scalar(0)) || k > N) continue;
    const Scalar scale = Scalar(1) / Tk;
    // Samples of derivative k in normalized time, all axes (V[k] coef, column by column: the
    // columns below k of V[k] are zero); the scale is applied to g.
    Eigen::Matrix<Scalar, kSamples, 3> samples;
    for (int d = 0; d < 3; ++d) {
      Eigen::Matrix<Scalar, kSamples, 1> acc = table.V[k].col(N) * coef(N, d);
      for (int i = N - 1; i >= k; --i) acc += table.V[k].col(i) * coef(i, d);
      samples.col(d) = acc;
    }
    const std::array<Scalar, N + 1>& fall = ::flatrate::detail::falling_row<N, Scalar>(k);
    const int n = N - k + 1;  // coefficients of derivative k
    const int nd = lim.per_axis ? n3 : 1;
    Scalar top = Scalar(0);
    for (int a = 0; a < nd; ++a) {
      // g = |f|^2 (norm) or f^2 (per axis: |f| both ways at once), from the samples
      int bj = 0;
      Scalar best = Scalar(-1);
      for (int j = 0; j < kSamples; ++j) {
        const Scalar g = lim.per_axis ? samples(j, a) * samples(j, a) : samples.row(j).squaredNorm();
        if (g > best) {
          best = g;
          bj = j;
        }
      }
      best *= scale * scale;
      // The scaled derivative's coefficients of the axes in g, for the Newton steps on g.
      const int dims = lim.per_axis ? 1 : n3;
      std::array<std::array<Scalar, N + 1>, 3> f{};
      for (int d = 0; d < dims; ++d) {
        const int col = lim.per_axis ? a : d;
        for (int i = 0; i < n; ++i)
          f[static_cast<std::size_t>(d)][static_cast<std::size_t>(i)] =
              coef(i + k, col) * fall[static_cast<std::size_t>(i)] * scale;
      }
      auto g_at = [&](Scalar t) {
        Scalar g = Scalar(0);
        for (int d = 0; d < dims; ++d) {
          const Scalar p = ::flatrate::detail::horner(f[static_cast<std::size_t>(d)].data(), n, t);
          g += p * p;
        }
        return g;
      };
      // Up to three Newton steps on g' from the best sample; a step is kept while it raises g.
      // The jet at a step's end gives the value that decides it (no separate evaluation of g
      // there), the last step's end is evaluated alone. A step shorter than kShortStep ends the
      // refinement: Newton's next correction would be of its square, far below what steering
      // needs (on 400 random plans the totals moved by at most 1.2e-6 relative against three
      // full steps, no iteration count changed; bench/README.md, round 6).
      constexpr Scalar kShortStep = Scalar(3e-3);
      Scalar t = Scalar(bj) / Scalar(kSamples - 1);
      for (int it = 0; it <= 3; ++it) {
        if (it == 3) {  // the end of the last step
          const Scalar g = g_at(t);
          if (g > best) best = g;
          break;
        }
        // g, g' and g'' at t (g = sum_d p_d^2), by Horner on p, p' and p''/2
        Scalar g = Scalar(0), dg = Scalar(0), ddg = Scalar(0);
        for (int d = 0; d < dims; ++d) {
          Scalar p, dp, ddp;
          ::flatrate::detail::horner3(f[static_cast<std::size_t>(d)].data(), n, t, p, dp, ddp);
          g += p * p;
          dg += Scalar(2) * p * dp;
          ddg += Scalar(2) * (dp * dp + p * ddp);
        }
        if (it > 0) {  // t is the end of step it - 1: kept only when it raised g
          if (!(g > best)) break;
          best = g;
        }
        if (!(ddg < Scalar(0))) break;
        const Scalar next = std::min(std::max(t - dg / ddg, Scalar(0)), Scalar(1));
        const bool short_step = std::abs(next - t) <= kShortStep;
        t = next;
        if (short_step) it = 2;  // the next pass evaluates the end of this step alone
      }
      top = std::max(top, best);
    }
    const Scalar r = std::sqrt(top) / L;  // eq (26)-(27): f = r^(1/k)
    const Scalar f = k == 1 ? r : k == 2 ? std::sqrt(r) : k == 3 ? std::cbrt(r) : std::sqrt(std::sqrt(r));
    if (std::isnan(f)) return f;
    s = std::max(s, f);
  }
  if (lim.vehicle.any()) {  // the vehicle's limits, sampled the same way (vehicle_limits.hpp)
    const Scalar f = vehicle_steering_factor(tr, m, lim.vehicle, s);  // max(s, f): s need not be searched under
    if (std::isnan(f)) return f;
    s = std::max(s, f);
  }
  return s;
}

/// The factor of the whole trajectory, max_m segment_factor: the uniform time scale that
/// puts the most critical derivative exactly at its limit; with vehicle limits, the smallest
/// scale at or above it where they hold too (vehicle_factor). `order`: see limited_max_all.
template <int N, class Scalar>
Scalar trajectory_factor(const Trajectory<N, Scalar>& tr, const Limits<Scalar>& lim, Scalar rtol = Scalar(1e-12),
                         const std::vector<int>* order = nullptr) {
  const Scalar s = factor_over(tr, 0, tr.num_segments(), lim, rtol, order);
  return lim.vehicle.any() ? vehicle_factor(tr, lim.vehicle, s, rtol, order) : s;
}

/// The distance a vertex's fixed velocity needs to stop at the acceleration limit (|v|^2 / 2a,
/// or |v| times 1 s without one); 0 at rest.
template <class Scalar>
Scalar stopping_distance(const Vertex<Scalar>& v, int n3, const Limits<Scalar>& lim) {
  Scalar v2 = Scalar(0);
  for (int d = 0; d < n3; ++d)
    if (v.is_fixed(d, 1)) v2 += v.value(d, 1) * v.value(d, 1);
  if (!(v2 > Scalar(0))) return Scalar(0);
  return lim.acceleration > Scalar(0) ? v2 / (Scalar(2) * lim.acceleration) : std::sqrt(v2);
}

/// A vertex's fixed acceleration (and jerk) against the vehicle limits, which time scaling
/// cannot change either: kInfeasible when the thrust |a + g e_z| of the fixed components is
/// above thrust_max (1 + tolerance), or, with x, y, z all fixed, below thrust_min (1 - tolerance),
/// or |j| / c above body_rate (1 + tolerance) with acceleration and jerk all fixed.
template <class Scalar>
Error check_fixed_thrust(const Vertex<Scalar>& v, int i, int n3, const VehicleLimits<Scalar>& vl, Scalar tolerance) {
  if (!vl.any()) return ok_error();
  Scalar c2 = Scalar(0), j2 = Scalar(0);
  bool all_a = n3 == 3, all_j = n3 == 3;
  for (int d = 0; d < n3; ++d) {
    if (v.is_fixed(d, 2)) {
      const Scalar a = v.value(d, 2) + (d == 2 ? Scalar(kGravity) : Scalar(0));
      c2 += a * a;
    } else {
      all_a = false;
    }
    if (v.is_fixed(d, 3)) j2 += v.value(d, 3) * v.value(d, 3); else all_j = false;
  }
  const Scalar c = std::sqrt(c2);
  if (vl.thrust_max > Scalar(0) && c > vl.thrust_max * (Scalar(1) + tolerance))
    return make_error(Status::kInfeasible,
                      "waypoint %d fixes the acceleration at a thrust of %g m/s^2, above the vehicle's thrust limit "
                      "%g m/s^2: no time allocation can satisfy it (a start state beyond the limits?)",
                      i, static_cast<double>(c), static_cast<double>(vl.thrust_max));
  if (all_a && vl.thrust_min > Scalar(0) && c < vl.thrust_min * (Scalar(1) - tolerance))
    return make_error(Status::kInfeasible,
                      "waypoint %d fixes the acceleration at a thrust of %g m/s^2, below the vehicle's minimum thrust "
                      "%g m/s^2: no time allocation can satisfy it (a start state beyond the limits?)",
                      i, static_cast<double>(c), static_cast<double>(vl.thrust_min));
  if (all_a && all_j && vl.body_rate > Scalar(0) && std::sqrt(j2) > vl.body_rate * (Scalar(1) + tolerance) * c)
    return make_error(Status::kInfeasible,
                      "waypoint %d fixes the jerk and acceleration at a body rate |j| / c of %g rad/s, above the "
                      "vehicle's body-rate limit %g rad/s: no time allocation can satisfy it (a start state beyond "
                      "the limits?)",
                      i, static_cast<double>(c > Scalar(0) ? std::sqrt(j2) / c : Scalar(INFINITY)),
                      static_cast<double>(vl.body_rate));
  return ok_error();
}

/// A derivative k = 1..4 that a vertex fixes (a start state to replan from) above its limit:
/// no time allocation satisfies it, since scaling time leaves fixed values as they are.
/// kInfeasible naming the vertex and the derivative; the norm over the fixed x, y, z
/// components (or each axis with per_axis) against limit (1 + tolerance).
template <class Scalar>
Error check_fixed_derivatives(const Problem<Scalar>& pb, const Limits<Scalar>& lim, Scalar tolerance) {
  static const char* const kNames[5] = {"position", "velocity", "acceleration", "jerk", "snap"};
  static const char* const kUnits[5] = {"m", "m/s", "m/s^2", "m/s^3", "m/s^4"};
  const int n3 = std::min(pb.dims, 3);
  for (int i = 0; i < static_cast<int>(pb.vertices.size()); ++i) {
    const Vertex<Scalar>& v = pb.vertices[static_cast<std::size_t>(i)];
    const Error e = check_fixed_thrust(v, i, n3, lim.vehicle, tolerance);
    if (!e.ok()) return e;
    for (int k = 1; k <= 4; ++k) {
      const Scalar L = lim.of(k);
      if (!(L > Scalar(0))) continue;
      Scalar norm2 = Scalar(0), worst = Scalar(0);
      for (int d = 0; d < n3; ++d)
        if (v.is_fixed(d, k)) {
          norm2 += v.value(d, k) * v.value(d, k);
          worst = std::max(worst, std::abs(v.value(d, k)));
        }
      const Scalar value = lim.per_axis ? worst : std::sqrt(norm2);
      if (value > L * (Scalar(1) + tolerance))
        return make_error(Status::kInfeasible,
                          "waypoint %d fixes the %s at %g %s%s, above the limit %g: no time allocation can satisfy "
                          "it (a start state beyond the limits?)",
                          i, kNames[k], static_cast<double>(value), kUnits[k], lim.per_axis ? " on an axis" : "",
                          static_cast<double>(L));
    }
  }
  return ok_error();
}

/// Initial segment times: straight-line distance (x, y, z) at the speed limit with an
/// acceleration ramp (trapezoid, or triangle when the segment is too short to reach
/// vmax). Fails when two consecutive waypoints coincide and the first is at rest (names the index).
template <class Scalar>
Error initial_times(const Problem<Scalar>& pb, const Limits<Scalar>& lim, std::vector<Scalar>& times) {
  const int M = pb.num_segments();
  times.assign(static_cast<std::size_t>(M), Scalar(1));
  const int n3 = std::min(pb.dims, 3);
  for (int m = 0; m < M; ++m) {
    Scalar d2 = Scalar(0);
    for (int d = 0; d < n3; ++d) {
      const Scalar dx = pb.vertices[static_cast<std::size_t>(m + 1)].value(d, 0) -
                        pb.vertices[static_cast<std::size_t>(m)].value(d, 0);
      d2 += dx * dx;
    }
    Scalar dist = std::sqrt(d2);
    // Replanning (issue 25 part 5): a start in motion may have to go out and come back to the
    // same point; the way out is about the stopping distance of its velocity.
    if (!(dist > Scalar(0))) dist = stopping_distance(pb.vertices[static_cast<std::size_t>(m)], n3, lim);
    if (!(dist > Scalar(0)))
      return make_error(Status::kInvalidArgument,
                        "waypoints %d and %d are identical: give segment times (--times) or remove one", m, m + 1);
    // Without an acceleration limit a thrust limit gives the acceleration scale (T_max - g).
    const Scalar v = lim.velocity;
    const Scalar a = lim.acceleration > Scalar(0) || !(lim.vehicle.thrust_max > Scalar(0))
                         ? lim.acceleration
                         : lim.vehicle.thrust_max - Scalar(kGravity);
    Scalar T;
    if (v > Scalar(0) && a > Scalar(0)) {
      T = (dist >= v * v / a) ? dist / v + v / a : Scalar(2) * std::sqrt(dist / a);
    } else if (v > Scalar(0)) {
      T = dist / v;
    } else if (a > Scalar(0)) {
      T = Scalar(2) * std::sqrt(dist / a);
    } else {
      T = dist;  // 1 m/s; the rescaling below fixes it
    }
    times[static_cast<std::size_t>(m)] = T;
  }
  return ok_error();
}

namespace detail {

/// The uniform time scale for a problem with fixed non-zero derivatives (a start state to
/// replan from, issue 25 part 5). Scaling time then no longer scales every derivative (the
/// fixed ones stay), so trajectory_factor is not exact and iterating it can stop short of the
/// limits or run away: a longer trajectory does not always help, as a fixed acceleration held
/// over a longer time drives the velocity up, so the factor f(s) of the times scaled by s falls,
/// then rises again, and its feasible window can be narrow. The search: f on the grid
/// s0 2^(j/4), j = -12..24 (1/8x to 64x; s0: the scalable estimate), up to the first grid point
/// with f <= 1, or else a golden-section search for the minimum around the grid's smallest f; then bisection (to 1e-4) of the smallest feasible scale from the
/// infeasible point on its left. On success `times` and `sol` are those of that scale,
/// certified; kInfeasible when no scale satisfies the limits (the derivative furthest above
/// its limit named), or the solver's error. solve(times, out) solves the problem at `times`.
template <int N, class Scalar, class Solve>
Error scale_into_limits(Solve&& solve, const Limits<Scalar>& lim, Scalar rtol, const std::vector<int>* order,
                        Scalar s0, std::vector<Scalar>& times, SolveResult<N, Scalar>& sol) {
  const std::vector<Scalar> base = times;
  std::vector<Scalar> t(base.size());
  SolveResult<N, Scalar> trial, last_ok;
  Error failure = ok_error();
  // f(s): the factor at scale s; +inf where the maxima overflow (too long or too short), NaN
  // when the solve failed (then `failure` says why)
  auto factor_at = [&](Scalar s, SolveResult<N, Scalar>& out) {
    for (std::size_t m = 0; m < base.size(); ++m) t[m] = base[m] * s;
    solve(t, out);
    if (!out.ok()) {
      failure = Error{out.status, out.message};
      return Scalar(NAN);
    }
    const Scalar f = trajectory_factor(out.trajectory, lim, rtol, order);
    return std::isfinite(f) ? f : Scalar(INFINITY);
  };
  if (!(std::isfinite(s0) && s0 > Scalar(0))) s0 = Scalar(1);
  constexpr int kLo = -12, kHi = 24;  // quarter octaves
  const Scalar step = std::log(Scalar(2)) / Scalar(4);
  Scalar grid_f[kHi - kLo + 1];
  int best = 0, first_ok = -1;
  for (int j = kLo; j <= kHi && first_ok < 0; ++j) {
    const Scalar f = factor_at(s0 * std::exp(step * Scalar(j)), trial);
    if (std::isnan(f)) return failure;
    grid_f[j - kLo] = f;
    if (f < grid_f[best]) best = j - kLo;
    if (f <= Scalar(1)) {
      first_ok = j - kLo;
      std::swap(sol, trial);
    } else {
      std::swap(last_ok, trial);  // the last solved (for the message)
    }
  }
  Scalar hi = Scalar(0), lo = Scalar(0);
  if (first_ok >= 0) {
    hi = s0 * std::exp(step * Scalar(first_ok + kLo));
    lo = first_ok > 0 ? hi * std::exp(-step) : Scalar(0);
  } else {  // the minimum lies within a grid step of the smallest f
    const Scalar g = Scalar(0.6180339887498949);
    Scalar a = std::log(s0) + Scalar(best + kLo - 1) * step;
    Scalar b = a + Scalar(2) * step;
    for (int it = 0; it < 24 && hi == Scalar(0); ++it) {
      const Scalar c = b - g * (b - a), d = a + g * (b - a);
      const Scalar fc = factor_at(std::exp(c), trial);
      if (std::isnan(fc)) return failure;
      if (fc <= Scalar(1)) {
        hi = std::exp(c);
        lo = std::exp(a);
        std::swap(sol, trial);
        break;
      }
      const Scalar fd = factor_at(std::exp(d), trial);
      if (std::isnan(fd)) return failure;
      if (fd <= Scalar(1)) {
        hi = std::exp(d);
        lo = std::exp(c);
        std::swap(sol, trial);
        break;
      }
      std::swap(last_ok, trial);
      if (fc < fd) b = d; else a = c;
    }
  }
  if (hi == Scalar(0)) {
    int worst = 1;
    Scalar ratio = Scalar(0);
    if (last_ok.ok())
      for (int k = 1; k <= 4; ++k)
        if (lim.of(k) > Scalar(0)) {
          const Scalar r = limited_max_all(last_ok.trajectory, k, lim.per_axis, rtol, order) / lim.of(k);
          if (r > ratio) {
            ratio = r;
            worst = k;
          }
        }
    static const char* const kNames[5] = {"", "velocity", "acceleration", "jerk", "snap"};
    if (ratio <= Scalar(1) && lim.vehicle.any())
      return make_error(Status::kInfeasible,
                        "the fixed derivatives (a start state?) keep the vehicle limits (thrust, body rate) violated "
                        "at every time scale (plan from a state within the limits, or with more room)");
    return make_error(Status::kInfeasible,
                      "the fixed derivatives (a start state?) keep the %s above its limit at every time scale "
                      "(at least %.4g times the limit; plan from a state within the limits, or with more room)",
                      kNames[worst], static_cast<double>(std::max(ratio, Scalar(1))));
  }
  // bisect: the smallest feasible scale above lo (f(lo) > 1 or lo = 0)
  if (lo == Scalar(0)) lo = hi * std::exp(-step);
  while (hi > lo * (Scalar(1) + Scalar(1e-4))) {
    const Scalar mid = std::sqrt(lo * hi);
    const Scalar f = factor_at(mid, trial);
    if (std::isnan(f)) break;  // keep the certified upper end
    if (f <= Scalar(1)) {
      hi = mid;
      std::swap(sol, trial);
    } else {
      lo = mid;
    }
  }
  for (std::size_t m = 0; m < base.size(); ++m) times[m] = base[m] * hi;
  return ok_error();
}

}  // namespace detail

/// Plan with time allocation (eq 26-27). Requires positions fixed at every vertex
/// (the distances give the initial times) and at least one positive limit.
template <int N, class Scalar = double>
PlanResult<N, Scalar> plan(const Problem<Scalar>& pb, const Limits<Scalar>& lim,
                           const PlanOptions<Scalar>& opt = PlanOptions<Scalar>()) {
  PlanResult<N, Scalar> res;
  auto fail = [&](const Error& e) {
    res.status = e.status;
    res.message = e.message;
    return res;
  };
  {
    Error e = validate<N>(pb);
    if (!e.ok()) return fail(e);
  }
  for (int k = 1; k <= 4; ++k) {
    const Scalar L = lim.of(k);
    if (L < Scalar(0) || !std::isfinite(L))
      return fail(make_error(Status::kInvalidArgument, "limit on derivative %d must be positive, got %g", k,
                             static_cast<double>(L)));
  }
  {
    Error e = lim.vehicle.validate();  // negative or NaN fields are not any(): checked first
    if (!e.ok()) return fail(e);
  }
  if (!lim.any())
    return fail(make_error(Status::kInvalidArgument, "time allocation needs at least one positive limit"));
  if (lim.vehicle.any()) {
    if (pb.dims < 3)
      return fail(make_error(Status::kInvalidArgument,
                             "vehicle limits (thrust, body rate) need x, y, z: the problem has %d dimensions", pb.dims));
    Limits<Scalar> rest = lim;
    rest.vehicle.thrust_min = Scalar(0);
    if (!rest.any())
      return fail(make_error(Status::kInvalidArgument,
                             "a minimum thrust alone does not bound the time scale: give thrust_max, body_rate or a "
                             "derivative limit too"));
  }
  {
    Error e = lim.box.validate();
    if (!e.ok()) return fail(e);
  }
  for (int i = 0; i < static_cast<int>(pb.vertices.size()); ++i)
    for (int d = 0; d < std::min(pb.dims, 3); ++d)
      if (!pb.vertices[static_cast<std::size_t>(i)].is_fixed(d, 0))
        return fail(make_error(Status::kInvalidArgument,
                               "time allocation needs the position of waypoint %d (dimension %d) fixed", i, d));
  for (int i = 0; i < static_cast<int>(pb.vertices.size()); ++i)
    for (int d = 0; d < std::min(pb.dims, 3); ++d) {
      const Scalar x = pb.vertices[static_cast<std::size_t>(i)].value(d, 0);
      if (x < lim.box.lower[d] || x > lim.box.upper[d])
        return fail(make_error(Status::kInvalidArgument,
                               "waypoint %d has %c = %g m, outside the position box [%g, %g]", i, "xyz"[d],
                               static_cast<double>(x), static_cast<double>(lim.box.lower[d]),
                               static_cast<double>(lim.box.upper[d])));
    }
  {
    Error e = check_fixed_derivatives(pb, lim, opt.tolerance);
    if (!e.ok()) return fail(e);
  }
  std::vector<Scalar> times;
  {
    Error e = initial_times(pb, lim, times);
    if (!e.ok()) return fail(e);
  }
  // The problem is validated (above): its solves check only the durations.
  const detail::ReducedPattern pattern = detail::reduced_pattern<N>(pb);
  const int M = pb.num_segments();
  // Uniform time scaling is exact (derivative k scales by alpha^-k, the optimum of the
  // scaled problem is the scaled optimum) when every fixed derivative k >= 1 is zero.
  bool scalable = true;
  for (const Vertex<Scalar>& v : pb.vertices)
    for (int d = 0; d < pb.dims; ++d)
      for (int k = 1; k <= kMaxVertexDerivative; ++k)
        if (v.is_fixed(d, k) && v.value(d, k) != Scalar(0)) scalable = false;
  SolveResult<N, Scalar> sol;
  SolveWorkspace ws;  // one vertex storage for all the iterations' solves (issue 25, part 3)
  std::vector<Scalar> s(static_cast<std::size_t>(M));
  Scalar smin = 0, smax = 0;
  // The balancing phase needs the per-segment factors only to steer (the uniform step
  // and the certificate below use tight certified bounds): they are estimates from
  // samples (steering_factor), a tenth of the cost of a Bernstein search.
  // One message for every way the scale factor can fail to be a positive finite number
  // (limits so large or so small that the factors underflow or overflow).
  static constexpr const char* kNotFiniteMessage =
      "the plan's maxima are not finite (limits too large or too small for double precision?)";
  const Scalar tight_rtol = std::min(Scalar(0.1) * opt.tolerance, Scalar(1e-10));
  // Segment indices by decreasing factor (ties in index order).
  auto by_decreasing = [M](const std::vector<Scalar>& f, std::vector<int>& idx) {
    idx.resize(static_cast<std::size_t>(M));
    for (int m = 0; m < M; ++m) idx[static_cast<std::size_t>(m)] = m;
    std::stable_sort(idx.begin(), idx.end(),
                     [&f](int i, int j) { return f[static_cast<std::size_t>(i)] > f[static_cast<std::size_t>(j)]; });
  };
  // The order in which solve_at estimates the segments: by decreasing factor of the last
  // accepted solve, where a rejected candidate most likely shows its largest factor first.
  std::vector<int> visit(static_cast<std::size_t>(M));
  for (int m = 0; m < M; ++m) visit[static_cast<std::size_t>(m)] = m;
  // solve_at solves at times t and estimates every segment's factor (f, their range); false
  // when the solve fails, a factor is NaN or infinite, or all are zero. A candidate is rejected
  // when fmax t_sum >= reject_at: as soon as one factor shows that, the others are not needed
  // (fmax can only grow), and solve_at returns false with `rejected` set. The decisions are
  // those of the full evaluation, at the cost of the factors up to the first that rejects.
  auto solve_at = [&](const std::vector<Scalar>& t, SolveResult<N, Scalar>& out, std::vector<Scalar>& f,
                      Scalar& fmin, Scalar& fmax, Scalar t_sum, Scalar reject_at, bool& rejected) {
    rejected = false;
    detail::solve_validated_into<N, Scalar>(pb, pattern, t, false, ws, out);  // the cost: once, at the end
    ++res.iterations;
    if (!out.ok()) return false;
    fmin = Scalar(INFINITY);
    fmax = Scalar(0);
    for (int i = 0; i < M; ++i) {
      const int m = visit[static_cast<std::size_t>(i)];
      const Scalar fm = steering_factor(out.trajectory, m, lim);
      if (std::isnan(fm)) return false;  // a non-finite coefficient: nothing to steer by
      f[static_cast<std::size_t>(m)] = fm;
      fmin = std::min(fmin, fm);
      fmax = std::max(fmax, fm);
      if (std::isfinite(fm) && fm * t_sum >= reject_at) {
        rejected = true;
        return false;
      }
    }
    return std::isfinite(fmax) && fmax > Scalar(0);
  };
  auto sum = [](const std::vector<Scalar>& t) {
    Scalar x = Scalar(0);
    for (Scalar v : t) x += v;
    return x;
  };
  bool rejected = false;
  if (!solve_at(times, sol, s, smin, smax, Scalar(1), Scalar(INFINITY), rejected)) {
    if (sol.ok()) return fail(make_error(Status::kNumericalError, "%s", kNotFiniteMessage));
    res.status = sol.status;
    res.message = sol.message;
    return res;
  }
  // Phase 1: per-segment rescaling of eq (27), relative to the most critical segment (the
  // uniform step below sets the scale), damped (T <- T (s_m / s_max)^beta) and accepted
  // only when it lowers the certified total time alpha * sum(T): a descent, so it cannot
  // run away the way the literal iteration does (docs/trajectory.md).
  Scalar best_total = smax * sum(times);
  Scalar beta = opt.damping;
  int rejections = 0;
  // Rejected steps that end the balancing: max_rejections, or one near its end (see PlanOptions;
  // on 400 random problems the retries there found gains below 0.6 % at the cost of two solves).
  auto near_end_range = [&]() { return smax < smin * (Scalar(1) + opt.near_end_range); };
  bool near_end = near_end_range();
  std::vector<Scalar> cand(times.size()), sc(s.size());
  SolveResult<N, Scalar> sol_c;
  for (int it = 0; it < opt.max_iterations; ++it) {
    if (smax <= smin * (Scalar(1) + opt.balance_tol)) break;
    for (int m = 0; m < M; ++m) {
      Scalar f = std::pow(s[static_cast<std::size_t>(m)] / smax, beta);
      f = std::min(std::max(f, Scalar(0.5)), Scalar(2));
      cand[static_cast<std::size_t>(m)] = times[static_cast<std::size_t>(m)] * f;
    }
    if (rejections == 0) by_decreasing(s, visit);  // s changed: the likely largest first
    Scalar cmin = 0, cmax = 0;
    const Scalar cand_sum = sum(cand), accept_below = best_total * (Scalar(1) - Scalar(1e-9));
    if (!solve_at(cand, sol_c, sc, cmin, cmax, cand_sum, accept_below, rejected) && !rejected) break;
    if (!rejected && cmax * cand_sum < accept_below) {
      times.swap(cand);
      std::swap(sol, sol_c);
      s.swap(sc);
      smin = cmin;
      smax = cmax;
      const bool small_gain = cmax * cand_sum > best_total * (Scalar(1) - opt.near_end_gain);
      best_total = cmax * cand_sum;
      beta = std::min(Scalar(1), beta * opt.damping_growth);
      rejections = 0;
      near_end = small_gain || near_end_range();
    } else {
      beta *= Scalar(0.5);
      if (++rejections >= (near_end ? std::min(1, opt.max_rejections) : opt.max_rejections)) break;
    }
  }
  // Phase 2: uniform scaling by alpha = the certified factor of the whole trajectory
  // (tight bounds, pruned across segments): every limit holds, the most critical one is
  // active. Exact by construction when scalable (no re-solve, so no solver round-off);
  // otherwise re-solve and repeat.
  // The certified searches visit the segments by decreasing estimate: the most critical
  // segment first sets the value the others are compared with, so they close sooner.
  std::vector<int> order;
  by_decreasing(s, order);
  // certified: res.max_value holds the certified maxima of the final trajectory (see below).
  bool certified = false;
  Scalar alpha;
  if (scalable) {
    // One set of searches gives both the uniform scale and the certificate: the certified
    // maximum top_k of every derivative of the balanced trajectory, alpha = max over the limited
    // k of (top_k / L_k)^(1/k), and the maxima of the scaled trajectory are top_k / alpha^k.
    // That division is exact in the mathematics: scale_time changes only the durations, the
    // normalized polynomials stay, so derivative k of every segment is divided by alpha^k. What
    // is not exact is the rounding of the durations alpha T_m, of the scales 1 / T_m^k in the
    // searches and of the division: about (2 k + 4) eps relative, covered by kScaleMargin.
    Scalar top[5] = {0, 0, 0, 0, 0};
    alpha = Scalar(0);
    for (int k = 1; k <= 4; ++k) {
      top[k] = limited_max_all(sol.trajectory, k, lim.per_axis, tight_rtol, &order);
      const Scalar L = lim.of(k);
      if (L > Scalar(0)) alpha = std::max(alpha, std::pow(top[k] / L, Scalar(1) / Scalar(k)));  // eq (26)-(27)
      if (std::isnan(top[k])) alpha = top[k];
    }
    // The vehicle limits: the smallest scale at or above alpha where they hold (certified;
    // scaling by more only divides the maxima above by more).
    if (lim.vehicle.any()) alpha = vehicle_factor(sol.trajectory, lim.vehicle, alpha, tight_rtol, &order);
    if (!(std::isfinite(alpha) && alpha > Scalar(0)))
      return fail(make_error(Status::kNumericalError, "%s", kNotFiniteMessage));
    for (Scalar& T : times) T *= alpha;
    sol.trajectory.scale_time(alpha);
    const Scalar kScaleMargin = Scalar(32) * std::numeric_limits<Scalar>::epsilon();
    Scalar alpha_k = Scalar(1);
    certified = true;
    for (int k = 1; k <= 4; ++k) {
      alpha_k *= alpha;
      res.max_value[k] = top[k] / alpha_k * (Scalar(1) + kScaleMargin);
      // alpha^k out of range (limits far from the waypoints' scale): search the result instead
      if (!(std::isfinite(alpha_k) && alpha_k > Scalar(0))) certified = false;
    }
  } else {
    // Fixed non-zero derivatives: re-solve at the scaled times until the factor is 1. That
    // converges when the fixed values are small against the path's (the earlier behaviour); a
    // start state to replan from (issue 25 part 5) can make it stop short or run away, and
    // then the scale is searched from the balanced times (detail::scale_into_limits).
    const std::vector<Scalar> balanced = times;
    const SolveResult<N, Scalar> balanced_sol = sol;
    alpha = trajectory_factor(sol.trajectory, lim, tight_rtol, &order);
    if (!(std::isfinite(alpha) && alpha > Scalar(0)))
      return fail(make_error(Status::kNumericalError, "%s", kNotFiniteMessage));
    const Scalar alpha0 = alpha;
    // With vehicle limits the iteration ends on the feasible side (factor in [1 - tol / 2, 1]):
    // the body rate moves with f^-3 and more, a factor of 1 + tol / 2 could break its certificate.
    const bool feasible_side = lim.vehicle.any();
    const Scalar pad = feasible_side ? Scalar(1) + Scalar(0.25) * opt.tolerance : Scalar(1);
    auto done = [&](Scalar a) {
      return feasible_side ? (a <= Scalar(1) && a >= Scalar(1) - opt.tolerance * Scalar(0.5))
                           : std::abs(a - Scalar(1)) <= opt.tolerance * Scalar(0.5);
    };
    for (int rep = 0; rep < 8 && !done(alpha); ++rep) {
      for (Scalar& T : times) T *= feasible_side ? alpha * pad : alpha;
      detail::solve_validated_into<N, Scalar>(pb, pattern, times, false, ws, sol);
      ++res.iterations;
      if (!sol.ok()) {
        res.status = sol.status;
        res.message = sol.message;
        return res;
      }
      alpha = trajectory_factor(sol.trajectory, lim, tight_rtol, &order);
      if (!(std::isfinite(alpha) && alpha > Scalar(0))) break;
    }
    if (!(alpha <= (feasible_side ? Scalar(1) : Scalar(1) + opt.tolerance * Scalar(0.5)))) {  // stopped above a limit, or ran away
      times = balanced;
      sol = balanced_sol;
      auto solve_times = [&](const std::vector<Scalar>& t, SolveResult<N, Scalar>& out) {
        detail::solve_validated_into<N, Scalar>(pb, pattern, t, false, ws, out);
        ++res.iterations;
      };
      const Error e = detail::scale_into_limits<N, Scalar>(solve_times, lim, tight_rtol, &order, alpha0, times, sol);
      if (!e.ok()) return fail(e);
    }
  }
  // Optional: shorten segments one at a time while the certificate still holds.
  if (opt.reduce_total_time) {
    SolveResult<N, Scalar> trial;
    for (int sweep = 0; sweep < opt.reduce_sweeps; ++sweep) {
      for (int m = 0; m < M; ++m) {
        const Scalar T0 = times[static_cast<std::size_t>(m)];
        times[static_cast<std::size_t>(m)] = T0 * Scalar(0.9);
        detail::solve_validated_into<N, Scalar>(pb, pattern, times, false, ws, trial);
        ++res.iterations;
        const bool fine =
            trial.ok() && trajectory_factor(trial.trajectory, lim, tight_rtol, &order) <= Scalar(1) + opt.tolerance;
        if (fine) {
          sol = trial;
          certified = false;
        } else {
          times[static_cast<std::size_t>(m)] = T0;
        }
      }
    }
  }
  // Certificate from certified maxima (upper bounds within tight_rtol of the true ones).
  res.trajectory = sol.trajectory;
  res.kkt_residual = sol.kkt_residual;
  res.error_estimate = sol.error_estimate;
  res.cost = res.trajectory.cost(pb.cost_order());  // eq (23) of the certified trajectory
  for (int k = 1; k <= 4; ++k) {
    if (!certified) res.max_value[k] = limited_max_all(res.trajectory, k, lim.per_axis, tight_rtol, &order);
    const Scalar mx = res.max_value[k];
    const Scalar L = lim.of(k);
    if (L > Scalar(0) && !(mx <= L * (Scalar(1) + opt.tolerance))) {
      res.status = Status::kNotConverged;
      res.message.set("time allocation did not certify the limit on derivative %d: max %.6g > %.6g", k,
                      static_cast<double>(mx), static_cast<double>(L));
    }
  }
  if (lim.vehicle.any()) {  // certified on the final trajectory, unpruned (its range is reported)
    const VehicleCheck<Scalar> c = check_vehicle(res.trajectory, lim.vehicle, Scalar(1), tight_rtol, opt.tolerance, false, &order);
    res.thrust_range[0] = c.thrust_min;
    res.thrust_range[1] = c.thrust_max;
    if (!c.ok && res.ok()) {
      res.status = Status::kNotConverged;
      if (c.failed == 0)
        res.message.set("time allocation did not certify the thrust limit: max %.6g > %.6g m/s^2",
                        static_cast<double>(c.thrust_max), static_cast<double>(lim.vehicle.thrust_max));
      else if (c.failed == 1)
        res.message.set("time allocation did not certify the minimum thrust: min %.6g < %.6g m/s^2",
                        static_cast<double>(c.thrust_min), static_cast<double>(lim.vehicle.thrust_min));
      else
        res.message.set("time allocation did not certify the body-rate limit %.6g rad/s",
                        static_cast<double>(lim.vehicle.body_rate));
    }
  }
  res.position = position_range(res.trajectory);
  if (res.ok()) {
    const Error e = certify_position_box(res.position, res.trajectory.dims(), lim.box);
    if (!e.ok()) {
      res.status = e.status;
      res.message = e.message;
    }
  }
  return res;
}

// Explicit instances of plan() for N = 7, 9, 11 in double; see the end of solver.hpp.
#define FLATRATE_TRAJECTORY_PLAN_INSTANCES(EXTERN, N)                                               \
  EXTERN template PlanResult<N, double> plan<N, double>(const Problem<double>&, const Limits<double>&, \
                                                        const PlanOptions<double>&);
#if defined(FLATRATE_EXTERN_TEMPLATES)
FLATRATE_TRAJECTORY_PLAN_INSTANCES(extern, 7)
FLATRATE_TRAJECTORY_PLAN_INSTANCES(extern, 9)
FLATRATE_TRAJECTORY_PLAN_INSTANCES(extern, 11)
#endif

}  // namespace trajectory
}  // namespace flatrate
