#include "flatrate/allocation/allocator.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <limits>
#include <random>

#include "flatrate/urdf.hpp"
#include "geometries.hpp"

namespace flatrate {
namespace {

int test_cases(int fallback) {
  const char* s = std::getenv("FLATRATE_TEST_CASES");
  const int n = s ? std::atoi(s) : 0;
  return n > 0 ? n : fallback;
}

// Built-in geometries plus every shipped URDF model the loader can read.
std::vector<std::pair<std::string, RotorGeometryD>> all_geometries() {
  auto list = test_geometries::built_in();
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(FLATRATE_MODELS_DIR, ec)) {
    if (entry.path().extension() != ".urdf") continue;
    RotorGeometryD g;
    if (load_urdf_geometry(entry.path().string(), &g).ok()) list.emplace_back(entry.path().filename().string(), g);
  }
  return list;
}

Eigen::Vector4d hover() { return Eigen::Vector4d(0, 0, 0, kGravity); }

double thrust_max(const RotorGeometryD& g) {
  double f = 0;
  for (int i = 0; i < g.num_rotors; ++i) f += g.rotor(i).k_n * g.rotor(i).n_max * g.rotor(i).n_max * g.rotor(i).axis_B.z();
  return f / g.mass;
}

void expect_in_range(const AllocationResult<double>& r, const RotorGeometryD& g, std::uint32_t failed = 0) {
  ASSERT_TRUE(r.n.allFinite());
  ASSERT_TRUE(r.achieved.allFinite());
  ASSERT_EQ(r.n.size(), g.num_rotors);
  for (int i = 0; i < g.num_rotors; ++i) {
    if ((failed >> i) & 1u) {
      EXPECT_EQ(r.n(i), 0.0) << "failed rotor " << i + 1;
      continue;
    }
    EXPECT_GE(r.n(i), g.rotor(i).n_min * (1 - 1e-12)) << i;
    EXPECT_LE(r.n(i), g.rotor(i).n_max * (1 + 1e-12)) << i;
  }
}

// A n^2 = u_i when unsaturated, for every geometry, on its own parameters and on
// estimated lumped parameters; the fixed-size allocator gives the same speeds.
TEST(Allocator, UnsaturatedAllocationIsExactForEveryGeometry) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> uni(-1, 1);
  const int n = test_cases(300);
  for (const auto& named : all_geometries()) {
    const RotorGeometryD& g = named.second;
    AllocatorD alloc;
    ASSERT_TRUE(alloc.set_geometry(g).ok()) << named.first;
    EXPECT_EQ(alloc.dropped_axes(), 0u);
    const AllocationMatrix<double> B = control_effectiveness(g);
    int exact = 0;
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector4d u(3 * uni(rng), 3 * uni(rng), 0.5 * uni(rng), kGravity * (1 + 0.2 * uni(rng)));
      const AllocationResult<double> r = alloc.allocate(u);
      expect_in_range(r, g);
      if (r.status != Status::kOk) continue;
      ++exact;
      Eigen::VectorXd n2 = r.n.array().square();
      EXPECT_LT((B * n2 - u).norm(), 1e-9 * u.norm()) << named.first;
      EXPECT_LT((r.achieved - u).norm(), 1e-9 * u.norm()) << named.first;
    }
    EXPECT_GT(exact, n * 9 / 10) << named.first;  // near hover nearly all fit
    // estimated lumped parameters (eq 18): diag(k) A n^2 = u_i
    if (g.inertia.isDiagonal()) {
      const Eigen::Vector4d k = lumped_parameters(g).cwiseProduct(Eigen::Vector4d(1.1, 0.9, 1.3, 1.05));
      ASSERT_TRUE(alloc.set_lumped_parameters(k).ok());
      const AllocationResult<double> r = alloc.allocate(hover() + Eigen::Vector4d(1, -1, 0.2, 0));
      ASSERT_EQ(r.status, Status::kOk);
      Eigen::VectorXd n2 = r.n.array().square();
      EXPECT_LT((k.asDiagonal() * allocation_matrix(g) * n2 - (hover() + Eigen::Vector4d(1, -1, 0.2, 0))).norm(), 1e-9);
      ASSERT_TRUE(alloc.use_geometry_parameters().ok());
    }
  }
  Allocator<double, 6> a6;
  AllocatorD ad;
  ASSERT_TRUE(a6.set_geometry(make_firefly<double>()).ok());
  ASSERT_TRUE(ad.set_geometry(make_firefly<double>()).ok());
  const Eigen::Vector4d u(2, -1, 0.3, 10);
  EXPECT_LT((a6.allocate(u).n - ad.allocate(u).n).norm(), 1e-9);
  Allocator<double, 4> wrong;
  EXPECT_EQ(wrong.set_geometry(make_firefly<double>()).status, Status::kInvalidArgument);
}

