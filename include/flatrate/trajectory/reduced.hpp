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
// Gram matrix well conditioned), never through the Hilbert-like monomial cost matrix; W and
// the map also in double-double, for the refinement of durations far apart (issue 25,
// ReducedFastSolve::refine_dd), and a basis that pairs the vertices of the short segments for
// those durations (ReducedPairedSolve). docs/trajectory.md, "Reduced formulation".
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <type_traits>
#include <vector>

#include "flatrate/polynomial.hpp"
#include "flatrate/status.hpp"
#include "flatrate/trajectory/double_double.hpp"
#include "flatrate/trajectory/problem.hpp"
#include "flatrate/trajectory/solve_result.hpp"
#include "flatrate/trajectory/trajectory.hpp"
#include "flatrate/trajectory/workspace.hpp"

// Full unrolling of the fast path's short fixed-trip loops (S, C, H, D: at most a dozen trips).
// GCC -O2 keeps them as loops, whose counters and address arithmetic were about a third of
// the block substitutions' instructions; the operations and their order are unchanged.
// Not under AddressSanitizer: instrumented and unrolled, one instance of the solver took GCC 12
// more than 30 minutes to compile (457 s without the unrolling; bench/README.md, build time).
// Define FLATRATE_UNROLL (empty) to turn it off elsewhere; `make sanitize` does.
#if !defined(FLATRATE_UNROLL) && defined(__SANITIZE_ADDRESS__)
#define FLATRATE_UNROLL
#endif
#if !defined(FLATRATE_UNROLL) && defined(__has_feature)
#if __has_feature(address_sanitizer)
#define FLATRATE_UNROLL
#endif
#endif
#if !defined(FLATRATE_UNROLL)
#if defined(__clang__)
#define FLATRATE_UNROLL _Pragma("unroll")
#elif defined(__GNUC__)
#define FLATRATE_UNROLL _Pragma("GCC unroll 16")
#else
#define FLATRATE_UNROLL
#endif
#endif

// The fast path's passes (ReducedFastSolve) are member functions called once each; GCC does
// not inline such functions of a class template by itself, and out of line the object escapes,
// so every store into the vertex storage makes it reload the object's tables (7.9 % more
// instructions than the one function of before, measured). Forced inline, the passes compile
// as one function, as the lambdas they replace did; output_segment alone stays out of line
// (as its lambda was): all inlined, the function took 6.8 % more, with it out of line 2.4 %
// fewer (callgrind, bench/README.md, issue 25 part 4).
#if defined(__GNUC__) || defined(__clang__)
#define FLATRATE_PASS __attribute__((always_inline)) inline
#else
#define FLATRATE_PASS inline
#endif

// The double-double refinement (ReducedFastSolve::refine_dd) stays out of line: inlined into
// run(), it would share the fast path's function and its register allocation.
#if defined(__GNUC__) || defined(__clang__)
#define FLATRATE_REFINE_OUT_OF_LINE __attribute__((noinline, cold))
#else
#define FLATRATE_REFINE_OUT_OF_LINE
#endif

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
    // Per Hermite slot h and derivative j: the Bernstein hull of derivative j of slot h's
    // polynomial (max_i |Delta^j BC(:, h)|_i, the constant N!/(N-j)! left out as in the
    // estimate), and the same with |.| accumulated for the rounding of c = Cd q.
    for (int c = 0; c < H; ++c) {
      Eigen::Matrix<Wide, D, 1> v = BC.col(c), a = BCabs.col(c).template cast<Wide>();
      for (int j = 0; j < D; ++j) {
        Wide gv = 0, ga = 0;
        for (int i = 0; i < D - j; ++i) {
          gv = std::max(gv, std::abs(v(i)));
          ga = std::max(ga, a(i));
        }
        slot_hull(j, c) = static_cast<double>(gv);
        slot_round(j, c) = static_cast<double>(ga);
        for (int i = 0; i + 1 < D - j; ++i) {
          v(i) = v(i + 1) - v(i);
          a(i) = a(i + 1) + a(i);
        }
      }
    }
    for (int j = 0; j < D; ++j) inv_binom[j] = static_cast<double>(Wide(1) / binom(N, j));
    // mono_hull(j, i): Bernstein hull of derivative j of tau^i (the same normalization), so
    // that rounding the stored monomial coefficients by |dc_i| moves derivative j's hull
    // by at most sum_i mono_hull(j, i) |dc_i|.
    for (int i = 0; i < D; ++i) {
      Eigen::Matrix<Wide, D, 1> v = to_bern.col(i);
      for (int j = 0; j < D; ++j) {
        Wide gv = 0;
        for (int k = 0; k < D - j; ++k) gv = std::max(gv, std::abs(v(k)));
        mono_hull(j, i) = static_cast<double>(gv);
        for (int k = 0; k + 1 < D - j; ++k) v(k) = v(k + 1) - v(k);
      }
    }
    // The fast path's tables (plain arrays, laid out for its loops). Rows 0..S of the map
    // are the identity (c_i = q_i) and are not used; the position slot 0 is taken out.
    // With no bubbles (R = 0) the map is the two-point Hermite interpolation in the scaled
    // Taylor data, an integer matrix: kept exact (rounded to the integers), with
    // 2^map_log2 >= its largest row sum of |entries| (see solve_reduced_fast).
    map_integral = (R == 0);
    Wide rowmax = 0;
    for (int i = 0; i < D; ++i) {
      Wide row = 0;
      for (int l = 0; l < H; ++l) {
        map_w[i][l] = Cw(i, l);
        map_d[i][l] = static_cast<double>(Cw(i, l));
        if (i <= S || l == 0) continue;
        const Wide r = std::round(Cw(i, l));
        if (std::abs(Cw(i, l) - r) > Wide(1e-12) * std::max(Wide(1), std::abs(r))) map_integral = false;
        if (map_integral) map_d[i][l] = static_cast<double>(r);
        row += std::abs(r);
      }
      rowmax = std::max(rowmax, row);
    }
    map_log2 = 0;
    while (Wide(std::ldexp(1.0, map_log2)) < rowmax) ++map_log2;
    if (map_log2 > 20) map_integral = false;
    for (int j = 0; j < D; ++j)
      for (int i = 0; i < D; ++i) end_binom[j][i] = i >= j ? static_cast<double>(binom(i, j)) : 0.0;
    // Estimate coefficients per derivative j (fast path, see solve_reduced_fast), terms:
    // - |dq_l| (the correction, slots 1..S, S+2..2S+1) through slot_hull;
    // - |q_l| (slots 1..2S+1) through kappa slot_hull for the rounding of q = (T/h)^j (y +
    //   known) (at most S + 2 half-ulps), plus, when the map runs in long double, gam
    //   slot_round for its H-term sums; with the exact map, the rounding of the stored
    //   coefficients c_i, i > S (each rounded once from the exact sum; c_i = q_i for
    //   i <= S): half_eps sum_i mono_hull(j, i) |c_i| <= half_eps sum_l (sum_i
    //   mono_hull(j, i) |map(i, l)|) |q_l|;
    // - g, the grid of the exact map's split (solve_reduced_fast), through
    //   H eps 2^map_log2 sum_(i>S) mono_hull(j, i): the rounding of its low part;
    // - with the long double map, max |c_i| (i = 1..N, c_0 is the waypoint) through
    //   half_eps mono_hull(j, i): the rounding of the stored coefficients (the bound through
    //   |map| |q| is loose at N = 11, where the map's entries are large).
    const double eps_d = std::numeric_limits<double>::epsilon();
    const double kappa = double(S + 2) * eps_d;
    const double gam = map_integral ? 0.0 : double(H + 3) * static_cast<double>(std::numeric_limits<Wide>::epsilon());
    const double mono = 0.5 * eps_d * (1.0 + 1e-10);
    const double mono_q = map_integral ? mono : 0.0;
    for (int j = 0; j < D; ++j) {
      for (int l = 1; l <= S; ++l) {
        est_coef[l - 1][j] = slot_hull(j, l);
        est_coef[S + l - 1][j] = slot_hull(j, S + 1 + l);
      }
      double lo = 0;
      for (int i = S + 1; i < D; ++i) lo += mono_hull(j, i);
      for (int l = 1; l < H; ++l) {
        double mc = 0;
        for (int i = 1; i < D; ++i) {
          if (i <= S) continue;  // c_i = q_i stored as computed
          mc += mono_hull(j, i) * std::abs(map_d[i][l]);
        }
        est_coef[2 * S + l - 1][j] = kappa * slot_hull(j, l) + gam * slot_round(j, l) + mono_q * mc;
      }
      est_coef[4 * S + 1][j] = map_integral ? double(H) * eps_d * std::ldexp(1.0, map_log2) * lo : 0.0;
      est_coef[4 * S + 2][j] = 0.0;
      for (int i = 1; i < D; ++i) est_coef[4 * S + 2 + i][j] = map_integral ? 0.0 : mono * mono_hull(j, i);
    }
    for (int t = 0; t < kEstTerms; ++t)
      for (int j = 0; j < D; ++j) est_m(j, t) = est_coef[t][j];
    for (int i = S + 1; i < D; ++i)
      for (int l = 0; l < H; ++l) map_rows(i - S - 1, l) = l == 0 ? 0.0 : map_d[i][l];
    condensed_cost_dd(o);
  }
  static constexpr int kEstTermsExact = 4 * S + 2;  ///< rows of est_coef used with the exact map
  static constexpr int kEstTerms = 4 * S + 2 + D;   ///< rows of est_coef
  bool map_integral = false;          ///< map_d holds the exact integer map (R = 0)
  int map_log2 = 0;                   ///< 2^map_log2 >= max_i sum_(l>=1) |map(i, l)| (rows i > S)
  double map_d[D][H];                 ///< Cw rounded (to the integers when map_integral), row-major
  Wide map_w[D][H];                   ///< Cw, row-major
  double end_binom[D][D];             ///< (j, i): C(i, j), 0 for i < j: p^(j)(1) / j! = sum_i C(i, j) c_i
  double est_coef[kEstTerms][D];      ///< (term, j): see the constructor
  Eigen::Matrix<double, D, kEstTerms> est_m;    ///< est_coef as a matrix, (j, term)
  Eigen::Matrix<double, D - S - 1, H> map_rows;  ///< rows S+1..N of map_d
  Eigen::Matrix<double, D, D> mono_hull;  ///< (j, i): hull of derivative j of tau^i
  Eigen::Matrix<double, D, H> slot_hull;   ///< (j, h): hull of derivative j of slot h's polynomial
  Eigen::Matrix<double, D, H> slot_round;  ///< the same through |to_bernstein| |Cd| (rounding of c = Cd q)
  double inv_binom[D];             ///< 1 / C(N, j): Delta^j b_0 = c_j / C(N, j)

  /// W in double-double (issue 25, part 2), for the refinement's residual: a short segment's
  /// cost has near-null directions (the polynomials of degree < o that vanish at both ends)
  /// that only its long neighbours resolve, at 1e-13 of its own stiffness for 1 ms next to
  /// 10 s. W rounded to double or long double moves those directions by more than that
  /// (1e-16 or 1e-19 of the stiffness: up to 1e-3 / 1e-6 relative in the answer), W here by
  /// about 1e-30. The same construction as above (Bernstein end data, Gram matrix, bubbles
  /// condensed out by Gaussian elimination on the positive definite Q_zz) in DoubleDouble.
  DoubleDouble Wdd[H][H];
  DoubleDouble Cdd[D][H];  ///< the coefficient map c = Cdd q in double-double
  DoubleDouble Yz[R > 0 ? R : 1][H];  ///< Qzz^-1 Qzh (the optimal bubbles are -Yz q)

  void condensed_cost_dd(int o) {
    using DD = DoubleDouble;
    auto bin = [](int n, int k) {  // exact integers (C(22, 11) < 2^53)
      double r = 1;
      for (int i = 1; i <= k; ++i) r = r * double(n - k + i) / double(i);
      return std::round(r);
    };
    DD P[D][D];
    for (int r = 0; r < D; ++r)
      for (int c = 0; c < D; ++c) P[r][c] = DD(0);
    for (int j = 0; j <= S; ++j)
      for (int i = 0; i <= j; ++i) {
        const DD f = DD(bin(j, i)) / DD(bin(N, i));
        P[j][i] = f;
        P[N - j][S + 1 + R + i] = (i % 2) ? -f : f;
      }
    for (int l = 0; l < R; ++l) P[S + 1 + l][S + 1 + l] = DD(1);
    const int n = N - o;
    // Dp = Delta^o P (rows 0..n), then Qu = f^2 Dp' G Dp.
    DD Dp[D][D], GDp[D][D], Qu[D][D];
    for (int i = 0; i <= n; ++i)
      for (int c = 0; c < D; ++c) {
        DD s = DD(0);
        for (int k = 0; k <= o; ++k) s += P[i + k][c] * (((o - k) % 2 ? -1.0 : 1.0) * bin(o, k));
        Dp[i][c] = s;
      }
    for (int i = 0; i <= n; ++i)
      for (int c = 0; c < D; ++c) {
        DD s = DD(0);
        for (int k = 0; k <= n; ++k)
          s += Dp[k][c] * (DD(bin(n, i) * bin(n, k)) / DD(double(2 * n + 1) * bin(2 * n, i + k)));
        GDp[i][c] = s;
      }
    double f = 1;
    for (int i = 0; i < o; ++i) f *= double(N - i);
    for (int r = 0; r < D; ++r)
      for (int c = 0; c < D; ++c) {
        DD s = DD(0);
        for (int i = 0; i <= n; ++i) s += Dp[i][r] * GDp[i][c];
        Qu[r][c] = s * (f * f);
      }
    auto uidx = [](int h) { return h <= S ? h : h + R; };
    for (int r = 0; r < H; ++r)
      for (int c = 0; c < H; ++c) Wdd[r][c] = Qu[uidx(r)][uidx(c)];
    if constexpr (R > 0) {
      // Zm = -Qzz^-1 Qzh by Gaussian elimination (Qzz positive definite: no pivoting), then
      // W += Qzh' Zm.
      DD Z[R][R];
      auto& Y = Yz;
      for (int r = 0; r < R; ++r) {
        for (int c = 0; c < R; ++c) Z[r][c] = Qu[S + 1 + r][S + 1 + c];
        for (int c = 0; c < H; ++c) Y[r][c] = Qu[S + 1 + r][uidx(c)];
      }
      for (int p = 0; p < R; ++p)
        for (int r = p + 1; r < R; ++r) {
          const DD l = Z[r][p] / Z[p][p];
          for (int c = p; c < R; ++c) Z[r][c] -= l * Z[p][c];
          for (int c = 0; c < H; ++c) Y[r][c] -= l * Y[p][c];
        }
      for (int p = R - 1; p >= 0; --p)
        for (int c = 0; c < H; ++c) {
          DD s = Y[p][c];
          for (int k = p + 1; k < R; ++k) s -= Z[p][k] * Y[k][c];
          Y[p][c] = s / Z[p][p];  // now (Qzz^-1 Qzh)(p, c)
        }
      for (int r = 0; r < H; ++r)
        for (int c = 0; c < H; ++c) {
          DD s = DD(0);
          for (int k = 0; k < R; ++k) s += Qu[S + 1 + k][uidx(r)] * Y[k][c];
          Wdd[r][c] -= s;
        }
    }
    for (int r = 0; r < H; ++r)
      for (int c = 0; c < r; ++c) Wdd[r][c] = Wdd[c][r];  // exactly symmetric
    // The coefficient map in double-double: Bernstein coefficients of the optimum from q,
    // BC = P_h + P_bubbles Zm, then to monomials, c_i = sum_(k<=i) C(N,i) C(i,k) (-1)^(i-k) b_k.
    DD BC[D][H];
    for (int r = 0; r < D; ++r)
      for (int c = 0; c < H; ++c) {
        DD v = P[r][uidx(c)];
        if constexpr (R > 0)
          for (int l = 0; l < R; ++l) v -= P[r][S + 1 + l] * Yz[l][c];
        BC[r][c] = v;
      }
    for (int i = 0; i < D; ++i)
      for (int c = 0; c < H; ++c) {
        DD v = DD(0);
        for (int k = 0; k <= i; ++k) v += BC[k][c] * (bin(N, i) * bin(i, k) * (((i - k) % 2) ? -1.0 : 1.0));
        Cdd[i][c] = v;
      }
  }

  static Wide binom(int n, int k) {
    if (k < 0 || k > n) return Wide(0);
    Wide r = Wide(1);
    for (int i = 1; i <= k; ++i) r = r * Wide(n - k + i) / Wide(i);
    return r;
  }
};

