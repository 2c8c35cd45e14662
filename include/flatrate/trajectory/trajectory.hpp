// flatrate — a piecewise-polynomial trajectory: M segments, each with its own duration
// T_m and one polynomial of order N per dimension (x, y, z and optionally yaw), eq (22).
//
// Coefficients are stored in normalized time tau = t / T_m in [0, 1]; a derivative k in
// seconds is T_m^-k times the derivative in tau. This keeps the coefficients of a 1 ms
// segment and of a 1000 s segment equally well scaled (docs/trajectory.md).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "flatrate/control/types.hpp"
#include "flatrate/polynomial.hpp"

namespace flatrate {
namespace trajectory {

/// Largest number of dimensions of a trajectory: x, y, z, yaw.
constexpr int kMaxDims = 4;

/// One sample of a trajectory: the flat outputs and their derivatives (p, v, a, j, snap; yaw
/// and yaw rate, 0 when the trajectory has no yaw axis). The same type the controllers take
/// (one shape per concept, issue 23 part 6): a sample is flown as it is, with no conversion.
template <class Scalar = double>
using Sample = FlatReference<Scalar>;

/// A multi-segment polynomial trajectory of order N.
template <int N, class Scalar = double>
class Trajectory {
 public:
  using Poly = Polynomial<N, Scalar>;
  using Coefficients = typename Poly::Coefficients;
  using VectorX = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;

  Trajectory() = default;

  /// An all-zero trajectory of `dims` dimensions with the given segment durations [s].
  Trajectory(int dims, const std::vector<Scalar>& times) { reset(dims, times); }

  void reset(int dims, const std::vector<Scalar>& times) {
    dims_ = dims;
    times_ = times;
    polys_.assign(times.size() * static_cast<std::size_t>(dims), Poly());
    update_starts();
  }

  int dims() const { return dims_; }
  int num_segments() const { return static_cast<int>(times_.size()); }
  bool empty() const { return times_.empty(); }
  /// Duration of segment m [s].
  Scalar segment_time(int m) const { return times_[static_cast<std::size_t>(m)]; }
  const std::vector<Scalar>& segment_times() const { return times_; }
  /// Start time of segment m [s]; segment_start(M) is the total time.
  Scalar segment_start(int m) const { return starts_[static_cast<std::size_t>(m)]; }
  Scalar total_time() const { return starts_.empty() ? Scalar(0) : starts_.back(); }

  /// The polynomial of segment m, dimension d, in normalized time tau in [0, 1].
  const Poly& normalized(int m, int d) const { return polys_[pi(m, d)]; }
  Poly& normalized(int m, int d) { return polys_[pi(m, d)]; }

  /// Coefficients of segment m, dimension d in seconds: ascending powers of local time
  /// t in [0, T_m] (c_i = c_hat_i / T_m^i). For export; evaluation uses tau.
  Coefficients coefficients_seconds(int m, int d) const {
    Coefficients c = normalized(m, d).coefficients();
    const Scalar inv = Scalar(1) / segment_time(m);
    Scalar f = Scalar(1);
    for (int i = 0; i <= N; ++i, f *= inv) c(i) *= f;
    return c;
  }

  /// Segment that contains time t (clamped to the trajectory) and the local time in it.
  /// Precondition: !empty() (the evaluation functions return zeros for an empty one).
  int locate(Scalar t, Scalar* local = nullptr) const {
    const int M = num_segments();
    int m = 0;
    if (M == 0) {
      if (local) *local = Scalar(0);
      return 0;
    }
    if (t >= starts_.back()) {
      m = M - 1;
    } else if (t > Scalar(0)) {
      m = static_cast<int>(std::upper_bound(starts_.begin(), starts_.end(), t) - starts_.begin()) - 1;
      m = std::min(std::max(m, 0), M - 1);
    }
    if (local) *local = std::min(std::max(t - segment_start(m), Scalar(0)), segment_time(m));
    return m;
  }

  /// Derivative k of dimension d at local time t in segment m [unit/s^k].
  Scalar evaluate_segment(int m, int d, Scalar t_local, int k) const {
    const Scalar T = segment_time(m);
    return normalized(m, d).evaluate(t_local / T, k) / std::pow(T, Scalar(k));
  }

