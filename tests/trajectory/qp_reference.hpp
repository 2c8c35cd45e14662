// Test-local high-precision reference for the multi-segment QP (eq 22-25), independent of
// include/flatrate/trajectory/solver.hpp: the KKT system in normalized time (different row
// and column scalings), assembled and solved entirely in T (__float128: 113-bit mantissa,
// about 34 digits) by banded Gaussian elimination with partial pivoting on
// row-equilibrated rows, plus three steps of iterative refinement in T. Only the four
// arithmetic operations and comparisons are used, so any T with those works.
#pragma once
#include <vector>
#include <algorithm>
#include <Eigen/Core>
#include <cmath>

#include "flatrate/trajectory/problem.hpp"
#include "flatrate/trajectory/trajectory.hpp"

namespace qp_reference {
template <class T> T tabs(T x) { return x < T(0) ? -x : x; }
template <class T> T tpow(T x, int k) { T r = T(1); for (int i = 0; i < k; ++i) r *= x; return r; }

/// Solution: coefficients c_hat[m][d][i] in T.
template <int N, class T>
struct Solution {
  std::vector<T> c;  // (m * dims + d) * (N + 1) + i
  T residual = T(0);
  T at(int m, int d, int i, int dims) const { return c[(static_cast<std::size_t>(m) * dims + d) * (N + 1) + i]; }
};

template <int N, class T>
Solution<N, T> solve(const flatrate::trajectory::Problem<double>& pb, const std::vector<double>& times_d) {
  constexpr int D = N + 1;
  const int M = pb.num_segments(), o = pb.cost_order(), K = pb.continuity, dims = pb.dims;
  std::vector<T> times(times_d.begin(), times_d.end());
  T fact[D + 1]; fact[0] = T(1); for (int j = 1; j <= D; ++j) fact[j] = fact[j - 1] * T(j);
  auto falling = [](int i, int k) { T f = T(1); for (int j = 0; j < k; ++j) f *= T(i - j); return f; };
  T binom[D][D];
  for (int i = 0; i < D; ++i) for (int j = 0; j < D; ++j) binom[i][j] = (j > i) ? T(0) : falling(i, j) / fact[j];
  Solution<N, T> sol; sol.c.assign(static_cast<std::size_t>(M) * dims * D, T(0));
  for (int d = 0; d < dims; ++d) {
    // rows: per vertex k, constraints; then segment k's D stationarity rows
    struct Con { int kind, seg, j; T val; };
    std::vector<std::vector<Con>> cons(M + 1);
    for (int k = 0; k <= M; ++k) {
      const auto& v = pb.vertices[k];
      if (k == 0) { for (int j = 0; j < D; ++j) if (v.is_fixed(d, j)) cons[k].push_back({0, 0, j, T(v.value(d, j))}); }
      else if (k == M) { for (int j = 0; j < D; ++j) if (v.is_fixed(d, j)) cons[k].push_back({1, M - 1, j, T(v.value(d, j))}); }
      else for (int j = 0; j <= K; ++j) {
        cons[k].push_back({2, k - 1, j, T(0)});
        if (v.is_fixed(d, j)) cons[k].push_back({0, k, j, T(v.value(d, j))});
      }
    }
    std::vector<int> lam(M + 1), cof(M);
    int n = 0;
    for (int k = 0; k <= M; ++k) { lam[k] = n; n += cons[k].size(); if (k < M) { cof[k] = n; n += D; } }
    // dense rows in a band: store as map col->val per row (band is small)
    // half bandwidth: a constraint row of vertex k touches segments k-1 and k
    int bw = 0;
    for (int k = 0; k <= M; ++k) {
      const int lo = (k > 0) ? cof[k - 1] : lam[k];
      const int hi = (k < M) ? cof[k] + D - 1 : lam[k] + static_cast<int>(cons[k].size()) - 1;
      for (std::size_t q = 0; q < cons[k].size(); ++q) bw = std::max({bw, lam[k] + static_cast<int>(q) - lo, hi - lam[k] - static_cast<int>(q)});
    }
    bw = std::max(bw, D);
    const int W = 2 * bw + 1 + bw;
    std::vector<T> A(static_cast<std::size_t>(n) * W, T(0)), b(n, T(0));
    auto at = [&](int r, int c) -> T& { return A[static_cast<std::size_t>(r) * W + (c - r + bw)]; };
    for (int k = 0; k <= M; ++k) for (std::size_t q = 0; q < cons[k].size(); ++q) {
      const Con& cn = cons[k][q]; const int r = lam[k] + q; const int j = cn.j;
      const T Ta = times[cn.seg];
      if (cn.kind == 0) { at(r, cof[cn.seg] + j) = T(1); b[r] = cn.val * tpow(Ta, j) / fact[j]; }
      else if (cn.kind == 1) { for (int i = j; i < D; ++i) at(r, cof[cn.seg] + i) = binom[i][j]; b[r] = cn.val * tpow(Ta, j) / fact[j]; }
      else {
        const T Tb = times[cn.seg + 1];
        // d^j/dt^j: (1/Ta^j) sum_i falling(i,j) c_a,i = (1/Tb^j) j! c_b,j ; times Ta^j Tb^j / j! / max(Ta,Tb)^j
        const T mx = Ta > Tb ? Ta : Tb;
        const T sa = tpow(Tb / mx, j), sb = tpow(Ta / mx, j);
        for (int i = j; i < D; ++i) at(r, cof[cn.seg] + i) = binom[i][j] * sa;
        at(r, cof[cn.seg + 1] + j) = -sb;
      }
    }
    // stationarity: 2 w_m Q c_m + A_m' lambda = 0, rows scaled by 1/(2 w_m); multipliers unscaled
    for (int m = 0; m < M; ++m) {
      const T w = tpow(T(1) / times[m], 2 * o - 1);
      for (int i = 0; i < D; ++i) {
        const int r = cof[m] + i;
        for (int l = 0; l < D; ++l)
          if (i >= o && l >= o) at(r, cof[m] + l) = falling(i, o) * falling(l, o) / T(i + l - 2 * o + 1);
      }
      (void)w;
    }
    // transposes: constraint row r with entry at column cof[m]+i -> entry (cof[m]+i, r) scaled by 1/(2 w_m)
    std::vector<int> seg_of(n, -1);
    for (int m = 0; m < M; ++m) for (int i = 0; i < D; ++i) seg_of[cof[m] + i] = m;
    for (int r = 0; r < n; ++r) {
      if (seg_of[r] >= 0) continue;
      for (int c = std::max(0, r - bw); c < std::min(n, r + bw + 1); ++c) {
        const T v = at(r, c); if (v == T(0)) continue;
        const int m = seg_of[c];
        if (m < 0) continue;
        const T w = tpow(T(1) / times[m], 2 * o - 1);
        at(c, r) = v / (T(2) * w);
      }
    }
    std::vector<T> A0 = A, b0 = b;
    // equilibrate rows
    for (int r = 0; r < n; ++r) {
      T mx = T(0);
      for (int c = std::max(0, r - bw); c < std::min(n, r + bw + 1); ++c) mx = std::max(mx, tabs(at(r, c)));
      if (mx > T(0)) { for (int c = std::max(0, r - bw); c < std::min(n, r + W - bw); ++c) if (c < n) at(r, c) /= mx; b[r] /= mx; }
    }
    std::vector<T> Aeq = A, beq = b;
    // banded GEPP (upper fill up to 2 bw)
    std::vector<int> piv(n);
    for (int j = 0; j < n; ++j) {
      int p = j; T best = tabs(at(j, j));
      for (int r = j + 1; r <= std::min(n - 1, j + bw); ++r) if (tabs(at(r, j)) > best) { best = tabs(at(r, j)); p = r; }
      piv[j] = p;
      const int cend = std::min(n - 1, j + 2 * bw);
      if (p != j) for (int c = j; c <= cend; ++c) std::swap(at(j, c), at(p, c));
      for (int r = j + 1; r <= std::min(n - 1, j + bw); ++r) {
        if (at(r, j) == T(0)) continue;
        const T l = at(r, j) / at(j, j); at(r, j) = l;
        for (int c = j + 1; c <= cend; ++c) at(r, c) -= l * at(j, c);
      }
    }
    auto lusolve = [&](std::vector<T>& x) {
      for (int j = 0; j < n; ++j) { if (piv[j] != j) std::swap(x[j], x[piv[j]]);
        for (int r = j + 1; r <= std::min(n - 1, j + bw); ++r) x[r] -= at(r, j) * x[j]; }
      for (int j = n - 1; j >= 0; --j) { for (int c = j + 1; c <= std::min(n - 1, j + 2 * bw); ++c) x[j] -= at(j, c) * x[c]; x[j] /= at(j, j); }
    };
    std::vector<T> x = beq; lusolve(x);
    T worst = T(0);
    for (int step = 0; step < 3; ++step) {
      std::vector<T> r(n); worst = T(0);
      for (int i = 0; i < n; ++i) {
        T s = beq[i], mag = tabs(beq[i]);
        for (int c = std::max(0, i - bw); c < std::min(n, i + bw + 1); ++c) { s -= Aeq[static_cast<std::size_t>(i) * W + (c - i + bw)] * x[c]; mag += tabs(Aeq[static_cast<std::size_t>(i) * W + (c - i + bw)] * x[c]); }
        r[i] = s; if (mag > T(0)) worst = std::max(worst, tabs(s) / mag);
      }
      lusolve(r); for (int i = 0; i < n; ++i) x[i] += r[i];
    }
    sol.residual = std::max(sol.residual, worst);
    for (int m = 0; m < M; ++m) for (int i = 0; i < D; ++i) sol.c[(static_cast<std::size_t>(m) * dims + d) * D + i] = x[cof[m] + i];
  }
  return sol;
}

// The power-to-Bernstein map of degree N: Bernstein coefficients = to_bern * power ones.
template <int N>
Eigen::Matrix<double, N + 1, N + 1> bernstein_matrix() {
  Eigen::Matrix<double, N + 1, N + 1> to_bern = Eigen::Matrix<double, N + 1, N + 1>::Zero();
  for (int k = 0; k <= N; ++k)
    for (int i = 0; i <= k; ++i) to_bern(k, i) = flatrate::Polynomial<N>::falling(k, i) / flatrate::Polynomial<N>::falling(N, i);
  return to_bern;
}

// Segment m, dimension d: for derivatives j = 0..K, num[j] and den[j] grow to the Bernstein
// bounds of the error's and the reference's j-th derivative in normalized time, times
// scale^j (1 / T for physical units, 1 to stay normalized).
template <int N, class Q>
void accumulate_sups(const flatrate::trajectory::Trajectory<N>& got, const Solution<N, Q>& ref, int m, int d, int K,
                     double scale, const Eigen::Matrix<double, N + 1, N + 1>& to_bern, double* num, double* den) {
  const int dims = got.dims();
  Eigen::Matrix<double, N + 1, 1> e, c;
  for (int i = 0; i <= N; ++i) {
    const Q r = ref.at(m, d, i, dims);
    e(i) = static_cast<double>(static_cast<Q>(got.normalized(m, d).coefficients()(i)) - r);
    c(i) = static_cast<double>(r);
  }
  Eigen::Matrix<double, N + 1, 1> be = to_bern * e, bc = to_bern * c;
  double f = 1;
  for (int j = 0; j <= K; ++j) {
    for (int k = 0; k <= N - j; ++k) {
      num[j] = std::max(num[j], std::abs(be(k)) * f);
      den[j] = std::max(den[j], std::abs(bc(k)) * f);
    }
    for (int k = 0; k < N - j; ++k) {
      be(k) = be(k + 1) - be(k);
      bc(k) = bc(k + 1) - bc(k);
    }
    f *= scale;
  }
}

/// Error of a double trajectory against the reference, the measure that
/// SolveResult::error_estimate promises on the fast path (issue 25, part 1; the fallbacks
/// promise segment_error below): per derivative j = 0..K, the sup
/// over the path of the error relative to the sup over the path of the derivative, in
/// physical units (a segment's normalized values times T^-j), over all dimensions, each sup
/// through Bernstein coefficients (the error's from above, the derivative's within the
/// Bernstein hull's factor); positions against the extent of the reference path (sampled at
/// 33 points per segment).
template <int N, class Q>
double true_error(const flatrate::trajectory::Trajectory<N>& got, const Solution<N, Q>& ref, int K) {
  const Eigen::Matrix<double, N + 1, N + 1> to_bern = bernstein_matrix<N>();
  const int dims = got.dims(), M = got.num_segments();
  double num[N + 1] = {}, den[N + 1] = {};
  std::vector<double> lo(dims, 1e300), hi(dims, -1e300);
  for (int m = 0; m < M; ++m) {
    for (int d = 0; d < dims; ++d) {
      for (int k = 0; k <= 32; ++k) {  // the extent of the path, sampled
        const Q tau = Q(k) / Q(32);
        Q p = Q(0);
        for (int i = N; i >= 0; --i) p = p * tau + ref.at(m, d, i, dims);
        lo[d] = std::min(lo[d], static_cast<double>(p));
        hi[d] = std::max(hi[d], static_cast<double>(p));
      }
      accumulate_sups(got, ref, m, d, K, 1.0 / got.segment_time(m), to_bern, num, den);
    }
  }
  den[0] = 0;
  for (int d = 0; d < dims; ++d) den[0] = std::max(den[0], hi[d] - lo[d]);
  double worst = 0;
  for (int j = 0; j <= K; ++j)
    if (den[j] > 0) worst = std::max(worst, num[j] / den[j]);
  return worst;
}

/// Error of a double trajectory against the reference in the per-segment measure that
/// SolveResult::error_estimate promises from the fallbacks (the extra-precise reduced path,
/// solve_kkt): per segment and derivative j = 0..K, the sup over
/// the segment of the error relative to the sup of the derivative, over all dimensions,
/// each sup bounded through Bernstein coefficients.
template <int N, class Q>
double segment_error(const flatrate::trajectory::Trajectory<N>& got, const Solution<N, Q>& ref, int K) {
  const Eigen::Matrix<double, N + 1, N + 1> to_bern = bernstein_matrix<N>();
  double worst = 0;
  for (int m = 0; m < got.num_segments(); ++m) {
    double num[N + 1] = {}, den[N + 1] = {};
    for (int d = 0; d < got.dims(); ++d) accumulate_sups(got, ref, m, d, K, 1.0, to_bern, num, den);
    for (int j = 0; j <= K; ++j)
      if (den[j] > 0) worst = std::max(worst, num[j] / den[j]);
  }
  return worst;
}

}  // namespace qp_reference
