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

/// Solve `q` from the feasible start `x0` (cols entries; E x0 defines the equalities; it is
/// clamped into the box, and entries within tol of a bound are put on it). `tol`: the
/// stationarity and multiplier tolerance and the rank threshold of the free rows;
/// `max_iterations`: the cap (each iteration moves to a bound, releases one, or ends).
template <class Scalar, int MaxRows, int MaxCols>
BoxLsSolution<Scalar, MaxCols> box_least_squares(const BoxLeastSquares<Scalar, MaxRows, MaxCols>& q, const Scalar* x0,
                                                 Scalar tol, int max_iterations) {
  BoxLsSolution<Scalar, MaxCols> sol;
  const int rows = q.rows, n = q.cols;
  if (!(rows >= 0 && rows <= MaxRows && n >= 0 && n <= MaxCols)) return sol;
  for (int i = 0; i < n; ++i) sol.x[i] = Scalar(0);
  for (int i = 0; i < n; ++i)
    if (!(q.lo[i] <= q.hi[i]) || !(q.p[i] == q.p[i]) || !(x0[i] == x0[i])) return sol;
  for (int r = 0; r < rows; ++r)
    for (int i = 0; i < n; ++i)
      if (!(q.E[r][i] == q.E[r][i])) return sol;
  const Scalar* l = q.lo;
  const Scalar* h = q.hi;
  Scalar x[MaxCols], g[MaxCols], d[MaxCols];
  bool fixed[MaxCols];  // the working set
  for (int i = 0; i < n; ++i) {
    x[i] = math::clamp(x0[i], l[i], h[i]);
    sol.x[i] = x[i];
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
  const auto& E = q.E;
  for (int iter = 0; iter < max_iterations; ++iter) {
    sol.iterations = iter + 1;
    // Rows Q orthogonal on the free columns, spanning E's rows restricted to them; the
    // same combinations on every column, so Q^T c below is E^T lambda.
    Scalar Q[MaxRows][MaxCols], qq[MaxRows];
    int m = 0;
    // m <= r always; the m < MaxRows guard says so to the compiler (GCC 12 -O2 with the
    // sanitizers otherwise warns of Q[m] out of bounds).
    for (int r = 0; r < rows && m < MaxRows; ++r) {
      Scalar e2 = Scalar(0);
      for (int i = 0; i < n; ++i) {
        Q[m][i] = E[r][i];
        if (!fixed[i]) e2 += E[r][i] * E[r][i];
      }
      for (int pass = 0; pass < 2; ++pass)  // twice: orthogonal to round-off
        for (int s = 0; s < m; ++s) {
          Scalar dot = Scalar(0);
          for (int i = 0; i < n; ++i)
            if (!fixed[i]) dot += Q[m][i] * Q[s][i];
          const Scalar cs = dot / qq[s];
          for (int i = 0; i < n; ++i) Q[m][i] -= cs * Q[s][i];
        }
      Scalar q2 = Scalar(0);
      for (int i = 0; i < n; ++i)
        if (!fixed[i]) q2 += Q[m][i] * Q[m][i];
      if (q2 > tol * tol * e2 && q2 > Scalar(0)) qq[m++] = q2;  // else dependent on F: skip
    }
    // gradient g = x - p; c = least-squares multipliers of the equality rows on F
    Scalar c[MaxRows] = {};
    for (int i = 0; i < n; ++i) g[i] = x[i] - q.p[i];
    for (int s = 0; s < m; ++s) {
      Scalar dot = Scalar(0);
      for (int i = 0; i < n; ++i)
        if (!fixed[i]) dot += Q[s][i] * g[i];
      c[s] = dot / qq[s];
    }
    Scalar dmax = Scalar(0);
    for (int i = 0; i < n; ++i) {
      Scalar r = g[i];
      for (int s = 0; s < m; ++s) r -= c[s] * Q[s][i];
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
        for (int i = 0; i < n; ++i) sol.x[i] = x[i];
        sol.status = BoxLsStatus::kOptimal;
        return sol;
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
  sol.status = BoxLsStatus::kIterationLimit;
  return sol;
}

}  // namespace detail
}  // namespace flatrate
