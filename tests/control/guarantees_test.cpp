// The guarantees of the control path (DESIGN.md section 3, issue 4), proven by counting:
//  - no heap allocation in PositionController::update, RateController::update and
//    Allocator::allocate after construction: global operator new/delete are replaced and
//    malloc/calloc/realloc/free are wrapped at link time (CMakeLists.txt), all counting;
//  - exactly one transcendental call per full control step (outer + inner + allocation):
//    counted twice, through the library's math shim hook and by wrapping the libm symbols
//    at link time (sin, cos, sincos, tan, atan, atan2, asin, acos, exp, log, pow, fmod,
//    double and float), so that a call that bypasses the shim is caught too.
//
// The counters are atomics on purpose: GCC knows that malloc, free and the libm functions
// are builtins that never call back into user code, so it may keep a plain static counter
// in a register across such a call and fold "after - before" to 0 (with the wrappers
// counting in vain). An atomic is re-read after every call.
#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <new>

static std::atomic<long> g_hook_calls{0};
#define FLATRATE_TRANSCENDENTAL_HOOK() (g_hook_calls.fetch_add(1, std::memory_order_relaxed))

#include <gtest/gtest.h>

#include "flatrate/allocation/allocator.hpp"
#include "flatrate/baselines/cascaded_controller.hpp"
#include "flatrate/baselines/indi_controller.hpp"
#include "flatrate/baselines/se3_controller.hpp"
#include "flatrate/control/position_controller.hpp"
#include "flatrate/control/rate_controller.hpp"
#include "test_util.hpp"

#include "heap_counting.hpp"

static std::atomic<long> g_libm_calls{0};
double* volatile g_escaped = nullptr;  // where a test lets a buffer escape

extern "C" {
#define FLATRATE_WRAP1(name, T)  \
  T __real_##name(T);            \
  T __wrap_##name(T x) {         \
    ++g_libm_calls;              \
    return __real_##name(x);     \
  }
#define FLATRATE_WRAP2(name, T)  \
  T __real_##name(T, T);         \
  T __wrap_##name(T x, T y) {    \
    ++g_libm_calls;              \
    return __real_##name(x, y);  \
  }
FLATRATE_WRAP2(atan2, double)
FLATRATE_WRAP2(atan2f, float)
FLATRATE_WRAP1(atan, double)
FLATRATE_WRAP1(atanf, float)
FLATRATE_WRAP1(sin, double)
FLATRATE_WRAP1(sinf, float)
FLATRATE_WRAP1(cos, double)
FLATRATE_WRAP1(cosf, float)
FLATRATE_WRAP1(tan, double)
FLATRATE_WRAP1(tanf, float)
FLATRATE_WRAP1(asin, double)
FLATRATE_WRAP1(asinf, float)
FLATRATE_WRAP1(acos, double)
FLATRATE_WRAP1(acosf, float)
FLATRATE_WRAP1(exp, double)
FLATRATE_WRAP1(expf, float)
FLATRATE_WRAP1(log, double)
FLATRATE_WRAP1(logf, float)
FLATRATE_WRAP2(pow, double)
FLATRATE_WRAP2(powf, float)
FLATRATE_WRAP2(fmod, double)
FLATRATE_WRAP2(fmodf, float)
void __real_sincos(double, double*, double*);
void __wrap_sincos(double x, double* s, double* c) {
  ++g_libm_calls;
  __real_sincos(x, s, c);
}
void __real_sincosf(float, float*, float*);
void __wrap_sincosf(float x, float* s, float* c) {
  ++g_libm_calls;
  __real_sincosf(x, s, c);
}
}  // extern "C"

