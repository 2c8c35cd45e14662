// flatrate — control allocation, part 2 of 3: the method (paper eq 17; docs/allocation.md).
//
//   n^2 = B^+ u_i                                             (eq 17, the pseudo-inverse)
// computed per axis set by a thin SVD of the dimensionless rows An (one-sided Jacobi,
// detail/column_svd.hpp), with a rank and condition check
// (pseudo_inverse). When B^+ u_i leaves the box [lo, hi] of the rotors, desaturate() searches
// the whole box (the null space of the kept axes too) by small linear programs on the stack
// (detail/lp.hpp), in the order a SaturationPriority (allocation_policy.hpp) names, and takes
// among all n^2 producing the decided u_i the one closest to B^+ u_i (detail/box_least_squares.hpp).
// hover_margin() is the LP the policy's hover-margin rule asks. Every function reads an
// Effectiveness (effectiveness.hpp) and decides nothing about which axes to keep: that is the
// policy's. No heap, no transcendental call.
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "flatrate/allocation/detail/box_least_squares.hpp"
#include "flatrate/allocation/detail/column_svd.hpp"
#include "flatrate/allocation/detail/lp.hpp"
#include "flatrate/allocation/effectiveness.hpp"
#include "flatrate/control/math.hpp"

namespace flatrate {

/// The order in which saturation gives axes up (the policy's choice; allocation_policy.hpp):
/// first the axes of `scaled` are scaled together with their direction kept (only as far as
/// no value of the other axes can give them), then each axis of `nearest`, in order, gets the
/// feasible value nearest to its demand. Axes not kept (dropped) are skipped.
struct SaturationPriority {
  std::uint32_t scaled = kAxisRoll | kAxisPitch;
  int nearest[2] = {3, 2};  ///< axis indices of u_i: thrust, then yaw
};

namespace allocation {

/// pseudo_inverse() on a view: P is num x 4, column-major (entry (i, a) at [i + num a]),
/// written only when true. Cap: the storage class (capacity_class) of num.
template <class Scalar, int Cap>
FLATRATE_NOINLINE FLATRATE_COLD bool pseudo_inverse_view(const EffectivenessView<Scalar>& e, std::uint32_t keep, Scalar max_condition,
                                           Scalar* P, Scalar* condition) {
  const int num = e.num;
  int rows[4];
  int m = 0;
  for (int a = 0; a < 4; ++a)
    if ((keep >> a) & 1u) rows[m++] = a;
  Eigen::Matrix<Scalar, Cap, 4> W;  // At = An's kept rows, transposed: num x m
  for (int c = 0; c < m; ++c)
    for (int i = 0; i < num; ++i) W(i, c) = e.an(rows[c], i);
  Eigen::Matrix<Scalar, 4, 4> V;
  Eigen::Matrix<Scalar, 4, 1> sv;
  if (!detail::column_svd<Scalar>(W, num, m, V, sv)) return false;  // At V = W = U S
  Scalar s_max = sv(0), s_min = sv(0);
  for (int k = 1; k < m; ++k) {
    s_max = sv(k) > s_max ? sv(k) : s_max;
    s_min = sv(k) < s_min ? sv(k) : s_min;
  }
  if (!(s_max > Scalar(1e-9)) || !(s_min * max_condition >= s_max)) return false;
  // (An_kept)^+ = (At^+)^T = U S^-1 V^T = W S^-2 V^T  (num x m)
  for (int j = 0; j < 4 * num; ++j) P[j] = Scalar(0);
  for (int c = 0; c < m; ++c) {
    const int a = rows[c];
    for (int k = 0; k < m; ++k) {
      const Scalar f = V(c, k) / (sv(k) * sv(k) * e.k[a]);
      for (int i = 0; i < num; ++i) P[i + num * a] += W(i, k) * f;
    }
  }
  // A failed rotor's row is zero in exact arithmetic (its column of An is); the rotations leave
  // round-off there (1e-12), which would put B^+ u_i outside the failed rotor's [0, 0] box
  // on every call and send each allocation down the slow path.
  for (int i = 0; i < num; ++i)
    if ((e.failed >> i) & 1u)
      for (int a = 0; a < 4; ++a) P[i + num * a] = Scalar(0);
  *condition = s_max / s_min;
  return true;
}

/// (An_keep)^+ / k for the axes `keep` (AxisBit), in u_i units: n^2 = P u_i; the columns of
/// axes not kept are zero, and so are the rows of failed rotors. False (P, condition left
/// unchanged) when the kept rows are rank deficient or their condition number (singular
/// values of An's kept rows) exceeds max_condition.
template <class Scalar, int Rotors>
bool pseudo_inverse(const Effectiveness<Scalar, Rotors>& e, std::uint32_t keep, Scalar max_condition,
                    Eigen::Matrix<Scalar, Rotors, 4, Eigen::ColMajor, Effectiveness<Scalar, Rotors>::kCapacity, 4>* P,
                    Scalar* condition) {
  constexpr int kCap = capacity_class(Rotors);
  Scalar out[4 * kCap];
  if (!pseudo_inverse_view<Scalar, kCap>(view_of(e), keep, max_condition, out, condition)) return false;
  P->resize(e.num, 4);
  for (int j = 0; j < 4 * e.num; ++j) P->data()[j] = out[j];
  return true;
}

/// Hover margin of the axis set `keep` (AllocatorOptions::min_hover_margin): an LP over the
/// live rotors' normalized n^2, x_i = lo_i + d_i (s + p_i), d_i = hi_i - lo_i:
///   maximize s  s.t.  sum_i E_a,i d_i p_i + (sum_i E_a,i d_i) s = f_a - sum_i E_a,i lo_i
///                     (the kept axes a, f = [0, 0, 0, hover_thrust] scaled as the stages),
///                     p_i + q_i + 2 s = 1   (x_i <= hi_i - s d_i),
///                     p_i, q_i in [0, 3],  s in [-1, 1/2]
/// (p_i >= 0 is x_i >= lo_i + s d_i). -1 when infeasible (or not solved). On a view, Cap the
/// storage class of e.num.
template <class Scalar, int Cap>
FLATRATE_NOINLINE FLATRATE_COLD Scalar hover_margin_view(const EffectivenessView<Scalar>& e, std::uint32_t keep, Scalar hover_thrust) {
  detail::LinearProgram<Scalar, 4 + Cap, 2 * Cap + 1> lp;
  int live[Cap];
  int L = 0;
  for (int i = 0; i < e.num; ++i)
    if (e.hi[i] > e.lo[i]) live[L++] = i;
  if (L == 0) return Scalar(-1);
  int m = 0;
  const int s_col = 2 * L;
  lp.cols = 2 * L + 1;
  for (int a = 0; a < 4; ++a) {
    if (!((keep >> a) & 1u)) continue;
    Scalar f = a == 3 ? hover_thrust / e.k[a] * e.row_scale[a] : Scalar(0);
    Scalar sum = Scalar(0);
    for (int j = 0; j < L; ++j) {
      const int i = live[j];
      const Scalar c = e.an(a, i) * e.n2_scale * e.row_scale[a];
      const Scalar d = (e.hi[i] - e.lo[i]) / e.n2_scale;
      lp.E[m][j] = c * d;
      lp.E[m][L + j] = Scalar(0);
      sum += c * d;
      f -= c * e.lo[i] / e.n2_scale;
    }
    lp.E[m][s_col] = sum;
    lp.f[m] = f;
    ++m;
  }
  for (int j = 0; j < L; ++j, ++m) {
    for (int c = 0; c < lp.cols; ++c) lp.E[m][c] = Scalar(0);
    lp.E[m][j] = Scalar(1);
    lp.E[m][L + j] = Scalar(1);
    lp.E[m][s_col] = Scalar(2);
    lp.f[m] = Scalar(1);
  }
  lp.rows = m;
  for (int c = 0; c < 2 * L; ++c) {
    lp.lo[c] = Scalar(0);
    lp.hi[c] = Scalar(3);
    lp.c[c] = Scalar(0);
  }
  lp.lo[s_col] = Scalar(-1);
  lp.hi[s_col] = Scalar(0.5);
  lp.c[s_col] = Scalar(1);
  const auto sol = detail::lp_solve(lp, detail::lp_default_tolerance<Scalar>());
  return sol.status == detail::LpStatus::kOptimal ? sol.x[s_col] : Scalar(-1);
}

/// hover_margin_view() of an Effectiveness.
template <class Scalar, int Rotors>
Scalar hover_margin(const Effectiveness<Scalar, Rotors>& e, std::uint32_t keep, Scalar hover_thrust) {
  return hover_margin_view<Scalar, capacity_class(Rotors)>(view_of(e), keep, hover_thrust);
}

/// The saturated path: prioritized allocation by small linear programs.
///
/// When B^+ u_i leaves the box [lo, hi], every stage is a linear program over n^2 in the box
/// (detail::lp_solve), in the order of a SaturationPriority (the default:
///   1. roll/pitch: the largest alpha in [0, 1] such that alpha (u_roll, u_pitch) is produced
///      exactly (direction kept), thrust and yaw free;
///   2. thrust: the demanded T when feasible with those roll/pitch, else the nearest feasible
///      T (the largest or the smallest one: "as little as needed");
///   3. yaw: the demanded yaw when feasible with roll/pitch/thrust fixed, else the nearest
///      feasible yaw), then a feasible n^2 producing exactly these values.
/// Rows are the dimensionless An scaled to max |entry| 1, n^2 scaled by the largest n_max^2,
/// so tolerances are relative. docs/allocation.md.
/// On a view (Cap: the storage class of e.num, capacity_class; P num x 4 column-major), one
/// body for every rotor count of a class; Desaturation below is its door for an Effectiveness.
template <class Scalar, int Cap>
class DesaturationView {
 public:
  using Eff = EffectivenessView<Scalar>;
  static constexpr int kCapacity = Cap;
  using Vector4 = Eigen::Matrix<Scalar, 4, 1>;