/// The basis for order N, shared order S and cost o, built once per process (long double,
/// a few hundred microseconds) and reused by every solve.
template <int N, int S>
const ReducedBasis<N, S>& reduced_basis(int o) {
  switch (o) {
    case 1: { static const ReducedBasis<N, S> b(1); return b; }
    case 2: { static const ReducedBasis<N, S> b(2); return b; }
    case 3: { static const ReducedBasis<N, S> b(3); return b; }
    default: { static const ReducedBasis<N, S> b(4); return b; }
  }
}

/// Per-vertex storage of the fast path: the factorization and two right-hand sides, all
/// dimensions as the columns of one block. The assembled blocks are not kept: the residual
/// recomputes them from the durations (the same products, the same bits). That halves the
/// storage (320 instead of 600 bytes per vertex at S = 3) and the memory traffic that grows
/// with M, and keeps M = 100 000 (32 MB) under glibc's 32 MiB ceiling for mmap, above which
/// every solve would fault in fresh pages (bench/README.md, issue 12 part 2, round 7).
template <int S, class Scalar>
struct alignas(16) ReducedVertex {
  ReducedVertex() {}  // no value-initialization: every member is written before it is read
  using Block = Eigen::Matrix<Scalar, S, S>;
  using Rhs = Eigen::Matrix<Scalar, S, kMaxDims, Eigen::RowMajor>;
  static constexpr int kLower = S * (S - 1) / 2;
  /// Index of L(i, j), j < i, in `l`.
  static constexpr int lo(int i, int j) { return i * (i - 1) / 2 + j; }
  Block X;                            ///< L_(k-1)^-1 B_(k-1)
  Scalar l[kLower > 0 ? kLower : 1];  ///< strictly lower part of the Cholesky factor L_k, by rows
  Scalar inv_l[S];                    ///< 1 / L_k(j, j)
  Scalar sw;                          ///< segment k's weight sqrt(w) (see scaling; in the padding before y)
  Rhs y;                              ///< the solution: forward, then backward substituted
  Rhs r;                              ///< the right-hand side b; then the residual and the correction
};

/// The reduced solve in working precision (Scalar) only, with one refinement step whose
/// correction estimates the error (the residual in working precision: the correction is of
/// the size of the error, about cond * eps; Higham, "Accuracy and Stability of Numerical
/// Algorithms", 2nd ed., sec. 12.1). When the estimated error exceeds `accept`, refine_dd
/// refines with residuals in double-double (issue 25, parts 1 and 2). run() returns false
/// when the Cholesky meets a non-positive pivot or that refinement does not reach `accept`:
/// the extra-precise path then decides (res is reset by the caller). Everything is O(M) with fixed-size blocks, in four
/// named passes over the vertices (issue 25, part 4): factor_forward (assembly,
/// factorization and forward substitution), backward_residual (backward substitution with
/// the residual), correction_forward (the correction's forward substitution) and
/// correction_backward_out (its backward substitution with the coefficients out). The
/// vertex storage comes from a SolveWorkspace.
template <int N, int S, class Scalar>
class ReducedFastSolve {
 public:
  static constexpr int H = 2 * (S + 1);
  static constexpr int D = N + 1;
  static constexpr int C = kMaxDims;
  using V = ReducedVertex<S, Scalar>;
  using Block = typename V::Block;
  using Rhs = typename V::Rhs;
  using RowC = Eigen::Matrix<Scalar, 1, C>;

  FLATRATE_PASS ReducedFastSolve(const Problem<Scalar>& pb, const std::vector<Scalar>& times, const ReducedPattern& pat,
                   const ReducedBasis<N, S>& basis, SolveWorkspace& ws)
      : pb_(pb), times_(times), pat_(pat), basis_(basis), ws_(ws), M_(pb.num_segments()), dims_(pb.dims),
        o_(pb.cost_order()) {
    vx_ = ws.storage<V>(static_cast<std::size_t>(M_ + 1));
    setup();
  }

  FLATRATE_PASS bool run(Scalar accept, SolveResult<N, Scalar>& res) {
    if (!factor_forward()) return false;
    backward_residual();
    correction_forward();
    if (correction_backward_out(accept, res) && finish(res)) return true;
    return refine_dd(accept, res);
  }
  /// The double-double refinement from given vertex unknowns instead of the fast path's
  /// answer (the paired basis's, when its estimate was above accept: issue 25): the factorization
  /// of this basis, then refine_dd. start(set) calls set(k, x) for the interior vertices.
  /// sizes: the path's sizes per derivative from the start's own output (PathError::den, the
  /// span in [0]) for the first stopping test, instead of a first double-double output; null:
  /// that output.
  template <class Start>
  bool refine_from(const Start& start, Scalar accept, SolveResult<N, Scalar>& res,
                   const typename PathError<Scalar, D>::Arr* sizes = nullptr) {
    if (!factor_forward()) return false;
    for (int k = 0; k <= M_; ++k) vertex(k).y.setZero();
    start([&](int k, const Rhs& x) { vertex(k).y = x; });
    return refine_dd(accept, res, sizes);
  }

 private:
  FLATRATE_PASS Scalar T(int m) const { return times_[static_cast<std::size_t>(m)]; }
  FLATRATE_PASS V& vertex(int k) { return vx_[static_cast<std::size_t>(k)]; }
  FLATRATE_PASS const Scalar* position(int k) const {
    return pb_.vertices[static_cast<std::size_t>(k)].value.col(0).data();
  }
  FLATRATE_PASS bool is_fixed_slot(int k, int j) const {
    return (k == 0 && j <= pat_.rest0) || (k == M_ && j <= pat_.restM);
  }

  // The reference time, W in Scalar, and the known end data in the vertex scaling
  // x_kj = h^j f^(j) / j!: positions everywhere, derivatives 1..rest at the ends (the only
  // vertices with more than a position).
  FLATRATE_PASS void setup() {
    Scalar tsum = 0;
    for (int m = 0; m < M_; ++m) tsum += T(m);
    tref_ = tsum / Scalar(M_);
    FLATRATE_UNROLL for (int i = 0; i < H; ++i)
      FLATRATE_UNROLL for (int j = 0; j < H; ++j) Wd_[i][j] = static_cast<Scalar>(basis_.Wd(i, j));
    FLATRATE_UNROLL for (int e = 0; e < 2; ++e)
      FLATRATE_UNROLL for (int j = 0; j <= S; ++j)
        FLATRATE_UNROLL for (int d = 0; d < C; ++d) kend_[e][j][d] = 0;
    FLATRATE_UNROLL for (int e = 0; e < 2; ++e) {
      const int k = e ? M_ : 0;
      const Vertex<Scalar>& v = pb_.vertices[static_cast<std::size_t>(k)];
      const Scalar hk = e ? T(M_ - 1) : T(0);  // h at an end: its one segment's duration
      Scalar hp = 1, fact = 1;
      FLATRATE_UNROLL for (int j = 1; j <= S; ++j) {
        hp *= hk;
        fact *= Scalar(j);
        if (is_fixed_slot(k, j))
          for (int d = 0; d < dims_; ++d) kend_[e][j][d] = v.value(d, j) * hp / fact;
      }
    }
    // An end with nonzero fixed derivatives needs the full known-data sums of its segment; at
    // rest (all zero, the default) its segment takes the interior path, whose sums are the
    // same without their zero terms (bit-identical: the dropped terms are exact zeros).
    FLATRATE_UNROLL for (int e = 0; e < 2; ++e) {
      end_data_[e] = false;
      FLATRATE_UNROLL for (int j = 1; j <= S; ++j)
        for (int d = 0; d < dims_; ++d)
          if (kend_[e][j][d] != Scalar(0)) end_data_[e] = true;  // NaN too (validated away before)
    }
  }

  // Segment scaling u = sqrt(w) ((T / h_a)^j, (T / h_b)^j), w = (T / tref)^(1-2o): the
  // segment's block of the reduced cost is E_ij = u_i u_j W_ij (see the top of the file).
  // weight(m) is sqrt(w), computed once per segment by the assembly and kept in vx[m].sw.
  FLATRATE_PASS Scalar weight(int m) const {
    const Scalar tr = T(m) / tref_;
    Scalar p = tr;
    for (int i = 1; i < 2 * o_ - 1; ++i) p *= tr;
    return std::sqrt(Scalar(1) / p);
  }
  // T / h at both ends of segment m, h_k the shorter duration next to vertex k.
  FLATRATE_PASS void ratios(int m, Scalar& ra, Scalar& rb) const {
    const Scalar Tm = T(m);
    ra = Tm / (m > 0 ? std::min(T(m - 1), Tm) : Tm);
    rb = Tm / (m + 1 < M_ ? std::min(Tm, T(m + 1)) : Tm);
  }
  FLATRATE_PASS void scaling(int m, Scalar sw, Scalar* u) const {
    Scalar ra, rb;
    ratios(m, ra, rb);
    Scalar pa = sw, pbb = sw;
    FLATRATE_UNROLL for (int j = 0; j <= S; ++j) {
      u[j] = pa;
      u[S + 1 + j] = pbb;
      pa *= ra;
      pbb *= rb;
    }
  }
  // Segment m's blocks of the reduced matrix from its scaling u: its parts of the diagonal
  // blocks of vertex m (Aa) and m + 1 (Ab), and the coupling B_m. The assembly and the
  // residual both call this: the residual sees the matrix that was factored, bit for bit.
  // W is exactly symmetric (ReducedBasis), so Aa and Ab are computed on and below the
  // diagonal and mirrored (the same products: u_i u_j W_ij = u_j u_i W_ji).
  FLATRATE_PASS void segment_blocks(const Scalar* u, Block& Aa, Block& Ab, Block& Bm) const {
    FLATRATE_UNROLL for (int j = 0; j < S; ++j) {
      const int ja = 1 + j, jb = S + 2 + j;
      FLATRATE_UNROLL for (int i = 0; i < S; ++i) {
        const int ia = 1 + i, ib = S + 2 + i;
        if (i >= j) {
          Aa(i, j) = u[ia] * u[ja] * Wd_[ia][ja];
          Ab(i, j) = u[ib] * u[jb] * Wd_[ib][jb];
        } else {
          Aa(i, j) = Aa(j, i);
          Ab(i, j) = Ab(j, i);
        }
        Bm(i, j) = u[ia] * u[jb] * Wd_[ia][jb];
      }
    }
  }
  // Fixed slots at the ends: identity rows of A, no coupling (rows of B_0 for the start,
  // columns of B_(M-1) for the end), zero right-hand side.
  FLATRATE_PASS void fix_diagonal(int k, Block& A) const {
    FLATRATE_UNROLL for (int j = 1; j <= S; ++j) {
      if (!is_fixed_slot(k, j)) continue;
      A.row(j - 1).setZero();
      A.col(j - 1).setZero();
      A(j - 1, j - 1) = Scalar(1);
    }
  }
  FLATRATE_PASS void fix_coupling(int m, Block& B) const {
    FLATRATE_UNROLL for (int j = 1; j <= S; ++j) {
      if (m == 0 && is_fixed_slot(0, j)) B.row(j - 1).setZero();
      if (m == M_ - 1 && is_fixed_slot(M_, j)) B.col(j - 1).setZero();
    }
  }
  // Forward and backward block substitution at vertex k on the member `which`, in place
  // (local copies: the blocks of neighbouring vertices would otherwise be reloaded for fear
  // of aliasing; rows of the fixed-size row-major right-hand sides, all dimensions at
  // once). zp carries the previous step's z.
  FLATRATE_PASS void forward_step(int k, Rhs V::*which, Rhs& zp) {
    V& v = vertex(k);
    Rhs z = v.*which;
    if (k > 0)
      FLATRATE_UNROLL for (int l = 0; l < S; ++l)
        FLATRATE_UNROLL for (int i = 0; i < S; ++i) z.row(i) -= v.X(l, i) * zp.row(l);
    FLATRATE_UNROLL for (int i = 0; i < S; ++i) {
      FLATRATE_UNROLL for (int l = 0; l < i; ++l) z.row(i) -= v.l[V::lo(i, l)] * z.row(l);
      z.row(i) *= v.inv_l[i];
    }
    v.*which = z;
    zp = z;
  }
  FLATRATE_PASS void backward_step(int k, Rhs V::*which, Rhs& zp) {
    V& v = vertex(k);
    Rhs z = v.*which;
    if (k < M_) {
      const V& n = vertex(k + 1);
      FLATRATE_UNROLL for (int i = 0; i < S; ++i)
        FLATRATE_UNROLL for (int l = 0; l < S; ++l) z.row(i) -= n.X(i, l) * zp.row(l);
    }
    FLATRATE_UNROLL for (int i = S - 1; i >= 0; --i) {
      FLATRATE_UNROLL for (int l = i + 1; l < S; ++l) z.row(i) -= v.l[V::lo(l, i)] * z.row(l);
      z.row(i) *= v.inv_l[i];
    }
    v.*which = z;
    zp = z;
  }

