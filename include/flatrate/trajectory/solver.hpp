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
#include <limits>
#include <vector>

#include "flatrate/status.hpp"
#include "flatrate/trajectory/banded_lu.hpp"
#include "flatrate/trajectory/problem.hpp"
#include "flatrate/trajectory/reduced.hpp"
#include "flatrate/trajectory/solve_result.hpp"
#include "flatrate/trajectory/trajectory.hpp"

namespace flatrate {
namespace trajectory {

namespace detail {

/// The KKT system of one dimension (or of several dimensions sharing the same
/// fixed/free pattern): layout, assembly through a callback, right-hand sides.
template <int N, class Scalar>
class Kkt {
 public:
  static constexpr int D = N + 1;
  /// Precision in which the scales are computed: emit<Wide>() gives the matrix the
  /// refinement's residual uses, emit<Scalar>() the same matrix rounded, for the factorization.
  using Wide = typename WideOf<Scalar>::type;

  struct Row {
    int kind;   // 0: fixed at start of segment seg; 1: fixed at end of seg; 2: continuity seg|seg+1
    int seg;
    int j;      // derivative
    int vertex;
    Wide sa = Wide(1), sb = Wide(1);  // continuity: (min T / T_a)^j, (min T / T_b)^j
    Wide wa = Wide(1), wb = Wide(1);  // multiplier column scale in the rows of seg, seg + 1
  };