  /// Writes n2 (B^+ u_i on entry, P u), returns the saturated axes (AxisBit) of the kept set
  /// `keep`; *tie tells whether the least-squares tie-break converged (left as it was when
  /// tie_break is false).
  FLATRATE_NOINLINE static std::uint32_t run(const Eff& e, const Scalar* P, std::uint32_t keep,
                                             const SaturationPriority& order, bool tie_break, const Vector4& u,
                                             Scalar* n2, bool* tie) {
    const int num = e.num;
    Scalar p[kCapacity];  // B^+ u_i (eq 17), scaled like the LPs' variables
    for (int i = 0; i < num; ++i) p[i] = n2[i] / e.n2_scale;
    int axes[4];
    Scalar targets[4];
    int rows = 0;
    for (int a = 0; a < 4; ++a)
      if ((order.scaled >> a) & (keep >> a) & 1u) {
        axes[rows] = a;
        targets[rows++] = u(a);
      }
    LpSolution lp;
    std::uint32_t saturated = 0;
    bool ok = true;
    // 1. the scaled group (roll/pitch), direction kept
    Scalar alpha = Scalar(1);
    bool demand = false;
    for (int r = 0; r < rows; ++r) demand = demand || targets[r] != Scalar(0);
    if (demand) {
      ok = lp_stage(e, rows, axes, targets, true, -1, Scalar(1), &lp);
      alpha = ok ? lp.x[num] : Scalar(0);
      if (alpha >= Scalar(1) - tol()) alpha = Scalar(1);
      if (alpha < Scalar(1)) {
        for (int r = 0; r < rows; ++r) {
          if (targets[r] != Scalar(0)) saturated |= 1u << axes[r];
          targets[r] *= alpha;
        }
      }
    }
    // 2., 3. the nearest feasible value of each further axis (thrust, yaw), then a point
    // producing exactly what was decided
    for (int a : order.nearest) {
      if (!((keep >> a) & 1u)) continue;
      if (!ok) break;
      Scalar got = u(a);
      ok = nearest(e, rows, axes, targets, a, u(a), &got, &lp);
      if (ok && got != u(a)) saturated |= 1u << a;
      if (ok) ++rows;
    }
    if (ok) {
      LpSolution exact;
      if (lp_stage(e, rows, axes, targets, false, -1, Scalar(1), &exact)) lp = exact;
    }
    if (ok) {
      Scalar x[kCapacity];
      for (int i = 0; i < num; ++i) x[i] = lp.x[i];
      if (tie_break) *tie = closest(e, rows, axes, p, x);
      for (int i = 0; i < num; ++i) n2[i] = math::clamp(x[i] * e.n2_scale, e.lo[i], e.hi[i]);
      return saturated;
    }
    // Not expected (the box always holds a point): clamp the pseudo-inverse solution.
    for (int i = 0; i < num; ++i) {
      Scalar v = Scalar(0);
      for (int a = 0; a < 4; ++a) v += P[i + num * a] * u(a);
      n2[i] = math::clamp(v, e.lo[i], e.hi[i]);
    }
    return kAxesAll & keep;
  }