  // Segment m's known data (positions, and fixed derivatives at the path's ends) into the
  // right-hand sides b (vertex m) and b_next (vertex m + 1), and its part k' E k of the
  // known cost into kek_. The cost does not see a constant (E (1, 0.., 1, 0..)' = 0), so the
  // positions enter as the step pb - pa only: no cancellation between large positions.
  FLATRATE_PASS void known_data(int m, const Scalar* u, Rhs& b, Rhs& b_next) {
    const Scalar* pa = position(m);
    const Scalar* pbp = position(m + 1);
    Scalar step[C] = {};
    for (int d = 0; d < dims_; ++d) step[d] = pbp[d] - pa[d];
    if ((m == 0 && end_data_[0]) || (m == M_ - 1 && end_data_[1])) {
      Scalar kv[H][C] = {};
      FLATRATE_UNROLL for (int d = 0; d < C; ++d) kv[S + 1][d] = step[d];
      FLATRATE_UNROLL for (int j = 1; j <= S; ++j)
        FLATRATE_UNROLL for (int d = 0; d < C; ++d) {
          if (m == 0) kv[j][d] = kend_[0][j][d];
          if (m == M_ - 1) kv[S + 1 + j][d] = kend_[1][j][d];
        }
      FLATRATE_UNROLL for (int i = 0; i < S; ++i) {
        const int ia = 1 + i, ib = S + 2 + i;
        // b -= E_(u, known) k
        Scalar ea[H], eb[H];
        FLATRATE_UNROLL for (int l = 0; l < H; ++l) {
          ea[l] = u[ia] * u[l] * Wd_[ia][l];
          eb[l] = u[ib] * u[l] * Wd_[ib][l];
        }
        FLATRATE_UNROLL for (int d = 0; d < C; ++d) {
          Scalar sa = 0, sb = 0;
          FLATRATE_UNROLL for (int l = 0; l <= S; ++l) {
            sa += ea[l] * kv[l][d] + ea[S + 1 + l] * kv[S + 1 + l][d];
            sb += eb[l] * kv[l][d] + eb[S + 1 + l] * kv[S + 1 + l][d];
          }
          b(i, d) -= sa;
          b_next(i, d) -= sb;
        }
      }
      // k' E k
      FLATRATE_UNROLL for (int l1 = 0; l1 < H; ++l1)
        FLATRATE_UNROLL for (int l2 = 0; l2 < H; ++l2) {
          const Scalar e = u[l1] * u[l2] * Wd_[l1][l2];
          for (int d = 0; d < dims_; ++d) kek_ += e * kv[l1][d] * kv[l2][d];
        }
    } else {
      // Interior segment (or an end at rest): the step is the only known datum,
      // the same sums as above without their zero terms. b -= E_(u, S+1) step, k' E k.
      FLATRATE_UNROLL for (int i = 0; i < S; ++i) {
        const int ia = 1 + i, ib = S + 2 + i;
        const Scalar ea = u[ia] * u[S + 1] * Wd_[ia][S + 1], eb = u[ib] * u[S + 1] * Wd_[ib][S + 1];
        FLATRATE_UNROLL for (int d = 0; d < C; ++d) {
          b(i, d) -= ea * step[d];
          b_next(i, d) -= eb * step[d];
        }
      }
      const Scalar e = u[S + 1] * u[S + 1] * Wd_[S + 1][S + 1];
      FLATRATE_UNROLL for (int d = 0; d < C; ++d) kek_ += e * step[d] * step[d];  // padding: + 0
    }
  }

  // Vertex k's Cholesky factor L_k L_k' = A - X_k' X_k, X_k = L_(k-1)^-1 B_prev, into vx[k];
  // false at a non-positive or non-finite pivot.
  FLATRATE_PASS bool factor_vertex(int k, const Block& A, const Block& B_prev) {
    V& v = vertex(k);
    Block L = A;
    if (k > 0) {
      const V& p = vertex(k - 1);
      FLATRATE_UNROLL for (int c = 0; c < S; ++c)
        FLATRATE_UNROLL for (int i = 0; i < S; ++i) {
          Scalar s = B_prev(i, c);
          FLATRATE_UNROLL for (int l = 0; l < i; ++l) s -= p.l[V::lo(i, l)] * v.X(l, c);
          v.X(i, c) = s * p.inv_l[i];
        }
      FLATRATE_UNROLL for (int i = 0; i < S; ++i)
        FLATRATE_UNROLL for (int j = 0; j <= i; ++j) {
          Scalar s = 0;
          FLATRATE_UNROLL for (int l = 0; l < S; ++l) s += v.X(l, i) * v.X(l, j);
          L(i, j) -= s;
        }
    }
    FLATRATE_UNROLL for (int j = 0; j < S; ++j) {
      Scalar dj = L(j, j);
      FLATRATE_UNROLL for (int l = 0; l < j; ++l) dj -= L(j, l) * L(j, l);
      if (!(dj > Scalar(0)) || !std::isfinite(dj)) return false;
      const Scalar ljj = std::sqrt(dj);
      L(j, j) = ljj;
      v.inv_l[j] = Scalar(1) / ljj;
      FLATRATE_UNROLL for (int i = j + 1; i < S; ++i) {
        Scalar s = L(i, j);
        FLATRATE_UNROLL for (int l = 0; l < j; ++l) s -= L(i, l) * L(j, l);
        L(i, j) = s * v.inv_l[j];
      }
    }
    FLATRATE_UNROLL for (int i = 1; i < S; ++i)
      FLATRATE_UNROLL for (int l = 0; l < i; ++l) v.l[V::lo(i, l)] = L(i, l);
    return true;
  }

  // Pass 1: assembly, block Cholesky and the forward substitution of y = A^-1 b, one vertex
  // per step: vertex k is complete once segment k is assembled. kek_ accumulates the known
  // part of the cost, sum over segments of k' E k. Carried from segment k - 1: its part of
  // A_k and b_k, and B_(k-1).
  FLATRATE_PASS bool factor_forward() {
    kek_ = 0;
    Block Ab_prev = Block::Zero(), B_prev = Block::Zero();
    Rhs b_next = Rhs::Zero(), zp = Rhs::Zero();
    for (int k = 0; k <= M_; ++k) {
      V& v = vertex(k);
      Block A, Aa, Ab, B;
      Rhs b = b_next;
      b_next.setZero();
      if (k < M_) {
        const int m = k;
        Scalar u[H];
        v.sw = weight(m);
        scaling(m, v.sw, u);
        segment_blocks(u, Aa, Ab, B);
        A = k > 0 ? Block(Ab_prev + Aa) : Aa;
        known_data(m, u, b, b_next);
        if (m == 0 || m == M_ - 1) fix_coupling(m, B);
      } else {
        A = Ab_prev;
        Ab.setZero();  // no segment after the last vertex
        B.setZero();
      }
      if (k == 0 || k == M_) {
        fix_diagonal(k, A);
        FLATRATE_UNROLL for (int j = 1; j <= S; ++j)
          if (is_fixed_slot(k, j)) b.row(j - 1).setZero();
      }
      if (!factor_vertex(k, A, B_prev)) return false;
      v.r = b;
      v.y = b;
      forward_step(k, &V::y, zp);
      Ab_prev = Ab;
      B_prev = B;
    }
    zp_ = zp;
    return true;
  }

  FLATRATE_PASS static RowC col_max(const Rhs& y) {  // max over the rows of |y|, per dimension
    RowC r = y.row(0).cwiseAbs();
    FLATRATE_UNROLL for (int l = 1; l < S; ++l) r = r.cwiseMax(y.row(l).cwiseAbs());
    return r;
  }
  // The residual of vertex k from A_k, B_(k-1) (k > 0) and B_k (k < M); ymax: col_max of
  // y_(k-1), y_k, y_(k+1) (zero where there is none). The residual replaces b_k in r; its
  // part of y'b goes to yb_, its backward error to backward_.
  FLATRATE_PASS void residual(int k, const Block& A, const Block& Bp, const Block& Bn, const RowC* ymax) {
    V& v = vertex(k);
    const Rhs b = v.r, yy = v.y;
    FLATRATE_UNROLL for (int i = 0; i < S; ++i)  // the padding columns add exact zeros
      FLATRATE_UNROLL for (int d = 0; d < C; ++d) yb_ += yy(i, d) * b(i, d);
    Rhs rr = b;
    FLATRATE_UNROLL for (int i = 0; i < S; ++i)
      FLATRATE_UNROLL for (int l = 0; l < S; ++l) rr.row(i) -= A(i, l) * yy.row(l);
    Scalar ra[S], rp[S], rn[S];
    FLATRATE_UNROLL for (int i = 0; i < S; ++i) {
      ra[i] = rp[i] = rn[i] = 0;
      FLATRATE_UNROLL for (int l = 0; l < S; ++l) ra[i] += std::abs(A(i, l));
    }
    if (k > 0) {
      const Rhs& yp = vertex(k - 1).y;
      FLATRATE_UNROLL for (int l = 0; l < S; ++l) {
        const RowC yl = yp.row(l);
        FLATRATE_UNROLL for (int i = 0; i < S; ++i) {
          const Scalar bb = Bp(l, i);
          rp[i] += std::abs(bb);
          rr.row(i) -= bb * yl;
        }
      }
    }
    if (k < M_) {
      const Rhs& yn = vertex(k + 1).y;
      FLATRATE_UNROLL for (int l = 0; l < S; ++l) {
        const RowC yl = yn.row(l);
        FLATRATE_UNROLL for (int i = 0; i < S; ++i) {
          const Scalar bb = Bn(i, l);
          rn[i] += std::abs(bb);
          rr.row(i) -= bb * yl;
        }
      }
    }
    // Per row, all dimensions at once (the padding columns have mag = 0 and are skipped).
    FLATRATE_UNROLL for (int i = 0; i < S; ++i) {
      const RowC mag = b.row(i).cwiseAbs() + ra[i] * ymax[1] + rp[i] * ymax[0] + rn[i] * ymax[2];
      const RowC rel = (mag.array() > Scalar(0)).select(rr.row(i).cwiseAbs().array() / mag.array(), Scalar(0));
      backward_ = std::max(backward_, rel.maxCoeff());
    }
    v.r = rr;
  }

  // Pass 2: the backward substitution, from the last vertex to the first. Once y_k is final,
  // vertex k + 1 has all its neighbours: its residual r = b - A y (one refinement step in
  // working precision: its correction estimates the error of y), its part of y'b for the
  // cost (at the solution, sum_k z' E z = k' E k - y' b), and its backward error, which
  // counts each unknown at the largest magnitude of its block (as solve_kkt does). The
  // residual's blocks are recomputed from the durations; carried from vertex k + 1: the
  // part of A_(k+1) from segment k + 1, and B_(k+1).
  FLATRATE_PASS void backward_residual() {
    backward_ = 0;
    yb_ = 0;
    Rhs zp = zp_;
    // Step k: y_k final (k >= 0), then the residual of vertex k + 1; k = -1 closes with vertex 0.
    // Aa[c], Bc[c] with c the parity of k: segment k's part of A_k and its coupling B_k; the other
    // slot holds segment k + 1's.
    Block Aa[2] = {Block::Zero(), Block::Zero()}, Bc[2] = {Block::Zero(), Block::Zero()};
    RowC ymax[3] = {RowC::Zero(), RowC::Zero(), RowC::Zero()};  // col_max of y_k, y_(k+1), y_(k+2)
    for (int k = M_; k >= -1; --k) {
      ymax[2] = ymax[1];
      ymax[1] = ymax[0];
      ymax[0].setZero();
      if (k >= 0) {
        backward_step(k, &V::y, zp);
        ymax[0] = col_max(vertex(k).y);
      }
      if (k == M_) continue;
      const int c = (k + 2) & 1, n = c ^ 1;  // k + 2 >= 1: the parity of k without a negative operand
      Block A;
      if (k >= 0) {
        Scalar u[H];
        Block Ab;
        scaling(k, vertex(k).sw, u);
        segment_blocks(u, Aa[c], Ab, Bc[c]);
        if (k == 0 || k == M_ - 1) fix_coupling(k, Bc[c]);
        if (k + 1 < M_) {
          A = Ab + Aa[n];
        } else {
          A = Ab;
          fix_diagonal(M_, A);
        }
      } else {
        A = Aa[n];
        fix_diagonal(0, A);
      }
      residual(k + 1, A, Bc[c], Bc[n], ymax);
    }
  }

  // Pass 3: the correction's forward substitution.
  FLATRATE_PASS void correction_forward() {
    zr_.setZero();
    for (int k = 0; k <= M_; ++k) forward_step(k, &V::r, zr_);
  }

  // Coefficients out, c = map q in normalized time with the positions taken out (q_0 = 0,
  // q_(S+1) the step, c_0 the waypoint), c_i = q_i for i <= S. A long segment's polynomial
  // can be a difference of end terms much larger than itself, so the rows i > S are not
  // summed in plain double: with no bubbles (R = 0) the map is an integer matrix and q is
  // split exactly, q = qh + ql with qh on a grid g coarse enough that map qh is exact in
  // double and ql <= g tiny (each c_i is then the correctly rounded sum up to a
  // negligible ql term; needs IEEE double without -ffast-math); otherwise in long double.
  // The error estimate per derivative j = 0..K over the path (PathError, issue 25): the
  // correction's Bernstein hull and the roundings (est_coef), over the largest lower bound of
  // derivative j's Bernstein hull, max(|Delta^j b_0|, |Delta^j b_(N-j)|) (its two end values),
  // both in physical units.
  static constexpr bool kExactMap = (2 * (S + 1) == N + 1) && std::is_same<Scalar, double>::value &&
                                    std::numeric_limits<double>::is_iec559;
  using Map = std::conditional_t<kExactMap, Scalar, long double>;
  static constexpr int NE = kExactMap ? ReducedBasis<N, S>::kEstTermsExact : ReducedBasis<N, S>::kEstTerms;
  static constexpr int NG = 4 * S + 1;  // index of g in the estimate terms
  using Q = Eigen::Matrix<Map, H, C, Eigen::RowMajor>;
  using Coef = Eigen::Matrix<Scalar, D, C, Eigen::RowMajor>;

  // Segment m's normalized end data q by rows (all dimensions at once; the padding columns
  // of y, r and kend are zeros), its first S + 1 coefficients, and the estimate terms ev
  // (max over dimensions): |dq| on slots 1..S, S+2..2S+1; |q| on slots 1..2S+1.
  FLATRATE_PASS void segment_data(int m, Q& q, Coef& cc, Scalar* ev) const {
    // (T / h)^j: with the exact map in double from the ratios; otherwise from the scaling
    // of the assembly, u_j / u_0 in long double (the most consistent with the solved system).
    const V& va = vx_[static_cast<std::size_t>(m)];
    const V& vb = vx_[static_cast<std::size_t>(m + 1)];
    Map fac[2][S + 1];
    if constexpr (kExactMap) {
      Scalar ra, rb;
      ratios(m, ra, rb);
      fac[0][0] = fac[1][0] = 1;
      FLATRATE_UNROLL for (int j = 1; j <= S; ++j) {
        fac[0][j] = fac[0][j - 1] * ra;
        fac[1][j] = fac[1][j - 1] * rb;
      }
    } else {
      Scalar u[H];
      scaling(m, va.sw, u);
      FLATRATE_UNROLL for (int j = 0; j <= S; ++j) {
        fac[0][j] = Map(u[j]) / Map(u[0]);
        fac[1][j] = Map(u[S + 1 + j]) / Map(u[0]);
      }
    }
    const Scalar* pa = position(m);
    const Scalar* pbp = position(m + 1);
    q.row(0).setZero();
    {
      RowC step = RowC::Zero();
      for (int d = 0; d < dims_; ++d) step[d] = pbp[d] - pa[d];  // as in the assembly
      q.row(S + 1) = step.template cast<Map>();
      ev[2 * S + S] = step.cwiseAbs().maxCoeff();
    }
    FLATRATE_UNROLL for (int j = 1; j <= S; ++j) {
      const Map fa = fac[0][j], fb = fac[1][j];
      RowC ya = va.y.row(j - 1), yb = vb.y.row(j - 1);
      if (m == 0) ya += Eigen::Map<const RowC>(kend_[0][j]);
      if (m == M_ - 1) yb += Eigen::Map<const RowC>(kend_[1][j]);
      q.row(j) = fa * ya.template cast<Map>();
      q.row(S + 1 + j) = fb * yb.template cast<Map>();
      ev[j - 1] = static_cast<Scalar>(fa) * va.r.row(j - 1).cwiseAbs().maxCoeff();
      ev[S + j - 1] = static_cast<Scalar>(fb) * vb.r.row(j - 1).cwiseAbs().maxCoeff();
      ev[2 * S + j - 1] = static_cast<Scalar>(q.row(j).cwiseAbs().maxCoeff());
      ev[2 * S + S + j] = static_cast<Scalar>(q.row(S + 1 + j).cwiseAbs().maxCoeff());
    }
    FLATRATE_UNROLL for (int d = 0; d < C; ++d) cc(0, d) = d < dims_ ? pa[d] : Scalar(0);
    cc.template middleRows<S>(1) = q.template middleRows<S>(1).template cast<Scalar>();
  }

