// flatrate — the thin SVD of a tall matrix with at most four columns, for the allocator's
// pseudo-inverse (allocation_method.hpp), by one-sided Jacobi (Hestenes 1958; Demmel &
// Veselić 1992):
//
//   W <- A, V <- I;  rotate column pairs (p, q) of W and V by the plane rotation that makes
//   w_p . w_q = 0, sweep over all pairs until every pair is orthogonal to round-off; then
//   A V = W = U S with S = diag(|w_k|), so A = U S Vᵀ.
//
// It works on A itself (not on AᵀA), so the singular values keep their relative accuracy as
// in a two-sided SVD: the condition check and the pseudo-inverse are as accurate as Eigen's
// JacobiSVD (tests/allocation/column_svd_test.cpp compares both). Fixed-size storage, no heap,
// no function-local statics, only sqrt: what a flight controller can run in flight when a
// rotor fails (docs/embedded.md). On the Cortex-M4F it is 1.4 KB of code for both rotor
// counts of the firmware replay, where Eigen's JacobiSVD was about 29 KB.
#pragma once

#include <Eigen/Core>
#include <cmath>

namespace flatrate {
namespace detail {

/// On entry W holds A (rows x cols, cols <= 4, rows >= cols); on return W = A V with
/// orthogonal columns, V (cols x cols) orthogonal and sigma(k) = |w_k|. False when the
/// sweeps did not converge (not expected: one-sided Jacobi converges quadratically; 30 sweeps
/// are far beyond the 4-6 a 6 x 4 matrix takes) or the data are not finite.
template <class Scalar, class MatW>
bool column_svd(MatW& W, int rows, int cols, Eigen::Matrix<Scalar, 4, 4>& V, Eigen::Matrix<Scalar, 4, 1>& sigma) {
  using std::abs;
  using std::sqrt;
  const Scalar eps = Eigen::NumTraits<Scalar>::epsilon();
  V.setIdentity();
  sigma.setZero();
  constexpr int kMaxSweeps = 30;
  bool converged = false;
  for (int sweep = 0; sweep < kMaxSweeps && !converged; ++sweep) {
    converged = true;
    for (int p = 0; p < cols - 1; ++p)
      for (int q = p + 1; q < cols; ++q) {
        Scalar alpha = Scalar(0), beta = Scalar(0), gamma = Scalar(0);
        for (int i = 0; i < rows; ++i) {
          alpha += W(i, p) * W(i, p);
          beta += W(i, q) * W(i, q);
          gamma += W(i, p) * W(i, q);
        }
        if (!(abs(gamma) > eps * sqrt(alpha * beta))) {  // orthogonal already (or NaN: below)
          if (!(alpha == alpha && beta == beta && gamma == gamma)) return false;
          continue;
        }
        converged = false;
        // the rotation angle θ with cot 2θ = ζ = (β - α) / (2γ), t = tan θ the smaller root
        const Scalar zeta = (beta - alpha) / (Scalar(2) * gamma);
        const Scalar az = abs(zeta);
        Scalar t = az > Scalar(1) / eps ? Scalar(0.5) / az : Scalar(1) / (az + sqrt(Scalar(1) + zeta * zeta));
        if (zeta < Scalar(0)) t = -t;
        const Scalar c = Scalar(1) / sqrt(Scalar(1) + t * t);
        const Scalar s = c * t;
        for (int i = 0; i < rows; ++i) {
          const Scalar wp = W(i, p), wq = W(i, q);
          W(i, p) = c * wp - s * wq;
          W(i, q) = s * wp + c * wq;
        }
        for (int i = 0; i < cols; ++i) {
          const Scalar vp = V(i, p), vq = V(i, q);
          V(i, p) = c * vp - s * vq;
          V(i, q) = s * vp + c * vq;
        }
      }
  }
  for (int k = 0; k < cols; ++k) {
    Scalar n2 = Scalar(0);
    for (int i = 0; i < rows; ++i) n2 += W(i, k) * W(i, k);
    sigma(k) = sqrt(n2);
    if (!(sigma(k) == sigma(k)) || sigma(k) > Eigen::NumTraits<Scalar>::highest()) return false;
  }
  return converged;
}

}  // namespace detail
}  // namespace flatrate