 private:
  static constexpr int kLpCols = kCapacity + 1;  // rotors + alpha
  using Lp = detail::LinearProgram<Scalar, 4, kLpCols>;
  using LpSolution = detail::LpSolution<Scalar, kLpCols>;

  static Scalar tol() { return detail::lp_default_tolerance<Scalar>(); }

  // An LP over the scaled n^2 with equality rows for the given axes and targets (u_i units),
  // maximizing sense * (axis `objective` of B n^2) when objective >= 0. With alpha_rows, one
  // more variable alpha in [0, 1] is maximized and the rows read B_a n^2 = alpha * target_a.
  // Returns false when infeasible.
  static bool lp_stage(const Eff& e, int rows, const int* axes, const Scalar* targets, bool alpha_rows,
                       int objective, Scalar sense, LpSolution* out) {
    const int num = e.num;
    Lp lp;
    lp.rows = rows;
    lp.cols = num + (alpha_rows ? 1 : 0);
    for (int i = 0; i < num; ++i) {
      lp.lo[i] = e.lo[i] / e.n2_scale;
      lp.hi[i] = e.hi[i] / e.n2_scale;
      lp.c[i] = objective >= 0 ? sense * e.an(objective, i) * e.n2_scale * e.row_scale[objective] : Scalar(0);
    }
    for (int r = 0; r < rows; ++r) {
      const int a = axes[r];
      // row a of An x n2_scale, normalized to max |entry| 1; n^2 = n2_scale * x
      for (int i = 0; i < num; ++i) lp.E[r][i] = e.an(a, i) * e.n2_scale * e.row_scale[a];
      const Scalar f = targets[r] / e.k[a] * e.row_scale[a];
      if (alpha_rows) {
        lp.E[r][num] = -f;
        lp.f[r] = Scalar(0);
      } else {
        lp.f[r] = f;
      }
    }
    if (alpha_rows) {
      lp.lo[num] = Scalar(0);
      lp.hi[num] = Scalar(1);
      lp.c[num] = Scalar(1);
    }
    *out = detail::lp_solve(lp, tol());
    return out->status == detail::LpStatus::kOptimal;
  }