  /// Derivative k of dimension d at time t (clamped to [0, total_time()]).
  Scalar evaluate(Scalar t, int d, int k) const {
    if (empty()) return Scalar(0);
    Scalar tl;
    const int m = locate(t, &tl);
    return evaluate_segment(m, d, tl, k);
  }

  /// Derivative k of all dimensions at time t.
  VectorX evaluate_all(Scalar t, int k = 0) const {
    VectorX out = VectorX::Zero(dims_);
    if (empty()) return out;
    Scalar tl;
    const int m = locate(t, &tl);
    for (int d = 0; d < dims_; ++d) out(d) = evaluate_segment(m, d, tl, k);
    return out;
  }

  /// The full sample (p, v, a, j, snap; yaw and yaw rate when dims() == 4) at time t.
  Sample<Scalar> sample(Scalar t) const {
    Sample<Scalar> s;
    if (empty()) return s;
    Scalar tl;
    const int m = locate(t, &tl);
    const Scalar T = segment_time(m);
    const Scalar tau = tl / T;
    const int n3 = std::min(dims_, 3);
    for (int d = 0; d < n3; ++d) {
      const Poly& p = normalized(m, d);
      Scalar inv = Scalar(1);
      s.p(d) = p.evaluate(tau, 0);
      inv /= T;
      s.v(d) = p.evaluate(tau, 1) * inv;
      inv /= T;
      s.a(d) = p.evaluate(tau, 2) * inv;
      inv /= T;
      s.j(d) = p.evaluate(tau, 3) * inv;
      inv /= T;
      s.snap(d) = p.evaluate(tau, 4) * inv;
    }
    if (dims_ >= 4) {
      s.yaw = normalized(m, 3).evaluate(tau, 0);
      s.yaw_rate = normalized(m, 3).evaluate(tau, 1) / T;
    }
    return s;
  }

  /// Batch sampling: `count` samples at t0, t0 + dt, ... appended to out.
  void sample(Scalar t0, Scalar dt, int count, std::vector<Sample<Scalar>>& out) const {
    out.reserve(out.size() + static_cast<std::size_t>(std::max(count, 0)));
    for (int i = 0; i < count; ++i) out.push_back(sample(t0 + dt * Scalar(i)));
  }

  /// Maximum over segment m of the Euclidean norm of derivative k over the position axes
  /// (x, y, z: the first min(dims, 3) dimensions) [unit/s^k], certified: value is an upper
  /// bound of the true maximum, above it by at most rtol (relative) plus round-off
  /// (max_norm_bound: Bernstein bounds, no sampling).
  Extremum<Scalar> max_norm_segment(int m, int k, Scalar rtol = Scalar(1e-12)) const {
    const int n3 = std::min(dims_, 3);
    Extremum<Scalar> e = max_norm_bound<N, Scalar>(&polys_[pi(m, 0)], n3, k, rtol);
    return to_seconds(m, k, e);
  }

  /// Maximum over segment m of |derivative k of dimension d| [unit/s^k], certified like
  /// max_norm_segment (value >= the true maximum, within rtol plus round-off).
  Extremum<Scalar> max_abs_segment(int m, int d, int k, Scalar rtol = Scalar(1e-12)) const {
    return to_seconds(m, k, max_abs_bound(normalized(m, d), k, rtol));
  }

  /// Signed minimum (largest = false) or maximum (largest = true) of dimension d's value
  /// (the position itself, not a derivative) over segment m [unit]; t in seconds. Certified
  /// on the safe side: the value is <= the true minimum, >= the true maximum, within
  /// rtol plus round-off.
  Extremum<Scalar> extreme_segment(int m, int d, bool largest, Scalar rtol = Scalar(1e-12)) const {
    return to_seconds(m, 0, extreme_bound(normalized(m, d), 0, largest, rtol));
  }

  /// Signed minimum or maximum of dimension d's value over the whole trajectory (certified
  /// on the safe side, like extreme_segment). Segments that cannot beat the best value so
  /// far are discarded after one bound.
  Extremum<Scalar> extreme_all(int d, bool largest, Scalar rtol = Scalar(1e-12)) const {
    const Scalar sign = largest ? Scalar(1) : Scalar(-1);
    ::flatrate::detail::MaxSearch<Scalar> s;
    // Start from the best segment start (p(0) = c_0, attained exactly): most segments then
    // cannot beat it and are closed by their first bound.
    for (int m = 0; m < num_segments(); ++m) {
      const Scalar v = sign * normalized(m, d).coefficients()(0);
      if (v > s.best) {
        s.best = v;
        s.best_t = Scalar(0);
        s.best_id = m;
      }
    }
    for (int m = 0; m < num_segments(); ++m) extreme_search(normalized(m, d), 0, sign, Scalar(1), rtol, m, s);
    if (num_segments() == 0) return Extremum<Scalar>{};
    // NaN (from a search that met a non-finite coefficient) propagates: nothing certified.
    return to_seconds(std::max(s.best_id, 0), 0, Extremum<Scalar>{s.best_t, sign * std::max(s.upper, s.best)});
  }

