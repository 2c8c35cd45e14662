// flatrate — the result of a fixed-time solve of the multi-segment QP (eq 22-25), shared
// by the general banded KKT solve (solver.hpp) and the reduced formulation (reduced.hpp),
// and the accuracy they promise (docs/trajectory.md, "Accuracy").
#pragma once

#include "flatrate/status.hpp"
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
  /// Estimated forward error, from extra-precise iterative refinement: max over segments
  /// and derivatives j = 0..K of the error of derivative j on the segment relative to its
  /// size there (sup norms over the segment and the dimensions solved together, bounded by
  /// Bernstein coefficients). Above kAccuracyBound the status is kNumericalError.
  Scalar error_estimate = Scalar(0);
  int refinement_steps = 0;           ///< corrections applied by the refinement (all groups)
  Formulation formulation = Formulation::kBandedKkt;  ///< which solver ran
  bool ok() const { return status == Status::kOk; }
};

/// Accuracy promised by solve(): the estimated relative error of every segment's
/// derivatives (SolveResult::error_estimate) is at most this, or the status is kNumericalError.
constexpr double kAccuracyBound = 1e-6;
/// Most corrections of the iterative refinement.
constexpr int kMaxRefinementSteps = 12;

namespace detail {

/// The precision in which residuals are accumulated for the refinement.
template <class Scalar>
struct WideOf {
  using type = long double;
};

}  // namespace detail

}  // namespace trajectory
}  // namespace flatrate
