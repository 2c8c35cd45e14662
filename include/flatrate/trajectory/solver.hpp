// flatrate — the closed-form solve of the multi-segment QP (eq 22-25) for fixed segment
// times: KKT system in normalized time, banded LU, O(M) in the number of segments.
//
// Unknowns per segment m: the normalized coefficients c_hat_m (N + 1 of them), with
// f_m(t) = sum_i c_hat_{m,i} (t / T_m)^i. In these coordinates (docs/trajectory.md):
//   cost     sum_m T_m^(1-2o) c_hat_m' Q_hat c_hat_m,  Q_hat_ij = i!/(i-o)! j!/(j-o)! / (i+j-2o+1)  (eq 23)
//   fixed    d^j f / dt^j = b  <=>  (T^j / j!) * that = row of binomials in c_hat           (eq 24)
//   continuity between m and m+1, scaled by min(T_m, T_m+1)^j / j!                         (eq 25)
// so the durations only enter through diagonal scalings, every entry is O(1)..O(C(N,j)),
// and the system is banded once ordered [lambda_0, c_0, lambda_1, c_1, ..., c_M-1, lambda_M].
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <vector>

#include "flatrate/status.hpp"
#include "flatrate/trajectory/banded_lu.hpp"
#include "flatrate/trajectory/problem.hpp"
#include "flatrate/trajectory/trajectory.hpp"

namespace flatrate {
namespace trajectory {

/// Result of a solve with fixed times.
template <int N, class Scalar = double>
struct SolveResult {
  Status status = Status::kOk;        ///< kOk, or why there is no trajectory
  Message message;                    ///< what went wrong (empty on success)
  Trajectory<N, Scalar> trajectory;   ///< the optimum (valid when usable(status))
  Scalar kkt_residual = Scalar(0);    ///< max over KKT rows of |residual| / (sum of |terms|) (relative)
  Scalar cost = Scalar(0);            ///< eq (23) summed over all dimensions
  bool ok() const { return status == Status::kOk; }
};

namespace detail {

/// The KKT system of one dimension (or of several dimensions sharing the same
/// fixed/free pattern): layout, assembly through a callback, right-hand sides.
template <int N, class Scalar>
class Kkt {
 public:
  static constexpr int D = N + 1;

  struct Row {
    int kind;   // 0: fixed at start of segment seg; 1: fixed at end of seg; 2: continuity seg|seg+1
    int seg;
    int j;      // derivative
    int vertex;
    Scalar sa = Scalar(1), sb = Scalar(1);  // continuity: (min T / T_a)^j, (min T / T_b)^j
    Scalar wa = Scalar(1), wb = Scalar(1);  // multiplier column scale in the rows of seg, seg + 1
  };