  /// Both: extreme_all(d, false) in lo and extreme_all(d, true) in hi (the same values), with one
  /// Bernstein form per segment for the two searches.
  void extremes_all(int d, Extremum<Scalar>& lo, Extremum<Scalar>& hi, Scalar rtol = Scalar(1e-12)) const {
    ::flatrate::detail::MaxSearch<Scalar> s_hi, s_lo;  // s_lo: the maximum of -p
    for (int m = 0; m < num_segments(); ++m) {  // the best segment starts, as extreme_all
      const Scalar v = normalized(m, d).coefficients()(0);
      if (v > s_hi.best) {
        s_hi.best = v;
        s_hi.best_t = Scalar(0);
        s_hi.best_id = m;
      }
      if (-v > s_lo.best) {
        s_lo.best = -v;
        s_lo.best_t = Scalar(0);
        s_lo.best_id = m;
      }
    }
    for (int m = 0; m < num_segments(); ++m)
      extremes_search(normalized(m, d), 0, Scalar(1), rtol, m, s_hi, s_lo);
    if (num_segments() == 0) {
      lo = hi = Extremum<Scalar>{};
      return;
    }
    hi = to_seconds(std::max(s_hi.best_id, 0), 0,
                    Extremum<Scalar>{s_hi.best_t, std::max(s_hi.upper, s_hi.best)});
    lo = to_seconds(std::max(s_lo.best_id, 0), 0,
                    Extremum<Scalar>{s_lo.best_t, -std::max(s_lo.upper, s_lo.best)});
  }

  /// Maximum over the whole trajectory of the norm of derivative k (x, y, z), certified
  /// like max_norm_segment. Segments that cannot beat the best value so far are discarded
  /// after one bound, so this costs little more than the worst segment alone.
  Extremum<Scalar> max_norm_all(int k, Scalar rtol = Scalar(1e-12)) const {
    const int M = num_segments();
    if (M == 0 || k > N) return Extremum<Scalar>{};
    const int n3 = std::min(dims_, 3);
    // The search runs in normalized time on each segment's derivative scaled by T^-k.
    ::flatrate::detail::MaxSearch<Scalar> s;
    for (int m = 0; m < M; ++m)
      max_norm_search<N, Scalar>(&polys_[pi(m, 0)], n3, k, Scalar(1) / std::pow(segment_time(m), Scalar(k)), rtol, m,
                                 s);
    // NaN (from a search that met a non-finite coefficient) propagates: nothing certified.
    const Scalar v = std::sqrt(std::max(std::max(s.upper, s.best), Scalar(0)));
    const int m = std::max(s.best_id, 0);
    return Extremum<Scalar>{segment_start(m) + s.best_t * segment_time(m), v};
  }

  /// Integral of the squared derivative o over the trajectory, summed over the
  /// dimensions in [d0, d1) (eq 23). By Gauss-Legendre quadrature of each segment's derivative
  /// o in normalized time (N - o + 1 points: exact for its square, of degree 2 (N - o)): a sum
  /// of positive terms, accurate to round-off in the values of the derivative. The quadratic
  /// form of the monomial coefficients (sum c_i c_j W_ij) cancels badly: at N = 11 it lost up
  /// to 2.5e-7 relative on planned trajectories (bench/README.md, issue 12 round 5).
  Scalar cost(int o, int d0 = 0, int d1 = -1) const {
    if (d1 < 0) d1 = dims_;
    switch (o) {  // the quadrature's sizes at compile time for the costs of eq (23) (its loops unroll)
      case 1: return cost_of_order<1>(1, d0, d1);
      case 2: return cost_of_order<2>(2, d0, d1);
      case 3: return cost_of_order<3>(3, d0, d1);
      case 4: return cost_of_order<4>(4, d0, d1);
      default: return cost_of_order<-1>(std::max(o, 0), d0, d1);
    }
  }