  // The rows S+1..N of the coefficients, c = map q (see above), with their estimate terms:
  // g (the exact map's grid) or max |c_i| (the long double map). False: q out of the exact
  // split's range, the precise path decides.
  FLATRATE_PASS bool map_out(const Q& q, Coef& cc, Scalar* ev) const {
    ev[NG] = 0;
    if constexpr (kExactMap) {
      Scalar qmax = 0;
      FLATRATE_UNROLL for (int t = 2 * S; t < NG; ++t) qmax = std::max(qmax, ev[t]);
      if (qmax != Scalar(0) && !(qmax >= Scalar(0x1p-500) && qmax <= Scalar(0x1p500))) return false;
      // sigma = 2^(E + map_log2 + 2) for 2^E <= qmax < 2^(E+1): qh = (q + sigma) - sigma is
      // exact (Sterbenz) and a multiple of g = 2^-53 sigma, and every partial sum of map qh
      // is a multiple of g below 2^53 g: exact in any order. |ql| <= g.
      std::uint64_t bits;
      std::memcpy(&bits, &qmax, sizeof bits);
      bits &= 0x7ff0000000000000ull;
      Scalar sigma;
      std::memcpy(&sigma, &bits, sizeof bits);
      sigma *= sigma_scale_;
      ev[NG] = sigma * Scalar(0x1p-53);
      Eigen::Matrix<Scalar, H, C, Eigen::RowMajor> qh, ql;
      FLATRATE_UNROLL for (int l = 0; l < H; ++l) {
        const RowC t = q.row(l).array() + sigma;  // stored, then sigma taken off: exact (Sterbenz)
        qh.row(l) = t.array() - sigma;
        ql.row(l) = q.row(l) - qh.row(l);
      }
      cc.template bottomRows<D - S - 1>().noalias() = basis_.map_rows.lazyProduct(qh);
      cc.template bottomRows<D - S - 1>().noalias() += basis_.map_rows.lazyProduct(ql);
    } else {
      FLATRATE_UNROLL for (int i = S + 1; i < D; ++i) {
        Map s[C] = {};
        FLATRATE_UNROLL for (int l = 1; l < H; ++l) {
          const Map f = basis_.map_w[i][l];
          FLATRATE_UNROLL for (int d = 0; d < C; ++d) s[d] += f * q(l, d);
        }
        FLATRATE_UNROLL for (int d = 0; d < C; ++d) cc(i, d) = static_cast<Scalar>(s[d]);
      }
      ev[NG + 1] = 0;
      FLATRATE_UNROLL for (int i = 1; i < D; ++i) ev[NG + 1 + i] = cc.row(i).cwiseAbs().maxCoeff();
    }
    return true;
  }

  // The estimate of segment m from its terms ev: numerators of all derivatives at once, then
  // the end values of derivatives S+1..jmax at tau = 1 (p^(j)(1) / j!) by a Taylor shift of
  // c to 1, jmax + 1 passes of additions; both into the path's measure (PathError), with
  // the segment's end and midpoint for the extent of the positions.
  FLATRATE_PASS void estimate(int m, const Coef& cc, const Scalar* ev) {
    using Arr = typename PathError<Scalar, D>::Arr;
    Arr num = basis_.est_m.col(0).template cast<Scalar>().array() * ev[0];
    FLATRATE_UNROLL for (int t = 1; t < NE; ++t) num += basis_.est_m.col(t).template cast<Scalar>().array() * ev[t];
    auto row_max = [](const auto& r) { return r.cwiseAbs().maxCoeff(); };
    Arr den = Arr::Zero();
    for (int j = 1; j <= jmax_; ++j) {
      Scalar dj;
      if (j <= S) {
        dj = std::max(ev[2 * S + j - 1], ev[3 * S + j]);  // max |q_j|, max |q_(S+1+j)| (c_j = q_j)
      } else {
        // p^(j)(1) / j! = sum_(i >= j) C(i, j) c_i: derivative j's end value at tau = 1.
        RowC end = cc.row(j);
        for (int i = j + 1; i < D; ++i) end += static_cast<Scalar>(basis_.end_binom[j][i]) * cc.row(i);
        dj = std::max(row_max(cc.row(j)), row_max(end));
      }
      den[j] = dj * static_cast<Scalar>(basis_.inv_binom[j]);
    }
    err_.add_segment(T(m), num, den);
    err_.add_position(position(m + 1));
    RowC mid = cc.row(D - 1);  // p(1/2) by Horner: a point of the path's extent
    for (int i = D - 2; i >= 0; --i) mid = Scalar(0.5) * mid + cc.row(i);
    err_.add_position(mid.data());
  }

  // Segment m out (vertices m and m + 1 final); false: the precise path decides.
  bool output_segment(int m, SolveResult<N, Scalar>& res) {
    Q q;
    Coef cc;
    Scalar ev[NE];  // estimate terms: see segment_data and map_out
    segment_data(m, q, cc, ev);
    if (!map_out(q, cc, ev)) return false;
    for (int d = 0; d < dims_; ++d) res.trajectory.normalized(m, d).coefficients() = cc.col(d);
    estimate(m, cc, ev);
    return true;
  }

  // Pass 4: the correction's backward substitution, from the last vertex to the first; at
  // each vertex then y += dy, and the segment that starts there (its end vertex is final).
  FLATRATE_PASS bool correction_backward_out(Scalar accept, SolveResult<N, Scalar>& res) {
    if (kExactMap && !basis_.map_integral) return false;  // not expected: the precise path decides
    sigma_scale_ = static_cast<Scalar>(std::ldexp(1.0, basis_.map_log2 + 2));
    jmax_ = std::min(pb_.continuity, N);
    res.trajectory.reset(dims_, times_);
    err_ = PathError<Scalar, D>();
    err_.add_position(position(0));
    for (int k = M_; k >= 0; --k) {
      backward_step(k, &V::r, zr_);
      V& v = vertex(k);
      v.y += v.r;
      if (k < M_ && !output_segment(k, res)) return false;
    }
    est_ = err_.value(jmax_, dims_);
    return est_ <= accept;  // too large, 0/0 or NaN: the precise path decides
  }

  // ---- The refinement in double-double (issue 25, parts 1 and 2) ----
  // With durations far apart (1 ms next to 10 s, or log-uniform over four decades) the
  // reduced matrix is ill-conditioned whatever the diagonal scaling of the unknowns (Cholesky
  // does not depend on it): a short segment's cost leaves the polynomials of degree < o that
  // vanish at its ends (t(1 - t), t^2(1 - t) for snap) to its long neighbours, whose stiffness
  // there is 1e-13 of the short one's at 1 ms / 10 s (the Jacobi-scaled matrix's condition
  // number 1e14, from M = 7 to 41, computed in 80 digits). A residual in double has errors of
  // eps times the short segment's terms, so its correction stalls at cond * eps. Here the
  // residual is computed in double-double from the durations, the known data and
  // ReducedBasis::Wdd (W itself to 1e-30), the corrections from the double factorization
  // (mixed-precision iterative refinement: it converges while cond * eps < 1 and reaches the
  // accuracy of the residual; Higham, "Accuracy and Stability of Numerical Algorithms", 2nd
  // ed., sec. 12.1; Moler 1967). The unknowns are kept in double-double between the steps.
  // For S = o - 1 the residual is residual_dev (W's structure, half the instructions).
  using DD = DoubleDouble;
  struct VertexDD {
    DD y[S][C];
  };
  static constexpr int kMaxDdSteps = 8;
  static constexpr double kDdTarget = 1e-10;  ///< the refinement stops at this estimate

  // The residual r = b - A y of yd in double-double: per segment the negative gradient of its
  // cost, -w u .* (Wdd (u .* z)), u = (T / h)^j at both ends, w = (T / tref)^(1-2o), z the
  // segment's end data (the step of the positions, the unknowns, the fixed end derivatives),
  // rounded into vx[k].r (0 on fixed slots); backward_ gets the largest |r| over its row's
  // magnitude.
  void residual_dd(const VertexDD* yd, const DD (&kend)[2][S + 1][C], DD tref) {
    DD acc[2][S][C];
    Scalar mag[2][S][C];
    for (int e = 0; e < 2; ++e)
      for (int i = 0; i < S; ++i)
        for (int d = 0; d < C; ++d) {
          acc[e][i][d] = DD(0);
          mag[e][i][d] = 0;
        }
    backward_ = 0;
    auto out = [&](int k, int e) {  // vertex k's residual is complete
      V& v = vertex(k);
      for (int i = 0; i < S; ++i)
        for (int d = 0; d < C; ++d) {
          const bool fixed = is_fixed_slot(k, i + 1) || d >= dims_;
          v.r(i, d) = fixed ? Scalar(0) : static_cast<Scalar>(acc[e][i][d]);
          if (!fixed && mag[e][i][d] > 0)
            backward_ = std::max(backward_, std::abs(v.r(i, d)) / mag[e][i][d]);
          acc[e][i][d] = DD(0);
          mag[e][i][d] = 0;
        }
    };
    for (int m = 0; m < M_; ++m) {
      const int a = m & 1, b = a ^ 1;  // accumulators of vertex m and m + 1
      const Scalar Tm = T(m);
      const Scalar ha = m > 0 ? std::min(T(m - 1), Tm) : Tm, hb = m + 1 < M_ ? std::min(Tm, T(m + 1)) : Tm;
      const DD ra = DD(Tm) / DD(ha), rb = DD(Tm) / DD(hb), tr = DD(Tm) / tref;
      DD pw = tr;
      for (int i = 1; i < 2 * o_ - 1; ++i) pw *= tr;
      const DD w = DD(1) / pw;
      DD u[H];
      u[0] = u[S + 1] = DD(1);
      for (int j = 1; j <= S; ++j) {
        u[j] = u[j - 1] * ra;
        u[S + 1 + j] = u[S + j] * rb;
      }
      const Scalar* pa = position(m);
      const Scalar* pbp = position(m + 1);
      DD sz[H][C];
      for (int d = 0; d < C; ++d) {
        sz[0][d] = DD(0);
        sz[S + 1][d] = d < dims_ ? two_sum(pbp[d], -pa[d]) : DD(0);  // the step, exactly
      }
      for (int j = 1; j <= S; ++j)
        for (int d = 0; d < C; ++d) {
          DD za = yd[m].y[j - 1][d], zb = yd[m + 1].y[j - 1][d];
          if (m == 0) za += kend[0][j][d];
          if (m == M_ - 1) zb += kend[1][j][d];
          sz[j][d] = u[j] * za;
          sz[S + 1 + j][d] = u[S + 1 + j] * zb;
        }
      for (int i = 1; i < H; ++i) {
        if (i == S + 1) continue;  // position rows: no unknown
        DD g[C];
        Scalar gm[C];
        for (int d = 0; d < C; ++d) {
          g[d] = DD(0);
          gm[d] = 0;
        }
        for (int l = 0; l < H; ++l) {
          const DD& wl = basis_.Wdd[i][l];
          for (int d = 0; d < dims_; ++d) {
            g[d] = mul_add(g[d], wl, sz[l][d]);
            gm[d] += std::abs(wl.hi * sz[l][d].hi);
          }
        }
        const DD wu = w * u[i];
        const int e = i <= S ? a : b, row = i <= S ? i - 1 : i - S - 2;
        for (int d = 0; d < dims_; ++d) {
          acc[e][row][d] = mul_add(acc[e][row][d], -wu, g[d]);
          mag[e][row][d] += std::abs(wu.hi) * gm[d];
        }
      }
      out(m, a);
    }
    out(M_, M_ & 1);
  }