  Kkt(const Problem<Scalar>& pb, const std::vector<Scalar>& times, int dim) : pb_(pb), times_(times), dim_(dim) {
    M_ = pb.num_segments();
    o_ = pb.cost_order();
    K_ = pb.continuity;
    // Q_hat (eq 23 in tau) and binomials.
    for (int i = 0; i < D; ++i)
      for (int j = 0; j < D; ++j)
        q_(i, j) = (i >= o_ && j >= o_) ? Polynomial<N, Scalar>::falling(i, o_) *
                                              Polynomial<N, Scalar>::falling(j, o_) / Scalar(i + j - 2 * o_ + 1)
                                        : Scalar(0);
    for (int i = 0; i < D; ++i) {
      binom_(i, 0) = Scalar(1);
      for (int j = 1; j < D; ++j) binom_(i, j) = (j > i) ? Scalar(0) : binom_(i, j - 1) * Scalar(i - j + 1) / Scalar(j);
    }
    fact_[0] = Scalar(1);
    for (int j = 1; j < D; ++j) fact_[j] = fact_[j - 1] * Scalar(j);
    // Reference time for the stationarity row scaling.
    Scalar tsum = Scalar(0);
    for (Scalar T : times) tsum += T;
    tref_ = tsum / Scalar(M_);
    // Layout.
    lam_off_.resize(static_cast<std::size_t>(M_ + 1));
    c_off_.resize(static_cast<std::size_t>(M_));
    int n = 0;
    for (int k = 0; k <= M_; ++k) {
      lam_off_[static_cast<std::size_t>(k)] = n;
      const Vertex<Scalar>& v = pb.vertices[static_cast<std::size_t>(k)];
      if (k == 0) {
        for (int j = 0; j < D; ++j)
          if (v.is_fixed(dim, j)) rows_.push_back(Row{0, 0, j, k});
      } else if (k == M_) {
        for (int j = 0; j < D; ++j)
          if (v.is_fixed(dim, j)) rows_.push_back(Row{1, M_ - 1, j, k});
      } else {
        for (int j = 0; j <= K_; ++j) {
          rows_.push_back(Row{2, k - 1, j, k});
          if (v.is_fixed(dim, j)) rows_.push_back(Row{0, k, j, k});
        }
      }
      n = static_cast<int>(rows_.size()) + k * D;
      if (k < M_) {
        c_off_[static_cast<std::size_t>(k)] = n;
        n += D;
      }
    }
    row_index_.resize(rows_.size());
    {
      int r = 0;
      for (int k = 0; k <= M_; ++k) {
        int pos = lam_off_[static_cast<std::size_t>(k)];
        const int end = (k < M_) ? c_off_[static_cast<std::size_t>(k)] : n;
        for (; pos < end; ++pos, ++r) row_index_[static_cast<std::size_t>(r)] = pos;
      }
    }
    n_ = n;
    // Scales, computed once (the emit passes run several times per solve).
    std::vector<Scalar> ls(static_cast<std::size_t>(M_));
    for (int m = 0; m < M_; ++m) ls[static_cast<std::size_t>(m)] = lam_scale(m);
    for (Row& row : rows_) {
      if (row.kind == 2) {
        const Scalar Ta = times_[static_cast<std::size_t>(row.seg)];
        const Scalar Tb = times_[static_cast<std::size_t>(row.seg + 1)];
        const Scalar mn = std::min(Ta, Tb);
        row.sa = ipow(mn / Ta, row.j);
        row.sb = ipow(mn / Tb, row.j);
        // Column scaling of this multiplier: the larger of its two stationarity
        // entries' scales becomes 1.
        const Scalar la = ls[static_cast<std::size_t>(row.seg)], lb = ls[static_cast<std::size_t>(row.seg + 1)];
        const Scalar sigma = std::max(la, lb);
        row.wa = la / sigma;
        row.wb = lb / sigma;
      }
    }
    block_.assign(static_cast<std::size_t>(n), 0);
    int id = 0;
    for (int k = 0; k <= M_; ++k) {
      const int l0 = lam_off_[static_cast<std::size_t>(k)];
      const int l1 = (k < M_) ? c_off_[static_cast<std::size_t>(k)] : n;
      for (int i = l0; i < l1; ++i) block_[static_cast<std::size_t>(i)] = id;
      ++id;
      if (k < M_) {
        for (int i = l1; i < l1 + D; ++i) block_[static_cast<std::size_t>(i)] = id;
        ++id;
      }
    }
    num_blocks_ = id;
  }

  /// Block (multipliers of a vertex, or coefficients of a segment) of unknown i.
  int block(int i) const { return block_[static_cast<std::size_t>(i)]; }
  int num_blocks() const { return num_blocks_; }

  int size() const { return n_; }
  int c_offset(int m) const { return c_off_[static_cast<std::size_t>(m)]; }

  /// Emit every nonzero (row, col, value) of the scaled KKT matrix.
  template <class Emit>
  void emit(Emit&& e) const {
    // Constraint rows and their transposes in the stationarity rows.
    for (std::size_t r = 0; r < rows_.size(); ++r) {
      const Row& row = rows_[r];
      const int ri = row_index_[r];
      const int j = row.j;
      const int ca = c_off_[static_cast<std::size_t>(row.seg)];
      if (row.kind == 0) {
        e(ri, ca + j, Scalar(1));
        e(ca + j, ri, Scalar(1));
      } else if (row.kind == 1) {
        for (int i = j; i < D; ++i) {
          e(ri, ca + i, binom_(i, j));
          e(ca + i, ri, binom_(i, j));
        }
      } else {
        for (int i = j; i < D; ++i) {
          const Scalar a = binom_(i, j) * row.sa;
          e(ri, ca + i, a);
          e(ca + i, ri, a * row.wa);
        }
        const int cb = c_off_[static_cast<std::size_t>(row.seg + 1)];
        e(ri, cb + j, -row.sb);
        e(cb + j, ri, -row.sb * row.wb);
      }
    }
    // Cost blocks (eq 23), stationarity rows scaled by T_m^(2o-1) relative to tref.
    for (int m = 0; m < M_; ++m) {
      const int c0 = c_off_[static_cast<std::size_t>(m)];
      for (int i = o_; i < D; ++i)
        for (int l = o_; l < D; ++l) e(c0 + i, c0 + l, q_(i, l));
    }
  }

