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

// ---- least-squares tie-break on the saturated path (docs/allocation.md) ---------------------
namespace flatrate {
namespace {

// Dense reference in the test (heap, any size): the minimum of |x - p|^2 over
// {lo <= x <= hi, E x = f} by enumerating every pattern (each rotor at lo, at hi or free)
// and solving the equality-constrained least squares on the free ones. Units: n^2.
Eigen::VectorXd reference_tie_break(const Eigen::MatrixXd& E, const Eigen::VectorXd& f, const Eigen::VectorXd& p,
                                    const Eigen::VectorXd& lo, const Eigen::VectorXd& hi) {
  const int n = static_cast<int>(p.size());
  int combos = 1;
  for (int i = 0; i < n; ++i) combos *= 3;
  const double scale = hi.maxCoeff();
  double best = std::numeric_limits<double>::infinity();
  Eigen::VectorXd best_x = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::quiet_NaN());
  for (int c = 0; c < combos; ++c) {
    Eigen::VectorXd x = p;
    std::vector<int> free_idx;
    int code = c;
    bool skip = false;
    for (int i = 0; i < n; ++i, code /= 3) {
      const int s = code % 3;
      if (!(hi(i) > lo(i)) && s != 0) skip = true;
      if (s == 0) x(i) = lo(i);
      if (s == 1) x(i) = hi(i);
      if (s == 2) free_idx.push_back(i);
    }
    if (skip) continue;
    Eigen::VectorXd r = f - E * x;  // with the free ones at p
    if (!free_idx.empty()) {
      Eigen::MatrixXd EF(E.rows(), static_cast<int>(free_idx.size()));
      for (int k = 0; k < EF.cols(); ++k) EF.col(k) = E.col(free_idx[k]);
      const Eigen::VectorXd dx = EF.completeOrthogonalDecomposition().solve(r);  // minimum norm
      for (int k = 0; k < EF.cols(); ++k) x(free_idx[k]) += dx(k);
    }
    if ((E * x - f).norm() > 1e-9 * (1 + f.norm())) continue;
    bool in = true;
    for (int i = 0; i < n; ++i) in = in && x(i) >= lo(i) - 1e-9 * scale && x(i) <= hi(i) + 1e-9 * scale;
    if (!in) continue;
    const double cost = (x - p).squaredNorm();
    if (cost < best) {
      best = cost;
      best_x = x;
    }
  }
  return best_x;
}

struct TieBreakCase {
  Eigen::VectorXd n2, p, lo, hi, f;
  Eigen::MatrixXd E;  // rows of the kept axes of B
};

TieBreakCase tie_break_case(const AllocatorD& alloc, const RotorGeometryD& g, const Eigen::Vector4d& u,
                            const AllocationResult<double>& r) {
  TieBreakCase c;
  const int n = g.num_rotors;
  c.n2 = r.n.array().square();
  c.p = alloc.pseudo_inverse() * u;
  c.lo.resize(n);
  c.hi.resize(n);
  for (int i = 0; i < n; ++i) {
    const bool failed = (alloc.failure_mask() >> i) & 1u;
    c.lo(i) = failed ? 0.0 : g.rotor(i).n_min * g.rotor(i).n_min;
    c.hi(i) = failed ? 0.0 : g.rotor(i).n_max * g.rotor(i).n_max;
  }
  std::vector<int> kept;
  for (int a = 0; a < 4; ++a)
    if (!((alloc.dropped_axes() >> a) & 1u)) kept.push_back(a);
  c.E.resize(static_cast<int>(kept.size()), n);
  for (int k = 0; k < c.E.rows(); ++k) c.E.row(k) = alloc.effectiveness().row(kept[k]);
  c.f = c.E * c.n2;
  return c;
}

// (1) the tie-break keeps the LP's achieved u_i; (2) its point is the minimum-distance one
// (KKT on the bounds, and equal to the dense enumeration); random saturated demands, all
// FireFly masks used in the failure tests, every geometry.
TEST(Allocator, TieBreakKeepsAchievedAndIsTheClosestPoint) {
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> uni(-1, 1);
  struct Config {
    std::string name;
    RotorGeometryD g;
    std::uint32_t mask;
  };
  std::vector<Config> configs;
  for (const auto& named : all_geometries()) configs.push_back({named.first, named.second, 0u});
  for (std::uint32_t mask : {1u, 2u, 4u, 9u, 18u}) configs.push_back({"firefly", make_firefly<double>(), mask});
  const int n_cases = test_cases(60);
  int checked = 0;
  for (const Config& cfg : configs) {
    const RotorGeometryD& g = cfg.g;
    AllocatorD ls, lp;
    AllocatorOptions<double> off;
    off.least_squares_tie_break = false;
    ASSERT_TRUE(ls.set_geometry(g).ok());
    ASSERT_TRUE(lp.set_geometry(g, off).ok());
    ls.set_failure_mask(cfg.mask);
    lp.set_failure_mask(cfg.mask);
    const double T_max = thrust_max(g);
    for (int k = 0; k < n_cases; ++k) {
      const Eigen::Vector4d u(60 * uni(rng), 60 * uni(rng), 10 * uni(rng), T_max * (0.5 + 0.5 * uni(rng)));
      const AllocationResult<double> r = ls.allocate(u);
      const AllocationResult<double> v = lp.allocate(u);
      expect_in_range(r, g, cfg.mask);
      EXPECT_EQ(r.saturated, v.saturated);
      EXPECT_EQ(r.status, v.status);
      EXPECT_FALSE(v.tie_break);
      const TieBreakCase c = tie_break_case(ls, g, u, r);
      const bool fits = ((c.p - c.lo).array() >= 0).all() && ((c.hi - c.p).array() >= 0).all();
      if (fits) {  // the fast path: B^+ u_i itself, no tie-break
        EXPECT_FALSE(r.tie_break);
        EXPECT_EQ(r.saturated, 0u);
        continue;
      }
      ASSERT_TRUE(r.tie_break) << cfg.name << " mask " << cfg.mask << " u " << u.transpose();
      ++checked;
      // (1) the same achieved u_i as the LP vertex on the kept axes (1e-9 relative)
      for (int a = 0; a < 4; ++a) {
        if ((ls.dropped_axes() >> a) & 1u) continue;
        const double sc = a == 3 ? T_max : 1.0 + std::abs(v.achieved(a));
        EXPECT_NEAR(r.achieved(a), v.achieved(a), 1e-9 * sc) << cfg.name << " axis " << a << " u " << u.transpose();
      }
      // (2a) KKT: gradient x - p = E^T lambda + mu, mu >= 0 at lo, <= 0 at hi, 0 when free
      const double scale = c.hi.maxCoeff();
      const double tol = 1e-7 * scale;
      std::vector<int> free_idx;
      for (int i = 0; i < g.num_rotors; ++i)
        if (c.n2(i) > c.lo(i) + tol && c.n2(i) < c.hi(i) - tol) free_idx.push_back(i);
      const Eigen::VectorXd grad = c.n2 - c.p;
      Eigen::VectorXd lambda = Eigen::VectorXd::Zero(c.E.rows());
      bool unique_lambda = false;  // the free columns of E have full row rank
      if (!free_idx.empty()) {
        Eigen::MatrixXd EFt(static_cast<int>(free_idx.size()), c.E.rows());
        Eigen::VectorXd gF(static_cast<int>(free_idx.size()));
        for (int k2 = 0; k2 < EFt.rows(); ++k2) {
          EFt.row(k2) = c.E.col(free_idx[k2]).transpose();
          gF(k2) = grad(free_idx[k2]);
        }
        const Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod(EFt);
        lambda = cod.solve(gF);
        Eigen::JacobiSVD<Eigen::MatrixXd> svd(EFt);
        const auto sv = svd.singularValues();
        unique_lambda = sv.size() == c.E.rows() && sv(sv.size() - 1) > 1e-3 * sv(0);
        EXPECT_LT((EFt * lambda - gF).cwiseAbs().maxCoeff(), 1e-6 * scale) << cfg.name << " u " << u.transpose();
      }
      // (2b) the dense reference: the same point (the minimum is unique)
      const Eigen::VectorXd ref = reference_tie_break(c.E, c.f, c.p, c.lo, c.hi);
      ASSERT_TRUE(ref.allFinite());
      EXPECT_LT((c.n2 - ref).cwiseAbs().maxCoeff(), 1e-6 * scale)
          << cfg.name << " mask " << cfg.mask << " u " << u.transpose() << "\n n2 " << c.n2.transpose()
          << "\n ref " << ref.transpose();
      EXPECT_LE((c.n2 - c.p).squaredNorm(), (ref - c.p).squaredNorm() * (1 + 1e-9) + 1e-9 * scale * scale);
      // the multiplier signs where the reference has them (on the bounds, not degenerate)
      const Eigen::VectorXd mu = grad - c.E.transpose() * lambda;
      if (unique_lambda)
        for (int i = 0; i < g.num_rotors; ++i) {
          if (!(c.hi(i) > c.lo(i))) continue;
          if (c.n2(i) <= c.lo(i) + tol) {
            EXPECT_GE(mu(i), -1e-6 * scale) << cfg.name << " rotor " << i;
          }
          if (c.n2(i) >= c.hi(i) - tol) {
            EXPECT_LE(mu(i), 1e-6 * scale) << cfg.name << " rotor " << i;
          }
        }
    }
  }
  EXPECT_GT(checked, 100);
}

// (3) continuity: a roll sweep through the saturation region in 1000 steps, and hover with
// rotor 1 failed under small perturbations: the speeds move by O(step), while the LP vertex
// jumps.
TEST(Allocator, TieBreakIsContinuousInTheDemand) {
  const RotorGeometryD g = make_firefly<double>();
  const double T_max = thrust_max(g);
  AllocatorD ls, lp;
  // all four axes kept after the failure (hover margin check off), so that the failed
  // hover below needs the slow path; by default yaw is dropped there
  // (allocator_hover_margin_test.cpp)
  AllocatorOptions<double> on, off;
  on.min_hover_margin = 0;
  off.min_hover_margin = 0;
  off.least_squares_tie_break = false;
  ASSERT_TRUE(ls.set_geometry(g, on).ok());
  ASSERT_TRUE(lp.set_geometry(g, off).ok());
  auto sweep = [&](const char* name, auto demand, int steps, double* max_dn2_ls, double* max_dn2_lp,
                   double* max_dn_ls, double* max_dn_lp, int* saturated) {
    Eigen::VectorXd prev_ls, prev_lp;
    *max_dn2_ls = *max_dn2_lp = *max_dn_ls = *max_dn_lp = 0;
    *saturated = 0;
    for (int k = 0; k <= steps; ++k) {
      const Eigen::Vector4d u = demand(k);
      const AllocationResult<double> r = ls.allocate(u), v = lp.allocate(u);
      expect_in_range(r, g, ls.failure_mask());
      *saturated += r.tie_break;  // the slow path ran and the tie-break converged
      if (r.saturated) {
        EXPECT_TRUE(r.tie_break) << name << " step " << k;
      }
      const Eigen::VectorXd a = r.n, b = v.n;
      if (k > 0) {
        *max_dn2_ls = std::max(*max_dn2_ls, (a.array().square() - prev_ls.array().square()).abs().maxCoeff());
        *max_dn2_lp = std::max(*max_dn2_lp, (b.array().square() - prev_lp.array().square()).abs().maxCoeff());
        *max_dn_ls = std::max(*max_dn_ls, (a - prev_ls).cwiseAbs().maxCoeff());
        *max_dn_lp = std::max(*max_dn_lp, (b - prev_lp).cwiseAbs().maxCoeff());
      }
      prev_ls = a;
      prev_lp = b;
    }
  };
  double dn2_ls, dn2_lp, dn_ls, dn_lp;
  int sat;
  // roll 0 -> 80 rad/s^2 at 0.8 T_max with some yaw: 0.08 rad/s^2 per step
  const int steps = 1000;
  sweep(
      "roll", [&](int k) { return Eigen::Vector4d(80.0 * k / steps, 0, 2.0, 0.8 * T_max); }, steps, &dn2_ls, &dn2_lp,
      &dn_ls, &dn_lp, &sat);
  std::printf("roll sweep (%d of %d saturated): max |dn| per step %.3f rad/s (LP vertex %.3f), max |dn^2| %.1f (LP %.1f)\n",
              sat, steps + 1, dn_ls, dn_lp, dn2_ls, dn2_lp);
  EXPECT_GT(sat, 300);
  // n^2 is Lipschitz in u: |d n^2| per step below 2x the largest |B^+| gain times the step
  const double gain = (ls.pseudo_inverse().cwiseAbs() * Eigen::Vector4d(0.08, 0, 0, 0)).maxCoeff();
  EXPECT_LT(dn2_ls, 20 * gain) << "gain " << gain;
  // |dn| <= sqrt(|dn^2|): near n = 0 the square root is steeper than the step, never a jump
  EXPECT_LT(dn_ls, 30.0);
  // rotor 1 failed, roll 0 -> 20 rad/s^2 at hover: 0.02 rad/s^2 per step. Positive roll
  // needs rotor 4 below n = 0 in B^+ u_i, so the whole sweep is on the slow path (negative
  // roll fits: the fast path; the crossing is in allocator_hover_margin_test.cpp)
  ASSERT_TRUE(usable(ls.set_failure_mask(1u).status));
  ASSERT_TRUE(usable(lp.set_failure_mask(1u).status));
  sweep(
      "failed roll", [&](int k) { return Eigen::Vector4d(20.0 * k / steps, 0, 0, kGravity); }, steps,
      &dn2_ls, &dn2_lp, &dn_ls, &dn_lp, &sat);
  std::printf("rotor 1 failed, roll sweep at hover (%d of %d on the slow path): max |dn| %.3f rad/s (LP vertex %.3f), max |dn^2| %.1f (LP %.1f)\n",
              sat, steps + 1, dn_ls, dn_lp, dn2_ls, dn2_lp);
  EXPECT_GT(sat, 900);
  const double gain1 = (ls.pseudo_inverse().cwiseAbs() * Eigen::Vector4d(0.02, 0, 0, 0)).maxCoeff();
  EXPECT_LT(dn2_ls, 20 * gain1) << "gain " << gain1;
  EXPECT_LT(dn_ls, 15.0);  // rotor 4 leaving n = 0: |dn| = sqrt(|dn^2|) there
  // rotor 1 failed, hover with small perturbations (1e-3 rad/s^2, 1e-3 m/s^2 per step), in
  // the direction that needs rotor 4 below n = 0 (slow path; the other one fits)
  sweep(
      "failed", [&](int k) {
        const double s = -1e-3 * k;
        return Eigen::Vector4d(0.3 * s, -0.2 * s, 0.1 * s, kGravity + 0.5 * s);
      },
      steps, &dn2_ls, &dn2_lp, &dn_ls, &dn_lp, &sat);
  std::printf("rotor 1 failed, perturbed hover (%d of %d on the slow path): max |dn| %.3f rad/s (LP vertex %.3f), max |dn^2| %.1f (LP %.1f)\n",
              sat, steps + 1, dn_ls, dn_lp, dn2_ls, dn2_lp);
  EXPECT_GT(sat, 900);
  EXPECT_LT(dn2_ls, 100.0);
  EXPECT_LT(dn_ls, 5.0);
}

// (4) FireFly hover with rotor 1 failed: the LP vertex is [0, 838, 419, 0, 838, 419]; the
// tie-break gives the speeds closest to the pseudo-inverse ones, as even as the
// constraints allow.
TEST(Allocator, TieBreakFireflyHoverRotorOneFailed) {
  const RotorGeometryD g = make_firefly<double>();
  AllocatorD ls, lp;
  // all four axes kept (hover margin check off): the case the tie-break was built for;
  // by default yaw is dropped here (allocator_hover_margin_test.cpp)
  AllocatorOptions<double> on, off;
  on.min_hover_margin = 0;
  off.min_hover_margin = 0;
  off.least_squares_tie_break = false;
  ASSERT_TRUE(ls.set_geometry(g, on).ok());
  ASSERT_TRUE(lp.set_geometry(g, off).ok());
  ls.set_failure_mask(1u);
  lp.set_failure_mask(1u);
  const AllocationResult<double> r = ls.allocate(hover()), v = lp.allocate(hover());
  std::printf("hover, rotor 1 failed: tie-break n = [%.1f %.1f %.1f %.1f %.1f %.1f] rad/s, LP vertex [%.1f %.1f %.1f %.1f %.1f %.1f]\n",
              r.n(0), r.n(1), r.n(2), r.n(3), r.n(4), r.n(5), v.n(0), v.n(1), v.n(2), v.n(3), v.n(4), v.n(5));
  expect_in_range(r, g, 1u);
  ASSERT_TRUE(r.tie_break);  // B^+ u_i does not fit (rotor 4 would need n^2 < 0)
  EXPECT_LT((r.achieved - v.achieved).cwiseAbs().maxCoeff(), 1e-9 * kGravity);
  EXPECT_NEAR(r.achieved(3), kGravity, 1e-9);
  const TieBreakCase c = tie_break_case(ls, g, hover(), r);
  const Eigen::VectorXd ref = reference_tie_break(c.E, c.f, c.p, c.lo, c.hi);
  EXPECT_LT((c.n2 - ref).cwiseAbs().maxCoeff(), 1e-6 * c.hi.maxCoeff());
  // more even than the vertex: a lower largest speed and a smaller spread
  double max_ls = 0, max_lp = 0;
  for (int i = 1; i < 6; ++i) {
    max_ls = std::max(max_ls, r.n(i));
    max_lp = std::max(max_lp, v.n(i));
  }
  EXPECT_LT(max_ls, max_lp);
  EXPECT_LT(max_ls, 838.0 * (1 - 1e-3));  // off the limit
}

}  // namespace
}  // namespace flatrate
