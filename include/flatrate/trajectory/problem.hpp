// flatrate — the multi-segment minimum-derivative problem (paper Sec. IV, eq 22-25):
// vertices with per-dimension, per-derivative fixed values (eq 24), continuity between
// segments up to a chosen derivative (eq 25), and the cost derivative (eq 23).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "flatrate/status.hpp"
#include "flatrate/trajectory/trajectory.hpp"

namespace flatrate {
namespace trajectory {

/// Highest derivative a vertex constraint may name (order 11 has derivatives 0..11).
constexpr int kMaxVertexDerivative = 11;

/// The derivative the cost integrates (eq 23).
enum class Cost : int { kVelocity = 1, kAcceleration = 2, kJerk = 3, kSnap = 4 };

/// Name of a cost ("velocity", ...).
inline const char* cost_name(Cost c) {
  switch (c) {
    case Cost::kVelocity: return "velocity";
    case Cost::kAcceleration: return "acceleration";
    case Cost::kJerk: return "jerk";
    case Cost::kSnap: return "snap";
  }
  return "unknown";
}

/// One vertex (waypoint): for each dimension and derivative, a fixed value or free (eq 24).
template <class Scalar = double>
struct Vertex {
  /// value(d, k): the fixed value of derivative k of dimension d [unit/s^k].
  Eigen::Matrix<Scalar, kMaxDims, kMaxVertexDerivative + 1> value =
      Eigen::Matrix<Scalar, kMaxDims, kMaxVertexDerivative + 1>::Zero();
  /// Bit k of fixed_mask[d] set: derivative k of dimension d is fixed.
  std::uint32_t fixed_mask[kMaxDims] = {0, 0, 0, 0};

  /// Fix derivative k of dimension d to v.
  void fix(int d, int k, Scalar v) {
    value(d, k) = v;
    fixed_mask[d] |= (1u << k);
  }
  /// Leave derivative k of dimension d free.
  void release(int d, int k) { fixed_mask[d] &= ~(1u << k); }
  bool is_fixed(int d, int k) const { return (fixed_mask[d] >> k) & 1u; }
};

/// The problem: M + 1 vertices, M segments, dims dimensions.
template <class Scalar = double>
struct Problem {
  int dims = 3;                          ///< 1..4 (x, y, z, yaw)
  std::vector<Vertex<Scalar>> vertices;  ///< M + 1 vertices
  Cost cost = Cost::kSnap;               ///< derivative o of eq (23)
  int continuity = 4;                    ///< K: derivatives 0..K continuous at interior vertices (eq 25)