  // The value of axis a of u_i = B n^2 at the LP's point.
  static Scalar lp_value(const Eff& e, const LpSolution& lp, int a) {
    Scalar v = Scalar(0);
    for (int i = 0; i < e.num; ++i) v += e.b(a, i) * lp.x[i] * e.n2_scale;
    return v;
  }

  // Nearest feasible value of axis `a` to `want`, with the rows already fixed. Leaves a
  // feasible point for the result in *lp. False when not even the fixed rows are feasible.
  static bool nearest(const Eff& e, int rows, int* axes, Scalar* targets, int a, Scalar want, Scalar* got,
                      LpSolution* lp) {
    axes[rows] = a;
    targets[rows] = want;
    if (lp_stage(e, rows + 1, axes, targets, false, -1, Scalar(1), lp)) {
      *got = want;
      return true;
    }
    if (!lp_stage(e, rows, axes, targets, false, a, Scalar(1), lp)) return false;
    Scalar v = lp_value(e, *lp, a);
    if (!(v < want)) {
      if (!lp_stage(e, rows, axes, targets, false, a, Scalar(-1), lp)) return false;
      v = lp_value(e, *lp, a);
      if (!(v > want)) v = want;  // inside [min, max] after all (round-off at the edge)
    }
    *got = v;
    targets[rows] = v;
    return true;
  }

