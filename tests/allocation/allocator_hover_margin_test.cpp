// The allocator gives up yaw by itself when holding zero yaw moment at hover leaves the
// rotors without a margin for roll and pitch (AllocatorOptions::min_hover_margin,
// docs/allocation.md). FireFly (PNPNPN) minus any one rotor: zero yaw moment at hover needs
// the opposite rotor at n = 0 (Michieletto, Ryll, Franchi, ICRA 2017), so yaw is dropped.
// The speeds are checked against the wrench computed here from the geometry (rotor
// positions, axes, spins, k_n, k_m, inertia, mass), not against `achieved`.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "flatrate/allocation/allocator.hpp"
#include "flatrate/urdf.hpp"
#include "geometries.hpp"

namespace flatrate {
namespace {

// [w_dot; T] of the speeds n: tau = sum p_i x (k_n n_i^2 a_i) - s_i k_m k_n n_i^2 a_i,
// w_dot = J^-1 tau, T = sum k_n n_i^2 a_i.z / m (docs/allocation.md, eq 15 written out).
Eigen::Vector4d wrench_of_speeds(const RotorGeometryD& g, const Eigen::VectorXd& n) {
  Eigen::Vector3d tau = Eigen::Vector3d::Zero();
  double fz = 0;
  for (int i = 0; i < g.num_rotors; ++i) {
    const RotorD& r = g.rotor(i);
    const Eigen::Vector3d F = r.k_n * n(i) * n(i) * r.axis_B;
    tau += r.p_B.cross(F) - r.spin * r.k_m * F;
    fz += F.z();
  }
  Eigen::Vector4d u;
  u.head<3>() = g.inertia.inverse() * tau;
  u(3) = fz / g.mass;
  return u;
}

// The same map as a matrix (columns: per n_i^2), built from wrench_of_speeds.
Eigen::MatrixXd effectiveness_of(const RotorGeometryD& g) {
  Eigen::MatrixXd B(4, g.num_rotors);
  for (int i = 0; i < g.num_rotors; ++i) {
    Eigen::VectorXd n = Eigen::VectorXd::Zero(g.num_rotors);
    n(i) = 1.0;
    B.col(i) = wrench_of_speeds(g, n);
  }
  return B;
}

std::vector<std::pair<std::string, RotorGeometryD>> fireflies() {
  std::vector<std::pair<std::string, RotorGeometryD>> list = {{"make_firefly", make_firefly<double>()}};
  RotorGeometryD g;
  if (load_urdf_geometry(std::string(FLATRATE_MODELS_DIR) + "/firefly.urdf", &g).ok()) list.emplace_back("firefly.urdf", g);
  return list;
}

const Eigen::Vector4d kHover(0, 0, 0, kGravity);

// FireFly minus each single rotor: yaw dropped (reported in the status, the result and
// dropped_axes()), hover with every live rotor strictly inside its limits, roll/pitch
// demands of a few rad/s^2 produced exactly (independent wrench), and the speeds are the
// minimum-norm least-squares solution of the roll, pitch and thrust rows (independent:
// Eigen's complete orthogonal decomposition of the in-test matrix). Only the interface
// that existed before the hover margin is used: this test fails on the old allocator.
TEST(Allocator, FireflyMinusAnyRotorDropsYawAndKeepsRollPitchAuthority) {
  for (const auto& named : fireflies()) {
    const RotorGeometryD& g = named.second;
    const Eigen::MatrixXd B = effectiveness_of(g);
    for (int k = 0; k < 6; ++k) {
      const std::uint32_t mask = 1u << k;
      SCOPED_TRACE(named.first + " rotor " + std::to_string(k + 1) + " failed");
      AllocatorD alloc;
      ASSERT_TRUE(alloc.set_geometry(g).ok());
      const Error e = alloc.set_failure_mask(mask);
      EXPECT_EQ(e.status, Status::kLimited);
      EXPECT_NE(std::string(e.message.c_str()).find("yaw"), std::string::npos) << e.message.c_str();
      EXPECT_EQ(alloc.dropped_axes(), static_cast<std::uint32_t>(kAxisYaw));
      // the independent least-squares reference: live columns of rows roll, pitch, thrust
      Eigen::MatrixXd B3(3, 5);
      for (int i = 0, c = 0; i < 6; ++i) {
        if (i == k) continue;
        B3.col(c++) = Eigen::Vector3d(B(0, i), B(1, i), B(3, i));
      }
      const Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod(B3);
      const Eigen::Vector2d demands[] = {{0, 0}, {3, 0}, {0, -3}, {2, 2}, {-3, 1.5}, {-2.5, -2.5}};
      for (const Eigen::Vector2d& rp : demands) {
        // a yaw demand too: it has no authority and must not disturb the other axes
        const Eigen::Vector4d u(rp(0), rp(1), 1.0, kGravity);
        const AllocationResult<double> r = alloc.allocate(u);
        EXPECT_EQ(r.status, Status::kLimited);
        EXPECT_EQ(r.dropped, static_cast<std::uint32_t>(kAxisYaw));
        EXPECT_EQ(r.saturated, 0u) << rp.transpose();
        ASSERT_EQ(r.n.size(), 6);
        EXPECT_EQ(r.n(k), 0.0);
        // every live rotor strictly inside its limits (by 10 % of its n^2 range)
        for (int i = 0; i < 6; ++i) {
          if (i == k) continue;
          const double lo = g.rotor(i).n_min * g.rotor(i).n_min, hi = g.rotor(i).n_max * g.rotor(i).n_max;
          const double x = (r.n(i) * r.n(i) - lo) / (hi - lo);
          EXPECT_GT(x, 0.1) << "rotor " << i + 1 << " u " << u.transpose();
          EXPECT_LT(x, 0.9) << "rotor " << i + 1 << " u " << u.transpose();
        }
        // roll, pitch, thrust exactly, from the wrench of the speeds
        const Eigen::VectorXd n = r.n;
        const Eigen::Vector4d w = wrench_of_speeds(g, n);
        EXPECT_NEAR(w(0), rp(0), 1e-9 * (1 + rp.norm())) << u.transpose();
        EXPECT_NEAR(w(1), rp(1), 1e-9 * (1 + rp.norm())) << u.transpose();
        EXPECT_NEAR(w(3), kGravity, 1e-9 * kGravity) << u.transpose();
        // = the minimum-norm least-squares solution of those three rows
        const Eigen::VectorXd ref = cod.solve(Eigen::Vector3d(rp(0), rp(1), kGravity));
        for (int i = 0, c = 0; i < 6; ++i) {
          if (i == k) continue;
          EXPECT_NEAR(n(i) * n(i), ref(c), 1e-9 * ref.cwiseAbs().maxCoeff()) << "rotor " << i + 1;
          ++c;
        }
      }
    }
  }
}

// The margins themselves. Intact FireFly, quadrotor X and + (identical rotors in the plane,
// symmetric): the best hover is the uniform one (by symmetry and convexity), so the margin
// is min(f, 1 - f), f = (n_h^2 - n_min^2) / (n_max^2 - n_min^2), n_h^2 = g m / (N k_n).
// FireFly minus one rotor: 0 with zero yaw moment (the opposite rotor must stop).
TEST(Allocator, HoverMarginClosedForms) {
  const std::pair<std::string, RotorGeometryD> planar[] = {{"firefly", make_firefly<double>()},
                                                           {"quad_x", test_geometries::quad_x()},
                                                           {"quad_plus", test_geometries::quad_plus()}};
  for (const auto& named : planar) {
    const RotorGeometryD& g = named.second;
    AllocatorD alloc;
    ASSERT_TRUE(alloc.set_geometry(g).ok()) << named.first;
    const RotorD& r = g.rotor(0);
    const double nh2 = kGravity * g.mass / (g.num_rotors * r.k_n);
    const double f = (nh2 - r.n_min * r.n_min) / (r.n_max * r.n_max - r.n_min * r.n_min);
    EXPECT_NEAR(alloc.hover_margin(), std::min(f, 1 - f), 1e-9) << named.first;
    EXPECT_NEAR(alloc.hover_margin_zero_yaw(), std::min(f, 1 - f), 1e-9) << named.first;
    EXPECT_EQ(alloc.dropped_axes(), 0u) << named.first;
    EXPECT_FALSE(alloc.yaw_dropped_for_hover());
    // the hover thrust option: at 95 % of the maximum thrust the margin is 0.05 < 0.1 with
    // and without yaw (symmetric): giving up yaw buys nothing, so yaw is kept
    AllocatorOptions<double> heavy;
    const double T_max = g.num_rotors * r.k_n * r.n_max * r.n_max / g.mass;
    const double T_min = g.num_rotors * r.k_n * r.n_min * r.n_min / g.mass;
    heavy.hover_thrust = T_min + 0.95 * (T_max - T_min);
    ASSERT_TRUE(alloc.set_geometry(g, heavy).ok()) << named.first;
    EXPECT_NEAR(alloc.hover_margin(), 0.05, 1e-9) << named.first;
    EXPECT_EQ(alloc.dropped_axes(), 0u) << named.first;
    // beyond the maximum thrust: hover infeasible with or without yaw, nothing dropped, and
    // the configuration says so (kInfeasible, kept: allocate() does its best and says it too)
    heavy.hover_thrust = 1.1 * T_max;  // the uniform hover is 0.1 T_max / (T_max - T_min) beyond
    const Error e = alloc.set_geometry(g, heavy);
    EXPECT_EQ(e.status, Status::kInfeasible) << named.first;
    EXPECT_NE(std::string(e.message.c_str()).find("cannot hover"), std::string::npos) << e.message.c_str();
    EXPECT_NEAR(alloc.hover_margin(), -0.1 * T_max / (T_max - T_min), 1e-9) << named.first;
    EXPECT_LT(alloc.hover_margin(), 0.0);
    EXPECT_EQ(alloc.dropped_axes(), 0u) << named.first;
    const AllocationResult<double> all_out = alloc.allocate(Eigen::Vector4d(0, 0, 0, heavy.hover_thrust));
    EXPECT_EQ(all_out.status, Status::kInfeasible) << named.first;
    for (int i = 0; i < g.num_rotors; ++i) EXPECT_NEAR(all_out.n(i), g.rotor(i).n_max, 1e-6) << named.first;
  }
  AllocatorD alloc;
  ASSERT_TRUE(alloc.set_geometry(make_firefly<double>()).ok());
  for (int k = 0; k < 6; ++k) {
    ASSERT_EQ(alloc.set_failure_mask(1u << k).status, Status::kLimited);
    EXPECT_NEAR(alloc.hover_margin_zero_yaw(), 0.0, 1e-9) << k;
    EXPECT_GT(alloc.hover_margin(), 0.25) << k;
    EXPECT_TRUE(alloc.yaw_dropped_for_hover());
    EXPECT_EQ(alloc.configuration_status().status, Status::kLimited);
  }
  ASSERT_EQ(alloc.set_failure_mask(0).status, Status::kOk);  // repaired: yaw back
  EXPECT_EQ(alloc.dropped_axes(), 0u);
  EXPECT_FALSE(alloc.yaw_dropped_for_hover());
  EXPECT_TRUE(alloc.configuration_status().ok());
}

// Every intact vehicle (built in and shipped URDF) keeps yaw and its hover is exact,
// yaw demand included; the quadrotors minus one rotor drop yaw for rank, as before, and cannot
// hover: zero roll and pitch moment needs the rotor opposite the failed one below its idle
// speed n_min (the closed form: T_opposite = 0, so its margin is -n_min^2 / (n_max^2 - n_min^2)).
TEST(Allocator, IntactVehiclesKeepYaw) {
  std::vector<std::pair<std::string, RotorGeometryD>> list = test_geometries::built_in();
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(FLATRATE_MODELS_DIR, ec)) {
    if (entry.path().extension() != ".urdf") continue;
    RotorGeometryD g;
    if (load_urdf_geometry(entry.path().string(), &g).ok()) list.emplace_back(entry.path().filename().string(), g);
  }
  EXPECT_GE(list.size(), 4u);
  for (const auto& named : list) {
    const RotorGeometryD& g = named.second;
    AllocatorD alloc;
    const Error e = alloc.set_geometry(g);
    ASSERT_TRUE(e.ok()) << named.first << ": " << e.message.c_str();
    EXPECT_EQ(alloc.dropped_axes(), 0u) << named.first;
    EXPECT_GE(alloc.hover_margin(), 0.25) << named.first;
    const Eigen::Vector4d u(1.0, -1.0, 0.5, kGravity);
    const AllocationResult<double> r = alloc.allocate(u);
    ASSERT_EQ(r.status, Status::kOk) << named.first;
    const Eigen::VectorXd n = r.n;
    const Eigen::Vector4d w = wrench_of_speeds(g, n);
    EXPECT_LT((w - u).cwiseAbs().maxCoeff(), 1e-9 * u.norm()) << named.first;
  }
  AllocatorD quad;
  ASSERT_TRUE(quad.set_geometry(test_geometries::quad_x()).ok());
  const RotorGeometryD quad_g = test_geometries::quad_x();
  const Rotor<double>& r0 = quad_g.rotor(0);
  const double idle = r0.n_min * r0.n_min / (r0.n_max * r0.n_max - r0.n_min * r0.n_min);
  for (int k = 0; k < 4; ++k) {
    EXPECT_EQ(quad.set_failure_mask(1u << k).status, r0.n_min > 0 ? Status::kInfeasible : Status::kLimited);
    EXPECT_NEAR(quad.hover_margin(), -idle, 1e-9) << k;
    EXPECT_EQ(quad.dropped_axes(), static_cast<std::uint32_t>(kAxisYaw));
    EXPECT_FALSE(quad.yaw_dropped_for_hover());  // rank: three rotors cannot hold yaw at all
  }
}

// A vehicle that cannot hover after a failure is infeasible (issue 27, N2), not "limited":
// the FireFly without rotors 1 and 2 has at most 7.85 m/s^2 of thrust with zero moments
// (rotors 3 and 6 flat out: the closed form 2 k_n n_max^2 / m), and without rotors 1-3 no zero
// roll/pitch moment at hover thrust at all. The mask is in use all the same and allocate()
// does its best, saying kInfeasible. A pair of opposite rotors (1 and 4) leaves a hover.
TEST(Allocator, FailureThatCannotHoverIsInfeasible) {
  const RotorGeometryD g = make_firefly<double>();
  AllocatorD alloc;
  ASSERT_TRUE(alloc.set_geometry(g).ok());
  const Error two = alloc.set_failure_mask(0x3u);
  EXPECT_EQ(two.status, Status::kInfeasible);
  EXPECT_NE(std::string(two.message.c_str()).find("cannot hover"), std::string::npos) << two.message.c_str();
  EXPECT_EQ(alloc.configuration_status().status, Status::kInfeasible);
  EXPECT_EQ(alloc.failure_mask(), 0x3u);
  EXPECT_LT(alloc.hover_margin(), 0.0);
  const AllocationResult<double> r = alloc.allocate(Eigen::Vector4d(0, 0, 0, kGravity));
  EXPECT_EQ(r.status, Status::kInfeasible);
  const double T_best = 2 * g.rotor(2).k_n * g.rotor(2).n_max * g.rotor(2).n_max / g.mass;
  EXPECT_NEAR(r.achieved(3), T_best, 1e-6 * T_best);  // as much thrust as zero moments allow
  EXPECT_LT(r.achieved(3), kGravity);
  const Error three = alloc.set_failure_mask(0x7u);
  EXPECT_EQ(three.status, Status::kInfeasible);
  EXPECT_EQ(alloc.allocate(Eigen::Vector4d(0, 0, 0, kGravity)).status, Status::kInfeasible);
  const Error pair = alloc.set_failure_mask(0x9u);
  EXPECT_EQ(pair.status, Status::kLimited) << pair.message.c_str();
  const AllocationResult<double> p = alloc.allocate(Eigen::Vector4d(0, 0, 0, kGravity));
  EXPECT_EQ(p.status, Status::kLimited);
  EXPECT_NEAR(p.achieved(3), kGravity, 1e-9);
  EXPECT_EQ(alloc.set_failure_mask(0).status, Status::kOk);
}

// min_hover_margin <= 0 switches the check off: the FireFly minus rotor 1 then keeps all
// four axes (the behaviour before the check), and its hover allocation has the opposite
// rotor 4 at n = 0 -- why the check exists. Bad options are rejected.
TEST(Allocator, HoverMarginCheckOffAndBadOptions) {
  const RotorGeometryD g = make_firefly<double>();
  AllocatorOptions<double> off;
  off.min_hover_margin = 0;
  AllocatorD alloc;
  ASSERT_TRUE(alloc.set_geometry(g, off).ok());
  EXPECT_EQ(alloc.set_failure_mask(1u).status, Status::kOk);
  EXPECT_EQ(alloc.dropped_axes(), 0u);
  const AllocationResult<double> h = alloc.allocate(kHover);
  EXPECT_LT(h.n(3), 1e-3);  // n^2 = 0 to round-off
  const Eigen::VectorXd n = h.n;
  EXPECT_LT((wrench_of_speeds(g, n) - kHover).cwiseAbs().maxCoeff(), 1e-9 * kGravity);
  for (double bad : {0.5, 0.7, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    AllocatorOptions<double> o;
    o.min_hover_margin = bad;
    EXPECT_EQ(alloc.set_geometry(g, o).status, Status::kInvalidArgument) << bad;
  }
  for (double bad : {0.0, -9.81, std::numeric_limits<double>::quiet_NaN()}) {
    AllocatorOptions<double> o;
    o.hover_thrust = bad;
    EXPECT_EQ(alloc.set_geometry(g, o).status, Status::kInvalidArgument) << bad;
  }
  // a threshold above the best the failed vehicle can do without yaw: keep all four
  AllocatorOptions<double> strict;
  strict.min_hover_margin = 0.45;
  ASSERT_TRUE(alloc.set_geometry(g, strict).ok());
  alloc.set_failure_mask(1u);
  EXPECT_TRUE(alloc.dropped_axes() & kAxisYaw);  // 0.30 > 0: still buys margin
}

// Four axes kept after a failure (check off): a roll sweep through the edge of the fast
// path (B^+ u_i fits for negative roll, not for positive: rotor 4 would go below n = 0) is
// continuous across it, the tie-break meeting the pseudo-inverse solution there.
TEST(Allocator, FastToSlowPathCrossingIsContinuous) {
  const RotorGeometryD g = make_firefly<double>();
  AllocatorOptions<double> off;
  off.min_hover_margin = 0;
  AllocatorD alloc;
  ASSERT_TRUE(alloc.set_geometry(g, off).ok());
  ASSERT_EQ(alloc.set_failure_mask(1u).status, Status::kOk);
  int fast = 0, slow = 0;
  double max_dn2 = 0;
  Eigen::VectorXd prev;
  const double step = 0.02;
  for (int k = 0; k <= 1000; ++k) {
    const Eigen::Vector4d u(-10.0 + step * k, 0, 0, kGravity);
    const AllocationResult<double> r = alloc.allocate(u);
    (r.tie_break ? slow : fast) += 1;
    const Eigen::VectorXd n = r.n;
    // roll, pitch, thrust exact (yaw gives for positive roll: zero yaw is infeasible there)
    const Eigen::Vector4d w = wrench_of_speeds(g, n);
    EXPECT_NEAR(w(0), u(0), 1e-8 * (1 + u.norm())) << u.transpose();
    EXPECT_NEAR(w(1), u(1), 1e-8 * (1 + u.norm())) << u.transpose();
    EXPECT_NEAR(w(3), u(3), 1e-8 * (1 + u.norm())) << u.transpose();
    if (!r.tie_break) {
      EXPECT_NEAR(w(2), 0.0, 1e-8) << u.transpose();
    }
    if (k > 0) max_dn2 = std::max(max_dn2, (n.array().square() - prev.array().square()).abs().maxCoeff());
    prev = n;
  }
  EXPECT_GT(fast, 400);
  EXPECT_GT(slow, 400);
  const double gain = (alloc.pseudo_inverse().cwiseAbs() * Eigen::Vector4d(step, 0, 0, 0)).maxCoeff();
  EXPECT_LT(max_dn2, 20 * gain) << "gain " << gain;
}

// Estimated lumped parameters (eq 18) re-run the check; float and the fixed-size allocator
// decide the same as double and give the same speeds.
TEST(Allocator, HoverMarginLumpedFloatFixedSize) {
  const RotorGeometryD g = make_firefly<double>();
  AllocatorD d;
  AllocatorF f;
  Allocator<double, 6> d6;
  ASSERT_TRUE(d.set_geometry(g).ok());
  ASSERT_TRUE(f.set_geometry(g.cast<float>()).ok());
  ASSERT_TRUE(d6.set_geometry(g).ok());
  for (int k = 0; k < 6; ++k) {
    d.set_failure_mask(1u << k);
    f.set_failure_mask(1u << k);
    d6.set_failure_mask(1u << k);
    EXPECT_EQ(f.dropped_axes(), static_cast<std::uint32_t>(kAxisYaw)) << k;
    EXPECT_EQ(d6.dropped_axes(), static_cast<std::uint32_t>(kAxisYaw)) << k;
    EXPECT_NEAR(f.hover_margin(), d.hover_margin(), 1e-5) << k;
    const Eigen::Vector4d u(2, -1, 0, kGravity);
    const AllocationResult<double> rd = d.allocate(u);
    const AllocationResult<float> rf = f.allocate(u.cast<float>());
    const AllocationResult<double, 6> r6 = d6.allocate(u);
    EXPECT_LT((rd.n - r6.n).cwiseAbs().maxCoeff(), 1e-9) << k;
    EXPECT_LT((rd.n - rf.n.cast<double>()).cwiseAbs().maxCoeff(), 1e-3 * 838) << k;
    EXPECT_EQ(rf.status, Status::kLimited);
  }
  const Eigen::Vector4d k = lumped_parameters(g).cwiseProduct(Eigen::Vector4d(1.1, 0.9, 1.2, 1.05));
  ASSERT_EQ(d.set_failure_mask(1u).status, Status::kLimited);
  ASSERT_EQ(d.set_lumped_parameters(k).status, Status::kLimited);
  EXPECT_EQ(d.dropped_axes(), static_cast<std::uint32_t>(kAxisYaw));
  EXPECT_NEAR(d.hover_margin_zero_yaw(), 0.0, 1e-9);  // still needs rotor 4 stopped
  ASSERT_EQ(d.set_failure_mask(0u).status, Status::kOk);
  EXPECT_EQ(d.dropped_axes(), 0u);
}

}  // namespace
}  // namespace flatrate