  /// Right-hand side for dimension d into b (stride nrhs, column col).
  void rhs(int d, Scalar* b, int nrhs, int col) const {
    for (int i = 0; i < n_; ++i) b[i * nrhs + col] = Scalar(0);
    for (std::size_t r = 0; r < rows_.size(); ++r) {
      const Row& row = rows_[r];
      if (row.kind == 2) continue;
      const Scalar T = times_[static_cast<std::size_t>(row.seg)];
      const Scalar v = pb_.vertices[static_cast<std::size_t>(row.vertex)].value(d, row.j);
      b[row_index_[r] * nrhs + col] = v * std::pow(T, Scalar(row.j)) / fact_[row.j];
    }
  }

 private:
  // lambda enters the stationarity rows of segment m as A' lambda / (2 w_m), with
  // w_m = (T_m / tref)^(1-2o): the cost block itself is then Q_hat, O(1).
  static Scalar ipow(Scalar x, int k) {
    Scalar r = Scalar(1);
    for (int i = 0; i < k; ++i) r *= x;
    return r;
  }
  Scalar lam_scale(int m) const {
    return std::pow(times_[static_cast<std::size_t>(m)] / tref_, Scalar(2 * o_ - 1));
  }

  const Problem<Scalar>& pb_;
  const std::vector<Scalar>& times_;
  int dim_;
  int M_ = 0, o_ = 0, K_ = 0, n_ = 0;
  Scalar tref_ = Scalar(1);
  Eigen::Matrix<Scalar, D, D> q_;
  Eigen::Matrix<Scalar, D, D> binom_;
  Scalar fact_[D];
  std::vector<Row> rows_;
  std::vector<int> row_index_;
  std::vector<int> lam_off_, c_off_;
  std::vector<int> block_;
  int num_blocks_ = 0;
};

/// True when dimensions a and b have the same fixed/free pattern at every vertex.
template <class Scalar>
bool same_pattern(const Problem<Scalar>& pb, int a, int b) {
  for (const Vertex<Scalar>& v : pb.vertices)
    if (v.fixed_mask[a] != v.fixed_mask[b]) return false;
  return true;
}

}  // namespace detail

/// Solve the QP of eq (22)-(25) for fixed segment durations `times` [s] (size M).
/// Dimensions with the same fixed/free pattern share one factorization (multiple
/// right-hand sides). O(M) time and memory.
template <int N, class Scalar = double>
SolveResult<N, Scalar> solve(const Problem<Scalar>& pb, const std::vector<Scalar>& times) {
  SolveResult<N, Scalar> res;
  {
    Error err = validate<N>(pb, &times);
    if (!err.ok()) {
      res.status = err.status;
      res.message = err.message;
      return res;
    }
  }
  const int dims = pb.dims;
  res.trajectory.reset(dims, times);
  bool done[kMaxDims] = {false, false, false, false};
  for (int d0 = 0; d0 < dims; ++d0) {
    if (done[d0]) continue;
    int group[kMaxDims];
    int ng = 0;
    for (int d = d0; d < dims; ++d)
      if (!done[d] && detail::same_pattern(pb, d0, d)) {
        group[ng++] = d;
        done[d] = true;
      }
    detail::Kkt<N, Scalar> kkt(pb, times, d0);
    const int n = kkt.size();
    // Bandwidths from the actual nonzeros.
    int kl = 0, ku = 0;
    kkt.emit([&](int r, int c, Scalar) {
      kl = std::max(kl, r - c);
      ku = std::max(ku, c - r);
    });
    BandedLu<Scalar> lu;
    lu.resize(n, kl, ku);
    std::vector<Scalar> colmax(static_cast<std::size_t>(n), Scalar(0));
    kkt.emit([&](int r, int c, Scalar v) {
      lu.at(r, c) += v;
      Scalar& cm = colmax[static_cast<std::size_t>(c)];
      cm = std::max(cm, std::abs(v));
    });
    std::vector<Scalar> b(static_cast<std::size_t>(n) * static_cast<std::size_t>(ng));
    for (int g = 0; g < ng; ++g) kkt.rhs(group[g], b.data(), ng, g);
    const std::vector<Scalar> b0 = b;
    // Singularity: a pivot of exactly zero, or, when a pivot is tiny relative to its
    // column (legitimate with durations mixed over decades: the time scales enter the
    // pivots as (T_a / T_b)^(2o-1)), the same pattern factored with unit durations, where
    // the scales are gone and a rank deficiency shows as a round-off-level pivot.
    int bad = lu.factor(Scalar(0), &colmax);
    if (bad < 0 && lu.min_pivot_ratio() < Scalar(1e-13)) {
      const std::vector<Scalar> unit(times.size(), Scalar(1));
      detail::Kkt<N, Scalar> kkt1(pb, unit, d0);
      BandedLu<Scalar> lu1;
      lu1.resize(n, kl, ku);
      kkt1.emit([&](int r, int c, Scalar v) { lu1.at(r, c) += v; });
      bad = lu1.factor(Scalar(1e-13));
    }
    if (bad >= 0) {
      // Map the failing column to a segment for the message.
      int seg = 0;
      for (int m = 0; m < pb.num_segments(); ++m)
        if (kkt.c_offset(m) <= bad) seg = m;
      res.status = Status::kInfeasible;
      res.message.set(
          "KKT system singular near segment %d (dimension %d): constraints contradicting or redundant, or the "
          "cost leaves a free direction",
          seg, d0);
      return res;
    }
    std::vector<Scalar> x = b;
    lu.solve(x.data(), ng);
    // Residual, relative to the size of the terms (each unknown counted at the largest
    // magnitude of its block, so a row whose exact value is zero is not judged against
    // round-off), and one step of iterative refinement.
    std::vector<Scalar> r(b.size()), mag(b.size());
    std::vector<Scalar> bmax(static_cast<std::size_t>(kkt.num_blocks() * ng));
    auto residual = [&]() {
      std::fill(bmax.begin(), bmax.end(), Scalar(0));
      for (int i = 0; i < n; ++i)
        for (int g = 0; g < ng; ++g) {
          Scalar& bm = bmax[static_cast<std::size_t>(kkt.block(i) * ng + g)];
          bm = std::max(bm, std::abs(x[static_cast<std::size_t>(i * ng + g)]));
        }
      for (std::size_t i = 0; i < b.size(); ++i) {
        r[i] = b0[i];
        mag[i] = std::abs(b0[i]);
      }
      kkt.emit([&](int row, int c, Scalar v) {
        for (int g = 0; g < ng; ++g) {
          const Scalar t = v * x[static_cast<std::size_t>(c * ng + g)];
          r[static_cast<std::size_t>(row * ng + g)] -= t;
          mag[static_cast<std::size_t>(row * ng + g)] +=
              std::abs(v) * bmax[static_cast<std::size_t>(kkt.block(c) * ng + g)];
        }
      });
      Scalar worst = Scalar(0);
      for (std::size_t i = 0; i < b.size(); ++i)
        if (mag[i] > Scalar(0)) worst = std::max(worst, std::abs(r[i]) / mag[i]);
      return worst;
    };
    Scalar rel = residual();
    for (int step = 0; step < 3 && rel > Scalar(1e-13); ++step) {
      std::vector<Scalar> dx = r;
      lu.solve(dx.data(), ng);
      const std::vector<Scalar> x_old = x;
      for (std::size_t i = 0; i < x.size(); ++i) x[i] += dx[i];
      const Scalar rel2 = residual();
      if (!(rel2 < rel)) {
        x = x_old;
        rel = residual();
        break;
      }
      rel = rel2;
    }
    if (!std::isfinite(rel)) {
      res.status = Status::kNumericalError;
      res.message.set("KKT solve produced non-finite values (dimension %d)", d0);
      return res;
    }
    res.kkt_residual = std::max(res.kkt_residual, rel);
    for (int g = 0; g < ng; ++g)
      for (int m = 0; m < pb.num_segments(); ++m) {
        auto& c = res.trajectory.normalized(m, group[g]).coefficients();
        const int off = kkt.c_offset(m);
        for (int i = 0; i <= N; ++i) c(i) = x[static_cast<std::size_t>((off + i) * ng + g)];
      }
  }
  res.cost = res.trajectory.cost(pb.cost_order());
  return res;
}

/// The same KKT as solve() uses, assembled dense (for tests and small M): matrix,
/// right-hand side of dimension d, and the offset of each segment's coefficients.
template <int N, class Scalar = double>
void assemble_dense_kkt(const Problem<Scalar>& pb, const std::vector<Scalar>& times, int d,
                        Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>& K,
                        Eigen::Matrix<Scalar, Eigen::Dynamic, 1>& b, std::vector<int>& c_offsets) {
  detail::Kkt<N, Scalar> kkt(pb, times, d);
  const int n = kkt.size();
  K.setZero(n, n);
  kkt.emit([&](int r, int c, Scalar v) { K(r, c) += v; });
  b.resize(n);
  kkt.rhs(d, b.data(), 1, 0);
  c_offsets.clear();
  for (int m = 0; m < pb.num_segments(); ++m) c_offsets.push_back(kkt.c_offset(m));
}

}  // namespace trajectory
}  // namespace flatrate