  // Tie-break among all n^2 that produce the decided u_i (docs/allocation.md). The LP vertex
  // x (scaled n^2) is one point of  F = {x in [lo, hi] : E x = E x_vertex},  E the scaled rows
  // of An (eq 15/16, diag(k) An = B, eq 18) of the fixed axes. Returns in x the unique point
  // of F closest to p = B^+ u_i / n2_scale (eq 17):
  //   min 1/2 |x - p|^2   s.t.   E x = E x_vertex,  lo <= x <= hi   (strictly convex),
  // by detail::box_least_squares (primal active set on the bounds, started at the vertex;
  // failed rotors, lo = hi = 0, never leave). False after its iteration cap (4 n + 16); x is
  // then left unchanged.
  static bool closest(const Eff& e, int rows, const int* axes, const Scalar* p, Scalar* x_io) {
    const int n = e.num;
    detail::BoxLeastSquares<Scalar, 4, kCapacity> q;
    q.rows = rows;
    q.cols = n;
    for (int i = 0; i < n; ++i) {
      q.lo[i] = e.lo[i] / e.n2_scale;
      q.hi[i] = e.hi[i] / e.n2_scale;
      q.p[i] = p[i];
    }
    for (int r = 0; r < rows; ++r)
      for (int i = 0; i < n; ++i) q.E[r][i] = e.an(axes[r], i) * e.n2_scale * e.row_scale[axes[r]];
    const detail::BoxLsSolution<Scalar, kCapacity> sol = detail::box_least_squares(q, x_io, tol(), 4 * n + 16);
    if (sol.status != detail::BoxLsStatus::kOptimal) return false;
    for (int i = 0; i < n; ++i) x_io[i] = sol.x[i];
    return true;
  }
};

/// The saturated path of an Effectiveness (DesaturationView on its view).
template <class Scalar, int Rotors>
class Desaturation {
 public:
  using Eff = Effectiveness<Scalar, Rotors>;
  static constexpr int kCapacity = Eff::kCapacity;
  using Vector4 = Eigen::Matrix<Scalar, 4, 1>;
  using Inverse = Eigen::Matrix<Scalar, Rotors, 4, Eigen::ColMajor, kCapacity, 4>;

  /// DesaturationView::run; P is e.num x 4.
  static std::uint32_t run(const Eff& e, const Inverse& P, std::uint32_t keep, const SaturationPriority& order,
                           bool tie_break, const Vector4& u, Scalar* n2, bool* tie) {
    return DesaturationView<Scalar, capacity_class(Rotors)>::run(view_of(e), P.data(), keep, order, tie_break, u, n2,
                                                                 tie);
  }
};

}  // namespace allocation
}  // namespace flatrate
