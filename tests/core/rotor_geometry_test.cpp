#include "flatrate/allocation/rotor_geometry.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <random>
#include <string>

namespace flatrate {
namespace {

bool contains(const Error& e, const char* text) {
  return std::string(e.message.c_str()).find(text) != std::string::npos;
}

TEST(RotorGeometry, FireflyMatchesReferenceNumbers) {
  const RotorGeometryD g = make_firefly<double>();
  ASSERT_TRUE(validate(g).ok()) << validate(g).message.c_str();
  EXPECT_EQ(g.num_rotors, 6);
  EXPECT_NEAR(g.mass, 1.53, 1e-12);
  // CoM rises by 6 * 0.005 * 0.037 / 1.53; the rotors then sit 0.037 - z_com above it.
  const double z_com = 6 * 0.005 * 0.037 / 1.53;
  EXPECT_NEAR(g.p_com_root.z(), z_com, 1e-15);
  const double deg = M_PI / 180.0;
  const double angles[6] = {30, 90, 150, 210, 270, 330};
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(g.rotor(i).p_B.x(), 0.215 * std::cos(angles[i] * deg), 1e-15);
    EXPECT_NEAR(g.rotor(i).p_B.y(), 0.215 * std::sin(angles[i] * deg), 1e-15);
    EXPECT_NEAR(g.rotor(i).p_B.z(), 0.037 - z_com, 1e-15);
    EXPECT_EQ(g.rotor(i).spin, i % 2 == 0 ? 1 : -1);  // ccw, cw, ccw, ... (eq 15)
  }
  // Rotor masses add about 6 * 0.005 * 0.215^2 / 2 to I_xx and I_yy, twice that to I_zz.
  EXPECT_NEAR(g.inertia(2, 2), 0.0977 + 6 * 0.005 * 0.215 * 0.215, 1e-12);
  EXPECT_GT(g.inertia(0, 0), 0.0347563);
  EXPECT_NEAR(g.inertia(0, 1), 0.0, 1e-15);
}

TEST(RotorGeometry, CastKeepsEveryField) {
  const RotorGeometryD g = make_firefly<double>();
  const RotorGeometryF f = g.cast<float>();
  ASSERT_TRUE(validate(f).ok()) << validate(f).message.c_str();
  EXPECT_EQ(f.num_rotors, g.num_rotors);
  EXPECT_FLOAT_EQ(f.rotor(3).k_n, static_cast<float>(g.rotor(3).k_n));
  EXPECT_FLOAT_EQ(f.rotor(3).p_B.y(), static_cast<float>(g.rotor(3).p_B.y()));
  EXPECT_EQ(f.rotor(3).spin, g.rotor(3).spin);
}

TEST(RotorGeometry, AddRotorStopsAtCapacity) {
  RotorGeometryD g;
  for (int i = 0; i < kMaxRotors; ++i) EXPECT_EQ(g.add_rotor(RotorD{}), Status::kOk);
  EXPECT_EQ(g.add_rotor(RotorD{}), Status::kInvalidArgument);
  EXPECT_EQ(g.num_rotors, kMaxRotors);
}

TEST(RotorGeometry, ValidateNamesWhatIsWrong) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  {
    RotorGeometryD g = make_firefly<double>();
    g.mass = 0;
    EXPECT_TRUE(contains(validate(g), "mass"));
  }
  {
    RotorGeometryD g = make_firefly<double>();
    g.inertia(1, 1) = -1;
    EXPECT_TRUE(contains(validate(g), "positive definite"));
  }
  {
    RotorGeometryD g = make_firefly<double>();
    g.inertia(0, 1) = 0.01;
    EXPECT_TRUE(contains(validate(g), "symmetric"));
  }
  {
    RotorGeometryD g = make_firefly<double>();
    g.num_rotors = 0;
    EXPECT_TRUE(contains(validate(g), "no rotors"));
  }
  {
    RotorGeometryD g = make_firefly<double>();
    g.rotor(2).k_n = -1;
    const Error e = validate(g);
    EXPECT_EQ(e.status, Status::kInvalidArgument);
    EXPECT_TRUE(contains(e, "rotor 3")) << e.message.c_str();
    EXPECT_TRUE(contains(e, "k_n"));
  }
  {
    RotorGeometryD g = make_firefly<double>();
    g.rotor(0).axis_B << 0, 0, 2;
    EXPECT_TRUE(contains(validate(g), "unit"));
  }
  {
    RotorGeometryD g = make_firefly<double>();
    g.rotor(5).p_B.x() = nan;
    EXPECT_TRUE(contains(validate(g), "rotor 6"));
  }
  {
    RotorGeometryD g = make_firefly<double>();
    g.rotor(1).spin = 0;
    EXPECT_TRUE(contains(validate(g), "spin"));
  }
  {
    RotorGeometryD g = make_firefly<double>();
    g.rotor(1).n_max = g.rotor(1).n_min;
    EXPECT_TRUE(contains(validate(g), "speed range"));
  }
  {
    RotorGeometryD g = make_firefly<double>();
    g.rotor(4).k_m = nan;
    EXPECT_TRUE(contains(validate(g), "k_m"));
  }
}

