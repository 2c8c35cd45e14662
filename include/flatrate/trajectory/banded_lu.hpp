// flatrate — LU factorization with partial pivoting of a banded matrix, O(n kl (kl+ku)).
//
// The KKT matrix of the multi-segment QP (eq 22-25) is banded once its unknowns are
// ordered segment by segment, with each vertex's multipliers between the coefficient
// blocks of the two segments they couple (docs/trajectory.md, "KKT structure").
// Factor once, then solve any number of right-hand sides (x, y, z, yaw).
//
// Storage is row-major: row i holds columns i-kl .. i+kl+ku (the extra kl columns take
// the fill-in of row interchanges), so the elimination updates are contiguous runs.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

namespace flatrate {
namespace trajectory {

/// A square banded matrix with lower bandwidth kl and upper bandwidth ku, and its LU
/// factorization with partial (row) pivoting in place.
template <class Scalar = double>
class BandedLu {
 public:
  BandedLu() = default;

  /// Zero n x n matrix with bandwidths kl (below) and ku (above the diagonal).
  void resize(int n, int kl, int ku) {
    n_ = n;
    kl_ = kl;
    ku_ = ku;
    w_ = 2 * kl + ku + 1;
    data_.assign(static_cast<std::size_t>(n) * static_cast<std::size_t>(w_), Scalar(0));
    piv_.assign(static_cast<std::size_t>(n), 0);
    factored_ = false;
  }

  int size() const { return n_; }
  int lower() const { return kl_; }
  int upper() const { return ku_; }

  /// Entry (i, c); precondition: -kl <= c - i <= ku before factoring.
  Scalar& at(int i, int c) { return data_[index(i, c)]; }
  Scalar get(int i, int c) const {
    const int off = c - i + kl_;
    if (off < 0 || off >= w_) return Scalar(0);
    return data_[static_cast<std::size_t>(i) * static_cast<std::size_t>(w_) + static_cast<std::size_t>(off)];
  }

  /// y = A x for the matrix as assembled (call before factor()).
  void multiply(const Scalar* x, int nrhs, Scalar* y) const {
    for (int i = 0; i < n_; ++i) {
      for (int r = 0; r < nrhs; ++r) y[i * nrhs + r] = Scalar(0);
      const int c0 = std::max(0, i - kl_);
      const int c1 = std::min(n_ - 1, i + ku_);
      for (int c = c0; c <= c1; ++c) {
        const Scalar a = data_[index(i, c)];
        if (a == Scalar(0)) continue;
        for (int r = 0; r < nrhs; ++r) y[i * nrhs + r] += a * x[c * nrhs + r];
      }
    }
  }

  /// Factor in place. Returns -1 on success, or the first column whose pivot is below
  /// rel_tol times that column's largest original entry (numerically singular).
  /// colmax_in, when given, holds those largest entries (saves a pass over the matrix).
  int factor(Scalar rel_tol, const std::vector<Scalar>* colmax_in = nullptr) {
    min_ratio_ = std::numeric_limits<Scalar>::infinity();
    std::vector<Scalar> own;
    if (!colmax_in) {
      own.assign(static_cast<std::size_t>(n_), Scalar(0));
      for (int i = 0; i < n_; ++i) {
        const int c0 = std::max(0, i - kl_);
        const int c1 = std::min(n_ - 1, i + ku_);
        for (int c = c0; c <= c1; ++c)
          own[static_cast<std::size_t>(c)] = std::max(own[static_cast<std::size_t>(c)], std::abs(data_[index(i, c)]));
      }
    }
    const std::vector<Scalar>& colmax = colmax_in ? *colmax_in : own;
    for (int j = 0; j < n_; ++j) {
      const int rmax = std::min(n_ - 1, j + kl_);
      int p = j;
      Scalar best = std::abs(data_[index(j, j)]);
      for (int r = j + 1; r <= rmax; ++r) {
        const Scalar v = std::abs(data_[index(r, j)]);
        if (v > best) {
          best = v;
          p = r;
        }
      }
      if (colmax[static_cast<std::size_t>(j)] > Scalar(0))
        min_ratio_ = std::min(min_ratio_, best / colmax[static_cast<std::size_t>(j)]);
      if (!(best > rel_tol * colmax[static_cast<std::size_t>(j)]) || !std::isfinite(best)) return j;
      piv_[static_cast<std::size_t>(j)] = p;
      const int cend = std::min(n_ - 1, j + kl_ + ku_);
      if (p != j) {
        Scalar* rj = &data_[index(j, j)];
        Scalar* rp = &data_[index(p, j)];
        for (int c = 0; c <= cend - j; ++c) std::swap(rj[c], rp[c]);
      }
      const Scalar* rj = &data_[index(j, j)];
      const Scalar inv = Scalar(1) / rj[0];
      const int len = cend - j;
      for (int r = j + 1; r <= rmax; ++r) {
        Scalar* rr = &data_[index(r, j)];
        if (rr[0] == Scalar(0)) continue;
        const Scalar l = rr[0] * inv;
        rr[0] = l;
        // Explicitly vectorized (Eigen packets): the compiler cannot prove rr and rj apart.
        Eigen::Map<Eigen::Matrix<Scalar, Eigen::Dynamic, 1>>(rr + 1, len) -=
            l * Eigen::Map<const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>>(rj + 1, len);
      }
    }
    factored_ = true;
    return -1;
  }

  /// Solve A X = B in place; B is n x nrhs, row-major (B[i * nrhs + r]).
  void solve(Scalar* b, int nrhs) const {
    for (int j = 0; j < n_; ++j) {
      const int p = piv_[static_cast<std::size_t>(j)];
      if (p != j)
        for (int r = 0; r < nrhs; ++r) std::swap(b[j * nrhs + r], b[p * nrhs + r]);
      const int rmax = std::min(n_ - 1, j + kl_);
      for (int i = j + 1; i <= rmax; ++i) {
        const Scalar l = data_[index(i, j)];
        if (l == Scalar(0)) continue;
        for (int r = 0; r < nrhs; ++r) b[i * nrhs + r] -= l * b[j * nrhs + r];
      }
    }
    for (int j = n_ - 1; j >= 0; --j) {
      const int cend = std::min(n_ - 1, j + kl_ + ku_);
      const Scalar* rj = &data_[index(j, j)];
      for (int c = j + 1; c <= cend; ++c) {
        const Scalar u = rj[c - j];
        if (u == Scalar(0)) continue;
        for (int r = 0; r < nrhs; ++r) b[j * nrhs + r] -= u * b[c * nrhs + r];
      }
      const Scalar inv = Scalar(1) / rj[0];
      for (int r = 0; r < nrhs; ++r) b[j * nrhs + r] *= inv;
    }
  }

  bool factored() const { return factored_; }
  /// Smallest |pivot| / (largest original entry of its column) seen by factor().
  Scalar min_pivot_ratio() const { return min_ratio_; }

 private:
  std::size_t index(int i, int c) const {
    return static_cast<std::size_t>(i) * static_cast<std::size_t>(w_) + static_cast<std::size_t>(c - i + kl_);
  }

  int n_ = 0, kl_ = 0, ku_ = 0, w_ = 1;
  std::vector<Scalar> data_;
  std::vector<int> piv_;
  bool factored_ = false;
  Scalar min_ratio_ = Scalar(1);
};

}  // namespace trajectory
}  // namespace flatrate
