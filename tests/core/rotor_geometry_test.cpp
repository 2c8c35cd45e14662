#include "flatrate/allocation/rotor_geometry.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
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

}  // namespace
}  // namespace flatrate