  // The same residual from the structure of W (issue 25, the cost target), for S = o - 1 (MINCO's
  // family, N = 2o - 1): W's null space is the end data of the polynomials of degree < o, so
  // W = Sigma' Wbb Sigma with Sigma q = q_b - Shift q_a (Shift_ji = C(i, j): the end data at 1 of
  // the polynomial of degree S with Taylor data q_a at 0) and Wbb the q_b block of W (W's
  // quadratic form depends on q only through the deviation d = Sigma q; the selection of q_b is
  // a right inverse of Sigma). Where a segment is short its d is much smaller than q (the
  // segment is nearly a polynomial of degree < o), and that cancellation is all the residual
  // needs in extra precision: d from the double-double q (q = f yd exactly up to 2^-104, the
  // scaling f = (T / h)^j a fixed double per segment and slot, shared with the output), then
  // everything in double: Wbb d (relative error eps of |Wbb| |d|, the null space kept exactly),
  // the gradient Sigma' (Wbb d) (small integers), and the sums at the vertices, whose terms are
  // all of the size of the forces that balance there. About 1/10 of residual_dd's instructions.
  void residual_dev(const VertexDD* yd, const DD (&kend)[2][S + 1][C]) {
    static_assert(S >= 1, "");
    DD acc[2][S][C];
    Scalar mag[2][S][C];
    for (int e = 0; e < 2; ++e)
      for (int i = 0; i < S; ++i)
        for (int d = 0; d < C; ++d) {
          acc[e][i][d] = DD(0);
          mag[e][i][d] = 0;
        }
    backward_ = 0;
    Scalar Wabs[S + 1];
    FLATRATE_UNROLL for (int i = 0; i <= S; ++i) {
      Wabs[i] = 0;
      FLATRATE_UNROLL for (int l = 0; l <= S; ++l) Wabs[i] += std::abs(basis_.Wdd[S + 1 + i][S + 1 + l].hi);
    }
    auto out = [&](int k, int e) {  // vertex k's residual is complete
      V& v = vertex(k);
      for (int i = 0; i < S; ++i)
        for (int d = 0; d < C; ++d) {
          const bool fixed = is_fixed_slot(k, i + 1) || d >= dims_;
          v.r(i, d) = fixed ? Scalar(0) : static_cast<Scalar>(acc[e][i][d]);
          if (!fixed && mag[e][i][d] > 0) backward_ = std::max(backward_, std::abs(v.r(i, d)) / mag[e][i][d]);
          acc[e][i][d] = DD(0);
          mag[e][i][d] = 0;
        }
    };
    for (int m = 0; m < M_; ++m) {
      const int a = m & 1, b = a ^ 1;  // accumulators of vertex m and m + 1
      Scalar fa[S + 1], fb[S + 1], wa[S + 1], wb[S + 1];
      dd_factors(m, fa, fb);
      const Scalar w = dd_weight(m);
      FLATRATE_UNROLL for (int i = 1; i <= S; ++i) {
        wa[i] = w * fa[i];
        wb[i] = -(w * fb[i]);
      }
      const Scalar* pa = position(m);
      const Scalar* pbp = position(m + 1);
      for (int d = 0; d < dims_; ++d) {
        DD qa[S + 1], qb[S + 1];
        qb[0] = two_sum(pbp[d], -pa[d]);  // the step, exactly
        FLATRATE_UNROLL for (int j = 1; j <= S; ++j) {
          DD za = yd[m].y[j - 1][d], zb = yd[m + 1].y[j - 1][d];
          if (m == 0) za += kend[0][j][d];
          if (m == M_ - 1) zb += kend[1][j][d];
          qa[j] = za * fa[j];
          qb[j] = zb * fb[j];
        }
        DD dv[S + 1];  // d_j = q_b,j - sum_(i>=j) C(i, j) q_a,i
        Scalar dabs = 0;
        FLATRATE_UNROLL for (int j = 0; j <= S; ++j) {
          DD t = qb[j];
          FLATRATE_UNROLL for (int i = (j > 0 ? j : 1); i <= S; ++i) {
            if (kBinom[i][j] == 1.0)
              t -= qa[i];
            else
              t = mul_add(t, qa[i], -kBinom[i][j]);
          }
          dv[j] = t;
          dabs = std::max(dabs, std::abs(t.hi));
        }
        DD g[S + 1];  // Wbb d
        FLATRATE_UNROLL for (int j = 0; j <= S; ++j) {
          DD t = DD(0);
          FLATRATE_UNROLL for (int l = 0; l <= S; ++l) t = mul_add(t, basis_.Wdd[S + 1 + j][S + 1 + l], dv[l]);
          g[j] = t;
        }
        FLATRATE_UNROLL for (int i = 1; i <= S; ++i) {
          DD ga = g[0];  // -(Sigma' g)_a,i = sum_(j<=i) C(i, j) g_j
          Scalar gam = Wabs[0];
          FLATRATE_UNROLL for (int j = 1; j <= i; ++j) {
            if (kBinom[i][j] == 1.0)
              ga += g[j];
            else
              ga = mul_add(ga, g[j], kBinom[i][j]);
            gam += kBinom[i][j] * Wabs[j];
          }
          // r = -grad: + w fa ga on vertex m, - w fb g_i on vertex m + 1
          acc[a][i - 1][d] = mul_add(acc[a][i - 1][d], ga, wa[i]);
          acc[b][i - 1][d] = mul_add(acc[b][i - 1][d], g[i], wb[i]);
          mag[a][i - 1][d] += std::abs(wa[i]) * gam * dabs;
          mag[b][i - 1][d] += std::abs(wb[i]) * Wabs[i] * dabs;
        }
      }
      out(m, a);
    }
    out(M_, M_ & 1);
  }
  // The refinement's fixed scaling of segment m's end data, f = (T / h)^j at both ends (from the
  // double ratios, by repeated products), and its cost weight w = (T / tref)^(1-2o): fixed doubles,
  // the same in the residual and the output (q = f z exactly), so rounding them only rescales the
  // unknowns and the segment's weight by a relative eps.
  void dd_factors(int m, Scalar* fa, Scalar* fb) const {
    Scalar ra, rb;
    ratios(m, ra, rb);
    fa[0] = fb[0] = 1;
    for (int j = 1; j <= S; ++j) {
      fa[j] = fa[j - 1] * ra;
      fb[j] = fb[j - 1] * rb;
    }
  }
  Scalar dd_weight(int m) const {
    const Scalar tr = T(m) / tref_;
    Scalar p = tr;
    for (int i = 1; i < 2 * o_ - 1; ++i) p *= tr;
    return Scalar(1) / p;
  }
  struct BinomTable {
    double v[S + 1][S + 1];
    constexpr BinomTable() : v() {
      for (int i = 0; i <= S; ++i)
        for (int j = 0; j <= S; ++j) v[i][j] = (j == 0 || j == i) ? 1.0 : (j > i ? 0.0 : 0.0);
      for (int i = 2; i <= S; ++i)
        for (int j = 1; j < i; ++j) v[i][j] = v[i - 1][j - 1] + v[i - 1][j];
    }
    constexpr const double* operator[](int i) const { return v[i]; }
  };
  static constexpr BinomTable kBinom{};

  // Segment m out from the double-double unknowns yd (the refinement's): q = (T / h)^j (yd +
  // known) and c = Cdd q in double-double, each coefficient rounded once. The estimate per
  // derivative j over the path (PathError, as the fast path's): the last correction through
  // slot_hull, the rounding of q (2^-100 |q|) through slot_hull, and the rounding of the
  // coefficients c_1..c_N (half an ulp each) through mono_hull; no term of eps |q| is left,
  // which bounded the fast path at 1e-8 where a short segment's end data are much larger than
  // its high derivatives (log-uniform durations).
  void output_segment_dd(int m, const VertexDD* yd, const DD (&kend)[2][S + 1][C], bool with_cost,
                         SolveResult<N, Scalar>& res) {
    const V& va = vertex(m);
    const V& vb = vertex(m + 1);
    const Scalar Tm = T(m);
    const Scalar ha = m > 0 ? std::min(T(m - 1), Tm) : Tm, hb = m + 1 < M_ ? std::min(Tm, T(m + 1)) : Tm;
    DD ra = DD(1), rb = DD(1);
    if (!dev_) {
      ra = DD(Tm) / DD(ha);
      rb = DD(Tm) / DD(hb);
    }
    Scalar fad[S + 1], fbd[S + 1];  // residual_dev's scaling (the q it solved for)
    dd_factors(m, fad, fbd);
    const Scalar* pa = position(m);
    const Scalar* pbp = position(m + 1);
    DD q[H][C];
    Scalar qabs[H] = {}, dq[H] = {};
    DD fa = DD(1), fb = DD(1);
    for (int d = 0; d < C; ++d) {
      q[0][d] = DD(0);
      q[S + 1][d] = d < dims_ ? two_sum(pbp[d], -pa[d]) : DD(0);
      qabs[S + 1] = std::max(qabs[S + 1], std::abs(q[S + 1][d].hi));
    }
    for (int j = 1; j <= S; ++j) {
      if (dev_) {
        fa = DD(fad[j]);
        fb = DD(fbd[j]);
      } else {
        fa *= ra;
        fb *= rb;
      }
      for (int d = 0; d < C; ++d) {
        DD za = yd[m].y[j - 1][d], zb = yd[m + 1].y[j - 1][d];
        if (m == 0) za += kend[0][j][d];
        if (m == M_ - 1) zb += kend[1][j][d];
        q[j][d] = dev_ ? za * fad[j] : fa * za;
        q[S + 1 + j][d] = dev_ ? zb * fbd[j] : fb * zb;
        qabs[j] = std::max(qabs[j], std::abs(q[j][d].hi));
        qabs[S + 1 + j] = std::max(qabs[S + 1 + j], std::abs(q[S + 1 + j][d].hi));
        dq[j] = std::max(dq[j], std::abs(fa.hi * va.r(j - 1, d)));
        dq[S + 1 + j] = std::max(dq[S + 1 + j], std::abs(fb.hi * vb.r(j - 1, d)));
      }
    }
    Coef cc;
    cc.setZero();
    for (int d = 0; d < dims_; ++d) {
      cc(0, d) = pa[d];
      for (int i = 1; i <= S; ++i) cc(i, d) = static_cast<Scalar>(q[i][d]);  // c_i = q_i
      for (int i = S + 1; i < D; ++i) {
        DD v = DD(0);
        if (basis_.map_integral) {  // the exact integer map (R = 0): products by doubles
          for (int l = 1; l < H; ++l) v = mul_add(v, q[l][d], basis_.map_d[i][l]);
        } else {
          for (int l = 1; l < H; ++l) v = mul_add(v, basis_.Cdd[i][l], q[l][d]);
        }
        cc(i, d) = static_cast<Scalar>(v);
      }
    }
    // The end waypoint: the rounded coefficients' sum misses it by up to half an ulp of the
    // largest (1 ms / 10 s: coefficients up to 1e13, misses up to 1e-3 m on a path whose
    // extent is 3e10 m). The miss (the sum in double-double) goes into c_1 when that changes
    // c_1 by at most 2^-40 of itself (the start velocity then moves by less than the knots'
    // continuity measure sees), else into the largest coefficient (a change of a few ulps).
    Scalar shift[D] = {};
    for (int d = 0; d < dims_; ++d) {
      DD e = DD(0);
      for (int i = 0; i < D; ++i) e += cc(i, d);
      const Scalar miss = static_cast<Scalar>(DD(pbp[d]) - e);
      int at = 1;
      if (!(std::abs(miss) <= Scalar(0x1p-40) * std::abs(cc(1, d))))
        for (int i = 2; i < D; ++i)
          if (std::abs(cc(i, d)) > std::abs(cc(at, d))) at = i;
      cc(at, d) += miss;
      shift[at] = std::max(shift[at], std::abs(miss));
    }
    for (int d = 0; d < dims_; ++d) res.trajectory.normalized(m, d).coefficients() = cc.col(d);
    if (with_cost) {
      // T^(1-2o) int_0^1 (p^(o))^2 from the coefficients c_o..c_N alone (eq 23): the
      // polynomials of degree < o that the short segments leave free do not enter, so the
      // sum has no cancellation of the size of q.
      Scalar cs = 0;
      for (int d = 0; d < dims_; ++d)
        for (int i = o_; i < D; ++i)
          for (int l = o_; l < D; ++l)
            cs += cc(i, d) * cc(l, d) * Polynomial<N, Scalar>::falling(i, o_) * Polynomial<N, Scalar>::falling(l, o_) /
                  Scalar(i + l - 2 * o_ + 1);
      cost_ += std::pow(Tm, Scalar(1 - 2 * o_)) * cs;
    }
    using Arr = typename PathError<Scalar, D>::Arr;
    Arr num = Arr::Zero(), den = Arr::Zero();
    const Scalar half_eps = Scalar(0.5) * std::numeric_limits<Scalar>::epsilon() * Scalar(1 + 1e-10);
    const Scalar dd_round = Scalar(0x1p-100);
    Arr corr = Arr::Zero();  // the correction's part of num
    for (int j = 0; j <= jmax_; ++j) {
      Scalar e = 0, ec = 0;
      for (int l = 1; l < H; ++l) {
        ec += Scalar(basis_.slot_hull(j, l)) * dq[l];
        e += Scalar(basis_.slot_hull(j, l)) * dd_round * qabs[l];
      }
      corr[j] = ec;
      e += ec;
      for (int i = 1; i < D; ++i) e += half_eps * Scalar(basis_.mono_hull(j, i)) * cc.row(i).cwiseAbs().maxCoeff();
      for (int i = 1; i < D; ++i) e += Scalar(basis_.mono_hull(j, i)) * shift[i];
      num[j] = e;
      if (j > 0) {
        RowC end = cc.row(j);
        for (int i = j + 1; i < D; ++i) end += static_cast<Scalar>(basis_.end_binom[j][i]) * cc.row(i);
        den[j] = std::max(cc.row(j).cwiseAbs().maxCoeff(), end.cwiseAbs().maxCoeff()) *
                 static_cast<Scalar>(basis_.inv_binom[j]);
      }
    }
    err_.add_position(pbp);
    round_.add_position(pbp);
    // Lower bounds of the sizes at tau = k / 4 too (the positions' extent, |p^(j)(tau)| / j!
    // by a Taylor shift of c to tau): a long segment next to short ones can be much larger
    // inside than at its ends (1 ms / 10 s: velocities 1e10 inside, 3e5 m/s at the ends).
    for (int k = 1; k < 4; ++k) {
      const Scalar tau = Scalar(k) / Scalar(4);
      Coef t = cc;
      for (int r = 0; r < D - 1; ++r)
        for (int i = D - 2; i >= r; --i) t.row(i) += tau * t.row(i + 1);
      err_.add_position(t.row(0).data());
      round_.add_position(t.row(0).data());
      for (int j = 1; j <= jmax_; ++j)
        den[j] = std::max(den[j], t.row(j).cwiseAbs().maxCoeff() * static_cast<Scalar>(basis_.inv_binom[j]));
    }
    err_.add_segment(Tm, num, den);
    round_.add_segment(Tm, num - corr, den);
  }

  void output_all_dd(const VertexDD* yd, const DD (&kend)[2][S + 1][C], bool with_cost, SolveResult<N, Scalar>& res) {
    res.trajectory.reset(dims_, times_);
    err_ = PathError<Scalar, D>();
    err_.add_position(position(0));
    round_ = err_;
    cost_ = 0;
    for (int m = M_ - 1; m >= 0; --m) output_segment_dd(m, yd, kend, with_cost, res);
    est_ = err_.value(jmax_, dims_);
  }

  // The correction's part of the estimate alone (the first terms of output_segment_dd), in
  // double from y's last correction r, against the sizes den of the last output: the
  // refinement's stopping test between two outputs.
  Scalar correction_indicator(const typename PathError<Scalar, D>::Arr& den) {
    Scalar worst = 0;
    for (int m = 0; m < M_; ++m) {
      Scalar ra, rb;
      ratios(m, ra, rb);
      const V& va = vertex(m);
      const V& vb = vertex(m + 1);
      Scalar dq[H] = {};
      Scalar fa = 1, fb = 1;
      for (int j = 1; j <= S; ++j) {
        fa *= ra;
        fb *= rb;
        for (int d = 0; d < dims_; ++d) {
          dq[j] = std::max(dq[j], fa * std::abs(va.r(j - 1, d)));
          dq[S + 1 + j] = std::max(dq[S + 1 + j], fb * std::abs(vb.r(j - 1, d)));
        }
      }
      const Scalar tinv = Scalar(1) / T(m);
      Scalar f = 1;
      for (int j = 0; j <= jmax_; ++j) {
        Scalar e = 0;
        for (int l = 1; l < H; ++l) e += Scalar(basis_.slot_hull(j, l)) * dq[l];
        if (den[j] > 0) worst = std::max(worst, e * f / den[j]);
        f *= tinv;
      }
    }
    return worst;
  }

