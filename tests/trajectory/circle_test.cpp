// The closed-form circle (trajectory/circle.hpp): derivatives against central differences of
// the sample one order below, the geometry (radius, speed, tilt), continuity at the ramp
// joints, and bad fields.
#include "flatrate/trajectory/circle.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "flatrate/control/types.hpp"

namespace flatrate {
namespace {

using trajectory::Circle;
using trajectory::Sample;
using Eigen::Vector3d;

TEST(Circle, DerivativesMatchFiniteDifferences) {
  Circle<double> c;
  const double h = 1e-5;
  for (double t = 0.05; t < c.duration(); t += 0.173) {
    const Sample<double> s = c.sample(t), p = c.sample(t + h), m = c.sample(t - h);
    const double scale = 1 + s.snap.norm();
    EXPECT_LT(((p.p - m.p) / (2 * h) - s.v).norm(), 1e-6 * scale) << "t=" << t;
    EXPECT_LT(((p.v - m.v) / (2 * h) - s.a).norm(), 1e-6 * scale) << "t=" << t;
    EXPECT_LT(((p.a - m.a) / (2 * h) - s.j).norm(), 1e-5 * scale) << "t=" << t;
    EXPECT_LT(((p.j - m.j) / (2 * h) - s.snap).norm(), 1e-5 * scale) << "t=" << t;
  }
}

TEST(Circle, CruiseIsTheCircleAtItsSpeedAndTilt) {
  Circle<double> c;
  for (double t = c.ramp_time; t <= c.ramp_time + c.cruise_time; t += 0.5) {
    const Sample<double> s = c.sample(t);
    EXPECT_NEAR((s.p - c.center).norm(), 1.5, 1e-12);
    EXPECT_NEAR(s.v.norm(), 4.3, 1e-12);
    EXPECT_NEAR(s.a.norm(), 4.3 * 4.3 / 1.5, 1e-9);  // centripetal
    EXPECT_NEAR(s.a.dot(s.p - c.center), -4.3 * 4.3, 1e-9);
    const double tilt = std::atan2(s.a.norm(), kGravity);
    EXPECT_GT(tilt, 0.85);  // about 51 deg
    EXPECT_LT(tilt, 0.92);
  }
}

// Rest at both ends, every derivative continuous through the joints of ramp and cruise.
TEST(Circle, RestAtTheEndsAndContinuousJoints) {
  Circle<double> c;
  const Sample<double> s0 = c.sample(0), s1 = c.sample(c.duration());
  EXPECT_LT((s0.p - c.start()).norm(), 1e-12);
  for (const Sample<double>& s : {s0, s1}) {
    EXPECT_LT(s.v.norm() + s.a.norm() + s.j.norm() + s.snap.norm(), 1e-12);
    EXPECT_NEAR((s.p - c.center).norm(), c.radius, 1e-12);
  }
  const double e = 1e-9;
  for (double tj : {c.ramp_time, c.ramp_time + c.cruise_time}) {
    const Sample<double> a = c.sample(tj - e), b = c.sample(tj + e);
    EXPECT_LT((a.p - b.p).norm(), 1e-7);
    EXPECT_LT((a.v - b.v).norm(), 1e-7);
    EXPECT_LT((a.a - b.a).norm(), 1e-7);
    EXPECT_LT((a.j - b.j).norm(), 1e-6);
    EXPECT_LT((a.snap - b.snap).norm(), 1e-5);
  }
  // clamped outside [0, duration]
  EXPECT_LT((c.sample(-1).p - s0.p).norm(), 1e-15);
  EXPECT_LT((c.sample(c.duration() + 5).p - s1.p).norm(), 1e-15);
}

TEST(Circle, BadFieldsAreNamed) {
  Circle<double> c;
  EXPECT_TRUE(c.validate().ok());
  c.radius = 0;
  EXPECT_NE(std::string(c.validate().message.c_str()).find("radius"), std::string::npos);
  c = Circle<double>();
  c.speed = std::nan("");
  EXPECT_NE(std::string(c.validate().message.c_str()).find("speed"), std::string::npos);
  c = Circle<double>();
  c.ramp_time = -1;
  EXPECT_EQ(c.validate().status, Status::kInvalidArgument);
  c = Circle<double>();
  c.center.x() = INFINITY;
  EXPECT_EQ(c.validate().status, Status::kInvalidArgument);
}

}  // namespace
}  // namespace flatrate
