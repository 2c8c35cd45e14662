// flatrate — the reduced formulation of the multi-segment QP (eq 22-25) for the patterns
// that matter most: positions fixed at every vertex (eq 24), the ends at rest or at given
// derivatives, continuity to K (eq 25), cost o = 1..4 (eq 23).
//
// Unknowns are the free derivatives 1..S shared at the vertices (the "unconstrained" form
// of Richter, Bry and Roy, ISRR 2013, sec. 3.3), S = K, or S = o - 1 when N = 2o - 1 and
// o - 1 <= K <= 2o - 2 (the optimum of order 2o - 1 is then C^(2o-2) by itself, so the
// constraints above o - 1 hold without being imposed). Per segment, the N + 1 - 2(S + 1)
// coefficients not fixed by the end derivatives are condensed out once for all segments
// in normalized time: the segment's cost is T^(1-2o) q' W q in its normalized end data
// q = (T^j f^(j) / j!) at both ends, with W the same 2(S+1) x 2(S+1) matrix for every
// segment (the durations enter only as the diagonal scaling q = diag(T / h)^j x of the
// vertex unknowns x = h^j f^(j) / j!, h the shorter neighbouring duration). The sum over
// segments is a symmetric positive definite block-tridiagonal system in the vertex
// unknowns, solved by block Cholesky with Eigen's fixed-size LLT in O(M), all dimensions
// as right-hand sides of one factorization. W and the coefficient map are computed in
// long double in the Bernstein basis (end data and bubbles are then explicit and the cost
// Gram matrix well conditioned), never through the Hilbert-like monomial cost matrix.
// docs/trajectory.md, "Reduced formulation".
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "flatrate/polynomial.hpp"
#include "flatrate/status.hpp"
#include "flatrate/trajectory/problem.hpp"
#include "flatrate/trajectory/solve_result.hpp"
#include "flatrate/trajectory/trajectory.hpp"

namespace flatrate {
namespace trajectory {
namespace detail {

/// Whether the reduced formulation covers a problem, and with which shared order S and
/// end conditions (derivatives 0..rest0 fixed at the start, 0..restM at the end).
struct ReducedPattern {
  bool covered = false;
  int S = 0;
  int rest0 = 0, restM = 0;
};

/// The pattern of pb for order N (covered = false: use the general banded KKT).
template <int N, class Scalar>
ReducedPattern reduced_pattern(const Problem<Scalar>& pb) {
  ReducedPattern p;
  const int o = pb.cost_order(), K = pb.continuity, M = pb.num_segments();
  if (M < 1 || o < 1 || o > 4 || K < 1) return p;
  int S = K;
  if (N == 2 * o - 1 && K >= o - 1 && K <= 2 * o - 2) S = o - 1;
  if (S < 1 || S > 5 || 2 * (S + 1) > N + 1) return p;
  const int dims = pb.dims;
  for (int k = 0; k <= M; ++k) {
    const Vertex<Scalar>& v = pb.vertices[static_cast<std::size_t>(k)];
    for (int d = 1; d < dims; ++d)
      if (v.fixed_mask[d] != v.fixed_mask[0]) return p;
    if (k > 0 && k < M && v.fixed_mask[0] != 1u) return p;  // interior: position only
  }
  auto end_rest = [&](const Vertex<Scalar>& v, int& R) {
    const std::uint32_t m = v.fixed_mask[0];
    if (!(m & 1u)) return false;
    R = 0;
    while (R + 1 <= kMaxVertexDerivative && ((m >> (R + 1)) & 1u)) ++R;
    return m == ((2u << R) - 1u) && R <= S;  // contiguous 0..R, within the shared derivatives
  };
  if (!end_rest(pb.vertices.front(), p.rest0) || !end_rest(pb.vertices.back(), p.restM)) return p;
  p.S = S;
  p.covered = true;
  return p;
}

/// The per-segment matrices of the reduced formulation for order N, shared order S and
/// cost derivative o, in normalized time. Hermite data q (size H = 2(S+1)):
/// q_j = p^(j)(0) / j!, q_(S+1+j) = p^(j)(1) / j!, j = 0..S.
template <int N, int S>
struct ReducedBasis {
  static constexpr int D = N + 1;
  static constexpr int H = 2 * (S + 1);
  static constexpr int R = D - H;  ///< coefficients condensed out per segment
  using Wide = long double;
  Eigen::Matrix<Wide, H, H> W;      ///< segment cost = T^(1-2o) q' W q (condensed, eq 23)
  Eigen::Matrix<double, H, H> Wd;   ///< W rounded
  Eigen::Matrix<Wide, D, H> Cw;     ///< normalized monomial coefficients c = Cw q of the optimum
  Eigen::Matrix<double, D, H> Cd;   ///< Cw rounded
  Eigen::Matrix<double, D, H> BCd;  ///< its Bernstein coefficients (for the error bound)
  Eigen::Matrix<double, D, H> BCabs;  ///< |to_bernstein| |Cd|: propagates the rounding of c = Cd q