  // After the fast path refused its answer (estimate above accept) with a factorization that
  // succeeded: corrections from residuals in double-double until the path's estimate (the
  // last correction's, plus the roundings of the output) no longer halves, at most
  // kMaxDdSteps. Accepted when the estimate is at most accept.
  FLATRATE_REFINE_OUT_OF_LINE bool refine_dd(Scalar accept, SolveResult<N, Scalar>& res,
                                              const typename PathError<Scalar, D>::Arr* sizes = nullptr) {
    if constexpr (!std::is_same<Scalar, double>::value) {
      (void)accept;
      (void)res;
      (void)sizes;
      return false;
    } else {
      VertexDD* yd = ws_.template storage<VertexDD, 1>(static_cast<std::size_t>(M_ + 1));
      for (int k = 0; k <= M_; ++k)
        for (int i = 0; i < S; ++i)
          for (int d = 0; d < C; ++d) yd[k].y[i][d] = DD(vertex(k).y(i, d));
      DD tsum = DD(0);
      for (int m = 0; m < M_; ++m) tsum += T(m);
      const DD tref = tsum / DD(Scalar(M_));
      DD kend[2][S + 1][C];
      for (int e = 0; e < 2; ++e) {
        const int k = e ? M_ : 0;
        const Vertex<Scalar>& v = pb_.vertices[static_cast<std::size_t>(k)];
        const Scalar hk = e ? T(M_ - 1) : T(0);
        DD hp = DD(1);
        double fact = 1;
        for (int j = 0; j <= S; ++j) {
          if (j > 0) {
            hp = hp * hk;
            fact *= double(j);
          }
          for (int d = 0; d < C; ++d)
            kend[e][j][d] = (j > 0 && d < dims_ && is_fixed_slot(k, j)) ? hp * v.value(d, j) / DD(fact) : DD(0);
        }
      }
      sigma_scale_ = static_cast<Scalar>(std::ldexp(1.0, basis_.map_log2 + 2));
      jmax_ = std::min(pb_.continuity, N);
      // The stopping test: the correction's part of the estimate (correction_indicator)
      // against the sizes of a first output, until it is below kDdTarget or a tenth of the
      // roundings' part, or stops halving; then the output and the full estimate. With the
      // sizes given (refine_from: the paired basis's output, its answer within 1e-5 of them),
      // the first test takes the correction's part against those, and no roundings' part
      // (floor 0: the test then stops at kDdTarget or when the corrections stall); the
      // accepted estimate is the final output's either way.
      using Arr = typename PathError<Scalar, D>::Arr;
      Arr den = Arr::Zero();
      Scalar floor = 0, prev = std::numeric_limits<Scalar>::infinity();
      int steps = 0;
      dev_ = (o_ == S + 1);
      while (steps < kMaxDdSteps) {
        if (dev_)
          residual_dev(yd, kend);
        else
          residual_dd(yd, kend, tref);
        Rhs zp = Rhs::Zero();
        for (int k = 0; k <= M_; ++k) forward_step(k, &V::r, zp);
        zp.setZero();
        for (int k = M_; k >= 0; --k) {
          backward_step(k, &V::r, zp);
          V& v = vertex(k);
          for (int i = 0; i < S; ++i)
            for (int d = 0; d < C; ++d) {
              yd[k].y[i][d] += v.r(i, d);
              v.y(i, d) = static_cast<Scalar>(yd[k].y[i][d]);
            }
        }
        ++steps;
        Scalar ind;
        if (steps == 1 && sizes != nullptr) {
          den = *sizes;
          ind = correction_indicator(den);
        } else if (steps == 1) {
          output_all_dd(yd, kend, false, res);
          den = err_.den;
          den[0] = err_.span(dims_);
          floor = round_.value(jmax_, dims_);
          ind = err_.value(jmax_, dims_);
        } else {
          ind = correction_indicator(den);
        }
        if (!(ind < Scalar(0.5) * prev)) break;  // stalled (or not finite)
        prev = ind;
        if (ind <= Scalar(kDdTarget) || ind <= Scalar(0.1) * floor) break;
      }
      output_all_dd(yd, kend, true, res);
      if (!(est_ <= accept)) return false;
      const Scalar eps = std::numeric_limits<Scalar>::epsilon();
      const Scalar c = cost_;
      if (!std::isfinite(c) || !std::isfinite(backward_)) return false;
      res.kkt_residual = backward_;
      res.refinement_steps = 1 + steps;
      res.path_measure = true;
      res.error_estimate = std::max(est_, eps);
      res.cost = c;
      res.formulation = Formulation::kReduced;
      return true;
    }
  }

  // The cost from the known part and y'b, and the result's fields.
  FLATRATE_PASS bool finish(SolveResult<N, Scalar>& res) const {
    const Scalar eps = std::numeric_limits<Scalar>::epsilon();
    const Scalar cost = std::pow(tref_, Scalar(1 - 2 * o_)) * (kek_ - yb_);
    if (!std::isfinite(cost) || !std::isfinite(backward_) ||
        !(cost >= Scalar(1e-5) * std::pow(tref_, Scalar(1 - 2 * o_)) * kek_))
      return false;  // non-finite, or the cost cancels by more than 5 digits: the precise path recomputes it
    res.kkt_residual = backward_;
    res.refinement_steps = 1;
    res.path_measure = true;
    res.error_estimate = std::max(est_, eps);
    res.cost = cost;
    res.formulation = Formulation::kReduced;
    return true;
  }

  const Problem<Scalar>& pb_;
  const std::vector<Scalar>& times_;
  const ReducedPattern& pat_;
  const ReducedBasis<N, S>& basis_;
  SolveWorkspace& ws_;
  const int M_, dims_, o_;
  V* vx_ = nullptr;
  Scalar tref_ = 0;
  Scalar Wd_[H][H];
  Scalar kend_[2][S + 1][C];
  bool end_data_[2] = {false, false};
  Scalar kek_ = 0, yb_ = 0, backward_ = 0, est_ = 0, sigma_scale_ = 1;
  PathError<Scalar, D> err_;
  PathError<Scalar, D> round_;  // the double-double output's rounding terms alone
  Scalar cost_ = 0;
  int jmax_ = 0;
  bool dev_ = false;  // the refinement's residual from W's structure (residual_dev), S = o - 1
  Rhs zp_, zr_;
};

/// Per-block storage of the paired solve (ReducedPairedSolve): a block is one interior vertex
/// (n = S unknowns) or the two vertices of a paired segment (n = 2S).
template <int S>
struct alignas(16) PairedBlock {
  PairedBlock() {}  // no value-initialization: every member is written before it is read
  static constexpr int NB = 2 * S;
  using Mat = Eigen::Matrix<double, NB, NB>;
  using Rhs = Eigen::Matrix<double, NB, kMaxDims, Eigen::RowMajor>;
  Mat A;   ///< assembled diagonal block (n x n)
  Mat B;   ///< coupling to the next block (n x n_next)
  Mat L;   ///< Cholesky factor of the Schur complement, lower
  Mat X;   ///< L_prev^-1 B_prev (n_prev x n)
  Rhs b;   ///< right-hand side
  Rhs y;   ///< the solution
  Rhs r;   ///< the residual, then the correction
  double inv[NB];  ///< 1 / L(j, j)
  int n;   ///< S or 2S
  int k;   ///< first vertex
};

/// The reduced solve in a basis that pairs the two vertices of every locally shortest
/// segment (issue 25, the cost target; bench/README.md, "paired basis"). For S = o - 1 and
/// a segment m shorter than both neighbours by kPairRatio, W's quadratic form depends on its
/// end data only through the deviation d = q_b - Shift q_a (residual_dev above) and h = T_m at
/// both its vertices (q = x), so its unknowns become z = (d_0, x_a2..x_aS, d_1..d_S) with
/// x_a1 = step - d_0 - x_a2 - .. - x_aS and x_b = d + Shift x_a: its stiffness acts on d
/// alone (w W_bb), its neighbours' on everything, and no assembled entry sums a stiff and a
/// soft term. The Jacobi-scaled condition number of 1 ms / 10 s falls from 1e14 to 7e3, so
/// the double factorization with one double refinement step is accurate. Blocks of S or 2S
/// unknowns, block-tridiagonal Cholesky; the ends fully fixed (rest0 = restM = S). run()
/// returns false when the factorization fails or the estimate is above accept (the fast path
/// and its double-double refinement then decide).
template <int N, int S>
class ReducedPairedSolve {
 public:
  static constexpr int H = 2 * (S + 1);
  static constexpr int D = N + 1;
  static constexpr int C = kMaxDims;
  static constexpr int NB = 2 * S;
  static constexpr double kPairRatio = 1.5;  ///< a segment this much shorter than both neighbours is paired
  static constexpr double kFarApart = 4;     ///< the basis is used when one is this much shorter than both
  using Blk = PairedBlock<S>;
  using Mat = typename Blk::Mat;
  using Rhs = typename Blk::Rhs;
  using RowC = Eigen::Matrix<double, 1, C>;
  using Xs = Eigen::Matrix<double, S, C, Eigen::RowMajor>;   // a vertex's x (all dimensions)
  using Coef = Eigen::Matrix<double, D, C, Eigen::RowMajor>;

  /// Whether the paired basis applies: S = o - 1, no bubbles, both ends fully fixed, and a
  /// segment shorter than both its neighbours by kPairRatio.
  static bool applies(const Problem<double>& pb, const std::vector<double>& times, const ReducedPattern& pat) {
    const int M = pb.num_segments();
    if (2 * (S + 1) != N + 1 || pb.cost_order() != S + 1 || pat.rest0 != S || pat.restM != S) return false;
    for (int m = 1; m + 1 < M; ++m)
      if (is_pair(times, m, kFarApart)) return true;
    return false;
  }

  ReducedPairedSolve(const Problem<double>& pb, const std::vector<double>& times, const ReducedBasis<N, S>& basis,
                     SolveWorkspace& ws)
      : pb_(pb), times_(times), basis_(basis), M_(pb.num_segments()), dims_(pb.dims), o_(pb.cost_order()) {
    nb_ = 0;
    for (int k = 1; k < M_; ++k) nb_ += (k + 1 < M_ && is_pair(times_, k)) ? (++k, 1) : 1;
    bl_ = ws.storage<Blk, 1>(static_cast<std::size_t>(nb_));
    int b = 0;
    for (int k = 1; k < M_; ++k, ++b) {
      bl_[b].k = k;
      bl_[b].n = (k + 1 < M_ && is_pair(times_, k)) ? NB : S;
      if (bl_[b].n == NB) ++k;
    }
    double tsum = 0;
    for (int m = 0; m < M_; ++m) tsum += T(m);
    tref_ = tsum / double(M_);
    pair_maps();
  }

  bool run(double accept, SolveResult<N, double>& res) {
    assemble();
    factored_ = factor();
    if (!factored_) return false;
    for (int b = 0; b < nb_; ++b) bl_[b].y = bl_[b].b;
    substitute(&Blk::y);
    residual();
    substitute(&Blk::r);
    for (int b = 0; b < nb_; ++b) bl_[b].y += bl_[b].r;
    return output(accept, res);
  }
  /// Whether run() got as far as a factorization (its answer is then the start refine_from takes).
  bool factored() const { return factored_; }
  /// The sizes of run()'s answer per derivative (PathError::den, the span in [0]) when its
  /// output was complete (also when refused for its estimate), else null: refine_from's first
  /// stopping test.
  const typename PathError<double, D>::Arr* sizes() const { return sized_ ? &sizes_ : nullptr; }
  /// f(k, x) for every interior vertex k with its unknowns x (the vertex scaling of
  /// ReducedFastSolve) from run()'s answer.
  template <class F>
  void each_vertex(F&& f) const {
    EndData first, last;
    for (int b = 0; b < nb_; ++b) {
      block_data(b, first, last);
      f(bl_[b].k, first.x);
      if (bl_[b].n == NB) f(bl_[b].k + 1, last.x);
    }
  }