namespace flatrate {
namespace {

struct Counts {
  long heap = 0, hook = 0, libm = 0;
};

// Runs f with the counters armed; nothing else (no gtest macro) inside the window.
template <class F>
Counts count(F&& f) {
  const long h0 = g_heap_calls, k0 = g_hook_calls, m0 = g_libm_calls;
  g_counting = true;
  f();
  g_counting = false;
  return Counts{g_heap_calls - h0, g_hook_calls - k0, g_libm_calls - m0};
}

TEST(Guarantees, CountersSeeWhatTheyShould) {
  int* volatile p = nullptr;
  const Counts c = count([&] { p = new int(3); });
  delete p;
  EXPECT_EQ(c.heap, 1);
  // Eigen's own allocation path (malloc). The pointer escapes through a volatile, so the
  // compiler may not remove the malloc/free pair (it may for an unused buffer).
  const Counts e = count([&] {
    Eigen::VectorXd v(100);
    v.setZero();
    g_escaped = v.data();
  });
  EXPECT_GE(e.heap, 2);  // malloc + free
  volatile double x = 0.3;
  const Counts m = count([&] { x = std::atan2(x, 1.0) + std::exp(x); });
  EXPECT_EQ(m.libm, 2);
}

template <class Scalar>
class GuaranteesTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(GuaranteesTest, Scalars);

// A changing reference and state, including saturating and limited cases.
template <class S>
void make_inputs(int i, FlatReference<S>* r, VehicleState<S>* s) {
  const testing_util::SineReference traj;
  const FlatReference<double> rd = traj.at(0.01 * i);
  *r = testing_util::cast_reference<S>(rd);
  Eigen::Matrix3d R = testing_util::flat_attitude(rd);
  R = (R * Eigen::AngleAxisd(0.05 * std::sin(0.1 * i), Eigen::Vector3d::UnitX())).eval();
  *s = testing_util::state_on<S>(rd, R);
  s->p_W += Eigen::Matrix<S, 3, 1>(S(0.1), S(-0.05), S(0.02)) * S(i % 7);
  s->w_B << S(0.1 * (i % 5)), S(-0.2), S(0.05);
  if (i % 50 == 0) r->j *= S(100);  // rate and thrust limits, allocator saturation
}

TYPED_TEST(GuaranteesTest, NoHeapAndOneTranscendentalPerFullStep) {
  using S = TypeParam;
  PositionController<S> pc;
  RateController<S> rc;
  Allocator<S> alloc;
  Allocator<S, 6> alloc6;
  ASSERT_TRUE(alloc.set_geometry(make_firefly<S>()).ok());
  ASSERT_TRUE(alloc6.set_geometry(make_firefly<S>()).ok());
  const int steps = 500;
  std::vector<FlatReference<S>> refs(steps);
  std::vector<VehicleState<S>> states(steps);
  for (int i = 0; i < steps; ++i) make_inputs(i, &refs[static_cast<std::size_t>(i)], &states[static_cast<std::size_t>(i)]);
  double sink = 0;
  std::uint32_t saturated = 0;
  for (std::uint32_t mask : {0u, 1u, 9u}) {  // nominal, rotor 1 failed, rotors 1 and 4 failed
    alloc.set_failure_mask(mask);
    alloc6.set_failure_mask(mask);
    const Counts c = count([&] {
      for (int i = 0; i < steps; ++i) {
        const auto& s = states[static_cast<std::size_t>(i)];
        const RateThrustCommand<S> cmd = pc.update(refs[static_cast<std::size_t>(i)], s, S(0.001));
        const VirtualCommand<S> u = rc.update(cmd, s.w_B);
        const AllocationResult<S> res = alloc.allocate(u.u_i);
        const AllocationResult<S, 6> res6 = alloc6.allocate(u.u_i);
        sink += double(res.n.sum() + res6.n.sum());
        saturated |= res6.saturated;
      }
    });
    EXPECT_EQ(c.heap, 0) << "mask " << mask;
    EXPECT_EQ(c.hook, steps) << "mask " << mask;  // exactly one per full step
    // float and double take the library's own atan2 (math::detail::atan2_ieee): no libm call
    EXPECT_EQ(c.libm, 0) << "mask " << mask;
  }
  EXPECT_NE(saturated, 0u);  // the saturation path was exercised inside the window
  EXPECT_TRUE(std::isfinite(sink));
  // Non-finite input: the guarded path allocates nothing and calls nothing transcendental.
  FlatReference<S> bad;
  bad.p.x() = std::numeric_limits<S>::quiet_NaN();
  const Counts c = count([&] {
    const RateThrustCommand<S> cmd = pc.update(bad, VehicleState<S>(), S(0.001));
    sink += double(alloc6.allocate(rc.update(cmd, cmd.w_B).u_i).n.sum());
  });
  EXPECT_EQ(c.heap, 0);
  EXPECT_EQ(c.hook, 0);
}

// The comparison controllers are allocation-free too (their transcendental count is
// reported by the benchmark, not promised).
TYPED_TEST(GuaranteesTest, BaselinesDoNotAllocate) {
  using S = TypeParam;
  baselines::Se3Controller<S> se3;
  baselines::CascadedController<S> cas;
  baselines::IndiController<S> indi;
  Allocator<S, 6> alloc6;
  ASSERT_TRUE(alloc6.set_geometry(make_firefly<S>()).ok());
  ASSERT_TRUE(se3.set_inertia(make_firefly<S>().inertia).ok());
  FlatReference<S> r;
  VehicleState<S> s;
  make_inputs(3, &r, &s);
  double sink = 0;
  const Counts c = count([&] {
    for (int i = 0; i < 100; ++i) {
      sink += double(alloc6.allocate(se3.update(r, s, S(0.001)).u_i).n.sum());
      sink += double(alloc6.allocate(cas.update(r, s, S(0.001)).u_i).n.sum());
      const AllocationResult<S, 6> a = alloc6.allocate(indi.update(r, s, S(0.001)).u_i);
      indi.observe_applied(a.achieved);  // its motor model and filters: no exp, no heap
      sink += double(a.n.sum());
    }
  });
  EXPECT_EQ(c.heap, 0);
  EXPECT_EQ(c.hook, 600);  // sin and cos of the reference yaw in each
  EXPECT_TRUE(std::isfinite(sink));
}

}  // namespace
}  // namespace flatrate
