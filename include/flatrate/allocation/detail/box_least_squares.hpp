// flatrate — nearest point of a box slice, the allocator's least-squares tie-break
// (docs/allocation.md):
//
//   minimize 1/2 |x - p|^2   subject to   E x = E x0,   lo <= x <= hi
//
// i.e. the projection of p onto F = {x in [lo, hi] : E x = E x0}, the set of points that
// give the same "rows" E x as a known feasible point x0 (the allocator's LP vertex). The
// problem is strictly convex, so the minimizer is unique. At most MaxRows rows and MaxCols
// variables, all storage fixed-size, no heap, no library call (no sqrt either).
//
// Method: primal active set on the bounds, started at x0 (feasible). On the free variables
// the step is the projection of -(x - p) onto the null space of E's free columns
// (Gram-Schmidt over the rows, twice for orthogonality), cut at the first bound it hits
// (that bound joins the working set); at a stationary point of the face the bound whose
// multiplier has the wrong sign is released, and with none the KKT conditions hold. Every
// step stays in F, so E x = E x0 to round-off. Fixed variables (lo = hi) never move.
#pragma once

#include <algorithm>
#include <limits>

#include "flatrate/control/math.hpp"

namespace flatrate {
namespace detail {

/// Outcome of box_least_squares().
enum class BoxLsStatus {
  kOptimal,         ///< x is the minimizer (KKT hold to the tolerance)
  kIterationLimit,  ///< not converged in max_iterations: x is x0 (clamped), unchanged
  kInvalidArgument  ///< sizes out of [0, capacity], lo > hi, or a NaN in the data
};

/// The problem: `rows` rows of E (the equalities are E x = E x0), the target p and the box.
/// Scale E's rows and x to O(1): `tol` is absolute.
template <class Scalar, int MaxRows, int MaxCols>
struct BoxLeastSquares {
  static_assert(MaxRows >= 1 && MaxCols >= 1, "capacity");
  int rows = 0;  ///< 0..MaxRows
  int cols = 0;  ///< 0..MaxCols
  Scalar E[MaxRows][MaxCols];
  Scalar p[MaxCols];   ///< the point to approach
  Scalar lo[MaxCols];  ///< finite lower bounds
  Scalar hi[MaxCols];  ///< finite upper bounds, >= lo
};

/// Result of box_least_squares().
template <class Scalar, int MaxCols>
struct BoxLsSolution {
  BoxLsStatus status = BoxLsStatus::kInvalidArgument;
  Scalar x[MaxCols];  ///< the minimizer (kOptimal), else x0 clamped into the box
  int iterations = 0;
};

/// The problem and the scratch as pointers with strides: box_least_squares_view() is the one
/// body for every capacity (issue 23: one copy of the code per scalar type in a program with
/// several rotor counts).
template <class Scalar>
struct BoxLsView {
  int rows = 0, cols = 0;
  const Scalar* E = nullptr;  ///< E[r * e_stride + i]
  int e_stride = 0;
  const Scalar *p = nullptr, *lo = nullptr, *hi = nullptr;
};
template <class Scalar>
struct BoxLsScratch {
  Scalar* Q = nullptr;  ///< rows x cols, Q[s * q_stride + i]
  int q_stride = 0;
  Scalar *qq = nullptr, *c = nullptr;              ///< rows each
  Scalar *x = nullptr, *g = nullptr, *d = nullptr;  ///< cols each
  bool* fixed = nullptr;                            ///< cols: the working set
};

#if defined(__GNUC__)
#define FLATRATE_BOXLS_NOINLINE __attribute__((noinline))
#else
#define FLATRATE_BOXLS_NOINLINE
#endif

/// box_least_squares() on a view (sizes already checked against the storage): x_out (cols
/// entries) and the iteration count written; see box_least_squares().
template <class Scalar>
FLATRATE_BOXLS_NOINLINE BoxLsStatus box_least_squares_view(const BoxLsView<Scalar>& q, const BoxLsScratch<Scalar>& w,
                                                           const Scalar* x0, Scalar tol, int max_iterations,
                                                           Scalar* x_out, int* iterations) {
  const int rows = q.rows, n = q.cols, es = q.e_stride, qs = w.q_stride;
  for (int i = 0; i < n; ++i) x_out[i] = Scalar(0);
  for (int i = 0; i < n; ++i)
    if (!(q.lo[i] <= q.hi[i]) || !(q.p[i] == q.p[i]) || !(x0[i] == x0[i])) return BoxLsStatus::kInvalidArgument;
  for (int r = 0; r < rows; ++r)
    for (int i = 0; i < n; ++i)
      if (!(q.E[r * es + i] == q.E[r * es + i])) return BoxLsStatus::kInvalidArgument;
  const Scalar* l = q.lo;
  const Scalar* h = q.hi;
  Scalar *const x = w.x, *const g = w.g, *const d = w.d;
  bool* const fixed = w.fixed;
  for (int i = 0; i < n; ++i) {
    x[i] = math::clamp(x0[i], l[i], h[i]);
    x_out[i] = x[i];
    fixed[i] = true;
    if (!(h[i] > l[i]))
      x[i] = l[i];
    else if (x[i] <= l[i] + tol)
      x[i] = l[i];
    else if (x[i] >= h[i] - tol)
      x[i] = h[i];
    else
      fixed[i] = false;
  }
  Scalar *const Q = w.Q, *const qq = w.qq, *const c = w.c;
  for (int iter = 0; iter < max_iterations; ++iter) {
    *iterations = iter + 1;
    // Rows Q orthogonal on the free columns, spanning E's rows restricted to them; the
    // same combinations on every column, so Q^T c below is E^T lambda.
    int m = 0;
    for (int r = 0; r < rows; ++r) {
      const Scalar* const Er = q.E + r * es;
      Scalar* const Qm = Q + m * qs;
      Scalar e2 = Scalar(0);
      for (int i = 0; i < n; ++i) {
        Qm[i] = Er[i];
        if (!fixed[i]) e2 += Er[i] * Er[i];
      }
      for (int pass = 0; pass < 2; ++pass)  // twice: orthogonal to round-off
        for (int s = 0; s < m; ++s) {
          const Scalar* const Qs = Q + s * qs;
          Scalar dot = Scalar(0);
          for (int i = 0; i < n; ++i)
            if (!fixed[i]) dot += Qm[i] * Qs[i];
          const Scalar cs = dot / qq[s];
          for (int i = 0; i < n; ++i) Qm[i] -= cs * Qs[i];
        }
      Scalar q2 = Scalar(0);
      for (int i = 0; i < n; ++i)
        if (!fixed[i]) q2 += Qm[i] * Qm[i];
      if (q2 > tol * tol * e2 && q2 > Scalar(0)) qq[m++] = q2;  // else dependent on F: skip
    }
    // gradient g = x - p; c = least-squares multipliers of the equality rows on F
    for (int s = 0; s < rows; ++s) c[s] = Scalar(0);
    for (int i = 0; i < n; ++i) g[i] = x[i] - q.p[i];
    for (int s = 0; s < m; ++s) {
      const Scalar* const Qs = Q + s * qs;
      Scalar dot = Scalar(0);
      for (int i = 0; i < n; ++i)
        if (!fixed[i]) dot += Qs[i] * g[i];
      c[s] = dot / qq[s];
    }
    Scalar dmax = Scalar(0);
    for (int i = 0; i < n; ++i) {
      Scalar r = g[i];
      for (int s = 0; s < m; ++s) r -= c[s] * Q[s * qs + i];
      d[i] = fixed[i] ? Scalar(0) : -r;  // on the bounds: r is the bound's multiplier
      if (fixed[i]) g[i] = r;
      dmax = std::max(dmax, d[i] < Scalar(0) ? -d[i] : d[i]);
    }
    if (dmax <= tol) {
      // stationary on the face: multipliers of the bounds (>= 0 at lo, <= 0 at hi)
      int drop = -1;
      Scalar worst = -tol;
      for (int i = 0; i < n; ++i) {
        if (!fixed[i] || !(h[i] > l[i])) continue;
        const Scalar mu = x[i] <= l[i] ? g[i] : -g[i];
        if (mu < worst) {
          worst = mu;
          drop = i;
        }
      }
      if (drop < 0) {  // KKT hold: the minimum
        for (int i = 0; i < n; ++i) x_out[i] = x[i];
        return BoxLsStatus::kOptimal;
      }
      fixed[drop] = false;
      continue;
    }
    Scalar t = Scalar(1);
    int block = -1;
    for (int i = 0; i < n; ++i) {
      if (fixed[i]) continue;
      Scalar ti = t;
      if (d[i] < Scalar(0))
        ti = (l[i] - x[i]) / d[i];
      else if (d[i] > Scalar(0))
        ti = (h[i] - x[i]) / d[i];
      if (ti < t) {
        t = std::max(ti, Scalar(0));
        block = i;
      }
    }
    for (int i = 0; i < n; ++i)
      if (!fixed[i]) x[i] = math::clamp(x[i] + t * d[i], l[i], h[i]);
    if (block >= 0) {
      x[block] = d[block] < Scalar(0) ? l[block] : h[block];
      fixed[block] = true;
    }
  }
  return BoxLsStatus::kIterationLimit;
}

/// Solve `q` from the feasible start `x0` (cols entries; E x0 defines the equalities; it is
/// clamped into the box, and entries within tol of a bound are put on it). `tol`: the
/// stationarity and multiplier tolerance and the rank threshold of the free rows;
/// `max_iterations`: the cap (each iteration moves to a bound, releases one, or ends).
template <class Scalar, int MaxRows, int MaxCols>
BoxLsSolution<Scalar, MaxCols> box_least_squares(const BoxLeastSquares<Scalar, MaxRows, MaxCols>& q, const Scalar* x0,
                                                 Scalar tol, int max_iterations) {
  BoxLsSolution<Scalar, MaxCols> sol;
  if (!(q.rows >= 0 && q.rows <= MaxRows && q.cols >= 0 && q.cols <= MaxCols)) return sol;
  Scalar Q[MaxRows][MaxCols], qq[MaxRows], c[MaxRows];
  Scalar x[MaxCols], g[MaxCols], d[MaxCols];
  bool fixed[MaxCols];
  BoxLsView<Scalar> view;
  view.rows = q.rows;
  view.cols = q.cols;
  view.E = &q.E[0][0];
  view.e_stride = MaxCols;
  view.p = q.p;
  view.lo = q.lo;
  view.hi = q.hi;
  BoxLsScratch<Scalar> w;
  w.Q = &Q[0][0];
  w.q_stride = MaxCols;
  w.qq = qq;
  w.c = c;
  w.x = x;
  w.g = g;
  w.d = d;
  w.fixed = fixed;
  sol.status = box_least_squares_view(view, w, x0, tol, max_iterations, sol.x, &sol.iterations);
  return sol;
}

}  // namespace detail
}  // namespace flatrate
