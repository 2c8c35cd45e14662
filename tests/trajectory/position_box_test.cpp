// Tests of the position box (issue 13 part 2, "the reference below the ground"):
// Polynomial::extreme against closed forms, Trajectory::extreme_all against dense sampling,
// and plan() / certify_position_box() refusing a reference that leaves the floor or box.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <string>

#include "flatrate/trajectory/planner.hpp"

namespace {

using namespace flatrate;
using namespace flatrate::trajectory;

TEST(PositionBox, PolynomialExtremeMatchesClosedForms) {
  // p = t^2 - t on [0, 1]: min -1/4 at 1/2, max 0 at an end.
  Polynomial<3> p((Polynomial<3>::Coefficients() << 0, -1, 1, 0).finished());
  const Extremum<double> lo = p.extreme(0, 0.0, 1.0, false);
  EXPECT_NEAR(lo.t, 0.5, 1e-12);
  EXPECT_NEAR(lo.value, -0.25, 1e-14);
  EXPECT_NEAR(p.extreme(0, 0.0, 1.0, true).value, 0.0, 1e-14);
  // q = 3t - t^3 on [0, 2]: max 2 at t = 1, min -2 at t = 2 (an endpoint, signed).
  Polynomial<3> q((Polynomial<3>::Coefficients() << 0, 3, 0, -1).finished());
  const Extremum<double> hi = q.extreme(0, 0.0, 2.0, true);
  EXPECT_NEAR(hi.t, 1.0, 1e-12);
  EXPECT_NEAR(hi.value, 2.0, 1e-14);
  const Extremum<double> qlo = q.extreme(0, 0.0, 2.0, false);
  EXPECT_EQ(qlo.t, 2.0);
  EXPECT_NEAR(qlo.value, -2.0, 1e-14);
  // Signed extremum of a derivative: q' = 3 - 3t^2 on [0, 2]: min -9 at 2, max 3 at 0.
  EXPECT_NEAR(q.extreme(1, 0.0, 2.0, false).value, -9.0, 1e-13);
  EXPECT_NEAR(q.extreme(1, 0.0, 2.0, true).value, 3.0, 1e-13);
}

Eigen::MatrixXd dip_waypoints() {
  Eigen::MatrixXd w(3, 3);
  w << 0, 0.6, 4,  //
      0, 0, 0,     //
      2.5, 0.5, 0.5;
  return w;
}

Limits<double> limits() {
  Limits<double> lim;
  lim.velocity = 2.0;
  lim.acceleration = 2.5;
  return lim;
}

TEST(PositionBox, RangeMatchesDenseSampling) {
  const PlanResult<11> r = plan<11>(make_waypoint_problem<double>(dip_waypoints(), Cost::kSnap), limits());
  ASSERT_TRUE(r.ok()) << r.message.c_str();
  const Trajectory<11>& tr = r.trajectory;
  double smin[3] = {1e300, 1e300, 1e300}, smax[3] = {-1e300, -1e300, -1e300}, tmin_z = 0;
  const double dt = 1e-4;
  for (double t = 0; t <= tr.total_time(); t += dt) {
    const Sample<double> s = tr.sample(t);
    for (int d = 0; d < 3; ++d) {
      if (s.p(d) < smin[d]) {
        smin[d] = s.p(d);
        if (d == 2) tmin_z = t;
      }
      smax[d] = std::max(smax[d], s.p(d));
    }
  }
  for (int d = 0; d < 3; ++d) {
    // The certified extremum bounds every sample and is within the sampling error of the best.
    EXPECT_LE(r.position.min[d].value, smin[d] + 1e-12) << d;
    EXPECT_GE(r.position.min[d].value, smin[d] - 1e-6) << d;
    EXPECT_GE(r.position.max[d].value, smax[d] - 1e-12) << d;
    EXPECT_LE(r.position.max[d].value, smax[d] + 1e-6) << d;
  }
  EXPECT_NEAR(r.position.min[2].t, tmin_z, 2 * dt);
  // The case is the one the issue describes: waypoints at >= 0.5 m, the reference lower.
  EXPECT_LT(r.position.min[2].value, 0.5 - 0.01);
}

// position_range searches both extremes of an axis with one Bernstein form per segment
// (Trajectory::extremes_all): the same values and times as the two separate searches of
// extreme_all, on a plan and on random polynomials of mixed sizes and signs.
TEST(PositionBox, RangeEqualsTheSeparateSearches) {
  const PlanResult<11> r = plan<11>(make_waypoint_problem<double>(dip_waypoints(), Cost::kSnap), limits());
  ASSERT_TRUE(r.ok()) << r.message.c_str();
  std::mt19937 rng(11);
  std::normal_distribution<double> nd;
  Trajectory<11> rt(3, {0.7, 1.3, 0.2, 2.5, 1.0});
  for (int m = 0; m < rt.num_segments(); ++m)
    for (int d = 0; d < 3; ++d)
      for (int i = 0; i <= 11; ++i)
        rt.normalized(m, d).coefficients()(i) = nd(rng) * std::pow(10.0, 2 * nd(rng));
  for (const Trajectory<11>* tr : {&r.trajectory, static_cast<const Trajectory<11>*>(&rt)}) {
    const PositionRange<double> range = position_range(*tr);
    for (int d = 0; d < 3; ++d) {
      const Extremum<double> lo = tr->extreme_all(d, false), hi = tr->extreme_all(d, true);
      EXPECT_EQ(range.min[d].value, lo.value) << d;
      EXPECT_EQ(range.min[d].t, lo.t) << d;
      EXPECT_EQ(range.max[d].value, hi.value) << d;
      EXPECT_EQ(range.max[d].t, hi.t) << d;
    }
  }
  // A NaN coefficient: both extremes of that axis are NaN (nothing certified), the others not.
  rt.normalized(3, 1).coefficients()(4) = std::numeric_limits<double>::quiet_NaN();
  const PositionRange<double> bad = position_range(rt);
  EXPECT_TRUE(std::isnan(bad.min[1].value));
  EXPECT_TRUE(std::isnan(bad.max[1].value));
  EXPECT_TRUE(std::isfinite(bad.min[0].value) && std::isfinite(bad.max[2].value));
}

TEST(PositionBox, PlanRefusesAReferenceBelowTheFloor) {
  const Problem<double> pb = make_waypoint_problem<double>(dip_waypoints(), Cost::kSnap);
  const PlanResult<11> free_plan = plan<11>(pb, limits());
  ASSERT_TRUE(free_plan.ok());
  const double zmin = free_plan.position.min[2].value;
  Limits<double> lim = limits();
  lim.box = PositionBox<double>::floor(0.5);
  const PlanResult<11> r = plan<11>(pb, lim);
  EXPECT_EQ(r.status, Status::kInfeasible);
  EXPECT_NE(std::string(r.message.c_str()).find("below the floor 0.5 m"), std::string::npos) << r.message.c_str();
  EXPECT_FALSE(usable(r.status));
  // A floor just under the exact minimum is certified; just above it is not.
  lim.box = PositionBox<double>::floor(zmin - 1e-6);
  EXPECT_TRUE(plan<11>(pb, lim).ok());
  lim.box = PositionBox<double>::floor(zmin + 1e-6);
  EXPECT_EQ(plan<11>(pb, lim).status, Status::kInfeasible);
  // The standalone certificate agrees on the unconstrained plan.
  EXPECT_EQ(certify_position_box(free_plan.trajectory, PositionBox<double>::floor(0.5)).status, Status::kInfeasible);
  EXPECT_TRUE(certify_position_box(free_plan.trajectory, PositionBox<double>::floor(zmin - 1e-6)).ok());
}

TEST(PositionBox, CeilingAndWalls) {
  const Problem<double> pb = make_waypoint_problem<double>(dip_waypoints(), Cost::kSnap);
  const PlanResult<11> free_plan = plan<11>(pb, limits());
  ASSERT_TRUE(free_plan.ok());
  Limits<double> lim = limits();
  // x overshoots past the last waypoint or not: a wall at the exact max passes, below fails.
  lim.box.upper[0] = free_plan.position.max[0].value + 1e-6;
  EXPECT_TRUE(plan<11>(pb, lim).ok());
  lim.box.upper[0] = 4.0;  // the last waypoint is on the wall: allowed when the path does not pass it
  const PlanResult<11> wall = plan<11>(pb, lim);
  if (free_plan.position.max[0].value > 4.0 + 1e-9) {
    EXPECT_EQ(wall.status, Status::kInfeasible);
    EXPECT_NE(std::string(wall.message.c_str()).find("above the upper bound"), std::string::npos);
  } else {
    EXPECT_TRUE(wall.ok());
  }
  lim = limits();
  lim.box.upper[2] = 2.0;  // the first waypoint at 2.5 m is above the ceiling
  const PlanResult<11> above = plan<11>(pb, lim);
  EXPECT_EQ(above.status, Status::kInvalidArgument);
  EXPECT_NE(std::string(above.message.c_str()).find("waypoint 0 has z = 2.5 m"), std::string::npos)
      << above.message.c_str();
}

TEST(PositionBox, BadBoxesAreRejected) {
  const Problem<double> pb = make_waypoint_problem<double>(dip_waypoints(), Cost::kSnap);
  Limits<double> lim = limits();
  lim.box.lower[1] = std::nan("");
  EXPECT_EQ(plan<11>(pb, lim).status, Status::kInvalidArgument);
  lim = limits();
  lim.box.lower[0] = 1;
  lim.box.upper[0] = 0;
  EXPECT_EQ(plan<11>(pb, lim).status, Status::kInvalidArgument);
  lim = limits();
  lim.box.upper[2] = -INFINITY;
  EXPECT_EQ(plan<11>(pb, lim).status, Status::kInvalidArgument);
  EXPECT_FALSE(PositionBox<double>().any());
  EXPECT_TRUE(PositionBox<double>::floor(0).any());
}

}  // namespace