  Kkt(const Problem<Scalar>& pb, const std::vector<Scalar>& times, int dim) : pb_(pb), times_(times), dim_(dim) {
    M_ = pb.num_segments();
    o_ = pb.cost_order();
    K_ = pb.continuity;
    // Q_hat (eq 23 in tau) and binomials.
    for (int i = 0; i < D; ++i)
      for (int j = 0; j < D; ++j)
        q_(i, j) = (i >= o_ && j >= o_) ? Polynomial<N, Wide>::falling(i, o_) *
                                              Polynomial<N, Wide>::falling(j, o_) / Wide(i + j - 2 * o_ + 1)
                                        : Wide(0);
    for (int i = 0; i < D; ++i) {
      binom_(i, 0) = Scalar(1);
      for (int j = 1; j < D; ++j) binom_(i, j) = (j > i) ? Scalar(0) : binom_(i, j - 1) * Scalar(i - j + 1) / Scalar(j);
    }
    fact_[0] = Wide(1);
    for (int j = 1; j < D; ++j) fact_[j] = fact_[j - 1] * Wide(j);
    // Reference time for the stationarity row scaling.
    Wide tsum = Wide(0);
    for (Scalar T : times) tsum += Wide(T);
    tref_ = tsum / Wide(M_);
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
    std::vector<Wide> ls(static_cast<std::size_t>(M_));
    for (int m = 0; m < M_; ++m) ls[static_cast<std::size_t>(m)] = lam_scale(m);
    for (Row& row : rows_) {
      if (row.kind == 2) {
        const Wide Ta = Wide(times_[static_cast<std::size_t>(row.seg)]);
        const Wide Tb = Wide(times_[static_cast<std::size_t>(row.seg + 1)]);
        const Wide mn = std::min(Ta, Tb);
        row.sa = ipow(mn / Ta, row.j);
        row.sb = ipow(mn / Tb, row.j);
        // Column scaling of this multiplier: the larger of its two stationarity
        // entries' scales becomes 1.
        const Wide la = ls[static_cast<std::size_t>(row.seg)], lb = ls[static_cast<std::size_t>(row.seg + 1)];
        const Wide sigma = std::max(la, lb);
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

  /// Emit every nonzero (row, col, value) of the scaled KKT matrix, values in V
  /// (Scalar, or Wide for the residual of the refinement).
  template <class V = Scalar, class Emit>
  void emit(Emit&& e) const {
    // Constraint rows and their transposes in the stationarity rows.
    for (std::size_t r = 0; r < rows_.size(); ++r) {
      const Row& row = rows_[r];
      const int ri = row_index_[r];
      const int j = row.j;
      const int ca = c_off_[static_cast<std::size_t>(row.seg)];
      if (row.kind == 0) {
        e(ri, ca + j, V(1));
        e(ca + j, ri, V(1));
      } else if (row.kind == 1) {
        for (int i = j; i < D; ++i) {
          e(ri, ca + i, V(binom_(i, j)));
          e(ca + i, ri, V(binom_(i, j)));
        }
      } else {
        for (int i = j; i < D; ++i) {
          const Wide a = Wide(binom_(i, j)) * row.sa;
          e(ri, ca + i, V(a));
          e(ca + i, ri, V(a * row.wa));
        }
        const int cb = c_off_[static_cast<std::size_t>(row.seg + 1)];
        e(ri, cb + j, V(-row.sb));
        e(cb + j, ri, V(-row.sb * row.wb));
      }
    }
    // Cost blocks (eq 23), stationarity rows scaled by T_m^(2o-1) relative to tref.
    for (int m = 0; m < M_; ++m) {
      const int c0 = c_off_[static_cast<std::size_t>(m)];
      for (int i = o_; i < D; ++i)
        for (int l = o_; l < D; ++l) e(c0 + i, c0 + l, V(q_(i, l)));
    }
  }

  /// Right-hand side for dimension d into b (stride nrhs, column col), values in V.
  template <class V>
  void rhs(int d, V* b, int nrhs, int col) const {
    for (int i = 0; i < n_; ++i) b[i * nrhs + col] = V(0);
    for (std::size_t r = 0; r < rows_.size(); ++r) {
      const Row& row = rows_[r];
      if (row.kind == 2) continue;
      const Wide T = Wide(times_[static_cast<std::size_t>(row.seg)]);
      const Wide v = Wide(pb_.vertices[static_cast<std::size_t>(row.vertex)].value(d, row.j));
      b[row_index_[r] * nrhs + col] = V(v * ipow(T, row.j) / fact_[row.j]);
    }
  }

 private:
  // lambda enters the stationarity rows of segment m as A' lambda / (2 w_m), with
  // w_m = (T_m / tref)^(1-2o): the cost block itself is then Q_hat, O(1).
  static Wide ipow(Wide x, int k) {
    Wide r = Wide(1);
    for (int i = 0; i < k; ++i) r *= x;
    return r;
  }
  Wide lam_scale(int m) const {
    return ipow(Wide(times_[static_cast<std::size_t>(m)]) / tref_, 2 * o_ - 1);
  }

  const Problem<Scalar>& pb_;
  const std::vector<Scalar>& times_;
  int dim_;
  int M_ = 0, o_ = 0, K_ = 0, n_ = 0;
  Wide tref_ = Wide(1);
  Eigen::Matrix<Wide, D, D> q_;
  Eigen::Matrix<Scalar, D, D> binom_;
  Wide fact_[D];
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

namespace detail {

/// The accuracy verdict shared by both formulations (issue 12: no silent wrong answers).
template <int N, class Scalar>
void apply_accuracy_bound(SolveResult<N, Scalar>& res) {
  if (!res.ok() || res.error_estimate <= Scalar(kAccuracyBound)) return;
  // The trajectory is kept for inspection, but the status says it is not accurate and by
  // how much.
  res.status = Status::kNumericalError;
  res.message.set(
      "solution not accurate: estimated relative error %.1e of a segment's derivatives (bound %.0e) after %d "
      "refinement steps; the durations are too disparate for double precision (residual %.1e)",
      static_cast<double>(res.error_estimate), kAccuracyBound, res.refinement_steps,
      static_cast<double>(res.kkt_residual));
}

}  // namespace detail

/// The general solver: the KKT system of eq (22)-(25) for fixed segment durations
/// `times` [s] (size M), banded LU with partial pivoting. Any fixed/free pattern.
/// Dimensions with the same pattern share one factorization (multiple right-hand sides).
/// O(M) time and memory. solve() uses it for the patterns the reduced formulation does
/// not cover.
template <int N, class Scalar = double>
SolveResult<N, Scalar> solve_kkt(const Problem<Scalar>& pb, const std::vector<Scalar>& times) {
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
    using Wide = typename detail::WideOf<Scalar>::type;
    std::vector<Wide> b0(b.size());
    for (int g = 0; g < ng; ++g) kkt.rhs(group[g], b0.data(), ng, g);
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
    // Extra-precise iterative refinement (Demmel, Hida, Kahan, Li, Mukherjee, Riedy 2006,
    // "Error bounds from extra-precise iterative refinement"): the residual b - A x is
    // accumulated in Wide (long double) with x kept in Wide, the correction comes from
    // the double factorization. The size of the corrections estimates the forward error;
    // a correction that does not shrink means the factorization no longer contracts
    // (condition near 1 / eps) and the answer is reported as not accurate.
    std::vector<Wide> xw(x.begin(), x.end()), r(b.size());
    std::vector<Scalar> mag(b.size()), dx(b.size());
    std::vector<Scalar> bmax(static_cast<std::size_t>(kkt.num_blocks() * ng));
    // Backward error: max over rows of |residual| / (sum of |terms|), each unknown counted
    // at the largest magnitude of its block, so a row whose exact value is zero is not
    // judged against round-off.
    auto residual = [&]() {
      std::fill(bmax.begin(), bmax.end(), Scalar(0));
      for (int i = 0; i < n; ++i)
        for (int g = 0; g < ng; ++g) {
          Scalar& bm = bmax[static_cast<std::size_t>(kkt.block(i) * ng + g)];
          bm = std::max(bm, static_cast<Scalar>(std::abs(xw[static_cast<std::size_t>(i * ng + g)])));
        }
      for (std::size_t i = 0; i < b.size(); ++i) {
        r[i] = b0[i];
        mag[i] = static_cast<Scalar>(std::abs(b0[i]));
      }
      kkt.template emit<Wide>([&](int row, int c, Wide v) {
        for (int g = 0; g < ng; ++g) {
          r[static_cast<std::size_t>(row * ng + g)] -= v * xw[static_cast<std::size_t>(c * ng + g)];
          mag[static_cast<std::size_t>(row * ng + g)] +=
              static_cast<Scalar>(std::abs(v)) * bmax[static_cast<std::size_t>(kkt.block(c) * ng + g)];
        }
      });
      Scalar worst = Scalar(0);
      for (std::size_t i = 0; i < b.size(); ++i)
        if (mag[i] > Scalar(0)) worst = std::max(worst, static_cast<Scalar>(std::abs(r[i])) / mag[i]);
      return worst;
    };
    // Forward error of a correction, in the sup norm on the segment: for every segment,
    // every derivative j = 0..K and every dimension of the group, max |dc^(j)| over
    // tau in [0, 1] relative to max |c^(j)| there, both bounded through Bernstein
    // coefficients (the Bernstein hull: max |p| <= max_k |b_k|, and b of p^(j) are the j-th
    // differences of b up to a constant factor that cancels). Monomial coefficient sums
    // would overstate it by up to (3 + 2 sqrt 2)^N for the near-null directions of the
    // Hilbert-like cost.
    Eigen::Matrix<Scalar, N + 1, N + 1> to_bern = Eigen::Matrix<Scalar, N + 1, N + 1>::Zero();
    for (int k = 0; k <= N; ++k)
      for (int i = 0; i <= k; ++i)
        to_bern(k, i) = Polynomial<N, Scalar>::falling(k, i) / Polynomial<N, Scalar>::falling(N, i);  // C(k,i)/C(N,i)
    const int jmax = std::min(pb.continuity, N);
    auto correction_size = [&]() {
      Scalar worst = Scalar(0);
      Eigen::Matrix<Scalar, N + 1, 1> cd, cx, bd, bx;
      for (int m = 0; m < pb.num_segments(); ++m) {
        const int off = kkt.c_offset(m);
        Scalar num[N + 1] = {}, den[N + 1] = {};
        for (int g = 0; g < ng; ++g) {
          for (int i = 0; i <= N; ++i) {
            cd(i) = dx[static_cast<std::size_t>((off + i) * ng + g)];
            cx(i) = static_cast<Scalar>(xw[static_cast<std::size_t>((off + i) * ng + g)]);
          }
          bd.noalias() = to_bern * cd;
          bx.noalias() = to_bern * cx;
          for (int j = 0; j <= jmax; ++j) {
            for (int k = 0; k <= N - j; ++k) {
              num[j] = std::max(num[j], std::abs(bd(k)));
              den[j] = std::max(den[j], std::abs(bx(k)));
            }
            for (int k = 0; k < N - j; ++k) {  // next derivative: differences
              bd(k) = bd(k + 1) - bd(k);
              bx(k) = bx(k + 1) - bx(k);
            }
          }
        }
        for (int j = 0; j <= jmax; ++j) {
          if (den[j] > Scalar(0)) worst = std::max(worst, num[j] / den[j]);
          else if (num[j] > Scalar(0)) worst = Scalar(INFINITY);
        }
      }
      return worst;
    };
    Scalar rel = residual();
    Scalar est = Scalar(INFINITY), prev = Scalar(INFINITY);
    const Scalar eps = std::numeric_limits<Scalar>::epsilon();
    int steps = 0;
    for (; steps < kMaxRefinementSteps; ++steps) {
      for (std::size_t i = 0; i < r.size(); ++i) dx[i] = static_cast<Scalar>(r[i]);
      lu.solve(dx.data(), ng);
      const Scalar size = correction_size();
      if (!(size < Scalar(0.5) * prev) && steps > 0) break;  // stalled: the last accepted estimate stands
      for (std::size_t i = 0; i < xw.size(); ++i) xw[i] += Wide(dx[i]);
      prev = size;
      est = size;
      rel = residual();
      if (size <= eps && steps > 0) break;  // converged to working precision
    }
    for (std::size_t i = 0; i < x.size(); ++i) x[i] = static_cast<Scalar>(xw[i]);
    if (!std::isfinite(rel)) {
      res.status = Status::kNumericalError;
      res.message.set("KKT solve produced non-finite values (dimension %d)", d0);
      return res;
    }
    // The last correction applied bounds the error left before it; the output is rounded
    // to Scalar on top.
    est = std::max(est, eps);
    res.error_estimate = std::max(res.error_estimate, est);
    res.refinement_steps += steps;
    res.kkt_residual = std::max(res.kkt_residual, rel);
    for (int g = 0; g < ng; ++g)
      for (int m = 0; m < pb.num_segments(); ++m) {
        auto& c = res.trajectory.normalized(m, group[g]).coefficients();
        const int off = kkt.c_offset(m);
        for (int i = 0; i <= N; ++i) c(i) = x[static_cast<std::size_t>((off + i) * ng + g)];
      }
  }
  res.cost = res.trajectory.cost(pb.cost_order());
  detail::apply_accuracy_bound(res);
  return res;
}

namespace detail {

/// solve() on a problem that validate<N>(pb) accepted, with its reduced_pattern<N>(pb), into
/// res with the storage of ws (the durations are still checked, validate_times). plan()
/// validates its problem once and solves it at many durations; the checks of its waypoints
/// were a tenth of a small solve. res keeps its trajectory's storage when the fast reduced
/// path answers (issue 25, part 3).
template <int N, class Scalar>
void solve_validated_into(const Problem<Scalar>& pb, const ReducedPattern& pat, const std::vector<Scalar>& times,
                          bool with_cost, SolveWorkspace& ws, SolveResult<N, Scalar>& res) {
  if (!pat.covered) {
    res = solve_kkt<N, Scalar>(pb, times);
    return;
  }
  res.status = Status::kOk;
  res.message = Message();
  res.kkt_residual = res.cost = res.error_estimate = Scalar(0);
  res.refinement_steps = 0;
  res.path_measure = false;
  res.formulation = Formulation::kBandedKkt;
  Error err = validate_times(pb, times);
  if (!err.ok()) {
    res = SolveResult<N, Scalar>();
    res.status = err.status;
    res.message = err.message;
    return;
  }
  solve_reduced<N, Scalar>(pb, times, pat, ws, res);
  // The cost of the returned polynomials (eq 23, by quadrature), as solve_kkt reports it: the
  // reduced form's own k'Ek - y'b (or q'Wq) is the cost of its vertex solution, and differed
  // from that of the coefficients by up to 1.5e-7 relative on planned problems (bench/README.md).
  auto quadrature_cost = [&]() {
    if (with_cost) res.cost = res.trajectory.cost(pb.cost_order());
  };
  if (res.ok() && res.error_estimate <= Scalar(kAccuracyBound)) {
    quadrature_cost();
    return;
  }
  // Durations disparate enough that the vertex-derivative form loses accuracy (the
  // long segment's polynomial is a difference of large end terms) or its Cholesky fails:
  // the general KKT solves the coefficients directly. Keep the more accurate of the two.
  SolveResult<N, Scalar> kkt = solve_kkt<N, Scalar>(pb, times);
  if (kkt.ok() || !res.ok() || kkt.error_estimate < res.error_estimate) {
    res = std::move(kkt);
    return;
  }
  apply_accuracy_bound(res);
  quadrature_cost();
}

}  // namespace detail

/// Solve the QP of eq (22)-(25) for fixed segment durations `times` [s] (size M).
/// Uses the reduced formulation (reduced.hpp: vertex derivatives as unknowns, block
/// Cholesky, O(M)) when the problem has its pattern — positions fixed at every vertex and
/// nothing else at interior vertices, the ends fixed from the position up to some
/// derivative R <= S, the same pattern for all dimensions, 2(S + 1) <= N + 1 — and the
/// general banded KKT (solve_kkt) otherwise; SolveResult::formulation says which.
/// Accurate to kAccuracyBound (SolveResult::error_estimate) or kNumericalError.
/// SolveResult::cost is eq (23) of the returned polynomials (Trajectory::cost); with
/// `with_cost` false the reduced formulation leaves its own value there instead, the cost of
/// its vertex solution (up to 1.5e-7 relative away, bench/README.md), and saves the
/// quadrature: for callers that do not read it (the time allocation's candidate solves).
/// This form writes into res and keeps its storage, and the fast path's vertex storage in ws:
/// after a first solve of a given size, another with the same ws and res allocates nothing
/// when the fast path answers (SolveResult::refinement_steps == 1; issue 25, part 3).
template <int N, class Scalar = double>
void solve(const Problem<Scalar>& pb, const std::vector<Scalar>& times, SolveWorkspace& ws,
           SolveResult<N, Scalar>& res, bool with_cost = true) {
  const detail::ReducedPattern pat = detail::reduced_pattern<N>(pb);
  if (!pat.covered) {
    res = solve_kkt<N, Scalar>(pb, times);
    return;
  }
  Error err = validate<N>(pb);  // the problem; solve_validated_into checks the durations
  if (!err.ok()) {
    res = SolveResult<N, Scalar>();
    res.status = err.status;
    res.message = err.message;
    return;
  }
  detail::solve_validated_into<N, Scalar>(pb, pat, times, with_cost, ws, res);
}

/// solve() with storage of its own (one allocation of the vertex storage per call).
template <int N, class Scalar = double>
SolveResult<N, Scalar> solve(const Problem<Scalar>& pb, const std::vector<Scalar>& times, bool with_cost = true) {
  SolveWorkspace ws;
  SolveResult<N, Scalar> res;
  solve<N, Scalar>(pb, times, ws, res, with_cost);
  return res;
}

/// The same KKT as solve_kkt() uses, assembled dense (for tests and small M): matrix,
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

// Explicit instances (the project's own build). With FLATRATE_EXTERN_TEMPLATES defined, a
// translation unit takes solve() and solve_kkt() for N = 7, 9, 11 in double from
// src/instances/trajectory_<N>.cpp instead of compiling them again: each costs minutes of
// GCC time per translation unit (one reduced formulation per shared order S, reduced.hpp;
// bench/README.md, build time). Header-only users define nothing and instantiate what they
// call, as before.
#define FLATRATE_TRAJECTORY_SOLVE_INSTANCES(EXTERN, N)                                                         \
  EXTERN template SolveResult<N, double> solve<N, double>(const Problem<double>&, const std::vector<double>&, bool); \
  EXTERN template void solve<N, double>(const Problem<double>&, const std::vector<double>&, SolveWorkspace&,         \
                                        SolveResult<N, double>&, bool);                                             \
  EXTERN template SolveResult<N, double> solve_kkt<N, double>(const Problem<double>&, const std::vector<double>&);
#if defined(FLATRATE_EXTERN_TEMPLATES)
FLATRATE_TRAJECTORY_SOLVE_INSTANCES(extern, 7)
FLATRATE_TRAJECTORY_SOLVE_INSTANCES(extern, 9)
FLATRATE_TRAJECTORY_SOLVE_INSTANCES(extern, 11)
#endif

}  // namespace trajectory
}  // namespace flatrate
