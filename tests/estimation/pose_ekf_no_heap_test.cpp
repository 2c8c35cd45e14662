// Proof that PoseEkf::predict / update_pose / update_position allocate no heap memory after
// construction (DESIGN.md 3). This binary replaces the global operator new/delete with
// counting versions; it is separate from pose_ekf_test so the replacement affects nothing
// else.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <limits>
#include <memory>
#include <new>
#include <random>

#include "flatrate/estimation/pose_ekf.hpp"
#include "pose_ekf_sim.hpp"

namespace {
std::atomic<long> g_allocations{0};

void* counted_alloc(std::size_t n) {
  ++g_allocations;
  void* p = std::malloc(n == 0 ? 1 : n);
  if (p == nullptr) std::abort();  // built with exceptions or not, never return null
  return p;
}
void* counted_aligned_alloc(std::size_t n, std::size_t align) {
  ++g_allocations;
  void* p = nullptr;
  if (posix_memalign(&p, align < sizeof(void*) ? sizeof(void*) : align, n == 0 ? 1 : n) != 0) {
    std::abort();
  }
  return p;
}
}  // namespace

void* operator new(std::size_t n) { return counted_alloc(n); }
void* operator new[](std::size_t n) { return counted_alloc(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept { return counted_alloc(n); }
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept { return counted_alloc(n); }
void* operator new(std::size_t n, std::align_val_t a) {
  return counted_aligned_alloc(n, static_cast<std::size_t>(a));
}
void* operator new[](std::size_t n, std::align_val_t a) {
  return counted_aligned_alloc(n, static_cast<std::size_t>(a));
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

namespace flatrate {
namespace {

template <class Scalar>
class PoseEkfNoHeap : public ::testing::Test {};
using Scalars = ::testing::Types<double, float>;
TYPED_TEST_SUITE(PoseEkfNoHeap, Scalars);

TYPED_TEST(PoseEkfNoHeap, PredictAndUpdatesDoNotAllocate) {
  using S = TypeParam;
  using Ekf = PoseEkf<S>;
  using V3 = typename Ekf::Vector3;
  using Q = typename Ekf::Quaternion;
  // the counter works
  const long before_probe = g_allocations.load();
  delete new int(1);
  ASSERT_EQ(g_allocations.load(), before_probe + 1);

  const test::TruthTrajectory traj(5);
  auto ekf = std::make_unique<Ekf>();  // construction may allocate; nothing after it
  typename Ekf::InitialState init;
  const test::Truth t0 = traj.at(0.0);
  init.p_W = t0.p_W.template cast<S>();
  init.v_W = t0.v_W.template cast<S>();
  init.q_WB = Q(t0.q_WB.template cast<S>());
  typename Ekf::Options options;
  options.pose_latency = S(0.05);  // the poses below are 50 ms late
  ASSERT_TRUE(ekf->initialize(options, init).ok());
  std::mt19937_64 rng(9);
  std::normal_distribution<double> N(0.0, 1.0);

  const long start = g_allocations.load();
  int applied = 0, outliers = 0, invalid = 0, predicted = 0;
  const double dt = 1e-3;
  for (int k = 0; k < 3000; ++k) {
    const test::Truth m = traj.at((k + 0.5) * dt);
    const test::Vec3 w = m.w_B + 3.39e-4 / std::sqrt(dt) * test::Vec3(N(rng), N(rng), N(rng));
    const test::Vec3 f = m.f_B + 4.0e-3 / std::sqrt(dt) * test::Vec3(N(rng), N(rng), N(rng));
    predicted += ekf->predict(w.template cast<S>(), f.template cast<S>(), S(dt)).ok();
    if ((k + 1) % 50 == 0 && k >= 100) {  // 20 Hz, captured 50 ms ago
      const double tc = (k + 1) * dt - 0.05;
      const test::Truth z = traj.at(tc);
      const V3 zp = (z.p_W + 0.01 * test::Vec3(N(rng), N(rng), N(rng))).template cast<S>();
      const Q zq(z.q_WB.template cast<S>());
      const bool pose = ((k + 1) / 50) % 2 == 0;
      const auto r = pose ? ekf->update_pose(zp, zq, tc) : ekf->update_position(zp, tc);
      applied += r.applied();
      // the rejection paths must not allocate either
      if ((k + 1) % 500 == 0) {
        outliers += ekf->update_position(zp + V3(S(1), S(0), S(0)), tc).verdict ==
                    PoseEkfVerdict::kRejectedOutlier;
        invalid += !ekf->predict(V3(std::numeric_limits<S>::quiet_NaN(), S(0), S(0)),
                                 f.template cast<S>(), S(dt))
                        .ok();
        invalid += !ekf->update_pose(zp, Q(S(0), S(0), S(0), S(0)), tc).applied();
      }
    }
    const auto est = ekf->estimate();
    (void)est;
  }
  const long used = g_allocations.load() - start;
  EXPECT_EQ(used, 0) << "heap allocations in predict/update";
  EXPECT_EQ(predicted, 3000);
  EXPECT_GT(applied, 50);
  EXPECT_EQ(outliers, 6);
  EXPECT_EQ(invalid, 12);
}

}  // namespace
}  // namespace flatrate
