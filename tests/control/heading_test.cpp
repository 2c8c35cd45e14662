// The exact heading rate (control/heading.hpp) against finite differences of the heading
// atan2(R_10, R_00) of attitudes that rotate at known body rates, and the heading attitude
// against its definition.
#include "flatrate/control/heading.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "test_util.hpp"

namespace flatrate {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

double heading_of(const Matrix3d& R) { return std::atan2(R(1, 0), R(0, 0)); }

Matrix3d random_attitude(std::mt19937& rng, double max_tilt) {
  std::uniform_real_distribution<double> u(-1, 1);
  const double yaw = M_PI * u(rng), tilt = max_tilt * std::abs(u(rng)), dir = M_PI * u(rng);
  return (Eigen::AngleAxisd(yaw, Vector3d::UnitZ()) *
          Eigen::AngleAxisd(tilt, Vector3d(std::cos(dir), std::sin(dir), 0.0)))
      .toRotationMatrix();
}

// R(t) = R0 exp(t [w]x): the body turns at the constant body rate w. The heading's rate by
// central differences of atan2, put into the map with w_y, must give back w_z.
TEST(Heading, BodyRateInvertsTheHeadingRateOfARotatingBody) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  const int n = testing_util::test_cases(500);
  double worst_eq8 = 0;
  for (int i = 0; i < n; ++i) {
    const Matrix3d R0 = random_attitude(rng, 1.3);  // up to 75 deg of tilt
    const Vector3d w(3 * u(rng), 3 * u(rng), 3 * u(rng));
    auto R_at = [&](double t) {
      return Matrix3d(R0 * Eigen::AngleAxisd(t * w.norm(), w.normalized()).toRotationMatrix());
    };
    const double h = 1e-6;
    double dpsi = heading_of(R_at(h)) - heading_of(R_at(-h));
    dpsi = std::remainder(dpsi, 2 * M_PI);
    const double psi_dot = dpsi / (2 * h);
    EXPECT_NEAR(heading_body_rate<double>(R0, psi_dot, w.y()), w.z(), 1e-6 * (1 + std::abs(psi_dot))) << "case " << i;
    worst_eq8 = std::max(worst_eq8, std::abs(psi_dot * R0(2, 2) - w.z()));
  }
  // The paper's eq (8) is not this map: somewhere in these cases it is off by far more.
  EXPECT_GT(worst_eq8, 0.5);
}

// Its derivative: along a path R(t) whose body rate at t = 0 is w_B = (w_x, w_y, w_z) with w_z
// the map's own output (the body turns the heading at psi_dot), with psi_dot(t) and w_y(t)
// changing at psi_ddot and w_dot_y, the central difference of
// heading_body_rate(R(t), psi_dot(t), w_y(t)) equals heading_body_acceleration.
TEST(Heading, BodyAccelerationIsTheDerivativeOfTheBodyRate) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 200; ++i) {
    const Matrix3d R0 = random_attitude(rng, 1.2);
    const double w_x = 2 * u(rng), w_y = 2 * u(rng), w_dot_y = 3 * u(rng);
    const double psi_dot = u(rng), psi_ddot = 2 * u(rng);
    const Vector3d w_B(w_x, w_y, heading_body_rate<double>(R0, psi_dot, w_y));
    // R(t) = R0 exp(t [w_B]x): only R_dot(0) = R0 [w_B]x enters a first derivative at 0.
    auto wz_at = [&](double t) {
      const Matrix3d R = R0 * Eigen::AngleAxisd(t * w_B.norm(), w_B.normalized()).toRotationMatrix();
      return heading_body_rate<double>(R, psi_dot + t * psi_ddot, w_y + t * w_dot_y);
    };
    const double h = 1e-5;
    const double fd = (wz_at(h) - wz_at(-h)) / (2 * h);
    EXPECT_NEAR(heading_body_acceleration<double>(R0, w_B, psi_dot, psi_ddot, w_dot_y), fd, 1e-5 * (1 + std::abs(fd)))
        << "case " << i;
  }
}

TEST(Heading, AttitudeHasTheRequestedHeadingAndThrustAxis) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 500; ++i) {
    const Vector3d z = Vector3d(u(rng), u(rng), 0.2 + std::abs(u(rng))).normalized();
    const double psi = M_PI * u(rng);
    Matrix3d R;
    ASSERT_TRUE(heading_attitude<double>(z, Vector3d(std::cos(psi), std::sin(psi), 0), Vector3d::UnitX(), &R));
    EXPECT_NEAR((R.transpose() * R - Matrix3d::Identity()).norm(), 0.0, 1e-12);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
    EXPECT_NEAR((R.col(2) - z).norm(), 0.0, 1e-12);
    EXPECT_NEAR(std::remainder(heading_of(R) - psi, 2 * M_PI), 0.0, 1e-12);
    // the same attitude as the test helper's, built from the definition
    FlatReference<double> r;
    r.a = z * 10.0 - kGravity * Vector3d::UnitZ();
    r.yaw = psi;
    EXPECT_NEAR((testing_util::flat_attitude_heading(r) - R).norm(), 0.0, 1e-9);
  }
  // 90 deg of roll towards the heading's normal: degenerate, still a rotation, flagged.
  Matrix3d R;
  EXPECT_FALSE(heading_attitude<double>(Vector3d::UnitY() * -1.0, Vector3d::UnitX(), Vector3d::UnitX(), &R));
  EXPECT_NEAR((R.transpose() * R - Matrix3d::Identity()).norm(), 0.0, 1e-12);
  EXPECT_FALSE(heading_attitude<double>(Vector3d::UnitY() * -1.0, Vector3d::UnitX(), Vector3d::UnitY(), &R));
  EXPECT_NEAR((R.transpose() * R - Matrix3d::Identity()).norm(), 0.0, 1e-12);
}

// At 90 deg of tilt the divisor is bounded: finite, bounded output.
TEST(Heading, BoundedAtNinetyDegreesOfTilt) {
  const Matrix3d R = Eigen::AngleAxisd(M_PI / 2, Vector3d::UnitX()).toRotationMatrix();
  const double wz = heading_body_rate<double>(R, 1.0, 2.0);
  EXPECT_TRUE(std::isfinite(wz));
  EXPECT_LE(std::abs(wz), (1.0 + 2.0) / kHeadingMinCosTilt<double>);
  EXPECT_TRUE(std::isfinite(heading_body_acceleration<double>(R, Vector3d(1, 2, 3), 1.0, 1.0, 1.0)));
}

}  // namespace
}  // namespace flatrate