  int num_segments() const { return static_cast<int>(vertices.size()) - 1; }
  int cost_order() const { return static_cast<int>(cost); }
};

/// Wrap an angle difference into (-pi, pi].
template <class Scalar>
Scalar wrap_angle(Scalar a) {
  const Scalar pi = Scalar(3.14159265358979323846);
  a = std::fmod(a + pi, Scalar(2) * pi);
  if (a <= Scalar(0)) a += Scalar(2) * pi;
  return a - pi;
}

/// Build the usual problem from waypoints (one column per waypoint, dims rows: x, y, z
/// and optionally yaw): positions fixed at every vertex, the start and end at rest
/// (derivatives 1..rest zero), everything else free. rest < 0, the default, means the
/// continuity order K: the paper's end conditions (Sec. IV, eq 24: the position and all
/// its derivatives given at the start and the end), so that no derivative up to K steps
/// at take-off or landing. With R = o - 1 (the pre-issue-12 default) the acceleration
/// cost started with a step of 2.3 m/s^2 in acceleration on the paper's square.
/// A yaw row (dims == 4) is unwrapped so consecutive yaws differ by at most pi.
template <class Scalar>
Problem<Scalar> make_waypoint_problem(const Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>& waypoints,
                                      Cost cost = Cost::kSnap, int continuity = 4, int rest = -1) {
  Problem<Scalar> pb;
  pb.dims = static_cast<int>(waypoints.rows());
  pb.cost = cost;
  pb.continuity = continuity;
  if (rest < 0) rest = continuity;
  const int n = static_cast<int>(waypoints.cols());
  pb.vertices.resize(static_cast<std::size_t>(n));
  Scalar yaw_prev = Scalar(0);
  for (int i = 0; i < n; ++i) {
    Vertex<Scalar>& v = pb.vertices[static_cast<std::size_t>(i)];
    for (int d = 0; d < pb.dims && d < kMaxDims; ++d) {
      Scalar x = waypoints(d, i);
      if (d == 3) {  // yaw: unwrap against the previous waypoint
        if (i > 0 && std::isfinite(x)) x = yaw_prev + wrap_angle(x - yaw_prev);
        yaw_prev = x;
      }
      v.fix(d, 0, x);
      if (i == 0 || i == n - 1)
        for (int k = 1; k <= rest && k <= kMaxVertexDerivative; ++k) v.fix(d, k, Scalar(0));
    }
  }
  return pb;
}

/// The state to plan from when replanning in flight (issue 25 part 5): derivatives 1..4
/// (velocity, acceleration, jerk, snap) of each dimension at the first vertex; the position is
/// the first waypoint. A reference sample carries yaw only to its acceleration: `known(d)` says
/// how many derivatives of dimension d are given (from_sample: 4 for x, y, z and 2 for yaw).
template <class Scalar = double>
struct StartState {
  /// derivative(d, k - 1): derivative k of dimension d [unit/s^k].
  Eigen::Matrix<Scalar, kMaxDims, 4> derivative = Eigen::Matrix<Scalar, kMaxDims, 4>::Zero();
  int known_derivatives[kMaxDims] = {4, 4, 4, 4};

  int known(int d) const { return known_derivatives[d]; }

