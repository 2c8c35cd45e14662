// flatrate — the result of a fixed-time solve of the multi-segment QP (eq 22-25), shared
// by the general banded KKT solve (solver.hpp) and the reduced formulation (reduced.hpp),
// and the accuracy they promise (docs/trajectory.md, "Accuracy").
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>

#include "flatrate/status.hpp"
#include "flatrate/trajectory/problem.hpp"
#include "flatrate/trajectory/trajectory.hpp"

namespace flatrate {
namespace trajectory {

/// Which solver produced a result.
enum class Formulation : int {
  kBandedKkt = 0,  ///< the general KKT system, banded LU with partial pivoting (solver.hpp)
  kReduced = 1,    ///< vertex derivatives as unknowns, block Cholesky (reduced.hpp)
};

/// Result of a solve with fixed times.
template <int N, class Scalar = double>
struct SolveResult {
  Status status = Status::kOk;        ///< kOk, or why there is no trajectory
  Message message;                    ///< what went wrong (empty on success)
  Trajectory<N, Scalar> trajectory;   ///< the optimum (valid when usable(status))
  Scalar kkt_residual = Scalar(0);    ///< max over KKT rows of |residual| / (sum of |terms|) (relative)
  Scalar cost = Scalar(0);            ///< eq (23) summed over all dimensions
  /// Estimated forward error. From the reduced formulation's fast path and its
  /// double-double refinement (path_measure; issue 25, parts 1 and 2) in the path measure: max over derivatives j = 0..K of the error of
  /// derivative j over the whole path relative to the derivative's size over the path, both
  /// sup norms over time and the dimensions solved together, in physical units (a segment's
  /// normalized values times T^-j), the error bounded from above and the size from below
  /// through Bernstein coefficients and end values; the position scale is the path's extent
  /// (bounded from below by the waypoints and the segments' midpoints, or at tau = k / 4
  /// after the double-double refinement). From the fallbacks
  /// (the extra-precise reduced path, solve_kkt) per segment, as before issue 25: max over
  /// segments and j of the error of derivative j on the segment relative to its size there.
  /// Above kAccuracyBound the status is kNumericalError.
  Scalar error_estimate = Scalar(0);
  /// Corrections applied by the refinement (all groups): 1 on the reduced fast path, 1 + the
  /// double-double steps after it (reduced.hpp), more on the fallbacks.
  int refinement_steps = 0;
  /// error_estimate is in the path measure (the reduced fast path and its double-double
  /// refinement), not per segment (the fallbacks).
  bool path_measure = false;
  Formulation formulation = Formulation::kBandedKkt;  ///< which solver ran
  bool ok() const { return status == Status::kOk; }
};

/// Accuracy promised by solve(): the estimated relative error of every segment's
/// derivatives (SolveResult::error_estimate) is at most this, or the status is kNumericalError.
constexpr double kAccuracyBound = 1e-6;
/// Most corrections of the iterative refinement.
constexpr int kMaxRefinementSteps = 12;

namespace detail {

/// The path measure of SolveResult::error_estimate, accumulated segment by segment: per
/// derivative j, the largest error bound and the largest lower bound of the derivative's size,
/// each a segment's normalized (tau) value times T^-j. Positions (j = 0) are measured against
/// the extent of the points given to add_position (the waypoints and the segments' midpoints:
/// a lower bound of the path's extent), or against their size when they all coincide.
template <class Scalar, int D>
struct PathError {
  using Arr = Eigen::Array<Scalar, D, 1>;
  using Pos = Eigen::Array<Scalar, kMaxDims, 1>;
  Arr num = Arr::Zero(), den = Arr::Zero();
  Arr sum = Arr::Zero();  ///< of the scaled error bounds: not finite when one is not
  Pos lo = Pos::Constant(std::numeric_limits<Scalar>::infinity());
  Pos hi = Pos::Constant(-std::numeric_limits<Scalar>::infinity());
  /// A waypoint (kMaxDims values; those beyond the problem's dimensions are not read out).
  void add_position(const Scalar* p) {
    const Pos v = Eigen::Map<const Pos>(p);
    lo = lo.min(v);
    hi = hi.max(v);
  }
  /// Segment of duration T: e[j], s[j] the bound of derivative j's error and the lower bound
  /// of its size there, in the same normalized units (s[0] is not used).
  void add_segment(Scalar T, const Arr& e, const Arr& s) {
    Arr f;
    f[0] = Scalar(1);
    const Scalar tinv = Scalar(1) / T;
    for (int j = 1; j < D; ++j) f[j] = f[j - 1] * tinv;
    const Arr ef = e * f;
    num = num.max(ef);
    den = den.max(s * f);
    sum += ef;
  }
  /// The estimate over derivatives 0..jmax (infinite when an error is not finite or has no
  /// size to compare with).
  /// The positions' scale: the extent seen over the dimensions (or the largest |position|
  /// when the path stays at one point).
  Scalar span(int dims) const {
    Scalar ext = Scalar(0), pos = Scalar(0);
    for (int d = 0; d < dims; ++d) {
      ext = std::max(ext, hi[d] - lo[d]);
      pos = std::max(pos, std::max(std::abs(lo[d]), std::abs(hi[d])));
    }
    return ext > Scalar(0) ? ext : pos;
  }
  Scalar value(int jmax, int dims) const {
    if (!sum.head(jmax + 1).allFinite()) return std::numeric_limits<Scalar>::infinity();
    const Scalar scale0 = span(dims);
    Scalar est = Scalar(0);
    for (int j = 0; j <= jmax; ++j) {
      const Scalar dj = j > 0 ? den[j] : scale0;
      if (dj > Scalar(0)) est = std::max(est, num[j] / dj);
      else if (num[j] > Scalar(0)) return std::numeric_limits<Scalar>::infinity();
    }
    return est;
  }
};

/// The precision in which residuals are accumulated for the refinement.
template <class Scalar>
struct WideOf {
  using type = long double;
};

}  // namespace detail

}  // namespace trajectory
}  // namespace flatrate