// Issue 27 N14: physically impossible vehicles are refused by validate(), the one check every
// entry point passes through (URDF loader, VehicleModel, Allocator, the plant). A mass outside
// [1 g, 10 t] ...
TEST(RotorGeometry, ValidateRefusesAbsurdMass) {
  const double inf = std::numeric_limits<double>::infinity();
  for (double m : {1e-300, 0.99e-3, 1.01e4, 1e300, inf}) {
    RotorGeometryD g = make_firefly<double>();
    g.mass = m;
    const Error e = validate(g);
    EXPECT_EQ(e.status, Status::kInvalidArgument) << m;
    EXPECT_TRUE(contains(e, m == inf ? "positive and finite" : "is outside [0.001, 10000] kg")) << e.message.c_str();
  }
  for (double m : {1e-3, 1.0, 1e4}) {
    RotorGeometryD g = make_firefly<double>();
    g.mass = m;
    EXPECT_TRUE(validate(g).ok()) << m << ": " << validate(g).message.c_str();
    EXPECT_TRUE(validate(g.cast<float>()).ok()) << m;
  }
}

// ... and an inertia no rigid body has: along principal axes J_1 + J_2 - J_3 = 2 int r_3^2 dm
// >= 0, so the largest principal moment cannot exceed the sum of the other two; validate()
// allows kInertiaTriangleSlack (25 %) over it, for RotorS's FireFly (20.7 % over). The decision is
// checked against the principal moments of an eigen-solver on seeded random rotated inertias.
TEST(RotorGeometry, ValidateRefusesAnInertiaNoRigidBodyHas) {
  EXPECT_EQ(kInertiaTriangleSlack, 0.25);
  {
    const RotorGeometryD g = make_firefly<double>();
    const double over = g.inertia(2, 2) / (g.inertia(0, 0) + g.inertia(1, 1)) - 1.0;
    EXPECT_NEAR(over, 0.2066, 1e-3);  // the FireFly: 20.7 % over, within the slack
    EXPECT_TRUE(validate(g).ok());
  }
  {
    RotorGeometryD g = make_firefly<double>();
    g.inertia = Eigen::Vector3d(0.01, 0.01, 0.1).asDiagonal();
    const Error e = validate(g);
    EXPECT_EQ(e.status, Status::kInvalidArgument);
    EXPECT_TRUE(contains(e, "not a rigid body's: the largest principal moment exceeds the sum of the other two by "
                            "over 25 %"))
        << e.message.c_str();
    EXPECT_TRUE(contains(e, "diagonal 0.01, 0.01, 0.1 kg m^2")) << e.message.c_str();
    EXPECT_EQ(validate(g.cast<float>()).status, Status::kInvalidArgument);
  }
  std::mt19937_64 rng(27);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int refused = 0, accepted = 0;
  for (int c = 0; c < 400; ++c) {
    // principal moments: two in [0.01, 0.1], the third up to 2x their sum, on a random axis
    Eigen::Vector3d J_p(0.01 + 0.09 * u(rng), 0.01 + 0.09 * u(rng), 0.0);
    J_p(2) = 2.0 * u(rng) * (J_p(0) + J_p(1));
    if (J_p(2) < 1e-4) J_p(2) = 1e-4;
    const Eigen::Quaterniond q = Eigen::Quaterniond::UnitRandom();
    RotorGeometryD g = make_firefly<double>();
    const Eigen::Matrix3d R = q.toRotationMatrix();
    g.inertia = R * J_p.asDiagonal() * R.transpose();
    g.inertia = 0.5 * (g.inertia + g.inertia.transpose()).eval();
    const Eigen::Vector3d lambda = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(g.inertia).eigenvalues();  // ascending
    const double excess = lambda(2) / (lambda(0) + lambda(1)) - 1.0;
    if (std::abs(excess - kInertiaTriangleSlack) < 1e-9) continue;  // on the bound: round-off decides
    const bool physical = excess <= kInertiaTriangleSlack;
    EXPECT_EQ(validate(g).ok(), physical) << "case " << c << ": principal moments " << lambda.transpose() << " ("
                                          << 100 * excess << " % over)";
    (physical ? accepted : refused)++;
  }
  EXPECT_GT(accepted, 100);
  EXPECT_GT(refused, 100);
}

}  // namespace
}  // namespace flatrate