  explicit ReducedBasis(int o) {
    // Work in the Bernstein basis of degree N, where the end data are well conditioned:
    // the first S + 1 Bernstein coefficients follow from the Taylor data at 0 by
    // b_j = sum_(i<=j) C(j,i) / C(N,i) q_i, the last S + 1 from the data at 1 (mirrored,
    // signs (-1)^i), and the R middle ones are exactly the polynomials with zero end data
    // (the bubbles condensed out). u = [q_a; z; q_b] -> b = P u.
    Eigen::Matrix<Wide, D, D> P = Eigen::Matrix<Wide, D, D>::Zero();
    for (int j = 0; j <= S; ++j)
      for (int i = 0; i <= j; ++i) {
        const Wide f = binom(j, i) / binom(N, i);
        P(j, i) = f;                                             // head from q_a
        P(N - j, S + 1 + R + i) = (i % 2) ? -f : f;              // tail from q_b
      }
    for (int l = 0; l < R; ++l) P(S + 1 + l, S + 1 + l) = Wide(1);  // middle: free
    // Cost (eq 23) in Bernstein form: p^(o) has the Bernstein coefficients
    // N!/(N-o)! Delta^o b of degree n = N - o, and the Gram matrix of the degree-n
    // Bernstein polynomials is C(n,i) C(n,k) / ((2n + 1) C(2n, i + k)): all entries
    // positive and O(1), unlike the Hilbert-like monomial cost matrix.
    const int n = N - o;
    Eigen::Matrix<Wide, Eigen::Dynamic, D> Dl = Eigen::Matrix<Wide, Eigen::Dynamic, D>::Zero(n + 1, D);
    for (int i = 0; i <= n; ++i)
      for (int k = 0; k <= o; ++k) Dl(i, i + k) = ((o - k) % 2 ? Wide(-1) : Wide(1)) * binom(o, k);
    Eigen::Matrix<Wide, Eigen::Dynamic, Eigen::Dynamic> G(n + 1, n + 1);
    for (int i = 0; i <= n; ++i)
      for (int k = 0; k <= n; ++k) G(i, k) = binom(n, i) * binom(n, k) / (Wide(2 * n + 1) * binom(2 * n, i + k));
    const Wide f = Polynomial<N, Wide>::falling(N, o);
    const Eigen::Matrix<Wide, Eigen::Dynamic, D> Dp = Dl * P;
    const Eigen::Matrix<Wide, D, D> Qu = (f * f) * (Dp.transpose() * G * Dp);
    // Hermite indices of u: q_a -> 0..S, q_b -> S+1+R..D-1; the bubbles S+1..S+R.
    Eigen::Matrix<Wide, D, H> Ph;  // columns of P for q = [q_a; q_b]
    Eigen::Matrix<Wide, H, H> Qhh;
    auto uidx = [](int h) { return h <= S ? h : h + R; };
    for (int c = 0; c < H; ++c) {
      Ph.col(c) = P.col(uidx(c));
      for (int r = 0; r < H; ++r) Qhh(r, c) = Qu(uidx(r), uidx(c));
    }
    Eigen::Matrix<Wide, D, H> BC = Ph;  // Bernstein coefficients of the optimum from q
    W = Qhh;
    if constexpr (R > 0) {
      Eigen::Matrix<Wide, R, R> Qzz;
      Eigen::Matrix<Wide, R, H> Qzh;
      for (int r = 0; r < R; ++r) {
        for (int c = 0; c < R; ++c) Qzz(r, c) = Qu(S + 1 + r, S + 1 + c);
        for (int c = 0; c < H; ++c) Qzh(r, c) = Qu(S + 1 + r, uidx(c));
      }
      const Eigen::Matrix<Wide, R, H> Zm = -Qzz.ldlt().solve(Qzh);  // optimal bubbles for given q
      W += Qzh.transpose() * Zm;
      BC += P.template middleCols<R>(S + 1) * Zm;
    }
    W = Wide(0.5) * (W + W.transpose()).eval();
    // Bernstein -> monomial (normalized time): c_i = sum_(k<=i) C(N,i) C(i,k) (-1)^(i-k) b_k.
    Eigen::Matrix<Wide, D, D> to_mono = Eigen::Matrix<Wide, D, D>::Zero(), to_bern = Eigen::Matrix<Wide, D, D>::Zero();
    for (int i = 0; i < D; ++i)
      for (int k = 0; k <= i; ++k) {
        to_mono(i, k) = binom(N, i) * binom(i, k) * (((i - k) % 2) ? Wide(-1) : Wide(1));
        to_bern(i, k) = binom(i, k) / binom(N, k);
      }
    Cw = to_mono * BC;
    Wd = W.template cast<double>();
    Cd = Cw.template cast<double>();
    BCd = BC.template cast<double>();
    BCabs = (to_bern.cwiseAbs() * Cw.cwiseAbs()).template cast<double>();
  }