// Hexacopter: every single-rotor failure and every opposite pair. Finite output, the
// failed rotors at zero, no lift at zero demand, dropped axes reported, no huge gains.
TEST(Allocator, HexacopterFailures) {
  const RotorGeometryD g = make_firefly<double>();
  std::vector<std::uint32_t> masks;
  for (int i = 0; i < 6; ++i) masks.push_back(1u << i);
  for (int i = 0; i < 3; ++i) masks.push_back((1u << i) | (1u << (i + 3)));
  for (std::uint32_t mask : masks) {
    AllocatorD alloc;
    ASSERT_TRUE(alloc.set_geometry(g).ok());
    const Error e = alloc.set_failure_mask(mask);
    ASSERT_TRUE(usable(e.status)) << e.message.c_str();
    const bool pair = (mask & (mask - 1)) != 0;
    if (pair) {  // opposite rotors spin opposite ways: the yaw column sums cancel, rank 3
      EXPECT_EQ(e.status, Status::kLimited);
      EXPECT_TRUE(alloc.dropped_axes() & kAxisYaw) << "mask " << mask;
    }
    EXPECT_FALSE(alloc.dropped_axes() & kAxisThrust);
    EXPECT_LE(alloc.condition(), 50.0);
    // no huge gains: the dimensionless pseudo-inverse stays O(1)
    const Eigen::MatrixXd P = alloc.pseudo_inverse() * alloc.lumped().asDiagonal();
    EXPECT_LT(P.cwiseAbs().maxCoeff(), 5.0) << "mask " << mask;
    // zero demand: no lift
    const AllocationResult<double> zero = alloc.allocate(Eigen::Vector4d::Zero());
    expect_in_range(zero, g, mask);
    EXPECT_EQ(zero.n.norm(), 0.0);
    EXPECT_EQ(zero.dropped, alloc.dropped_axes());
    // hover: thrust kept, roll and pitch balanced
    const AllocationResult<double> h = alloc.allocate(hover());
    expect_in_range(h, g, mask);
    EXPECT_NEAR(h.achieved(3), kGravity, 1e-9) << "mask " << mask;
    EXPECT_NEAR(h.achieved(0), 0.0, 1e-9) << "mask " << mask;
    EXPECT_NEAR(h.achieved(1), 0.0, 1e-9) << "mask " << mask;
    EXPECT_EQ(h.dropped, alloc.dropped_axes());
    // a roll/pitch demand on top is still followed
    const AllocationResult<double> rp = alloc.allocate(hover() + Eigen::Vector4d(1.0, -1.0, 0, 0));
    expect_in_range(rp, g, mask);
    EXPECT_NEAR(rp.achieved(0), 1.0, 1e-6) << "mask " << mask;
    EXPECT_NEAR(rp.achieved(1), -1.0, 1e-6) << "mask " << mask;
    EXPECT_NEAR(rp.achieved(3), kGravity, 1e-6) << "mask " << mask;
  }
}