 private:
  static bool is_pair(const std::vector<double>& t, int m, double ratio = kPairRatio) {
    const double Tm = t[static_cast<std::size_t>(m)];
    return ratio * Tm < t[static_cast<std::size_t>(m - 1)] && ratio * Tm < t[static_cast<std::size_t>(m + 1)];
  }
  double T(int m) const { return times_[static_cast<std::size_t>(m)]; }
  const double* position(int k) const { return pb_.vertices[static_cast<std::size_t>(k)].value.col(0).data(); }
  RowC step(int m) const {
    RowC s = RowC::Zero();
    for (int d = 0; d < dims_; ++d) s[d] = position(m + 1)[d] - position(m)[d];
    return s;
  }
  // T / h at both ends of segment m (as ReducedFastSolve::ratios), w = (T / tref)^(1-2o).
  void ratios(int m, double& ra, double& rb) const {
    const double Tm = T(m);
    ra = Tm / (m > 0 ? std::min(T(m - 1), Tm) : Tm);
    rb = Tm / (m + 1 < M_ ? std::min(Tm, T(m + 1)) : Tm);
  }
  double weight(int m) const {
    const double tr = T(m) / tref_;
    double p = tr;
    for (int i = 1; i < 2 * o_ - 1; ++i) p *= tr;
    return 1.0 / p;
  }
  // Index in z of a paired block: d_0 -> 0, x_ai -> i - 1 (i >= 2), d_j -> S - 1 + j.
  // The first (a) or second (b) vertex of block b as x = R z + s; single blocks: R = [I 0],
  // s = 0; a pair's first R_a: x_a1 = -d_0 - x_a2 - .. - x_aS (+ step), x_ai = z_(i-1); its
  // second R_b: x_bj = d_j + sum_(i>=j) C(i, j) x_ai, s the step in row 0 (x_a1, x_b1) for both.
  // R is not formed: right_map applies it.
  enum MapKind { kSingle, kFirst, kSecond };
  MapKind map_kind(int b, bool second) const { return bl_[b].n == S ? kSingle : second ? kSecond : kFirst; }
  Xs vertex_offset(int b) const {
    Xs s = Xs::Zero();
    if (bl_[b].n == NB) s.row(0) = step(bl_[b].k);
    return s;
  }
  // X R for R of map_kind (k rows, padded to NB columns: zeros beyond the block's n), from the
  // structure of R alone: X R_a has the columns -X_0 and X_(i-1) - X_0 (i = 2..S), then zeros;
  // X R_b = (X Shift) R_a + [0 | X] with Shift(j-1, i-1) = C(i, j) (R_b = Shift R_a + [0 | I]).
  template <int k>
  Eigen::Matrix<double, k, NB> right_map(const Eigen::Matrix<double, k, S>& X, MapKind kind) const {
    Eigen::Matrix<double, k, NB> out;
    if (kind == kSingle) {
      out.template leftCols<S>() = X;
      out.template rightCols<NB - S>().setZero();
      return out;
    }
    Eigen::Matrix<double, k, S> Y;
    if (kind == kFirst) {
      Y = X;
      out.template rightCols<NB - S>().setZero();
    } else {
      FLATRATE_UNROLL for (int i = 1; i <= S; ++i) {
        Y.col(i - 1) = X.col(0) * binom_[i][1];
        FLATRATE_UNROLL for (int j = 2; j <= i; ++j) Y.col(i - 1) += binom_[i][j] * X.col(j - 1);
      }
      out.template rightCols<S>() = X;
    }
    out.col(0) = -Y.col(0);
    FLATRATE_UNROLL for (int i = 2; i <= S; ++i) out.col(i - 1) = Y.col(i - 1) - Y.col(0);
    return out;
  }
  void pair_maps() {
    for (int i = 0; i <= S; ++i)
      for (int j = 0; j <= S; ++j) binom_[i][j] = j <= i ? binom(i, j) : 0.0;
  }
  static double binom(int n, int k) {
    double r = 1;
    for (int i = 1; i <= k; ++i) r = r * double(n - k + i) / double(i);
    return r;
  }
  // The known end data of vertex 0 or M in the vertex scaling (h = its one segment's duration).
  Xs end_data(int k) const {
    Xs s = Xs::Zero();
    const Vertex<double>& v = pb_.vertices[static_cast<std::size_t>(k)];
    const double hk = k == 0 ? T(0) : T(M_ - 1);
    double hp = 1, fact = 1;
    for (int j = 1; j <= S; ++j) {
      hp *= hk;
      fact *= double(j);
      for (int d = 0; d < dims_; ++d) s(j - 1, d) = v.value(d, j) * hp / fact;
    }
    return s;
  }
  // Segment m between block ba's last vertex (ba = -1: vertex 0) and block bb's first
  // (bb = nb: vertex M): E = u u' .* W (u with sqrt(w) folded in), then R' E R into the blocks.
  void assemble_between(int m, int ba, int bb) {
    double ra, rb;
    ratios(m, ra, rb);
    double u[H];
    const double sw = std::sqrt(weight(m));
    double pa = sw, pbb = sw;
    for (int j = 0; j <= S; ++j) {
      u[j] = pa;
      u[S + 1 + j] = pbb;
      pa *= ra;
      pbb *= rb;
    }
    Eigen::Matrix<double, S, S> Eaa, Eab, Ebb;
    Eigen::Matrix<double, S, 1> ea0, eb0;
    for (int i = 0; i < S; ++i) {
      const int ia = 1 + i, ib = S + 2 + i;
      ea0(i) = u[ia] * u[S + 1] * basis_.Wd(ia, S + 1);
      eb0(i) = u[ib] * u[S + 1] * basis_.Wd(ib, S + 1);
      for (int j = 0; j < S; ++j) {
        const int ja = 1 + j, jb = S + 2 + j;
        Eaa(i, j) = u[ia] * u[ja] * basis_.Wd(ia, ja);
        Ebb(i, j) = u[ib] * u[jb] * basis_.Wd(ib, jb);
        Eab(i, j) = u[ia] * u[jb] * basis_.Wd(ia, jb);
      }
    }
    Xs sa, sb;
    const MapKind ka = ba >= 0 ? map_kind(ba, true) : kSingle, kb = bb < nb_ ? map_kind(bb, false) : kSingle;
    if (ba >= 0) sa = vertex_offset(ba); else sa = end_data(0);
    if (bb < nb_) sb = vertex_offset(bb); else sb = end_data(M_);
    const RowC st = step(m);
    const Xs ga = Eaa.lazyProduct(sa) + Eab.lazyProduct(sb) + ea0 * st;
    const Xs gb = Eab.transpose().lazyProduct(sa) + Ebb.lazyProduct(sb) + eb0 * st;
    // R' E R = (right_map(right_map(E)')'), R' g = right_map(g')' (E symmetric per block).
    using Gt = Eigen::Matrix<double, NB, S>;
    using Gc = Eigen::Matrix<double, C, S>;
    if (ba >= 0) {
      Blk& A = bl_[ba];
      const Gt G = right_map<S>(Eaa, ka).transpose();
      A.A.noalias() += right_map<NB>(G, ka).transpose();
      A.b.noalias() -= right_map<C>(Gc(ga.transpose()), ka).transpose();
      if (bb < nb_) {
        const Gt Gb = right_map<S>(Eab, kb).transpose();  // (E_ab R_b)'
        A.B.noalias() = right_map<NB>(Gb, ka).transpose();
      }
    }
    if (bb < nb_) {
      Blk& B = bl_[bb];
      const Gt G = right_map<S>(Ebb, kb).transpose();
      B.A.noalias() += right_map<NB>(G, kb).transpose();
      B.b.noalias() -= right_map<C>(Gc(gb.transpose()), kb).transpose();
    }
  }
  // The paired segment of block b: w W_bb on d = (z_0, z_S .. z_(2S-1)).
  void assemble_pair(int b) {
    const double w = weight(bl_[b].k);
    for (int i = 0; i <= S; ++i)
      for (int j = 0; j <= S; ++j)
        bl_[b].A(i ? S - 1 + i : 0, j ? S - 1 + j : 0) += w * basis_.Wd(S + 1 + i, S + 1 + j);
  }
  void assemble() {
    for (int b = 0; b < nb_; ++b) {
      bl_[b].A.setZero();
      bl_[b].B.setZero();
      bl_[b].b.setZero();
      if (bl_[b].n == NB) assemble_pair(b);
    }
    for (int b = -1; b < nb_; ++b) {
      const int m = b < 0 ? 0 : bl_[b].k + (bl_[b].n == NB ? 1 : 0);  // the segment after block b
      assemble_between(m, b, b + 1);
    }
  }
  // Block sizes as compile-time constants for the kernels (S, 2S, or 0 for no neighbour): the
  // loops then unroll as the fast path's do.
  template <class F>
  static void with_size(int n, F&& f) {
    if (n == S)
      f(std::integral_constant<int, S>());
    else if (n == NB)
      f(std::integral_constant<int, NB>());
    else
      f(std::integral_constant<int, 0>());
  }
  template <class F>
  static void with_block_size(int n, F&& f) {  // a block itself: S or 2S
    if (n == S)
      f(std::integral_constant<int, S>());
    else
      f(std::integral_constant<int, NB>());
  }
  int size(int b) const { return b >= 0 && b < nb_ ? bl_[b].n : 0; }
  // Block Cholesky: L_b L_b' = A_b - X_b' X_b, X_b = L_(b-1)^-1 B_(b-1); inv = 1 / diag(L).
  template <int n, int np>
  bool factor_block(Blk& v, const Blk* p) {
    Mat Ar = v.A;
    if constexpr (np > 0) {
      FLATRATE_UNROLL for (int c = 0; c < n; ++c)
        FLATRATE_UNROLL for (int i = 0; i < np; ++i) {
          double s = p->B(i, c);
          FLATRATE_UNROLL for (int l = 0; l < i; ++l) s -= p->L(i, l) * v.X(l, c);
          v.X(i, c) = s * p->inv[i];
        }
      FLATRATE_UNROLL for (int i = 0; i < n; ++i)
        FLATRATE_UNROLL for (int j = 0; j <= i; ++j) {
          double s = 0;
          FLATRATE_UNROLL for (int l = 0; l < np; ++l) s += v.X(l, i) * v.X(l, j);
          Ar(i, j) -= s;
        }
    }
    FLATRATE_UNROLL for (int j = 0; j < n; ++j) {
      double dj = Ar(j, j);
      FLATRATE_UNROLL for (int l = 0; l < j; ++l) dj -= v.L(j, l) * v.L(j, l);
      if (!(dj > 0) || !std::isfinite(dj)) return false;
      v.L(j, j) = std::sqrt(dj);
      v.inv[j] = 1.0 / v.L(j, j);
      FLATRATE_UNROLL for (int i = j + 1; i < n; ++i) {
        double s = Ar(i, j);
        FLATRATE_UNROLL for (int l = 0; l < j; ++l) s -= v.L(i, l) * v.L(j, l);
        v.L(i, j) = s * v.inv[j];
      }
    }
    return true;
  }
  bool factor() {
    bool ok = true;
    for (int b = 0; b < nb_ && ok; ++b)
      with_block_size(size(b), [&](auto n) {
        with_size(size(b - 1), [&](auto np) { ok = factor_block<n(), np()>(bl_[b], b > 0 ? &bl_[b - 1] : nullptr); });
      });
    return ok;
  }
  // Forward and backward substitution on the member `which`, in place.
  template <int n, int np>
  static void forward_block(Blk& v, const Blk* p, Rhs Blk::*which) {
    Rhs& z = v.*which;
    if constexpr (np > 0)
      FLATRATE_UNROLL for (int i = 0; i < n; ++i)
        FLATRATE_UNROLL for (int l = 0; l < np; ++l) z.row(i) -= v.X(l, i) * (p->*which).row(l);
    FLATRATE_UNROLL for (int i = 0; i < n; ++i) {
      FLATRATE_UNROLL for (int l = 0; l < i; ++l) z.row(i) -= v.L(i, l) * z.row(l);
      z.row(i) *= v.inv[i];
    }
  }
  template <int n, int nn>
  static void backward_block(Blk& v, const Blk* nx, Rhs Blk::*which) {
    Rhs& z = v.*which;
    if constexpr (nn > 0)
      FLATRATE_UNROLL for (int i = 0; i < n; ++i)
        FLATRATE_UNROLL for (int l = 0; l < nn; ++l) z.row(i) -= nx->X(i, l) * (nx->*which).row(l);
    FLATRATE_UNROLL for (int i = n - 1; i >= 0; --i) {
      FLATRATE_UNROLL for (int l = i + 1; l < n; ++l) z.row(i) -= v.L(l, i) * z.row(l);
      z.row(i) *= v.inv[i];
    }
  }
  void substitute(Rhs Blk::*which) {
    for (int b = 0; b < nb_; ++b)
      with_block_size(size(b), [&](auto n) {
        with_size(size(b - 1), [&](auto np) { forward_block<n(), np()>(bl_[b], b > 0 ? &bl_[b - 1] : nullptr, which); });
      });
    for (int b = nb_ - 1; b >= 0; --b)
      with_block_size(size(b), [&](auto n) {
        with_size(size(b + 1), [&](auto nn) {
          backward_block<n(), nn()>(bl_[b], b + 1 < nb_ ? &bl_[b + 1] : nullptr, which);
        });
      });
  }
  // r = b - A y in double (the paired basis's entries are accurate), and the backward error:
  // |r| over |b| + |A| |y| per row, each unknown counted at the largest magnitude of its block
  // (as ReducedFastSolve::residual).
  template <int n, int np, int nn>
  double residual_block(Blk& v, const Blk* p, const Blk* nx) const {
    Rhs r = v.b;
    const RowC ym = v.y.template topRows<n>().cwiseAbs().colwise().maxCoeff();
    RowC yp = RowC::Zero(), yn = RowC::Zero();
    if constexpr (np > 0) yp = p->y.template topRows<np>().cwiseAbs().colwise().maxCoeff();
    if constexpr (nn > 0) yn = nx->y.template topRows<nn>().cwiseAbs().colwise().maxCoeff();
    double back = 0;
    FLATRATE_UNROLL for (int i = 0; i < n; ++i) {
      double sa = 0, sp = 0, sn = 0;
      FLATRATE_UNROLL for (int l = 0; l < n; ++l) {
        r.row(i) -= v.A(i, l) * v.y.row(l);
        sa += std::abs(v.A(i, l));
      }
      FLATRATE_UNROLL for (int l = 0; l < np; ++l) {
        r.row(i) -= p->B(l, i) * p->y.row(l);
        sp += std::abs(p->B(l, i));
      }
      FLATRATE_UNROLL for (int l = 0; l < nn; ++l) {
        r.row(i) -= v.B(i, l) * nx->y.row(l);
        sn += std::abs(v.B(i, l));
      }
      const RowC mag = v.b.row(i).cwiseAbs() + sa * ym + sp * yp + sn * yn;
      for (int d = 0; d < dims_; ++d)
        if (mag[d] > 0) back = std::max(back, std::abs(r(i, d)) / mag[d]);
    }
    v.r = r;
    return back;
  }
  void residual() {
    backward_ = 0;
    for (int b = 0; b < nb_; ++b)
      with_block_size(size(b), [&](auto n) {
        with_size(size(b - 1), [&](auto np) {
          with_size(size(b + 1), [&](auto nn) {
            const double back = residual_block<n(), np(), nn()>(bl_[b], b > 0 ? &bl_[b - 1] : nullptr,
                                                                  b + 1 < nb_ ? &bl_[b + 1] : nullptr);
            backward_ = std::max(backward_, back);
          });
        });
      });
  }
  // A vertex's data for the output: x = R y + s, its last correction R dz, and a bound of
  // |R| |y| + |s| (the size its rounding is relative to). b = -1 and b = nb: the fixed
  // vertices 0 and M. A pair's two vertices from the map of pair_maps written out (no
  // products with the padded R): x_a1 = step - d_0 - x_a2 - .. - x_aS, x_ai = z_(i-1) (i >= 2),
  // x_bj = d_j + sum_(i>=j) C(i, j) x_ai; the bound for x_b through the triangle inequality,
  // |d_j| + sum_(i>=j) C(i, j) (|R_a| |y| + |s|)_i (at least |R_b| |y| + |s_b|, and at least the
  // magnitude of every partial sum formed, so kappa covers the roundings of these sums).
  struct EndData {
    Xs x, dx, mag;
  };
  void block_data(int b, EndData& first, EndData& last) const {
    if (b < 0 || b >= nb_) {
      first.x = end_data(b < 0 ? 0 : M_);
      first.dx.setZero();
      first.mag = first.x.cwiseAbs();
      last = first;
      return;
    }
    const Blk& v = bl_[b];
    if (v.n == S) {
      first.x = v.y.template topRows<S>();
      first.dx = v.r.template topRows<S>();
      first.mag = first.x.cwiseAbs();
      last = first;
      return;
    }
    const RowC st = step(v.k);
    first.x.row(0) = st - v.y.row(0);
    first.dx.row(0) = -v.r.row(0);
    first.mag.row(0) = st.cwiseAbs() + v.y.row(0).cwiseAbs();
    FLATRATE_UNROLL for (int i = 2; i <= S; ++i) {
      first.x.row(0) -= v.y.row(i - 1);
      first.dx.row(0) -= v.r.row(i - 1);
      first.mag.row(0) += v.y.row(i - 1).cwiseAbs();
      first.x.row(i - 1) = v.y.row(i - 1);
      first.dx.row(i - 1) = v.r.row(i - 1);
      first.mag.row(i - 1) = v.y.row(i - 1).cwiseAbs();
    }
    FLATRATE_UNROLL for (int j = 1; j <= S; ++j) {
      last.x.row(j - 1) = v.y.row(S - 1 + j);
      last.dx.row(j - 1) = v.r.row(S - 1 + j);
      last.mag.row(j - 1) = v.y.row(S - 1 + j).cwiseAbs();
      FLATRATE_UNROLL for (int i = j; i <= S; ++i) {
        const double c = binom_[i][j];
        last.x.row(j - 1) += c * first.x.row(i - 1);
        last.dx.row(j - 1) += c * first.dx.row(i - 1);
        last.mag.row(j - 1) += c * first.mag.row(i - 1);
      }
    }
  }
  using Q = Eigen::Matrix<double, H, C, Eigen::RowMajor>;
  // Rows S+1..N of segment m's coefficients, c = map q, by the fast path's exact split
  // (ReducedFastSolve::map_out; no long double): with no bubbles the map is the integer
  // two-point Hermite matrix (ReducedBasis::map_integral), q = qh + ql with qh on the grid
  // g = 2^-53 sigma, sigma = 2^(E + map_log2 + 2) for 2^E <= qmax < 2^(E+1), so that every
  // partial sum of map qh is exact and |ql| <= g; each c_i is then the correctly rounded sum up
  // to the rounding of map ql (the estimate's g term). q_0 = 0 (the positions are taken out).
  // False: qmax out of the split's range (the vertex basis decides).
  bool map_coefficients(int m, const Q& q, double qmax, Coef& cc, double& g) const {
    if (qmax != 0 && !(qmax >= 0x1p-500 && qmax <= 0x1p500)) return false;
    std::uint64_t bits;
    std::memcpy(&bits, &qmax, sizeof bits);
    bits &= 0x7ff0000000000000ull;
    double sigma;
    std::memcpy(&sigma, &bits, sizeof bits);
    sigma *= sigma_scale_;
    g = sigma * 0x1p-53;
    Q qh, ql;
    FLATRATE_UNROLL for (int l = 0; l < H; ++l) {
      const RowC t = q.row(l).array() + sigma;  // stored, then sigma taken off: exact (Sterbenz)
      qh.row(l) = t.array() - sigma;
      ql.row(l) = q.row(l) - qh.row(l);
    }
    const double* pa = position(m);
    FLATRATE_UNROLL for (int d = 0; d < C; ++d) cc(0, d) = d < dims_ ? pa[d] : 0.0;
    cc.template middleRows<S>(1) = q.template middleRows<S>(1);
    // c_i = map qh (exact) + map ql, as map_out's two products; written out, not through the
    // same Eigen product as map_out (a second caller of that kernel made the compiler stop
    // inlining it into the fast path, +7 % instructions there).
    FLATRATE_UNROLL for (int i = 0; i < D - S - 1; ++i) {
      RowC sh = basis_.map_rows(i, 1) * qh.row(1), sl = basis_.map_rows(i, 1) * ql.row(1);
      FLATRATE_UNROLL for (int l = 2; l < H; ++l) {
        sh += basis_.map_rows(i, l) * qh.row(l);
        sl += basis_.map_rows(i, l) * ql.row(l);
      }
      cc.row(S + 1 + i) = sh + sl;
    }
    return true;
  }
  // Segment m out with the numerators num (the correction and the roundings of q): the end
  // waypoint's miss folded in (as output_segment_dd), the rounding of the stored coefficients
  // and of the split (g), the sizes. The miss from a compensated sum of the coefficients
  // (Ogita, Rump, Oishi 2005, Sum2: the sum as accurate as in twice the precision, all
  // dimensions at once), p(1) = sum_i c_i against the waypoint. The cost is not formed here:
  // solve() reports Trajectory::cost of the coefficients, as for the fast path.
  void finish_segment(int m, Coef& cc, double g, typename PathError<double, D>::Arr& num, SolveResult<N, double>& res) {
    using A = Eigen::Array<double, 1, C>;
    const double* pbp = position(m + 1);
    A hi = cc.row(0).array(), lo = A::Zero();
    FLATRATE_UNROLL for (int i = 1; i < D; ++i) {
      const A b = cc.row(i).array(), s = hi + b, bb = s - hi;
      lo += (hi - (s - bb)) + (b - bb);
      hi = s;
    }
    finite_ = finite_ && hi.isFinite().all();
    double shift[D] = {};
    for (int d = 0; d < dims_; ++d) {
      const double miss = (pbp[d] - hi[d]) - lo[d];
      int at = 1;
      if (!(std::abs(miss) <= 0x1p-40 * std::abs(cc(1, d))))
        for (int i = 2; i < D; ++i)
          if (std::abs(cc(i, d)) > std::abs(cc(at, d))) at = i;
      cc(at, d) += miss;
      shift[at] = std::max(shift[at], std::abs(miss));
    }
    for (int d = 0; d < dims_; ++d) res.trajectory.normalized(m, d).coefficients() = cc.col(d);
    const double half_eps = 0.5 * std::numeric_limits<double>::epsilon() * (1 + 1e-10);
    using Arr = typename PathError<double, D>::Arr;
    Eigen::Matrix<double, D, 1> cmax;
    FLATRATE_UNROLL for (int i = 0; i < D; ++i) cmax[i] = i ? half_eps * cc.row(i).cwiseAbs().maxCoeff() + shift[i] : 0.0;
    // fixed-size products over all derivatives (those above jmax are not read)
    num += basis_.mono_hull.lazyProduct(cmax).array() + basis_.est_m.col(kGridTerm).array() * g;
    // The sizes (as ReducedFastSolve::estimate): |c_j|, the end value p^(j)(1) / j! and, as a
    // long segment between short ones is much larger inside than at its ends, |p^(j)(1/2)| / j!
    // (output_segment_dd takes tau = k / 4); both by Taylor shifts of c (additions, and halvings).
    Coef t1 = cc, th = cc;
    FLATRATE_UNROLL for (int r = 0; r < D - 1; ++r)
      FLATRATE_UNROLL for (int i = D - 2; i >= r; --i) {
        t1.row(i) += t1.row(i + 1);
        th.row(i) += 0.5 * th.row(i + 1);
      }
    Arr den = Arr::Zero();
    for (int j = 1; j <= jmax_; ++j)
      den[j] = std::max(std::max(cc.row(j).cwiseAbs().maxCoeff(), t1.row(j).cwiseAbs().maxCoeff()),
                        th.row(j).cwiseAbs().maxCoeff()) *
               basis_.inv_binom[j];
    err_.add_position(pbp);
    err_.add_position(th.row(0).data());
    err_.add_segment(T(m), num, den);
  }
  static constexpr int kGridTerm = 4 * S + 1;  // the column of g in ReducedBasis::est_m
  // An unpaired segment between two vertices' data: q = (T / h)^j x (ratios as the fast path).
  bool output_between(int m, const EndData& a, const EndData& b, SolveResult<N, double>& res) {
    double ra, rb;
    ratios(m, ra, rb);
    Q q;
    q.row(0).setZero();
    q.row(S + 1) = step(m);
    Eigen::Matrix<double, H, 1> t;  // |dq| + kappa |q| per slot, through slot_hull
    const double kappa = double(2 * S + 4) * std::numeric_limits<double>::epsilon();
    t[0] = 0;
    double qmax = q.row(S + 1).cwiseAbs().maxCoeff();
    t[S + 1] = kappa * qmax;
    double fa = 1, fb = 1;
    FLATRATE_UNROLL for (int j = 1; j <= S; ++j) {
      fa *= ra;
      fb *= rb;
      q.row(j) = fa * a.x.row(j - 1);
      q.row(S + 1 + j) = fb * b.x.row(j - 1);
      qmax = std::max(qmax, std::max(q.row(j).cwiseAbs().maxCoeff(), q.row(S + 1 + j).cwiseAbs().maxCoeff()));
      t[j] = fa * (a.dx.row(j - 1).cwiseAbs().maxCoeff() + kappa * a.mag.row(j - 1).maxCoeff());
      t[S + 1 + j] = fb * (b.dx.row(j - 1).cwiseAbs().maxCoeff() + kappa * b.mag.row(j - 1).maxCoeff());
    }
    Coef cc;
    double g;
    if (!map_coefficients(m, q, qmax, cc, g)) return false;
    typename PathError<double, D>::Arr num = basis_.slot_hull.lazyProduct(t).array();
    finish_segment(m, cc, g, num, res);
    return true;
  }
  // The paired segment of block b: c_1..S = x_a and c_(S+1..N) = map(0, d) (c = [x_a; 0] +
  // map(0, d): the polynomial of degree S with Taylor data x_a plus the deviation, no
  // cancellation); d is the block's unknowns themselves (no rounding of q).
  bool output_pair(int b, const EndData& a, SolveResult<N, double>& res) {
    const int m = bl_[b].k;
    Q q;
    q.template topRows<S + 1>().setZero();
    Eigen::Matrix<double, H, 1> dd = Eigen::Matrix<double, H, 1>::Zero();
    double qmax = 0;
    FLATRATE_UNROLL for (int l = 0; l <= S; ++l) {
      const int zi = l ? S - 1 + l : 0;
      q.row(S + 1 + l) = bl_[b].y.row(zi);
      dd[S + 1 + l] = bl_[b].r.row(zi).cwiseAbs().maxCoeff();
      qmax = std::max(qmax, q.row(S + 1 + l).cwiseAbs().maxCoeff());
    }
    Coef cc;
    double g;
    if (!map_coefficients(m, q, qmax, cc, g)) return false;
    cc.template middleRows<S>(1) = a.x;
    const double kappa = double(2 * S + 4) * std::numeric_limits<double>::epsilon();
    Eigen::Matrix<double, D, 1> xe = Eigen::Matrix<double, D, 1>::Zero();  // |dx_a| + kappa |x_a| per c_i
    FLATRATE_UNROLL for (int i = 1; i <= S; ++i)
      xe[i] = a.dx.row(i - 1).cwiseAbs().maxCoeff() + kappa * a.mag.row(i - 1).maxCoeff();
    typename PathError<double, D>::Arr num =
        basis_.slot_hull.lazyProduct(dd).array() + basis_.mono_hull.lazyProduct(xe).array();
    finish_segment(m, cc, g, num, res);
    return true;
  }
  bool output(double accept, SolveResult<N, double>& res) {
    if (!basis_.map_integral) return false;  // not expected for S = o - 1: the vertex basis decides
    sigma_scale_ = std::ldexp(1.0, basis_.map_log2 + 2);
    jmax_ = std::min(pb_.continuity, N);
    res.trajectory.reset(dims_, times_);
    err_ = PathError<double, D>();
    err_.add_position(position(0));
    finite_ = true;
    sized_ = false;
    EndData left, first, last;
    block_data(-1, left, last);
    for (int b = 0; b <= nb_; ++b) {
      block_data(b, first, last);
      const int m = b < nb_ ? bl_[b].k - 1 : M_ - 1;
      if (!output_between(m, left, first, res)) return false;
      if (b == nb_) break;
      if (bl_[b].n == NB && !output_pair(b, first, res)) return false;
      left = last;
    }
    est_ = err_.value(jmax_, dims_);
    sizes_ = err_.den;
    sizes_[0] = err_.span(dims_);
    sized_ = finite_ && sizes_.allFinite();
    if (!(est_ <= accept) || !finite_ || !std::isfinite(backward_)) return false;
    res.kkt_residual = backward_;
    res.refinement_steps = 1;
    res.path_measure = true;
    res.error_estimate = std::max(est_, std::numeric_limits<double>::epsilon());
    res.cost = 0;  // solve() reports Trajectory::cost of the coefficients (as for the fast path)
    res.formulation = Formulation::kReduced;
    return true;
  }

