// flatrate — gain design for the per-axis error dynamics of the outer loop (paper eq 9-11).
//
// After the inversion of eq (13)-(14) the vehicle behaves, per world axis, as a chain of
// integrators driven by two pseudo inputs (paper Sec. III-B): along the thrust axis z_B the
// commanded acceleration u_a acts at once (a double integrator p -> v, "acceleration
// channel"), across it the commanded jerk u_j drives a triple integrator p -> v -> a ("jerk
// channel"). At hover the z axis is pure acceleration channel and x, y pure jerk channel;
// tilted, the inversion mixes the two but each channel keeps its own error dynamics. The
// gains are designed per channel, by pole placement from a bandwidth and a damping, or by
// LQR with the continuous algebraic Riccati equation solved here (Newton-Kleinman, fixed
// size matrices). Derivation and choice of defaults: docs/control.md.
//
// Sign convention: the error is e = x_ref - x and u_err = K e with positive gains; that is
// eq (11) with the paper's minus sign folded into K.
#pragma once

#include <Eigen/Core>
#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <limits>

#include "flatrate/control/math.hpp"
#include "flatrate/status.hpp"

namespace flatrate {

/// State-feedback gains of one channel on the errors of [p, v, a] (eq 11).
template <class Scalar = double>
struct ChannelGains {
  Scalar k_p = Scalar(0);  ///< on the position error [1/s^2 (accel.) or 1/s^3 (jerk)]
  Scalar k_v = Scalar(0);  ///< on the velocity error [1/s or 1/s^2]
  Scalar k_a = Scalar(0);  ///< on the acceleration error [1 or 1/s]
};

/// Closed-loop poles of a channel (the third is unused, 0, for the acceleration channel).
template <class Scalar = double>
struct ChannelPoles {
  std::array<std::complex<Scalar>, 3> poles{};  ///< sorted by imaginary part, then real
  int count = 0;                                ///< 3 for the jerk channel, 2 for acceleration
};

/// Result of a gain design: the gains, their closed-loop poles and a status.
template <class Scalar = double>
struct GainDesign {
  ChannelGains<Scalar> gains;
  ChannelPoles<Scalar> poles;
  Status status = Status::kOk;  ///< kInvalidArgument for bad parameters, kNotConverged
  int iterations = 0;           ///< Newton-Kleinman iterations (LQR only)
};

namespace detail {
template <class Scalar>
void sort_poles(ChannelPoles<Scalar>* p) {
  for (int i = 0; i < p->count; ++i)
    for (int k = i + 1; k < p->count; ++k) {
      auto& a = p->poles[static_cast<std::size_t>(i)];
      auto& b = p->poles[static_cast<std::size_t>(k)];
      if (b.imag() < a.imag() || (b.imag() == a.imag() && b.real() < a.real())) std::swap(a, b);
    }
}
template <class Scalar>
bool positive_finite(Scalar x) {
  return math::finite(x) && x > Scalar(0);
}
}  // namespace detail

/// The error dynamics matrix of the jerk channel, x = [e_p, e_v, e_a], e_a' = -K e:
/// the companion matrix of s^3 + k_a s^2 + k_v s + k_p.
template <class Scalar>
Eigen::Matrix<Scalar, 3, 3> jerk_channel_closed_loop(const ChannelGains<Scalar>& k) {
  Eigen::Matrix<Scalar, 3, 3> M;
  M << 0, 1, 0, 0, 0, 1, -k.k_p, -k.k_v, -k.k_a;
  return M;
}

/// The error dynamics matrix of the acceleration channel, x = [e_p, e_v], e_v' = -K e.
template <class Scalar>
Eigen::Matrix<Scalar, 2, 2> acceleration_channel_closed_loop(const ChannelGains<Scalar>& k) {
  Eigen::Matrix<Scalar, 2, 2> M;
  M << 0, 1, -k.k_p, -k.k_v;
  return M;
}

namespace detail {
/// Roots of s^2 + b s + c (real b, c) in the form without cancellation (the larger real
/// root from the quadratic formula, the other from Vieta's c = r0 r1).
template <class Scalar>
void quadratic_roots(Scalar b, Scalar c, std::complex<Scalar>* r) {
  using std::sqrt;
  const Scalar disc = b * b - Scalar(4) * c;
  if (disc >= Scalar(0)) {
    const Scalar q = Scalar(-0.5) * (b + std::copysign(sqrt(disc), b));
    r[0] = std::complex<Scalar>(q, Scalar(0));
    r[1] = std::complex<Scalar>(q != Scalar(0) ? c / q : Scalar(0), Scalar(0));
  } else {
    const Scalar im = Scalar(0.5) * sqrt(-disc);
    r[0] = std::complex<Scalar>(Scalar(-0.5) * b, im);
    r[1] = std::complex<Scalar>(Scalar(-0.5) * b, -im);
  }
}

/// Roots of s^3 + a s^2 + b s + c: the real root that every real cubic has, by Newton's
/// method safeguarded with bisection inside the Cauchy bound |s| <= 1 + max(|a|, |b|, |c|),
/// then the quadratic left after deflation, s^2 + (a + r) s + (b + r (a + r)). Closed form
/// instead of an eigenvalue solver for the companion matrix: the same roots, and the header
/// compiles in a fraction of the time.
template <class Scalar>
void cubic_roots(Scalar a, Scalar b, Scalar c, std::complex<Scalar>* r) {
  using std::abs;
  const auto f = [&](Scalar x) { return ((x + a) * x + b) * x + c; };
  Scalar lo = -(Scalar(1) + std::max(abs(a), std::max(abs(b), abs(c))));
  Scalar hi = -lo;  // f(lo) < 0 < f(hi)
  Scalar x = Scalar(0);
  for (int it = 0; it < 200; ++it) {
    const Scalar fx = f(x);
    if (fx == Scalar(0)) break;
    if (fx < Scalar(0)) lo = x; else hi = x;
    const Scalar dfx = (Scalar(3) * x + Scalar(2) * a) * x + b;
    Scalar next = dfx != Scalar(0) ? x - fx / dfx : Scalar(0.5) * (lo + hi);
    if (!(next > lo && next < hi)) next = Scalar(0.5) * (lo + hi);  // Newton left the bracket
    if (next == x || hi - lo <= Scalar(4) * std::numeric_limits<Scalar>::epsilon() * abs(x)) {
      x = next;
      break;
    }
    x = next;
  }
  r[0] = std::complex<Scalar>(x, Scalar(0));
  const Scalar q1 = a + x;
  quadratic_roots(q1, b + x * q1, r + 1);
}
}  // namespace detail

/// Closed-loop poles of the jerk channel (eigenvalues of the matrix above, the roots of
/// s^3 + k_a s^2 + k_v s + k_p). Non-finite gains give NaN poles.
template <class Scalar>
ChannelPoles<Scalar> jerk_channel_poles(const ChannelGains<Scalar>& k) {
  ChannelPoles<Scalar> p;
  p.count = 3;
  if (!(math::finite(k.k_p) && math::finite(k.k_v) && math::finite(k.k_a))) {
    const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
    for (auto& z : p.poles) z = std::complex<Scalar>(nan, nan);
    return p;
  }
  detail::cubic_roots(k.k_a, k.k_v, k.k_p, p.poles.data());
  detail::sort_poles(&p);
  return p;
}

/// Closed-loop poles of the acceleration channel (roots of s^2 + k_v s + k_p).
template <class Scalar>
ChannelPoles<Scalar> acceleration_channel_poles(const ChannelGains<Scalar>& k) {
  ChannelPoles<Scalar> p;
  p.count = 2;
  if (!(math::finite(k.k_p) && math::finite(k.k_v))) {
    const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
    for (auto& z : p.poles) z = std::complex<Scalar>(nan, nan);
    return p;
  }
  detail::quadratic_roots(k.k_v, k.k_p, p.poles.data());
  detail::sort_poles(&p);
  return p;
}

/// Pole placement for the jerk channel: closed-loop characteristic polynomial
/// (s^2 + 2 zeta omega s + omega^2)(s + alpha omega). omega [rad/s] > 0, zeta > 0,
/// alpha > 0 (the real pole as a multiple of omega).
template <class Scalar>
GainDesign<Scalar> place_jerk_channel(Scalar omega, Scalar zeta, Scalar alpha = Scalar(1)) {
  GainDesign<Scalar> d;
  if (!(detail::positive_finite(omega) && detail::positive_finite(zeta) && detail::positive_finite(alpha))) {
    d.status = Status::kInvalidArgument;
    return d;
  }
  const Scalar w = omega, w2 = omega * omega;
  d.gains.k_a = (Scalar(2) * zeta + alpha) * w;
  d.gains.k_v = (Scalar(1) + Scalar(2) * zeta * alpha) * w2;
  d.gains.k_p = alpha * w2 * w;
  d.poles = jerk_channel_poles(d.gains);
  return d;
}

/// Pole placement for the acceleration channel: s^2 + 2 zeta omega s + omega^2.
template <class Scalar>
GainDesign<Scalar> place_acceleration_channel(Scalar omega, Scalar zeta) {
  GainDesign<Scalar> d;
  if (!(detail::positive_finite(omega) && detail::positive_finite(zeta))) {
    d.status = Status::kInvalidArgument;
    return d;
  }
  d.gains.k_v = Scalar(2) * zeta * omega;
  d.gains.k_p = omega * omega;
  d.poles = acceleration_channel_poles(d.gains);
  return d;
}

/// Solution of the continuous algebraic Riccati equation
/// A'P + PA - P B R^-1 B' P + Q = 0 and the optimal gain K = R^-1 B' P.
template <class Scalar, int N, int M>
struct CareSolution {
  Eigen::Matrix<Scalar, N, N> P = Eigen::Matrix<Scalar, N, N>::Zero();
  Eigen::Matrix<Scalar, M, N> K = Eigen::Matrix<Scalar, M, N>::Zero();
  Scalar residual = Scalar(0);  ///< max abs entry of the Riccati residual
  int iterations = 0;
  Status status = Status::kOk;  ///< kNotConverged, kNumericalError, kInvalidArgument
};

/// Solve the CARE by Newton-Kleinman iteration from a stabilizing gain K0 (Kleinman 1968):
/// each step solves the Lyapunov equation (A-BK)'P + P(A-BK) = -(Q + K'RK) through its
/// Kronecker form (N^2 unknowns, fixed size) and sets K = R^-1 B'P. Converges
/// quadratically and monotonically when K0 stabilizes A - B K0, Q >= 0 and R > 0.
template <class Scalar, int N, int M>
CareSolution<Scalar, N, M> solve_care(const Eigen::Matrix<Scalar, N, N>& A, const Eigen::Matrix<Scalar, N, M>& B,
                                      const Eigen::Matrix<Scalar, N, N>& Q, const Eigen::Matrix<Scalar, M, M>& R,
                                      const Eigen::Matrix<Scalar, M, N>& K0, int max_iterations = 60) {
  using MatN = Eigen::Matrix<Scalar, N, N>;
  using Kron = Eigen::Matrix<Scalar, N * N, N * N>;
  using VecK = Eigen::Matrix<Scalar, N * N, 1>;
  CareSolution<Scalar, N, M> s;
  if (!(A.allFinite() && B.allFinite() && Q.allFinite() && R.allFinite() && K0.allFinite())) {
    s.status = Status::kInvalidArgument;
    return s;
  }
  Eigen::FullPivLU<Eigen::Matrix<Scalar, M, M>> R_lu(R);
  if (!R_lu.isInvertible()) {
    s.status = Status::kInvalidArgument;
    return s;
  }
  const Eigen::Matrix<Scalar, M, M> R_inv = R_lu.solve(Eigen::Matrix<Scalar, M, M>::Identity());
  Eigen::Matrix<Scalar, M, N> K = K0;
  const MatN I = MatN::Identity();
  const Scalar tol = Scalar(std::numeric_limits<Scalar>::epsilon()) * Scalar(1e3);
  s.status = Status::kNotConverged;
  for (int it = 0; it < max_iterations; ++it) {
    const MatN Ac = A - B * K;
    const MatN Qk = Q + K.transpose() * R * K;
    // vec(Ac' P + P Ac) = (I (x) Ac' + Ac' (x) I) vec(P), column-major vec.
    Kron L;
    for (int i = 0; i < N; ++i)
      for (int j = 0; j < N; ++j) {
        MatN blk = Ac(j, i) * I;
        if (i == j) blk += Ac.transpose();
        L.template block<N, N>(i * N, j * N) = blk;
      }
    VecK q;
    for (int j = 0; j < N; ++j) q.template segment<N>(j * N) = -Qk.col(j);
    Eigen::FullPivLU<Kron> lu(L);
    if (!lu.isInvertible()) {
      s.status = Status::kNumericalError;  // K0 did not stabilize, or A - BK has eigenvalue pairs summing to 0
      return s;
    }
    const VecK p = lu.solve(q);
    MatN P;
    for (int j = 0; j < N; ++j) P.col(j) = p.template segment<N>(j * N);
    P = (Scalar(0.5) * (P + P.transpose())).eval();
    const Eigen::Matrix<Scalar, M, N> K_next = R_inv * B.transpose() * P;
    const Scalar change = (K_next - K).cwiseAbs().maxCoeff();
    const Scalar scale = Scalar(1) + K_next.cwiseAbs().maxCoeff();
    K = K_next;
    s.P = P;
    s.iterations = it + 1;
    if (!(change == change)) {
      s.status = Status::kNumericalError;
      return s;
    }
    if (change <= tol * scale) {
      s.status = Status::kOk;
      break;
    }
  }
  s.K = K;
  const MatN res = A.transpose() * s.P + s.P * A - s.P * B * R_inv * B.transpose() * s.P + Q;
  s.residual = res.cwiseAbs().maxCoeff();
  return s;
}

/// LQR for the jerk channel (triple integrator, input jerk): cost
/// integral of q_p e_p^2 + q_v e_v^2 + q_a e_a^2 + r u_j^2. q_p > 0, q_v, q_a >= 0, r > 0.
template <class Scalar>
GainDesign<Scalar> lqr_jerk_channel(Scalar q_p, Scalar q_v, Scalar q_a, Scalar r) {
  GainDesign<Scalar> d;
  if (!(detail::positive_finite(q_p) && math::finite(q_v) && q_v >= 0 && math::finite(q_a) && q_a >= 0 &&
        detail::positive_finite(r))) {
    d.status = Status::kInvalidArgument;
    return d;
  }
  Eigen::Matrix<Scalar, 3, 3> A;
  A << 0, 1, 0, 0, 0, 1, 0, 0, 0;
  const Eigen::Matrix<Scalar, 3, 1> B(0, 0, 1);
  const Eigen::Matrix<Scalar, 3, 3> Q = Eigen::Matrix<Scalar, 3, 1>(q_p, q_v, q_a).asDiagonal();
  const Eigen::Matrix<Scalar, 1, 1> R(r);
  // Start from the Butterworth-like placement at the bandwidth the cost implies for q_v =
  // q_a = 0 (poles of |s|^6 = q_p / r); it is stabilizing, so Kleinman converges.
  using std::sqrt;
  const Scalar w0 = sqrt(sqrt(sqrt(q_p / r)));  // (q_p/r)^(1/8), close enough as a start
  const GainDesign<Scalar> start = place_jerk_channel<Scalar>(w0, Scalar(0.5), Scalar(1));
  const Eigen::Matrix<Scalar, 1, 3> K0(start.gains.k_p, start.gains.k_v, start.gains.k_a);
  const CareSolution<Scalar, 3, 1> s = solve_care<Scalar, 3, 1>(A, B, Q, R, K0);
  d.status = s.status;
  d.iterations = s.iterations;
  d.gains.k_p = s.K(0, 0);
  d.gains.k_v = s.K(0, 1);
  d.gains.k_a = s.K(0, 2);
  d.poles = jerk_channel_poles(d.gains);
  return d;
}

/// LQR for the acceleration channel (double integrator, input acceleration): cost
/// integral of q_p e_p^2 + q_v e_v^2 + r u_a^2. q_p > 0, q_v >= 0, r > 0.
template <class Scalar>
GainDesign<Scalar> lqr_acceleration_channel(Scalar q_p, Scalar q_v, Scalar r) {
  GainDesign<Scalar> d;
  if (!(detail::positive_finite(q_p) && math::finite(q_v) && q_v >= 0 && detail::positive_finite(r))) {
    d.status = Status::kInvalidArgument;
    return d;
  }
  Eigen::Matrix<Scalar, 2, 2> A;
  A << 0, 1, 0, 0;
  const Eigen::Matrix<Scalar, 2, 1> B(0, 1);
  const Eigen::Matrix<Scalar, 2, 2> Q = Eigen::Matrix<Scalar, 2, 1>(q_p, q_v).asDiagonal();
  const Eigen::Matrix<Scalar, 1, 1> R(r);
  using std::sqrt;
  const Scalar w0 = sqrt(sqrt(q_p / r));
  const Eigen::Matrix<Scalar, 1, 2> K0(w0 * w0, Scalar(2) * w0);
  const CareSolution<Scalar, 2, 1> s = solve_care<Scalar, 2, 1>(A, B, Q, R, K0);
  d.status = s.status;
  d.iterations = s.iterations;
  d.gains.k_p = s.K(0, 0);
  d.gains.k_v = s.K(0, 1);
  d.poles = acceleration_channel_poles(d.gains);
  return d;
}

}  // namespace flatrate
