// The Autopilot's on_* calls and tick() allocate no heap memory (issue 9): global operator
// new/delete are replaced and malloc/calloc/realloc/free wrapped at link time, counting
// (tests/control/heap_counting.hpp). Flown through every mode: tracking
// a hold, rejected events, a pose outage (hold, descent), a detected rotor failure.
#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <memory>
#include <new>

#include <gtest/gtest.h>

#include "body_sim.hpp"
#include "flatrate/autopilot/autopilot.hpp"

#include "../control/heap_counting.hpp"

namespace flatrate {
namespace {

template <class S>
long heap_calls_in_a_flight() {
  const RotorGeometryD g = make_firefly<double>();
  testing_util::BodySim body(g);
  auto ap = std::make_unique<Autopilot<S>>();
  EXPECT_TRUE(ap->configure(g.cast<S>()).ok());
  Allocator<double> a;
  EXPECT_TRUE(a.set_geometry(g).ok());
  Eigen::VectorXd n_cmd = a.allocate(Eigen::Vector4d(0, 0, 0, kGravity)).n;
  for (int i = 0; i < 6; ++i) body.n[i] = n_cmd(i);
  EXPECT_TRUE(ap->initialize(0.0, body.p.cast<S>(), body.q().cast<S>()).ok());
  EXPECT_TRUE(ap->hold(Eigen::Matrix<S, 3, 1>(0, 0, S(1)), S(0)).ok());
  const S nan = std::numeric_limits<S>::quiet_NaN();
  g_heap_calls = 0;
  long sum = 0;
  for (int k = 1; k <= 9000; ++k) {
    body.step(n_cmd, 1e-3);
    if (k == 7000) body.stopped = 1u << 2;
    const double t = k * 1e-3;
    S n[kMaxRotors];
    for (int i = 0; i < 6; ++i) n[i] = S(body.n[i]);
    const Eigen::Matrix<S, 3, 1> w = body.w.cast<S>(), f = body.f_B().cast<S>(), p = body.p.cast<S>();
    const Eigen::Quaternion<S> q = body.q().cast<S>();
    g_counting = true;
    ap->on_imu(t, w, f);
    if (k % 50 == 0 && (k < 1000 || k > 6800)) ap->on_pose(t, p, q);  // outage 1 s .. 6.8 s
    if (k == 500) {  // rejected events
      ap->on_imu(t, Eigen::Matrix<S, 3, 1>(nan, 0, 0), f);
      ap->on_pose(t + 5.0, p, q);
      ap->on_pose(t, Eigen::Matrix<S, 3, 1>(nan, 0, 0), q);
      ap->on_rotor_speeds(t, n, 3);
    }
    ap->on_rotor_speeds(t, n, 6);
    const AutopilotOutput<S> o = ap->tick(t);
    g_counting = false;
    for (int i = 0; i < 6; ++i) n_cmd(i) = static_cast<double>(o.n(i));
    sum += g_heap_calls.exchange(0);
  }
  EXPECT_NE(ap->failure_mask(), 0u);  // the flight went through the failure too
  return sum;
}

TEST(AutopilotNoHeap, CountersSeeAnAllocation) {
  g_heap_calls = 0;
  g_counting = true;
  std::unique_ptr<int> p(new int(3));
  g_counting = false;
  EXPECT_GE(g_heap_calls.load(), 1);
}

TEST(AutopilotNoHeap, EventsAndTicksDouble) { EXPECT_EQ(heap_calls_in_a_flight<double>(), 0); }
TEST(AutopilotNoHeap, EventsAndTicksFloat) { EXPECT_EQ(heap_calls_in_a_flight<float>(), 0); }

}  // namespace
}  // namespace flatrate