  const Problem<double>& pb_;
  const std::vector<double>& times_;
  const ReducedBasis<N, S>& basis_;
  const int M_, dims_, o_;
  int nb_ = 0, jmax_ = 0;
  bool factored_ = false;
  Blk* bl_ = nullptr;
  double binom_[S + 1][S + 1];  // pair_maps: C(i, j)
  double tref_ = 0, backward_ = 0, est_ = 0, sigma_scale_ = 1;
  bool finite_ = true, sized_ = false;
  PathError<double, D> err_;
  typename PathError<double, D>::Arr sizes_;
};

/// The fast reduced solve (ReducedFastSolve) with the vertex storage of ws.
template <int N, int S, class Scalar>
bool solve_reduced_fast(const Problem<Scalar>& pb, const std::vector<Scalar>& times, const ReducedPattern& pat,
                        const ReducedBasis<N, S>& basis, Scalar accept, SolveWorkspace& ws,
                        SolveResult<N, Scalar>& res) {
  ReducedFastSolve<N, S, Scalar> solve(pb, times, pat, basis, ws);
  return solve.run(accept, res);
}

/// The reduced solve for shared order S (see the top of this file), extra precise: the
/// assembly and the residuals in long double, iterative refinement until the corrections
/// stall. Fills res; the caller has validated pb and times.
template <int N, int S, class Scalar>
void solve_reduced_precise(const Problem<Scalar>& pb, const std::vector<Scalar>& times, const ReducedPattern& pat,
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
  const Basis& basis = reduced_basis<N, S>(o);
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
  res.cost = cost;  // sum of T^(1-2o) q' W q (solve() reports Trajectory::cost of the coefficients)
  res.formulation = Formulation::kReduced;
}

/// Error estimate up to which the working-precision answer is returned without the
/// extra-precise refinement: two decades inside kAccuracyBound. Measured with the path
/// measure (issue 25, bench/README.md): durations uniform in [0.5, 2] s estimate 5-8e-10 at
/// M = 100 .. 100 000 (20 seeds each, all kept), true errors at most 6.8e-13 against a
/// __float128 reference. With the per-segment measure of before, the same durations estimated
/// up to 7.5e-9 at M = 1000 and took the extra-precise path for 2 of 6 seeds there.
constexpr double kFastAccept = 1e-8;

/// The reduced solve for shared order S: the working-precision path when its estimated
/// error is at most kFastAccept, else the extra-precise one.
template <int N, int S, class Scalar>
void solve_reduced_impl(const Problem<Scalar>& pb, const std::vector<Scalar>& times, const ReducedPattern& pat,
                        SolveWorkspace& ws, SolveResult<N, Scalar>& res) {
  const ReducedBasis<N, S>& basis = reduced_basis<N, S>(pb.cost_order());
  if constexpr (std::is_same<Scalar, double>::value && 2 * (S + 1) == N + 1) {
    if (ReducedPairedSolve<N, S>::applies(pb, times, pat)) {
      // Durations far apart: the paired basis; when its estimate is above kFastAccept, the
      // double-double refinement in the vertex basis from its answer (fewer steps than from the
      // fast path's), then the precise path.
      ReducedPairedSolve<N, S> paired(pb, times, basis, ws);
      if (paired.run(kFastAccept, res)) return;
      res = SolveResult<N, Scalar>();
      if (paired.factored()) {
        ReducedFastSolve<N, S, Scalar> fast(pb, times, pat, basis, ws);
        if (fast.refine_from([&](const auto& set) { paired.each_vertex(set); }, Scalar(kFastAccept), res,
                             paired.sizes()))
          return;
        res = SolveResult<N, Scalar>();
        solve_reduced_precise<N, S, Scalar>(pb, times, pat, res);
        return;
      }
    }
  }
  if (solve_reduced_fast<N, S, Scalar>(pb, times, pat, basis, Scalar(kFastAccept), ws, res)) return;
  res = SolveResult<N, Scalar>();
  solve_reduced_precise<N, S, Scalar>(pb, times, pat, res);
}

/// Dispatch on the shared order S.
template <int N, class Scalar>
void solve_reduced(const Problem<Scalar>& pb, const std::vector<Scalar>& times, const ReducedPattern& pat,
                   SolveWorkspace& ws, SolveResult<N, Scalar>& res) {
  switch (pat.S) {
    case 1: if constexpr (2 * 2 <= N + 1) solve_reduced_impl<N, 1>(pb, times, pat, ws, res); break;
    case 2: if constexpr (2 * 3 <= N + 1) solve_reduced_impl<N, 2>(pb, times, pat, ws, res); break;
    case 3: if constexpr (2 * 4 <= N + 1) solve_reduced_impl<N, 3>(pb, times, pat, ws, res); break;
    case 4: if constexpr (2 * 5 <= N + 1) solve_reduced_impl<N, 4>(pb, times, pat, ws, res); break;
    case 5: if constexpr (2 * 6 <= N + 1) solve_reduced_impl<N, 5>(pb, times, pat, ws, res); break;
    default: break;
  }
}

}  // namespace detail
}  // namespace trajectory
}  // namespace flatrate
