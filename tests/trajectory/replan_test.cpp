// Tests of replanning from a state (issue 25 part 5): fix_start_state (problem.hpp) and the
// planner's checks of fixed derivatives (planner.hpp). A trajectory planned from the sample of
// another at time t must continue it with no step in any derivative up to snap; the fixed-time
// solve from a start state must be the QP's optimum (an independent __float128 KKT solve); a
// start state beyond the limits, non-finite, or driving through the floor is refused.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "flatrate/trajectory/planner.hpp"
#include "flatrate/trajectory/solver.hpp"
#include "qp_reference.hpp"

namespace {

using namespace flatrate;
using namespace flatrate::trajectory;
using MatX = Eigen::MatrixXd;

int test_cases(int fallback) {
  const char* env = std::getenv("FLATRATE_TEST_CASES");
  return env ? std::max(1, std::atoi(env)) : fallback;
}

/// The largest |derivative k| (norm over x, y, z) of a trajectory, sampled densely: the scale
/// a hand-over's step in derivative k is measured against.
template <int N>
double derivative_scale(const Trajectory<N>& tr, int k) {
  double s = 0;
  const int n = 2000;
  for (int i = 0; i <= n; ++i) {
    const double t = tr.total_time() * i / n;
    s = std::max(s, tr.evaluate_all(t, k).head(3).norm());
  }
  return s;
}

/// Random waypoints: a start, then `count - 1` points 0.5..4 m from the previous one.
MatX random_waypoints(std::mt19937_64& rng, int count, int dims) {
  std::uniform_real_distribution<double> u(-1.0, 1.0), len(0.5, 4.0);
  MatX w(dims, count);
  w.col(0).setZero();
  w(2, 0) = 2.0;
  for (int i = 1; i < count; ++i) {
    Eigen::Vector3d dir(u(rng), u(rng), 0.3 * u(rng));
    dir.normalize();
    w.col(i).head(3) = w.col(i - 1).head(3) + len(rng) * dir;
    if (dims == 4) w(3, i) = 3.0 * u(rng);
  }
  if (dims == 4) w(3, 0) = 0.0;
  return w;
}

/// 1,000 random hand-overs (the target): plan through random waypoints, take the
/// sample at a random time, plan from it to new goals with the same limits. Every plan made
/// continues the old trajectory to 1e-9 of each derivative's scale up to snap and is certified
/// (limits within their tolerance). A start in motion toward another goal cannot always keep
/// the limits on a minimum-snap path (a fixed acceleration away from the goal overshoots the
/// speed at every duration): such a plan must be refused as kInfeasible with the derivative
/// named, and, for one segment, where the duration is the only freedom, a scan of 300 durations
/// from 0.05x to 1000x the initial one must find none within the limits either.
TEST(Replan, RandomHandOversAreContinuousUpToSnap) {
  std::mt19937_64 rng(2025);
  std::uniform_real_distribution<double> uv(1.0, 3.0), ua(1.5, 4.0), frac(0.02, 0.98);
  const int cases = test_cases(1000);
  int planned = 0, refused = 0;
  double worst[5] = {0, 0, 0, 0, 0};
  for (int c = 0; c < cases; ++c) {
    const int dims = c % 4 == 0 ? 4 : 3;
    Limits<double> lim;
    lim.velocity = uv(rng);
    lim.acceleration = ua(rng);
    const MatX w0 = random_waypoints(rng, 2 + c % 4, dims);
    const PlanResult<11> first = plan<11>(make_waypoint_problem<double>(w0), lim);
    ASSERT_TRUE(first.ok()) << "case " << c << ": " << first.message.c_str();
    const double t = first.trajectory.total_time() * frac(rng);
    const Sample<double> s = first.trajectory.sample(t);
    MatX w1 = random_waypoints(rng, 2 + (c / 4) % 3, dims);
    const Eigen::VectorXd shift = first.trajectory.evaluate_all(t, 0) - w1.col(0);
    for (int i = 0; i < w1.cols(); ++i) w1.col(i) += shift;  // the new plan starts where the old one is at t
    Problem<double> pb = make_waypoint_problem<double>(w1);
    ASSERT_TRUE(fix_start_state(pb, StartState<double>::from_sample(s)).ok());
    const PlanResult<11> next = plan<11>(pb, lim);
    if (!next.ok()) {
      ++refused;
      const std::string msg = next.message.c_str();
      EXPECT_EQ(next.status, Status::kInfeasible) << "case " << c << ": " << msg;
      EXPECT_TRUE(msg.find("velocity") != std::string::npos || msg.find("acceleration") != std::string::npos)
          << "case " << c << ": " << msg;
      if (w1.cols() == 2) {
        std::vector<double> t0;
        ASSERT_TRUE(initial_times(pb, lim, t0).ok());
        double fmin = INFINITY;
        for (int i = 0; i < 300; ++i) {
          const std::vector<double> t1 = {t0[0] * 0.05 * std::pow(20000.0, i / 299.0)};
          const SolveResult<11> r = solve<11>(pb, t1);
          if (r.ok()) fmin = std::min(fmin, trajectory_factor(r.trajectory, lim));
        }
        EXPECT_GT(fmin, 1.0) << "case " << c << ": refused, yet a duration keeps the limits: " << msg;
      }
      continue;
    }
    ++planned;
    const Sample<double> s1 = next.trajectory.sample(0.0);
    const Eigen::Vector3d step[5] = {s1.p - s.p, s1.v - s.v, s1.a - s.a, s1.j - s.j, s1.snap - s.snap};
    for (int k = 0; k <= 4; ++k) {
      const double scale =
          k == 0 ? std::max(1.0, (w1.rightCols(w1.cols() - 1).colwise() - w1.col(0)).topRows(3).colwise().norm().maxCoeff())
                 : derivative_scale(first.trajectory, k);
      const double rel = step[k].norm() / scale;
      worst[k] = std::max(worst[k], rel);
      EXPECT_LE(rel, 1e-9) << "case " << c << ", derivative " << k;
    }
    if (dims == 4) {
      EXPECT_NEAR(s1.yaw, s.yaw, 1e-9) << "case " << c;
      EXPECT_NEAR(s1.yaw_rate, s.yaw_rate, 1e-9 * std::max(1.0, std::abs(s.yaw_rate))) << "case " << c;
      EXPECT_NEAR(s1.yaw_acceleration, s.yaw_acceleration, 1e-9 * std::max(1.0, std::abs(s.yaw_acceleration)))
          << "case " << c;
    }
    EXPECT_LE(next.max_value[1], lim.velocity * (1 + 1e-9)) << "case " << c;
    EXPECT_LE(next.max_value[2], lim.acceleration * (1 + 1e-9)) << "case " << c;
  }
  EXPECT_EQ(planned + refused, cases);
  EXPECT_GT(planned, 0);
  std::printf("hand-overs: %d planned, %d refused as infeasible; worst step relative to scale: p %.2e v %.2e a %.2e "
              "j %.2e s %.2e\n",
              planned, refused, worst[0], worst[1], worst[2], worst[3], worst[4]);
}

/// With fixed segment times the plan from a start state is the QP's optimum: against an
/// independent __float128 KKT solve of the same constraints (the start's derivatives 1..4
/// fixed, 5..K free), within 1e-9 of each derivative's sup.
TEST(Replan, FixedTimesSolveIsTheOptimumFromTheStart) {
  MatX w(3, 4);
  w << 0, 2, 3, 1,  //
      0, 1, -1, -2,  //
      1, 1.5, 1.2, 1;
  StartState<double> st;
  st.derivative.col(0) << 1.2, -0.4, 0.3, 0;  // velocity
  st.derivative.col(1) << -0.5, 2.0, 0.1, 0;  // acceleration
  st.derivative.col(2) << 3.0, -1.0, 0.5, 0;  // jerk
  st.derivative.col(3) << -8.0, 4.0, 2.0, 0;  // snap
  for (int K : {2, 4, 6}) {
    Problem<double> pb = make_waypoint_problem<double>(w, Cost::kSnap, K);
    ASSERT_TRUE(fix_start_state(pb, st).ok());
    for (int d = 0; d < 3; ++d)
      for (int k = 1; k <= 11; ++k) EXPECT_EQ(pb.vertices[0].is_fixed(d, k), k <= std::min(K, 4)) << K << " " << k;
    const std::vector<double> times = {1.5, 2.0, 1.7};
    const SolveResult<11> r = solve<11>(pb, times);
    ASSERT_TRUE(r.ok()) << r.message.c_str();
    const auto ref = qp_reference::solve<11, __float128>(pb, times);
    EXPECT_LE(qp_reference::true_error(r.trajectory, ref, K), 1e-9) << "K = " << K;
    const Sample<double> s0 = r.trajectory.sample(0.0);
    EXPECT_LE((s0.v - st.derivative.col(0).head(3)).norm(), 1e-9);
    if (K >= 4) {
      EXPECT_LE((s0.snap - st.derivative.col(3).head(3)).norm(), 1e-8);
    }
  }
}

/// Bad input: a start state that is not finite (kInvalidArgument, the derivative named and the
/// problem unchanged), one beyond a limit (kInfeasible, the derivative named), one that drives
/// through the floor (kInfeasible from the position box), a bad count of known derivatives.
TEST(Replan, BadStartStatesAreRefusedWithTheDerivativeNamed) {
  MatX w(3, 2);
  w << 0, 3,  //
      0, 0,   //
      1, 1;
  Limits<double> lim;
  lim.velocity = 2.0;
  lim.acceleration = 3.0;
  {
    Problem<double> pb = make_waypoint_problem<double>(w);
    const Problem<double> before = pb;
    StartState<double> st;
    st.derivative(1, 2) = NAN;
    const Error e = fix_start_state(pb, st);
    EXPECT_EQ(e.status, Status::kInvalidArgument);
    EXPECT_NE(std::string(e.message.c_str()).find("jerk"), std::string::npos) << e.message.c_str();
    EXPECT_EQ(pb.vertices[0].fixed_mask[1], before.vertices[0].fixed_mask[1]);
    st.derivative(1, 2) = 0;
    st.known_derivatives[2] = 5;
    EXPECT_EQ(fix_start_state(pb, st).status, Status::kInvalidArgument);
  }
  const char* names[5] = {"", "velocity", "acceleration", "jerk", "snap"};
  for (int k = 1; k <= 2; ++k) {
    Problem<double> pb = make_waypoint_problem<double>(w);
    StartState<double> st;
    st.derivative(0, k - 1) = 1.2 * lim.of(k);
    ASSERT_TRUE(fix_start_state(pb, st).ok());
    const PlanResult<11> r = plan<11>(pb, lim);
    EXPECT_EQ(r.status, Status::kInfeasible) << k;
    EXPECT_NE(std::string(r.message.c_str()).find(names[k]), std::string::npos) << r.message.c_str();
  }
  {  // per axis: 1.5 m/s on two axes is 2.1 m/s in norm but within 2 m/s per axis
    Problem<double> pb = make_waypoint_problem<double>(w);
    StartState<double> st;
    st.derivative(0, 0) = 1.5;
    st.derivative(1, 0) = 1.5;
    ASSERT_TRUE(fix_start_state(pb, st).ok());
    EXPECT_EQ(plan<11>(pb, lim).status, Status::kInfeasible);
    Limits<double> axis = lim;
    axis.per_axis = true;
    const PlanResult<11> r = plan<11>(pb, axis);
    EXPECT_TRUE(r.ok()) << r.message.c_str();
  }
  {  // 1.9 m/s straight down from 0.3 m above a floor at 0: the box is left (2 s of braking at 3 m/s^2 need 0.6 m)
    MatX w2(3, 2);
    w2 << 0, 2,  //
        0, 0,    //
        0.3, 0.5;
    Problem<double> pb = make_waypoint_problem<double>(w2);
    StartState<double> st;
    st.derivative(2, 0) = -1.9;
    ASSERT_TRUE(fix_start_state(pb, st).ok());
    Limits<double> floor = lim;
    floor.box = PositionBox<double>::floor(0.0);
    const PlanResult<11> r = plan<11>(pb, floor);
    EXPECT_EQ(r.status, Status::kInfeasible) << r.message.c_str();
    EXPECT_LT(r.position.min[2].value, 0.0);
  }
}

/// A start in motion at its goal (a new goal where the vehicle is, while it moves): the segment
/// has zero length, yet is planned (out and back, the time from the stopping distance), and it
/// starts at the state and ends at rest on the goal.
TEST(Replan, ZeroLengthSegmentFromAMovingStart) {
  MatX w(3, 2);
  w << 1, 1,  //
      2, 2,   //
      1.5, 1.5;
  Limits<double> lim;
  lim.velocity = 2.0;
  lim.acceleration = 2.5;
  Problem<double> pb = make_waypoint_problem<double>(w);
  EXPECT_EQ(plan<11>(pb, lim).status, Status::kInvalidArgument);  // at rest: identical waypoints
  StartState<double> st;
  st.derivative(0, 0) = 1.0;
  st.derivative(1, 1) = -0.5;
  ASSERT_TRUE(fix_start_state(pb, st).ok());
  const PlanResult<11> r = plan<11>(pb, lim);
  ASSERT_TRUE(r.ok()) << r.message.c_str();
  const double T = r.trajectory.total_time();
  EXPECT_LE((r.trajectory.sample(0).v - Eigen::Vector3d(1, 0, 0)).norm(), 1e-9);
  EXPECT_LE((r.trajectory.sample(T).p - w.col(1)).norm(), 1e-9);
  EXPECT_LE(r.trajectory.sample(T).v.norm(), 1e-9);
  EXPECT_GT(r.position.max[0].value, 1.0 + 0.1);  // it went out along +x before coming back
}

}  // namespace