  /// Stretch time by alpha > 0: t -> alpha t. Derivative k scales by exactly alpha^-k
  /// (normalized coefficients are unchanged).
  void scale_time(Scalar alpha) {
    for (Scalar& T : times_) T *= alpha;
    update_starts();
  }

  /// Set the duration of segment m, keeping its normalized polynomial.
  void set_segment_time(int m, Scalar T) {
    times_[static_cast<std::size_t>(m)] = T;
    update_starts();
  }

  /// Append `other` (same dims) after this trajectory. Continuity at the junction is
  /// the caller's business (e.g. other starts where this one ends).
  bool append(const Trajectory& other) {
    if (empty()) {
      *this = other;
      return true;
    }
    if (other.dims_ != dims_) return false;
    times_.insert(times_.end(), other.times_.begin(), other.times_.end());
    polys_.insert(polys_.end(), other.polys_.begin(), other.polys_.end());
    update_starts();
    return true;
  }

  /// Split at time t (0 < t < total_time()) into [0, t] and [t, total]; the segment
  /// containing t is cut in two (its normalized polynomials re-parametrized exactly).
  bool split(Scalar t, Trajectory& before, Trajectory& after) const {
    if (!(t > Scalar(0) && t < total_time())) return false;
    Scalar tl;
    const int m = locate(t, &tl);
    const Scalar T = segment_time(m);
    const Scalar r = tl / T;
    std::vector<Scalar> tb(times_.begin(), times_.begin() + m);
    std::vector<Scalar> ta(times_.begin() + m + 1, times_.end());
    const bool cut_inside = tl > Scalar(0);
    if (cut_inside) tb.push_back(tl);
    ta.insert(ta.begin(), T - tl);
    before.reset(dims_, tb);
    after.reset(dims_, ta);
    for (int k = 0; k < m; ++k)
      for (int d = 0; d < dims_; ++d) before.normalized(k, d) = normalized(k, d);
    for (int k = m + 1; k < num_segments(); ++k)
      for (int d = 0; d < dims_; ++d) after.normalized(k - m, d) = normalized(k, d);
    for (int d = 0; d < dims_; ++d) {
      const Poly& p = normalized(m, d);
      Coefficients lo, hi;
      Scalar rp = Scalar(1), qp = Scalar(1), fact = Scalar(1);
      for (int i = 0; i <= N; ++i) {
        if (i > 0) fact *= Scalar(i);
        lo(i) = p.coefficients()(i) * rp;        // p(r s), s in [0, 1]
        hi(i) = p.evaluate(r, i) / fact * qp;    // p(r + (1 - r) s): Taylor at r
        rp *= r;
        qp *= (Scalar(1) - r);
      }
      if (cut_inside) before.normalized(m, d) = Poly(lo);
      after.normalized(0, d) = Poly(hi);
    }
    return true;
  }

 private:
  /// cost() for derivative o (= O when O >= 0, known at compile time): N - o + 1
  /// Gauss-Legendre points per segment and dimension.
  template <int O>
  Scalar cost_of_order(int o, int d0, int d1) const {
    if (O >= 0) o = O;
    Scalar total = Scalar(0);
    if (o > N) return total;  // no derivative o left
    const int n = N - o + 1;  // coefficients of derivative o, and points (a constant when O >= 0)
    const ::flatrate::detail::GaussLegendre<N + 1, Scalar>& rule = ::flatrate::detail::gauss_legendre<N + 1, Scalar>();
    const std::array<Scalar, N + 1>& x = rule.x[static_cast<std::size_t>(n)];
    const std::array<Scalar, N + 1>& wq = rule.w[static_cast<std::size_t>(n)];
    const std::array<Scalar, N + 1>& fall = ::flatrate::detail::falling_row<N, Scalar>(o);
    for (int m = 0; m < num_segments(); ++m) {
      const Scalar T = segment_time(m);
      const Scalar w = o > 0 ? Scalar(1) / ::flatrate::detail::power(T, 2 * o - 1) : T;  // T^(1 - 2o)
      for (int d = d0; d < d1; ++d) {
        const Coefficients& c = normalized(m, d).coefficients();
        std::array<Scalar, N + 1> f;
        for (int i = 0; i < n; ++i) f[static_cast<std::size_t>(i)] = c(i + o) * fall[static_cast<std::size_t>(i)];
        Scalar s = Scalar(0);
        for (int j = 0; j < n; ++j) {
          const Scalar t = x[static_cast<std::size_t>(j)];
          Scalar v = f[static_cast<std::size_t>(n - 1)];
          for (int i = n - 2; i >= 0; --i) v = v * t + f[static_cast<std::size_t>(i)];
          s += wq[static_cast<std::size_t>(j)] * v * v;
        }
        total += w * s;
      }
    }
    return total;
  }