TEST(Allocator, QuadrotorFailureDropsYawAndAllFailedIsInfeasible) {
  const RotorGeometryD g = test_geometries::quad_plus();
  AllocatorD alloc;
  ASSERT_TRUE(alloc.set_geometry(g).ok());
  for (int i = 0; i < 4; ++i) {
    const Error e = alloc.set_failure_mask(1u << i);
    EXPECT_EQ(e.status, Status::kLimited);
    EXPECT_EQ(alloc.dropped_axes(), static_cast<std::uint32_t>(kAxisYaw));
    const AllocationResult<double> r = alloc.allocate(hover());
    expect_in_range(r, g, 1u << i);
    EXPECT_NEAR(r.achieved(3), kGravity, 1e-9);
    EXPECT_EQ(r.status, Status::kLimited);
  }
  EXPECT_EQ(alloc.set_failure_mask(15u).status, Status::kInfeasible);
  const AllocationResult<double> r = alloc.allocate(hover());
  EXPECT_EQ(r.status, Status::kInfeasible);
  EXPECT_EQ(r.n.norm(), 0.0);
  EXPECT_EQ(alloc.set_failure_mask(0).status, Status::kOk);
  EXPECT_EQ(alloc.dropped_axes(), 0u);
}

// Full thrust plus full roll: roll is kept (the thrust is lowered as little as needed),
// yaw gives.
TEST(Allocator, FullThrustPlusFullRollKeepsRollAndYawGives) {
  const RotorGeometryD g = make_firefly<double>();
  AllocatorD alloc;
  ASSERT_TRUE(alloc.set_geometry(g).ok());
  const double T_max = thrust_max(g);
  const Eigen::Vector4d u(40.0, 0.0, 3.0, T_max);
  const AllocationResult<double> r = alloc.allocate(u);
  expect_in_range(r, g);
  EXPECT_EQ(r.status, Status::kLimited);
  EXPECT_NEAR(r.achieved(0), 40.0, 1e-9);  // roll kept
  EXPECT_NEAR(r.achieved(1), 0.0, 1e-9);
  EXPECT_LT(r.achieved(3), T_max);         // thrust gave what roll needs
  EXPECT_GT(r.achieved(3), 0.7 * T_max);
  EXPECT_LT(std::abs(r.achieved(2)), 3.0);  // yaw gave
  EXPECT_GE(r.achieved(2), -1e-9);
  EXPECT_TRUE(r.saturated & kAxisYaw);
  EXPECT_TRUE(r.saturated & kAxisThrust);
  EXPECT_FALSE(r.saturated & kAxisRoll);
  // thrust + roll that fit, yaw that does not: thrust and roll exact, yaw reduced
  const Eigen::Vector4d v(30.0, -10.0, 50.0, 0.6 * T_max);
  const AllocationResult<double> s = alloc.allocate(v);
  expect_in_range(s, g);
  EXPECT_EQ(s.saturated, static_cast<std::uint32_t>(kAxisYaw));
  EXPECT_NEAR(s.achieved(0), 30.0, 1e-9);
  EXPECT_NEAR(s.achieved(1), -10.0, 1e-9);
  EXPECT_NEAR(s.achieved(3), 0.6 * T_max, 1e-9);
  EXPECT_GT(s.achieved(2), 0.0);
  EXPECT_LT(s.achieved(2), 50.0);
  // a roll no thrust can give: roll scaled (direction kept), never negative n^2
  const AllocationResult<double> t = alloc.allocate(Eigen::Vector4d(1e4, 0, 0, kGravity));
  expect_in_range(t, g);
  EXPECT_TRUE(t.saturated & kAxisRoll);
  EXPECT_GT(t.achieved(0), 10.0);
  EXPECT_NEAR(t.achieved(1), 0.0, 1e-6);
  // negative or zero thrust demand: speeds at their minimum, never negative
  const AllocationResult<double> z = alloc.allocate(Eigen::Vector4d(0, 0, 0, -5));
  expect_in_range(z, g);
  EXPECT_EQ(z.n.norm(), 0.0);
}