  /// The state of a reference sample (a trajectory's, or Autopilot::reference_at's).
  static StartState from_sample(const Sample<Scalar>& s) {
    StartState st;
    for (int d = 0; d < 3; ++d) {
      st.derivative(d, 0) = s.v(d);
      st.derivative(d, 1) = s.a(d);
      st.derivative(d, 2) = s.j(d);
      st.derivative(d, 3) = s.snap(d);
    }
    st.derivative(3, 0) = s.yaw_rate;
    st.derivative(3, 1) = s.yaw_acceleration;
    st.known_derivatives[3] = 2;
    return st;
  }
};

/// Plan from a state instead of rest (issue 25 part 5): the first vertex's derivatives
/// 1..min(K, known) of every dimension are fixed to `start`, its higher derivatives are free, so
/// that a trajectory handed over at that state continues the old one with no step in any
/// derivative up to min(K, 4) (snap with the default K = 4). The rest of the problem (the
/// waypoints, the end at rest) is unchanged. kInvalidArgument (pb unchanged) for a problem
/// without vertices, a non-finite derivative, or a known count outside 0..4.
template <class Scalar>
Error fix_start_state(Problem<Scalar>& pb, const StartState<Scalar>& start) {
  static const char* const kNames[4] = {"velocity", "acceleration", "jerk", "snap"};
  if (pb.vertices.empty()) return make_error(Status::kInvalidArgument, "start state: the problem has no vertices");
  for (int d = 0; d < pb.dims && d < kMaxDims; ++d) {
    if (start.known(d) < 0 || start.known(d) > 4)
      return make_error(Status::kInvalidArgument, "start state: dimension %d gives %d derivatives, 0..4 allowed", d,
                        start.known(d));
    for (int k = 1; k <= start.known(d); ++k)
      if (!std::isfinite(start.derivative(d, k - 1)))
        return make_error(Status::kInvalidArgument, "start state: the %s of dimension %d is not finite",
                          kNames[k - 1], d);
  }
  Vertex<Scalar>& v0 = pb.vertices.front();
  for (int d = 0; d < pb.dims && d < kMaxDims; ++d) {
    const int fixed = std::min(pb.continuity, start.known(d));
    for (int k = 1; k <= kMaxVertexDerivative; ++k) {
      if (k <= fixed)
        v0.fix(d, k, start.derivative(d, k - 1));
      else
        v0.release(d, k);
    }
  }
  return ok_error();
}

/// The segment durations for pb: one per segment, each positive and finite (validate()
/// checks them after the problem; solve() on a problem validated once, as plan() does, checks
/// only these).
template <class Scalar>
Error validate_times(const Problem<Scalar>& pb, const std::vector<Scalar>& times) {
  const int M = pb.num_segments();
  if (static_cast<int>(times.size()) != M)
    return make_error(Status::kInvalidArgument, "need %d segment times, got %d", M,
                      static_cast<int>(times.size()));
  for (int m = 0; m < M; ++m) {
    const Scalar T = times[static_cast<std::size_t>(m)];
    if (!(T > Scalar(0)) || !std::isfinite(T))
      return make_error(Status::kInvalidArgument, "segment time %d must be positive and finite, got %g", m,
                        static_cast<double>(T));
  }
  return ok_error();
}

/// Check a problem for order N and (optionally) segment times. Names what is wrong:
/// the waypoint index, dimension, derivative or segment.
template <int N, class Scalar>
Error validate(const Problem<Scalar>& pb, const std::vector<Scalar>* times = nullptr) {
  const int nv = static_cast<int>(pb.vertices.size());
  if (nv < 2) return make_error(Status::kInvalidArgument, "need at least 2 waypoints, got %d", nv);
  if (pb.dims < 1 || pb.dims > kMaxDims)
    return make_error(Status::kInvalidArgument, "dims must be 1..4, got %d", pb.dims);
  const int o = pb.cost_order();
  if (o < 1 || o > 4) return make_error(Status::kInvalidArgument, "cost derivative must be 1..4, got %d", o);
  const int K = pb.continuity;
  if (K < 0) return make_error(Status::kInvalidArgument, "continuity K must be >= 0, got %d", K);
  if (N < 2 * o - 1)
    return make_error(Status::kInvalidArgument,
                      "polynomial order N=%d too small for cost derivative %d: need N >= 2o-1 = %d", N, o,
                      2 * o - 1);
  if (K >= N)
    return make_error(Status::kInvalidArgument,
                      "polynomial order N=%d too small for continuity K=%d: need N > K", N, K);
  const int M = nv - 1;
  for (int i = 0; i < nv; ++i) {
    const Vertex<Scalar>& v = pb.vertices[static_cast<std::size_t>(i)];
    for (int d = 0; d < pb.dims; ++d) {
      // (the loop ends at the highest fixed derivative: one pass for an interior waypoint)
      for (int k = 0; k <= kMaxVertexDerivative && (v.fixed_mask[d] >> k) != 0u; ++k) {
        if (!v.is_fixed(d, k)) continue;
        if (!std::isfinite(v.value(d, k)))
          return make_error(Status::kInvalidArgument, "waypoint %d, dimension %d, derivative %d is not finite", i,
                            d, k);
        if (k > N)
          return make_error(Status::kInvalidArgument,
                            "polynomial order N=%d too small: waypoint %d fixes derivative %d", N, i, k);
        if (i > 0 && i < M && k > K)
          return make_error(Status::kInvalidArgument,
                            "waypoint %d fixes derivative %d above the continuity K=%d: contradicting constraints "
                            "(which side?)",
                            i, k, K);
      }
    }
  }
  // Count: fixed values plus continuity rows against unknowns, per dimension.
  for (int d = 0; d < pb.dims; ++d) {
    long count = static_cast<long>(M - 1) * (K + 1);
    const std::uint32_t all = (2u << kMaxVertexDerivative) - 1u;
    for (int i = 0; i < nv; ++i)
      for (std::uint32_t m = pb.vertices[static_cast<std::size_t>(i)].fixed_mask[d] & all; m != 0u; m &= m - 1u)
        ++count;  // one per set bit
    const long unknowns = static_cast<long>(M) * (N + 1);
    if (count > unknowns)
      return make_error(Status::kInfeasible,
                        "more constraints (%ld) than unknowns (%ld) in dimension %d: raise N, or lower K or the "
                        "derivatives fixed at the ends (rest)",
                        count,
                        unknowns, d);
  }
  if (times) return validate_times(pb, *times);
  return ok_error();
}

}  // namespace trajectory
}  // namespace flatrate