  /// An extremum of derivative k found in normalized time on segment m, in seconds.
  Extremum<Scalar> to_seconds(int m, int k, Extremum<Scalar> e) const {
    const Scalar T = segment_time(m);
    if (k > 0) e.value /= std::pow(T, Scalar(k));
    e.t = segment_start(m) + e.t * T;
    return e;
  }
  std::size_t pi(int m, int d) const {
    return static_cast<std::size_t>(m) * static_cast<std::size_t>(dims_) + static_cast<std::size_t>(d);
  }
  void update_starts() {
    starts_.assign(times_.size() + 1, Scalar(0));
    for (std::size_t m = 0; m < times_.size(); ++m) starts_[m + 1] = starts_[m] + times_[m];
  }

  int dims_ = 0;
  std::vector<Scalar> times_;
  std::vector<Scalar> starts_{Scalar(0)};
  std::vector<Poly> polys_;
};

/// CSV of samples every dt seconds (and at the end): t, p, v, a, j, snap (x y z each),
/// then yaw, yaw_rate when the trajectory has a yaw axis. One header line.
template <int N, class Scalar>
std::string to_csv(const Trajectory<N, Scalar>& traj, Scalar dt) {
  std::string out = "t,px,py,pz,vx,vy,vz,ax,ay,az,jx,jy,jz,sx,sy,sz";
  const bool yaw = traj.dims() >= 4;
  if (yaw) out += ",yaw,yaw_rate";
  out += "\n";
  char buf[64];
  auto put = [&](Scalar v, bool last) {
    std::snprintf(buf, sizeof(buf), "%.17g%s", static_cast<double>(v), last ? "\n" : ",");
    out += buf;
  };
  const Scalar total = traj.total_time();
  const long count = (dt > Scalar(0)) ? static_cast<long>(std::floor(total / dt + Scalar(1e-9))) + 1 : 1;
  for (long i = 0; i <= count; ++i) {
    Scalar t = dt * Scalar(i);
    if (i == count) {
      if (t - dt >= total - Scalar(1e-12) * total) break;
      t = total;
    }
    if (t > total) t = total;
    const Sample<Scalar> s = traj.sample(t);
    put(t, false);
    const Eigen::Matrix<Scalar, 3, 1>* vs[5] = {&s.p, &s.v, &s.a, &s.j, &s.snap};
    for (int q = 0; q < 5; ++q)
      for (int d = 0; d < 3; ++d) put((*vs[q])(d), !yaw && q == 4 && d == 2);
    if (yaw) {
      put(s.yaw, false);
      put(s.yaw_rate, true);
    }
  }
  return out;
}

/// JSON object {"segment_times": [...], "coefficients": [[[c0..cN] per dim] per segment]},
/// coefficients in seconds (ascending powers of local t), full precision.
template <int N, class Scalar>
std::string to_json(const Trajectory<N, Scalar>& traj) {
  std::string out = "{\"segment_times\": [";
  char buf[40];
  for (int m = 0; m < traj.num_segments(); ++m) {
    std::snprintf(buf, sizeof(buf), "%s%.17g", m ? ", " : "", static_cast<double>(traj.segment_time(m)));
    out += buf;
  }
  out += "], \"coefficients\": [";
  for (int m = 0; m < traj.num_segments(); ++m) {
    out += m ? ", [" : "[";
    for (int d = 0; d < traj.dims(); ++d) {
      out += d ? ", [" : "[";
      const auto c = traj.coefficients_seconds(m, d);
      for (int i = 0; i <= N; ++i) {
        std::snprintf(buf, sizeof(buf), "%s%.17g", i ? ", " : "", static_cast<double>(c(i)));
        out += buf;
      }
      out += "]";
    }
    out += "]";
  }
  out += "]}";
  return out;
}

}  // namespace trajectory
}  // namespace flatrate
