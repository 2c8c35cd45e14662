// flatrate — a small dense linear program solver for the allocator (docs/allocation.md).
//
//   maximize  c^T x   subject to   E x = f,   lo <= x <= hi
//
// with at most MaxRows equality rows and MaxCols variables, all storage fixed-size (on the
// stack), no heap, no library call, no exceptions. Bounded-variable primal simplex on a
// dense tableau, two phases (phase 1: one artificial per row, driven to zero), Bland's
// smallest-index rule for the entering and the leaving variable (no cycling on degenerate
// problems), an iteration cap. Meant for the allocator's tiny problems (4 rows and n + 1
// columns on the saturated path, n + 4 rows and 2 n + 1 columns for the hover margin).
#pragma once

#include <algorithm>
#include <limits>

#include "flatrate/control/math.hpp"
#include "flatrate/status.hpp"

namespace flatrate {
namespace detail {

/// Outcome of lp_solve().
enum class LpStatus {
  kOptimal,         ///< x is an optimal vertex
  kInfeasible,      ///< no x satisfies E x = f in the bounds (phase-1 residual above tolerance)
  kUnbounded,       ///< the objective grows without bound along a ray of the feasible set
  kIterationLimit,  ///< no optimality within 50 (cols + rows + 1) pivots
  kInvalidArgument  ///< sizes out of [0, capacity], lo > hi, or a NaN in the data
};

/// "No bound": a bound with lo <= -lp_infinity() or hi >= lp_infinity() is absent. Finite
/// (std::numeric_limits::max()), so the test is valid under -ffinite-math-only too.
template <class Scalar>
constexpr Scalar lp_infinity() {
  return std::numeric_limits<Scalar>::max();
}

/// The default feasibility tolerance of lp_solve(): the phase-1 residual (sum of the
/// artificials) must be at most tol * max(1, |f - E x_start| per row).
template <class Scalar>
constexpr Scalar lp_default_tolerance() {
  return Scalar(1000) * std::numeric_limits<Scalar>::epsilon();
}

/// A linear program with `rows` equality rows and `cols` variables (fixed capacity).
/// Rows should be scaled to entries O(1) by the caller: the pivot threshold is absolute
/// (100 machine epsilons).
template <class Scalar, int MaxRows, int MaxCols>
struct LinearProgram {
  static_assert(MaxRows >= 1 && MaxCols >= 1, "capacity");
  int rows = 0;             ///< equality rows used, 0..MaxRows
  int cols = 0;             ///< variables used, 0..MaxCols
  Scalar E[MaxRows][MaxCols];  ///< row r: sum_j E[r][j] x_j = f[r]
  Scalar f[MaxRows];
  Scalar lo[MaxCols];  ///< lower bounds (<= -lp_infinity(): none)
  Scalar hi[MaxCols];  ///< upper bounds (>= lp_infinity(): none)
  Scalar c[MaxCols];   ///< objective, maximized
};

/// Solution of lp_solve(): `x` (cols entries, inside the bounds) is meaningful for
/// kOptimal; for kUnbounded and kIterationLimit it is the last feasible iterate (phase 2)
/// or the phase-1 iterate, for kInfeasible the phase-1 iterate (E x != f).
template <class Scalar, int MaxCols>
struct LpSolution {
  LpStatus status = LpStatus::kInvalidArgument;
  Scalar x[MaxCols];
  Scalar objective = Scalar(0);  ///< c^T x
  int iterations = 0;            ///< pivots and bound flips, both phases
};

/// The problem and the solver's scratch as pointers with strides: lp_solve_view() is the one
/// body of the simplex for every capacity, so a program with several LP sizes holds its code
/// once per scalar type (issue 23: four sizes were four copies, 9 KB on the Cortex-M4F).
template <class Scalar>
struct LpView {
  int rows = 0, cols = 0;
  const Scalar* E = nullptr;  ///< E[r * e_stride + j]
  int e_stride = 0;
  const Scalar *f = nullptr, *lo = nullptr, *hi = nullptr, *c = nullptr;
};
template <class Scalar>
struct LpScratch {
  Scalar* T = nullptr;  ///< rows x (cols + rows), T[i * t_stride + j]
  int t_stride = 0;
  Scalar *l = nullptr, *u = nullptr, *c = nullptr, *x = nullptr;  ///< cols + rows each
  unsigned char* is_basic = nullptr;                               ///< cols + rows
  int* basis = nullptr;                                            ///< rows
  Scalar* c_basis = nullptr;                                       ///< rows: c[basis[i]]
};

/// The simplex of lp_solve() on a view (sizes already checked against the storage): x_out
/// (cols entries), the objective and the iteration count written for every status but
/// kInvalidArgument, which leaves x_out at 0.
template <class Scalar>
FLATRATE_NOINLINE LpStatus lp_solve_view(const LpView<Scalar>& lp, const LpScratch<Scalar>& w, Scalar tol,
                                         Scalar* x_out, Scalar* objective, int* iterations_out) {
  const int k = lp.rows, n = lp.cols, N = n + k;
  const int es = lp.e_stride, ts = w.t_stride;
  const Scalar big = lp_infinity<Scalar>();
  for (int j = 0; j < n; ++j) x_out[j] = Scalar(0);
  for (int j = 0; j < n; ++j)
    if (!(lp.lo[j] <= lp.hi[j]) || !(lp.c[j] == lp.c[j])) return LpStatus::kInvalidArgument;  // also NaN
  for (int i = 0; i < k; ++i) {
    if (!(lp.f[i] == lp.f[i])) return LpStatus::kInvalidArgument;
    for (int j = 0; j < n; ++j)
      if (!(lp.E[i * es + j] == lp.E[i * es + j])) return LpStatus::kInvalidArgument;
  }
  Scalar* const T = w.T;
  Scalar *const l = w.l, *const u = w.u, *const c = w.c, *const x = w.x;
  int* const basis = w.basis;
  unsigned char* const is_basic = w.is_basic;
  Scalar* const cb = w.c_basis;
  const Scalar eps = Scalar(100) * std::numeric_limits<Scalar>::epsilon();
  for (int j = 0; j < n; ++j) {
    l[j] = lp.lo[j] <= -big ? -big : lp.lo[j];
    u[j] = lp.hi[j] >= big ? big : lp.hi[j];
    x[j] = l[j] > -big ? l[j] : (u[j] < big ? u[j] : Scalar(0));
  }
  Scalar fscale = Scalar(1);
  for (int i = 0; i < k; ++i) {
    Scalar r = lp.f[i];
    for (int j = 0; j < n; ++j) r -= lp.E[i * es + j] * x[j];
    const Scalar s = r >= Scalar(0) ? Scalar(1) : Scalar(-1);
    for (int j = 0; j < n; ++j) T[i * ts + j] = s * lp.E[i * es + j];
    for (int a = 0; a < k; ++a) T[i * ts + n + a] = a == i ? Scalar(1) : Scalar(0);
    l[n + i] = Scalar(0);
    u[n + i] = big;
    x[n + i] = s * r;
    basis[i] = n + i;
    fscale = std::max(fscale, s * r);
  }
  for (int j = 0; j < N; ++j) is_basic[j] = j >= n;
  int iterations = 0;
  // One simplex phase on the objective c; kOptimal, kUnbounded or kIterationLimit.
  auto run = [&]() -> LpStatus {
    for (int i = 0; i < k; ++i) cb[i] = c[basis[i]];
    for (int iter = 0; iter < 50 * (N + 1); ++iter) {
      int enter = -1;
      Scalar dir = Scalar(0);
      for (int j = 0; j < N && enter < 0; ++j) {  // Bland: the first improving column
        if (is_basic[j] || !(u[j] > l[j])) continue;
        Scalar d = c[j];  // the reduced cost c_j - c_B^T T_j
        for (int i = 0; i < k; ++i) d -= cb[i] * T[i * ts + j];
        if (d > eps && x[j] < u[j]) {
          enter = j;
          dir = Scalar(1);
        } else if (d < -eps && x[j] > l[j]) {
          enter = j;
          dir = Scalar(-1);
        }
      }
      if (enter < 0) return LpStatus::kOptimal;
      ++iterations;
      // step: the entering variable's own range (a bound flip), or the first basic
      // variable to reach a bound (smallest basis index on ties)
      Scalar t = (u[enter] < big && l[enter] > -big) ? u[enter] - l[enter] : big;
      int leave = -1;
      bool leave_upper = false;
      for (int i = 0; i < k; ++i) {
        const Scalar a = dir * T[i * ts + enter];
        const int b = basis[i];
        Scalar lim = big;
        if (a > eps) {
          if (!(l[b] > -big)) continue;
          lim = (x[b] - l[b]) / a;
        } else if (a < -eps && u[b] < big) {
          lim = (u[b] - x[b]) / -a;
        } else {
          continue;
        }
        if (lim < Scalar(0)) lim = Scalar(0);
        if (lim < t || (lim == t && leave >= 0 && b < basis[leave])) {
          t = lim;
          leave = i;
          leave_upper = a < Scalar(0);
        }
      }
      if (!(t < big)) return LpStatus::kUnbounded;
      x[enter] += dir * t;
      for (int i = 0; i < k; ++i) x[basis[i]] -= dir * t * T[i * ts + enter];
      if (leave < 0) {  // bound flip
        x[enter] = dir > Scalar(0) ? u[enter] : l[enter];
        continue;
      }
      const int out = basis[leave];
      x[out] = leave_upper ? u[out] : l[out];
      Scalar* const pivot_row = T + leave * ts;
      const Scalar pv = pivot_row[enter];
      for (int j = 0; j < N; ++j) pivot_row[j] /= pv;
      for (int i = 0; i < k; ++i) {
        if (i == leave) continue;
        Scalar* const row = T + i * ts;
        const Scalar m = row[enter];
        if (m != Scalar(0))
          for (int j = 0; j < N; ++j) row[j] -= m * pivot_row[j];
      }
      is_basic[out] = 0;
      is_basic[enter] = 1;
      basis[leave] = enter;
      cb[leave] = c[enter];
    }
    return LpStatus::kIterationLimit;
  };
  auto finish = [&](LpStatus status) {
    *iterations_out = iterations;
    *objective = Scalar(0);
    for (int j = 0; j < n; ++j) {
      x_out[j] = math::clamp(x[j], l[j], u[j]);
      *objective += lp.c[j] * x_out[j];
    }
    return status;
  };
  // phase 1: drive the artificials to zero (maximize minus their sum)
  for (int j = 0; j < N; ++j) c[j] = j < n ? Scalar(0) : Scalar(-1);
  LpStatus st = run();
  if (st != LpStatus::kOptimal) return finish(st == LpStatus::kUnbounded ? LpStatus::kIterationLimit : st);
  Scalar residual = Scalar(0);
  for (int i = 0; i < k; ++i) residual += x[n + i];
  if (!(residual <= tol * fscale)) return finish(LpStatus::kInfeasible);
  for (int i = 0; i < k; ++i) u[n + i] = Scalar(0);  // artificials stay at zero
  // phase 2
  for (int j = 0; j < N; ++j) c[j] = j < n ? lp.c[j] : Scalar(0);
  return finish(run());
}

/// Solve `lp` (see the file comment). `tol`: feasibility tolerance (lp_default_tolerance).
/// Nonbasic variables start at their lower bound, at the upper one when there is no lower,
/// at 0 when free. A pure function: no state, no heap; the tableau (MaxRows x
/// (MaxCols + MaxRows)) lives on the stack; the simplex itself is lp_solve_view().
template <class Scalar, int MaxRows, int MaxCols>
LpSolution<Scalar, MaxCols> lp_solve(const LinearProgram<Scalar, MaxRows, MaxCols>& lp,
                                     Scalar tol = lp_default_tolerance<Scalar>()) {
  constexpr int kAll = MaxCols + MaxRows;
  LpSolution<Scalar, MaxCols> sol;
  if (!(lp.rows >= 0 && lp.rows <= MaxRows && lp.cols >= 0 && lp.cols <= MaxCols)) return sol;
  Scalar T[MaxRows][kAll];
  Scalar l[kAll], u[kAll], c[kAll], x[kAll], c_basis[MaxRows];
  unsigned char is_basic[kAll];
  int basis[MaxRows];
  LpView<Scalar> view;
  view.rows = lp.rows;
  view.cols = lp.cols;
  view.E = &lp.E[0][0];
  view.e_stride = MaxCols;
  view.f = lp.f;
  view.lo = lp.lo;
  view.hi = lp.hi;
  view.c = lp.c;
  LpScratch<Scalar> w;
  w.T = &T[0][0];
  w.t_stride = kAll;
  w.l = l;
  w.u = u;
  w.c = c;
  w.x = x;
  w.basis = basis;
  w.is_basic = is_basic;
  w.c_basis = c_basis;
  sol.status = lp_solve_view(view, w, tol, sol.x, &sol.objective, &sol.iterations);
  return sol;
}

}  // namespace detail
}  // namespace flatrate
