// The vehicle model (allocation/vehicle_model.hpp): each derived quantity against a closed form
// or a property computed here from the rotors, and bad input refused with nothing changed.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "flatrate/allocation/vehicle_model.hpp"
#include "geometries.hpp"

namespace flatrate {
namespace {

TEST(VehicleModel, ThrustLimitAndHoverSpeedsFromTheRotors) {
  for (const auto& named : test_geometries::built_in()) {
    const RotorGeometryD& g = named.second;
    VehicleModelD m;
    ASSERT_TRUE(usable(m.build(g).status)) << named.first;
    double t_max = 0;
    for (int i = 0; i < g.num_rotors; ++i) t_max += g.rotor(i).k_n * g.rotor(i).n_max * g.rotor(i).n_max;
    EXPECT_NEAR(m.thrust_max(), t_max / g.mass, 1e-12 * t_max / g.mass) << named.first;
    if (m.hover_status() != Status::kOk) continue;  // a vehicle that cannot hover level
    // The wrench of the hover speeds, from the rotors directly (not the allocator's matrices).
    Eigen::Vector3d F = Eigen::Vector3d::Zero(), tau = Eigen::Vector3d::Zero();
    for (int i = 0; i < g.num_rotors; ++i) {
      const RotorD& r = g.rotor(i);
      const double n = m.hover_speeds()(i);
      EXPECT_GE(n, r.n_min - 1e-9);
      EXPECT_LE(n, r.n_max + 1e-9);
      const Eigen::Vector3d f = r.k_n * n * n * r.axis_B;
      F += f;
      tau += r.p_B.cross(f) - r.spin * r.k_m * f;
    }
    EXPECT_NEAR(F.z() / g.mass, kGravity, 1e-9) << named.first;
    EXPECT_LT(tau.norm(), 1e-9) << named.first;
  }
}

TEST(VehicleModel, RateBoundFollowsTheAuthorityAndTheBrakingAngle) {
  VehicleModelD m;
  ASSERT_TRUE(m.build(make_firefly<double>()).ok());
  const double alpha = m.roll_pitch_authority();
  EXPECT_GT(alpha, 40.0);  // the FireFly: ~48 rad/s^2 (pitch)
  EXPECT_LT(alpha, 60.0);
  EXPECT_GT(m.yaw_authority(), 0.0);
  // The default rule: braking one rate-loop time constant (1 / 20 s) late, the vehicle stops
  // within 0.25 rad: w tau + w^2 / (2 alpha) = 0.25 (the defining equation, not the root's form).
  const double w = m.rate_max_xy();
  EXPECT_NEAR(w * 0.05 + w * w / (2 * alpha), 0.25, 1e-12);
  EXPECT_LT(w, std::sqrt(2 * alpha * 0.25));  // a delay lowers the bound
  EXPECT_GT(w, 2.5);                          // the FireFly: about 3.0 rad/s
  VehicleModelOptions<double> o;
  o.rate_brake_delay = 0;  // no delay: w^2 = 2 alpha angle
  ASSERT_TRUE(m.set_options(o).ok());
  EXPECT_NEAR(m.rate_max_xy(), std::sqrt(2 * alpha * 0.25), 1e-12);
  o.rate_brake_delay = 0.2;
  o.rate_brake_angle = 1.0;
  ASSERT_TRUE(m.set_options(o).ok());
  EXPECT_NEAR(m.rate_max_xy() * 0.2 + m.rate_max_xy() * m.rate_max_xy() / (2 * alpha), 1.0, 1e-12);
  EXPECT_NEAR(m.rate_bound(alpha / 4) * 0.2 + m.rate_bound(alpha / 4) * m.rate_bound(alpha / 4) / (alpha / 2), 1.0,
              1e-12);  // the same rule at another authority (after a rotor failure)
  o.rate_brake_delay = 0;
  o.rate_brake_angle = 2.0;  // sqrt(2 * 48 * 2) > 10: the cap
  ASSERT_TRUE(m.set_options(o).ok());
  EXPECT_EQ(m.rate_max_xy(), 10.0);
  // Lumped parameters: B = diag(k) A, so the authority scales with k (the same vehicle, k x 4).
  const Eigen::Vector4d k = lumped_parameters(make_firefly<double>());
  ASSERT_TRUE(m.set_lumped_parameters(k).ok());
  const double a1 = m.roll_pitch_authority();
  ASSERT_TRUE(m.set_lumped_parameters(4 * k).ok());
  EXPECT_NEAR(m.roll_pitch_authority(), 4 * a1, 1e-9 * a1);
  EXPECT_NEAR(a1, alpha, 0.05 * alpha);  // diag(k) A against the exact inertia: close
}

TEST(VehicleModel, BadInputIsRefusedAndNothingChanges) {
  VehicleModelD m;
  EXPECT_EQ(m.set_options(VehicleModelOptions<double>()).status, Status::kNotAvailable);
  RotorGeometryD g = make_firefly<double>();
  g.mass = -1;
  EXPECT_EQ(m.build(g).status, Status::kInvalidArgument);
  EXPECT_FALSE(m.built());
  ASSERT_TRUE(m.build(make_firefly<double>()).ok());
  const double w = m.rate_max_xy();
  VehicleModelOptions<double> o;
  o.lumped_k = Eigen::Vector4d(1, 0, 1, 1);  // neither all zero nor all positive
  EXPECT_EQ(m.set_options(o).status, Status::kInvalidArgument);
  o = VehicleModelOptions<double>();
  o.rate_brake_angle = 3;
  EXPECT_EQ(m.set_options(o).status, Status::kInvalidArgument);
  for (double delay : {-1e-3, 1.5, std::nan("")}) {
    o = VehicleModelOptions<double>();
    o.rate_brake_delay = delay;
    const Error e = m.set_options(o);
    EXPECT_EQ(e.status, Status::kInvalidArgument) << delay;
    EXPECT_NE(std::string(e.message.c_str()).find("rate_brake_delay"), std::string::npos) << e.message.c_str();
  }
  o = VehicleModelOptions<double>();
  o.allocation.max_condition = 0.5;
  EXPECT_EQ(m.build(make_firefly<double>(), o).status, Status::kInvalidArgument);
  EXPECT_EQ(m.rate_max_xy(), w);
  VehicleModel<double, 4> four;
  EXPECT_EQ(four.build(make_firefly<double>()).status, Status::kInvalidArgument);
  VehicleModelF f;  // float builds and agrees
  ASSERT_TRUE(f.build(make_firefly<float>()).ok());
  EXPECT_NEAR(f.rate_max_xy(), w, 1e-4 * w);
}

// A vehicle heavier than its rotors lift is still built (the plant flies it and falls), with
// hover_status() kInfeasible and every rotor flat out in hover_speeds(): the closed form for
// the FireFly at three times its mass (6 k_n n_max^2 / m = 0.79 g).
TEST(VehicleModel, AVehicleThatCannotHoverIsBuiltAndSaysSo) {
  RotorGeometryD g = make_firefly<double>();
  g.mass *= 3.0;
  VehicleModelD m;
  const Error e = m.build(g);
  ASSERT_TRUE(e.ok()) << e.message.c_str();
  EXPECT_EQ(m.hover_status(), Status::kInfeasible);
  for (int i = 0; i < g.num_rotors; ++i) EXPECT_NEAR(m.hover_speeds()(i), g.rotor(i).n_max, 1e-6) << i;
  EXPECT_LT(m.thrust_max(), kGravity);
}

}  // namespace
}  // namespace flatrate