// Random demands, some far outside the envelope: always in range, and whenever thrust and
// roll/pitch fit without yaw, they are kept exactly and only yaw gives.
TEST(Allocator, RandomSaturationKeepsPriorities) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> uni(-1, 1);
  const int n = test_cases(500);
  for (const auto& named : all_geometries()) {
    const RotorGeometryD& g = named.second;
    AllocatorD alloc;
    ASSERT_TRUE(alloc.set_geometry(g).ok());
    const double T_max = thrust_max(g);
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector4d u(80 * uni(rng), 80 * uni(rng), 30 * uni(rng), T_max * (0.5 + 0.6 * uni(rng)));
      const AllocationResult<double> r = alloc.allocate(u);
      expect_in_range(r, g);
      const AllocationResult<double> no_yaw = alloc.allocate(Eigen::Vector4d(u(0), u(1), 0, u(3)));
      if (no_yaw.status == Status::kOk) {
        EXPECT_LT((r.achieved - u).template head<2>().norm(), 1e-8 * (1 + u.norm())) << named.first;
        EXPECT_NEAR(r.achieved(3), u(3), 1e-8 * u(3)) << named.first;
        EXPECT_FALSE(r.saturated & (kAxisRoll | kAxisPitch | kAxisThrust));
        EXPECT_GE(r.achieved(2) * u(2), -1e-9);  // yaw never reversed
      }
    }
  }
}

TEST(Allocator, BadInputAndUnconfigured) {
  AllocatorD alloc;
  AllocationResult<double> r = alloc.allocate(hover());
  EXPECT_EQ(r.status, Status::kNotAvailable);
  EXPECT_EQ(alloc.set_failure_mask(1).status, Status::kNotAvailable);
  RotorGeometryD bad = make_firefly<double>();
  bad.mass = 0;
  EXPECT_EQ(alloc.set_geometry(bad).status, Status::kInvalidArgument);
  ASSERT_TRUE(alloc.set_geometry(make_firefly<double>()).ok());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  r = alloc.allocate(Eigen::Vector4d(nan, 0, std::numeric_limits<double>::infinity(), kGravity));
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_TRUE(r.n.allFinite());
  EXPECT_NEAR(r.achieved(3), kGravity, 1e-9);  // the finite part is still served
  EXPECT_EQ(alloc.set_lumped_parameters(Eigen::Vector4d(1, 1, 0, 1)).status, Status::kInvalidArgument);
  AllocatorF f;
  ASSERT_TRUE(f.set_geometry(make_firefly<float>()).ok());
  const AllocationResult<float> rf = f.allocate(Eigen::Vector4f(1, 2, 0.1f, 9.81f));
  EXPECT_EQ(rf.status, Status::kOk);
  EXPECT_NEAR(rf.achieved(1), 2.0f, 1e-4);
}

}  // namespace
}  // namespace flatrate

namespace flatrate {
namespace {

// float runs the same saturation path as double (the LPs are scaled to O(1) entries, so
// the float tolerances are relative): same priorities, achieved u_i to float accuracy.
TEST(Allocator, FloatSaturationMatchesDouble) {
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> uni(-1, 1);
  const RotorGeometryD g = make_firefly<double>();
  const double T_max = thrust_max(g);
  for (std::uint32_t mask : {0u, 1u, 9u}) {
    AllocatorD d;
    AllocatorF f;
    ASSERT_TRUE(d.set_geometry(g).ok());
    ASSERT_TRUE(f.set_geometry(make_firefly<float>()).ok());
    d.set_failure_mask(mask);
    f.set_failure_mask(mask);
    int saturated = 0;
    for (int i = 0; i < 200; ++i) {
      const Eigen::Vector4d u(200 * uni(rng), 200 * uni(rng), 20 * uni(rng), T_max * (0.5 + 0.5 * uni(rng)));
      const AllocationResult<double> rd = d.allocate(u);
      const AllocationResult<float> rf = f.allocate(u.cast<float>());
      saturated += rd.saturated != 0u;
      EXPECT_EQ(rf.saturated != 0u, rd.saturated != 0u) << "mask " << mask << " u " << u.transpose();
      const Eigen::Vector4d scale(60, 60, 5, T_max);
      EXPECT_LT(((rf.achieved.cast<double>() - rd.achieved).cwiseQuotient(scale)).cwiseAbs().maxCoeff(), 2e-3)
          << "mask " << mask << " u " << u.transpose();
      for (int r = 0; r < 6; ++r) {
        EXPECT_GE(rf.n(r), 0.0f);
        EXPECT_LE(rf.n(r), 838.0f * (1 + 1e-6f));
      }
    }
    EXPECT_GT(saturated, 100) << "the saturation path must be exercised";
  }
}

}  // namespace
}  // namespace flatrate
