// Tests of include/flatrate/trajectory/workspace.hpp (issue 25, part 3): a solve with a
// SolveWorkspace into the same SolveResult allocates nothing after the first solve of a given
// size, and gives the same bits as a solve with storage of its own. Allocations are counted by
// replacing operator new and wrapping malloc and its relatives at link time (CMakeLists.txt).
#include "flatrate/trajectory/solver.hpp"

#include <gtest/gtest.h>

#include <random>

#include "../control/heap_counting.hpp"

namespace {

using namespace flatrate::trajectory;

Problem<double> random_problem(int M, unsigned seed, std::vector<double>& times) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> step(-2.0, 2.0), T(0.5, 2.0);
  Eigen::MatrixXd w(3, M + 1);
  w.col(0).setZero();
  times.clear();
  for (int i = 1; i <= M; ++i) {
    for (int d = 0; d < 3; ++d) w(d, i) = w(d, i - 1) + step(rng);
    times.push_back(T(rng));
  }
  return make_waypoint_problem<double>(w, Cost::kSnap, 6, 3);
}

template <int N>
bool same_bits(const SolveResult<N>& a, const SolveResult<N>& b) {
  if (a.trajectory.num_segments() != b.trajectory.num_segments()) return false;
  for (int m = 0; m < a.trajectory.num_segments(); ++m)
    for (int d = 0; d < a.trajectory.dims(); ++d)
      if (a.trajectory.normalized(m, d).coefficients() != b.trajectory.normalized(m, d).coefficients()) return false;
  return a.error_estimate == b.error_estimate && a.kkt_residual == b.kkt_residual && a.cost == b.cost;
}

TEST(SolveWorkspace, NoAllocationAfterTheFirstSolveOfASize) {
  std::vector<double> times;
  const Problem<double> pb = random_problem(300, 5, times);
  SolveWorkspace ws;
  SolveResult<7> res;
  solve<7>(pb, times, ws, res);  // first solve: the storage grows
  ASSERT_TRUE(res.ok()) << res.message.c_str();
  ASSERT_EQ(res.refinement_steps, 1);  // the fast path (the fallbacks keep their own storage)
  const std::size_t held = ws.capacity_bytes();
  EXPECT_GE(held, 301u * sizeof(detail::ReducedVertex<3, double>));
  std::vector<double> other = times;  // other durations of the same size, prepared beforehand
  for (double& T : other) T *= 1.25;
  g_heap_calls = 0;
  g_counting = true;
  for (int rep = 0; rep < 3; ++rep) {
    solve<7>(pb, rep % 2 ? other : times, ws, res);
    if (!res.ok()) break;
  }
  g_counting = false;
  EXPECT_TRUE(res.ok()) << res.message.c_str();
  EXPECT_EQ(g_heap_calls.load(), 0) << "heap calls in three solves with a workspace";
  EXPECT_EQ(ws.capacity_bytes(), held);
  // Without the workspace, every solve allocates (the contrast that makes the count above mean
  // something): the vertex storage and the result's trajectory.
  g_heap_calls = 0;
  g_counting = true;
  const SolveResult<7> own = solve<7>(pb, times);
  g_counting = false;
  EXPECT_GT(g_heap_calls.load(), 0);
  // The same answer, bit for bit, with or without the workspace.
  solve<7>(pb, times, ws, res);
  EXPECT_TRUE(same_bits(own, res));
}

TEST(SolveWorkspace, ASmallerSolveReusesTheStorageAndAnErrorLeavesNoStaleTrajectory) {
  std::vector<double> times;
  const Problem<double> big = random_problem(200, 9, times);
  SolveWorkspace ws;
  SolveResult<7> res;
  solve<7>(big, times, ws, res);
  ASSERT_TRUE(res.ok());
  const std::size_t held = ws.capacity_bytes();
  std::vector<double> t_small;
  const Problem<double> small = random_problem(20, 10, t_small);
  solve<7>(small, t_small, ws, res);
  ASSERT_TRUE(res.ok());
  EXPECT_EQ(res.trajectory.num_segments(), 20);
  EXPECT_EQ(ws.capacity_bytes(), held);
  const SolveResult<7> own = solve<7>(small, t_small);
  EXPECT_TRUE(same_bits(own, res));
  // Bad durations: a status, and the previous trajectory is not handed back as if it were the answer.
  t_small[3] = -1.0;
  solve<7>(small, t_small, ws, res);
  EXPECT_EQ(res.status, flatrate::Status::kInvalidArgument);
  EXPECT_TRUE(res.trajectory.empty());
}

}  // namespace