  static Wide binom(int n, int k) {
    if (k < 0 || k > n) return Wide(0);
    Wide r = Wide(1);
    for (int i = 1; i <= k; ++i) r = r * Wide(n - k + i) / Wide(i);
    return r;
  }
};

/// The reduced solve for shared order S (see the top of this file). Fills res; the
/// caller has validated pb and times.
template <int N, int S, class Scalar>
void solve_reduced_impl(const Problem<Scalar>& pb, const std::vector<Scalar>& times, const ReducedPattern& pat,
                        SolveResult<N, Scalar>& res) {
  using Basis = ReducedBasis<N, S>;
  constexpr int H = Basis::H;
  constexpr int D = Basis::D;
  using Wide = long double;
  using BlockW = Eigen::Matrix<Wide, S, S>;
  using Block = Eigen::Matrix<Scalar, S, S>;
  using VecW = Eigen::Matrix<Wide, S, kMaxDims>;  // one column per dimension
  using Vec = Eigen::Matrix<Scalar, S, kMaxDims>;
  const int M = pb.num_segments(), dims = pb.dims, o = pb.cost_order();
  const Basis basis(o);
  const Scalar eps = std::numeric_limits<Scalar>::epsilon();
  // Vertex scales h_k (the shorter neighbouring duration) and the reference time.
  std::vector<Wide> h(static_cast<std::size_t>(M + 1));
  Wide tsum = 0;
  for (int m = 0; m < M; ++m) tsum += Wide(times[static_cast<std::size_t>(m)]);
  const Wide tref = tsum / Wide(M);
  for (int k = 0; k <= M; ++k) {
    Wide v = Wide(INFINITY);
    if (k > 0) v = std::min(v, Wide(times[static_cast<std::size_t>(k - 1)]));
    if (k < M) v = std::min(v, Wide(times[static_cast<std::size_t>(k)]));
    h[static_cast<std::size_t>(k)] = v;
  }
  // Known vertex data x_kj = h^j f^(j) / j! (positions; derivatives 1..rest at the ends).
  std::vector<Eigen::Matrix<Wide, S + 1, kMaxDims>> known(static_cast<std::size_t>(M + 1));
  auto is_fixed_slot = [&](int k, int j) {  // slot j = 1..S of vertex k fixed (ends only)
    return (k == 0 && j <= pat.rest0) || (k == M && j <= pat.restM);
  };
  for (int k = 0; k <= M; ++k) {
    auto& x = known[static_cast<std::size_t>(k)];
    x.setZero();
    const Vertex<Scalar>& v = pb.vertices[static_cast<std::size_t>(k)];
    Wide hp = Wide(1), fact = Wide(1);
    for (int j = 0; j <= S; ++j) {
      if (j > 0) {
        hp *= h[static_cast<std::size_t>(k)];
        fact *= Wide(j);
      }
      if (j == 0 || is_fixed_slot(k, j))
        for (int d = 0; d < dims; ++d) x(j, d) = Wide(v.value(d, j)) * hp / fact;
    }
  }
  // Segment scalings q = dvec .* [x_m; x_m+1], dvec = ((T / h_m)^j, (T / h_m+1)^j), and
  // weights w = (T / tref)^(1-2o).
  auto segment_scaling = [&](int m, Eigen::Matrix<Wide, H, 1>& dv, Wide& w) {
    const Wide T = Wide(times[static_cast<std::size_t>(m)]);
    const Wide ra = T / h[static_cast<std::size_t>(m)], rb = T / h[static_cast<std::size_t>(m + 1)];
    Wide pa = Wide(1), pbb = Wide(1);
    for (int j = 0; j <= S; ++j) {
      dv(j) = pa;
      dv(S + 1 + j) = pbb;
      pa *= ra;
      pbb *= rb;
    }
    const Wide tr = T / tref;
    w = Wide(1);
    for (int i = 0; i < 2 * o - 1; ++i) w /= tr;
  };
  // Assembly (long double): diagonal blocks A_k, coupling B_k (vertex k rows, k+1 cols),
  // right-hand sides b_k from the known data.
  std::vector<BlockW, Eigen::aligned_allocator<BlockW>> A(static_cast<std::size_t>(M + 1), BlockW::Zero()),
      B(static_cast<std::size_t>(M), BlockW::Zero());
  std::vector<VecW, Eigen::aligned_allocator<VecW>> b(static_cast<std::size_t>(M + 1), VecW::Zero());
  for (int m = 0; m < M; ++m) {
    Eigen::Matrix<Wide, H, 1> dv;
    Wide w;
    segment_scaling(m, dv, w);
    const Eigen::Matrix<Wide, H, H> E = (w * dv * dv.transpose()).cwiseProduct(basis.W);
    Eigen::Matrix<Wide, H, kMaxDims> kv;
    kv.template topRows<S + 1>() = known[static_cast<std::size_t>(m)];
    kv.template bottomRows<S + 1>() = known[static_cast<std::size_t>(m + 1)];
    const Eigen::Matrix<Wide, H, kMaxDims> g = E * kv;
    A[static_cast<std::size_t>(m)] += E.template block<S, S>(1, 1);
    A[static_cast<std::size_t>(m + 1)] += E.template block<S, S>(S + 2, S + 2);
    B[static_cast<std::size_t>(m)] = E.template block<S, S>(1, S + 2);
    b[static_cast<std::size_t>(m)] -= g.template block<S, kMaxDims>(1, 0);
    b[static_cast<std::size_t>(m + 1)] -= g.template block<S, kMaxDims>(S + 2, 0);
  }
  // Fixed slots at the ends: identity rows, no coupling, zero right-hand side.
  for (int j = 1; j <= S; ++j) {
    for (int k : {0, M}) {
      if (!is_fixed_slot(k, j)) continue;
      BlockW& a = A[static_cast<std::size_t>(k)];
      a.row(j - 1).setZero();
      a.col(j - 1).setZero();
      a(j - 1, j - 1) = Wide(1);
      b[static_cast<std::size_t>(k)].row(j - 1).setZero();
      if (k == 0) B[0].row(j - 1).setZero();
      if (k == M) B[static_cast<std::size_t>(M - 1)].col(j - 1).setZero();
    }
  }
  // Block Cholesky of the block-tridiagonal matrix (double): L_k L_k' = A_k - X_k' X_k,
  // X_k = L_(k-1)^-1 B_(k-1).
  std::vector<Eigen::LLT<Block>, Eigen::aligned_allocator<Eigen::LLT<Block>>> llt(static_cast<std::size_t>(M + 1));
  std::vector<Block, Eigen::aligned_allocator<Block>> X(static_cast<std::size_t>(M + 1), Block::Zero());
  for (int k = 0; k <= M; ++k) {
    Block Dk = A[static_cast<std::size_t>(k)].template cast<Scalar>();
    if (k > 0) {
      Block Xk = B[static_cast<std::size_t>(k - 1)].template cast<Scalar>();
      llt[static_cast<std::size_t>(k - 1)].matrixL().solveInPlace(Xk);
      X[static_cast<std::size_t>(k)] = Xk;
      Dk.noalias() -= Xk.transpose() * Xk;
    }
    llt[static_cast<std::size_t>(k)].compute(Dk);
    if (llt[static_cast<std::size_t>(k)].info() != Eigen::Success || !Dk.allFinite()) {
      res.status = Status::kInfeasible;
      res.message.set(
          "reduced system not positive definite at vertex %d: the cost leaves a free direction (or the durations "
          "are too disparate)",
          k);
      return;
    }
  }
  auto block_solve = [&](std::vector<Vec, Eigen::aligned_allocator<Vec>>& y) {
    for (int k = 0; k <= M; ++k) {
      if (k > 0) y[static_cast<std::size_t>(k)].noalias() -= X[static_cast<std::size_t>(k)].transpose() * y[static_cast<std::size_t>(k - 1)];
      llt[static_cast<std::size_t>(k)].matrixL().solveInPlace(y[static_cast<std::size_t>(k)]);
    }
    for (int k = M; k >= 0; --k) {
      if (k < M) y[static_cast<std::size_t>(k)].noalias() -= X[static_cast<std::size_t>(k + 1)] * y[static_cast<std::size_t>(k + 1)];
      llt[static_cast<std::size_t>(k)].matrixU().solveInPlace(y[static_cast<std::size_t>(k)]);
    }
  };
  std::vector<Vec, Eigen::aligned_allocator<Vec>> dy(static_cast<std::size_t>(M + 1));
  std::vector<VecW, Eigen::aligned_allocator<VecW>> yw(static_cast<std::size_t>(M + 1), VecW::Zero());
  for (int k = 0; k <= M; ++k) dy[static_cast<std::size_t>(k)] = b[static_cast<std::size_t>(k)].template cast<Scalar>();
  block_solve(dy);
  // Extra-precise refinement (as in solve_kkt): residual in long double, corrections from
  // the double factorization; stop when a correction does not halve.
  Scalar scale[kMaxDims] = {0, 0, 0, 0};
  for (int k = 0; k <= M; ++k)
    for (int d = 0; d < dims; ++d)
      scale[d] = std::max(scale[d], static_cast<Scalar>(known[static_cast<std::size_t>(k)].col(d).cwiseAbs().maxCoeff()));
  Scalar backward = Scalar(0);
  auto residual = [&]() {  // r = b - A y into dy (rounded); backward error
    backward = Scalar(0);
    for (int k = 0; k <= M; ++k) {
      VecW r = b[static_cast<std::size_t>(k)] - A[static_cast<std::size_t>(k)] * yw[static_cast<std::size_t>(k)];
      VecW mag = b[static_cast<std::size_t>(k)].cwiseAbs() +
                 A[static_cast<std::size_t>(k)].cwiseAbs() * yw[static_cast<std::size_t>(k)].cwiseAbs();
      if (k > 0) {
        r.noalias() -= B[static_cast<std::size_t>(k - 1)].transpose() * yw[static_cast<std::size_t>(k - 1)];
        mag.noalias() += B[static_cast<std::size_t>(k - 1)].transpose().cwiseAbs() * yw[static_cast<std::size_t>(k - 1)].cwiseAbs();
      }
      if (k < M) {
        r.noalias() -= B[static_cast<std::size_t>(k)] * yw[static_cast<std::size_t>(k + 1)];
        mag.noalias() += B[static_cast<std::size_t>(k)].cwiseAbs() * yw[static_cast<std::size_t>(k + 1)].cwiseAbs();
      }
      for (int d = 0; d < dims; ++d)
        for (int j = 0; j < S; ++j)
          if (mag(j, d) > Wide(0)) backward = std::max(backward, static_cast<Scalar>(std::abs(r(j, d)) / mag(j, d)));
      dy[static_cast<std::size_t>(k)] = r.template cast<Scalar>();
    }
  };
  auto correction_norm = [&]() {
    Scalar worst = Scalar(0);
    for (int k = 0; k <= M; ++k)
      for (int d = 0; d < dims; ++d) {
        const Scalar s = std::max(scale[d], static_cast<Scalar>(yw[static_cast<std::size_t>(k)].col(d).cwiseAbs().maxCoeff()));
        const Scalar v = dy[static_cast<std::size_t>(k)].col(d).cwiseAbs().maxCoeff();
        if (s > Scalar(0)) worst = std::max(worst, v / s);
        else if (v > Scalar(0)) worst = Scalar(INFINITY);
      }
    return worst;
  };
  // First solution, then corrections. last_dy keeps the last applied correction for
  // the error bound.
  for (int k = 0; k <= M; ++k) yw[static_cast<std::size_t>(k)] = dy[static_cast<std::size_t>(k)].template cast<Wide>();
  std::vector<Vec, Eigen::aligned_allocator<Vec>> last_dy(static_cast<std::size_t>(M + 1), Vec::Zero());
  Scalar prev = Scalar(INFINITY);
  int steps = 0;
  bool have_correction = false;
  for (; steps < kMaxRefinementSteps; ++steps) {
    residual();
    block_solve(dy);
    const Scalar size = correction_norm();
    if (!std::isfinite(size)) break;
    if (steps > 0 && !(size < Scalar(0.5) * prev)) break;  // stalled: keep the last applied one
    for (int k = 0; k <= M; ++k) {
      yw[static_cast<std::size_t>(k)] += dy[static_cast<std::size_t>(k)].template cast<Wide>();
      last_dy[static_cast<std::size_t>(k)] = dy[static_cast<std::size_t>(k)];
    }
    have_correction = true;
    prev = size;
    if (steps > 0 && size <= eps) {
      ++steps;
      break;
    }
  }
  residual();
  res.kkt_residual = backward;
  res.refinement_steps = steps;
  // Coefficients out (c = C q per segment), cost T^(1-2o) q' W q, and the error bound:
  // the last correction mapped to each segment's Bernstein coefficients, per derivative
  // j = 0..K relative to the derivative's Bernstein bound, over the dimensions.
  const int jmax = std::min(pb.continuity, N);
  res.trajectory.reset(dims, times);
  Scalar est = Scalar(0), cost = Scalar(0);
  bool finite = true;
  for (int m = 0; m < M; ++m) {
    Eigen::Matrix<Wide, H, 1> dvw;
    Wide w;
    segment_scaling(m, dvw, w);
    const Eigen::Matrix<Scalar, H, 1> dv = dvw.template cast<Scalar>();
    Eigen::Matrix<Wide, H, kMaxDims> qw;
    Eigen::Matrix<Scalar, H, kMaxDims> dq;
    for (int part = 0; part < 2; ++part) {
      const int k = m + part;
      const auto& kn = known[static_cast<std::size_t>(k)];
      const auto& y = yw[static_cast<std::size_t>(k)];
      const auto& e = last_dy[static_cast<std::size_t>(k)];
      for (int d = 0; d < kMaxDims; ++d) {
        qw(part * (S + 1), d) = kn(0, d);
        dq(part * (S + 1), d) = Scalar(0);
        for (int j = 1; j <= S; ++j) {
          qw(part * (S + 1) + j, d) = kn(j, d) + y(j - 1, d);
          dq(part * (S + 1) + j, d) = e(j - 1, d);
        }
      }
    }
    qw = dvw.asDiagonal() * qw;
    dq = dv.asDiagonal() * dq;
    // The output map in long double: a long segment's polynomial can be a difference of
    // end terms much larger than itself.
    const Eigen::Matrix<Scalar, D, kMaxDims> c = (basis.Cw * qw).template cast<Scalar>();
    const Eigen::Matrix<Scalar, H, kMaxDims> q = qw.template cast<Scalar>();
    Eigen::Matrix<Scalar, D, kMaxDims> bx = basis.BCd * q, be = basis.BCd * dq;
    // Rounding of c = Cw q in long double, in Bernstein terms: (H + 1) eps_w |B| |C| |q|.
    const Scalar eps_w = static_cast<Scalar>(std::numeric_limits<Wide>::epsilon());
    Eigen::Matrix<Scalar, D, kMaxDims> br = (Scalar(H + 1) * eps_w) * (basis.BCabs * q.cwiseAbs());
    const Scalar Tw = std::pow(times[static_cast<std::size_t>(m)], Scalar(1 - 2 * o));
    for (int d = 0; d < dims; ++d) {
      res.trajectory.normalized(m, d).coefficients() = c.col(d);
      cost += Tw * q.col(d).dot(basis.Wd * q.col(d));
    }
    if (!c.allFinite()) finite = false;
    for (int j = 0; j <= jmax; ++j) {
      Scalar num = Scalar(0), den = Scalar(0);
      for (int d = 0; d < dims; ++d) {
        num = std::max(num, (be.col(d).head(D - j).cwiseAbs() + br.col(d).head(D - j)).maxCoeff());
        den = std::max(den, bx.col(d).head(D - j).cwiseAbs().maxCoeff());
        for (int i = 0; i < D - j - 1; ++i) {  // next derivative: differences
          be(i, d) = be(i + 1, d) - be(i, d);
          bx(i, d) = bx(i + 1, d) - bx(i, d);
          br(i, d) = br(i + 1, d) + br(i, d);
        }
      }
      if (den > Scalar(0)) est = std::max(est, num / den);
      else if (num > Scalar(0)) est = Scalar(INFINITY);
    }
  }
  if (!finite || !std::isfinite(backward)) {
    res.status = Status::kNumericalError;
    res.message.set("reduced solve produced non-finite values");
    return;
  }
  if (!have_correction) est = Scalar(INFINITY);
  res.error_estimate = std::max(est, eps);
  res.cost = cost;  // sum of T^(1-2o) q' W q: more accurate than Trajectory::cost's monomial sum at N = 11
  res.formulation = Formulation::kReduced;
}

/// Dispatch on the shared order S.
template <int N, class Scalar>
void solve_reduced(const Problem<Scalar>& pb, const std::vector<Scalar>& times, const ReducedPattern& pat,
                   SolveResult<N, Scalar>& res) {
  switch (pat.S) {
    case 1: if constexpr (2 * 2 <= N + 1) solve_reduced_impl<N, 1>(pb, times, pat, res); break;
    case 2: if constexpr (2 * 3 <= N + 1) solve_reduced_impl<N, 2>(pb, times, pat, res); break;
    case 3: if constexpr (2 * 4 <= N + 1) solve_reduced_impl<N, 3>(pb, times, pat, res); break;
    case 4: if constexpr (2 * 5 <= N + 1) solve_reduced_impl<N, 4>(pb, times, pat, res); break;
    case 5: if constexpr (2 * 6 <= N + 1) solve_reduced_impl<N, 5>(pb, times, pat, res); break;
    default: break;
  }
}

}  // namespace detail
}  // namespace trajectory
}  // namespace flatrate
