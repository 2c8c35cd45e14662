// Tests of include/flatrate/trajectory/vehicle_limits.hpp and vehicle_limits_model.hpp: the
// time allocation certifies the thrust range |a + g e_z| and the body rate |j| / c (issue 25
// part 6). The checks sample the flat map densely (independent of the Bernstein certificate);
// closed forms on a vertical segment pin the factor; bad input gets a status each.
#include "flatrate/trajectory/vehicle_limits.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>

#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/trajectory/planner.hpp"
#include "flatrate/trajectory/vehicle_limits_model.hpp"

namespace {

using namespace flatrate;
using namespace flatrate::trajectory;
using MatX = Eigen::MatrixXd;
constexpr double g = kGravity;

int test_cases(int fallback) {
  const char* env = std::getenv("FLATRATE_TEST_CASES");
  return env ? std::max(1, std::atoi(env)) : fallback;
}

// Worst ratios over a dense sampling of the flat map (200 points per segment plus the ends):
// c / thrust_max, thrust_min / c, (|j| / c) / body_rate, and the derivative limits'.
struct Sampled {
  double thrust_hi = 0, thrust_lo = 0, rate = 0, kin = 0;
  double c_min = INFINITY, c_max = 0;
};

template <int N>
Sampled sample_dense(const Trajectory<N>& tr, const Limits<double>& lim) {
  Sampled s;
  for (int m = 0; m < tr.num_segments(); ++m) {
    const double t0 = tr.segment_start(m), T = tr.segment_time(m);
    for (int i = 0; i <= 200; ++i) {
      const Sample<double> x = tr.sample(t0 + T * i / 200.0);
      const Eigen::Vector3d c_W = x.a + Eigen::Vector3d(0, 0, g);
      const double c = c_W.norm();
      s.c_min = std::min(s.c_min, c);
      s.c_max = std::max(s.c_max, c);
      if (lim.vehicle.thrust_max > 0) s.thrust_hi = std::max(s.thrust_hi, c / lim.vehicle.thrust_max);
      if (lim.vehicle.thrust_min > 0) s.thrust_lo = std::max(s.thrust_lo, lim.vehicle.thrust_min / c);
      if (lim.vehicle.body_rate > 0) s.rate = std::max(s.rate, x.j.norm() / c / lim.vehicle.body_rate);
      const Eigen::Vector3d d[4] = {x.v, x.a, x.j, x.snap};
      for (int k = 1; k <= 4; ++k)
        if (lim.of(k) > 0) s.kin = std::max(s.kin, d[k - 1].norm() / lim.of(k));
    }
  }
  return s;
}

// The body rate of eq (14) itself, from the attitude of the flat map: z_B = c_W / c, x_B from
// the yaw (here 0), w_x = -y_B.j / c, w_y = x_B.j / c. Its norm must equal |j_perp| / c <= |j| / c.
double flat_map_rate(const Eigen::Vector3d& a, const Eigen::Vector3d& j) {
  const Eigen::Vector3d c_W = a + Eigen::Vector3d(0, 0, g);
  const double c = c_W.norm();
  const Eigen::Vector3d z = c_W / c;
  const Eigen::Vector3d y = z.cross(Eigen::Vector3d::UnitX()).normalized();
  const Eigen::Vector3d x = y.cross(z);
  return std::hypot(-y.dot(j) / c, x.dot(j) / c);
}

// 1,000 random plans (FLATRATE_TEST_CASES to change): random waypoints, random derivative
// limits, random and often tight vehicle limits; a fifth replan from a moving start. Every plan
// must be certified and no dense sample may exceed a limit by more than 1e-6 (relative); the
// binding limit must be reached (within 2 %: the allocation is not merely conservative).
TEST(VehicleLimits, RandomPlansMeetThrustAndBodyRateBySampling) {
  std::mt19937 rng(20261225);
  std::uniform_real_distribution<double> u(0, 1);
  const int cases = test_cases(1000);
  int violations = 0, failures = 0, loose = 0, infeasible_anyway = 0;
  double worst = 0;
  for (int n = 0; n < cases; ++n) {
    const int pts = 2 + static_cast<int>(u(rng) * 5);
    MatX w(3, pts);
    for (int i = 0; i < pts; ++i)
      for (int d = 0; d < 3; ++d) w(d, i) = (u(rng) - 0.5) * (d == 2 ? 4 : 10);
    Problem<double> pb = make_waypoint_problem<double>(w);
    const bool moving = n % 5 == 4;
    if (moving) {
      StartState<double> st;
      for (int d = 0; d < 3; ++d) st.derivative(d, 0) = (u(rng) - 0.5) * 1.0;
      ASSERT_TRUE(fix_start_state(pb, st).ok());
    }
    Limits<double> lim;
    if (u(rng) < 0.6) lim.velocity = 1 + 4 * u(rng);
    if (u(rng) < 0.4) lim.acceleration = 2 + 8 * u(rng);
    if (u(rng) < 0.2) lim.jerk = 5 + 20 * u(rng);
    const int pick = n % 4;  // 0 thrust_max, 1 body rate, 2 both plus a floor, 3 all three, tight
    if (pick != 1) lim.vehicle.thrust_max = g * (1.05 + (pick == 3 ? 0.2 : 2.0) * u(rng));
    if (pick != 0) lim.vehicle.body_rate = (pick == 3 ? 0.2 : 0.3) + (pick == 3 ? 0.5 : 4.0) * u(rng);
    if (pick >= 2) lim.vehicle.thrust_min = g * (0.1 + 0.85 * u(rng));
    const PlanResult<11> r = plan<11>(pb, lim);
    if (!r.ok()) {
      // a replanning start that is infeasible without the vehicle limits too (issue 25 part 5's
      // limits on a start state) is not this test's business
      Limits<double> kin = lim;
      kin.vehicle = VehicleLimits<double>();
      if (moving && r.status == Status::kInfeasible && kin.any() && plan<11>(pb, kin).status == Status::kInfeasible) {
        ++infeasible_anyway;
        continue;
      }
      ++failures;
      ADD_FAILURE() << "case " << n << ": " << status_name(r.status) << ": " << r.message.c_str();
      continue;
    }
    const Sampled s = sample_dense(r.trajectory, lim);
    const double top = std::max(std::max(s.thrust_hi, s.thrust_lo), std::max(s.rate, s.kin));
    worst = std::max(worst, top);
    if (top > 1 + 1e-6) {
      ++violations;
      ADD_FAILURE() << "case " << n << ": a limit exceeded by " << top - 1 << " (thrust " << s.thrust_hi
                    << ", floor " << s.thrust_lo << ", rate " << s.rate << ", derivatives " << s.kin << ")";
    }
    if (!moving && top < 0.98) ++loose;
    // The certified thrust range contains the sampled one.
    EXPECT_LE(r.thrust_range[0], s.c_min * (1 + 1e-12)) << "case " << n;
    EXPECT_GE(r.thrust_range[1], s.c_max * (1 - 1e-12)) << "case " << n;
  }
  std::printf("vehicle limits: %d plans, %d violations, %d not certified, %d infeasible without the vehicle limits "
              "too, %d with no limit within 2 %%, worst %.9f\n",
              cases, violations, failures, infeasible_anyway, loose, worst);
  EXPECT_LE(infeasible_anyway, cases / 50);
  EXPECT_EQ(violations, 0);
  EXPECT_EQ(failures, 0);
  EXPECT_EQ(loose, 0);
}

// The bound |j| / c is above the body rate of the flat map (eq 14) at every sample.
TEST(VehicleLimits, BodyRateBoundCoversTheFlatMapsRate) {
  MatX w(3, 4);
  w << 0, 3, 3, -1,  //
      0, 0, 4, 2,    //
      0, 1, -1, 0;
  Limits<double> lim;
  lim.vehicle.body_rate = 1.0;
  lim.vehicle.thrust_max = 2 * g;
  const PlanResult<11> r = plan<11>(make_waypoint_problem<double>(w), lim);
  ASSERT_TRUE(r.ok()) << r.message.c_str();
  double worst = 0;
  for (int i = 0; i <= 4000; ++i) {
    const Sample<double> s = r.trajectory.sample(r.trajectory.total_time() * i / 4000.0);
    worst = std::max(worst, flat_map_rate(s.a, s.j));
  }
  EXPECT_LE(worst, 1.0 * (1 + 1e-6));
  EXPECT_GT(worst, 0.5);  // the bound is not far from the rate itself here
}

// A vertical rest-to-rest segment: the thrust is g + a_z, so a thrust limit T_max is the
// acceleration limit T_max - g on the way up (the profile is antisymmetric, max a_z = -min a_z),
// and a minimum thrust T_min the acceleration limit g - T_min on the way down. The factors, and
// so the durations, must agree to 1e-6; the sampled peak must be at the limit.
TEST(VehicleLimits, VerticalSegmentClosedForm) {
  for (const double dz : {2.0, -3.0}) {
    MatX w(3, 2);
    w << 0, 0, 0, 0, 0, dz;
    const Problem<double> pb = make_waypoint_problem<double>(w);
    Limits<double> thrust, accel;
    if (dz > 0) {
      thrust.vehicle.thrust_max = 1.5 * g;
      accel.acceleration = 0.5 * g;
    } else {
      thrust.vehicle.thrust_min = 0.6 * g;
      thrust.vehicle.thrust_max = 5 * g;  // not binding (a minimum thrust alone is refused)
      accel.acceleration = 0.4 * g;
    }
    const PlanResult<11> a = plan<11>(pb, thrust), b = plan<11>(pb, accel);
    ASSERT_TRUE(a.ok()) << a.message.c_str();
    ASSERT_TRUE(b.ok()) << b.message.c_str();
    EXPECT_NEAR(a.trajectory.total_time() / b.trajectory.total_time(), 1.0, 1e-6) << dz;
    const Sampled s = sample_dense(a.trajectory, thrust);
    if (dz > 0) {
      EXPECT_NEAR(s.c_max, 1.5 * g, 1e-3 * g);
      EXPECT_NEAR(a.thrust_range[1], 1.5 * g, 1e-6 * g);
    } else {
      EXPECT_NEAR(s.c_min, 0.6 * g, 1e-3 * g);
      EXPECT_NEAR(a.thrust_range[0], 0.6 * g, 1e-6 * g);
    }
  }
}

// A vertical segment with a body-rate limit only: j is vertical, so |j| / c with c = g + a_z;
// the point factor solves psi(w) = K exactly: check the per-point factor against bisection of
// the defining inequality |j|^2 / f^6 <= r^2 |a / f^2 + g e_z|^2.
TEST(VehicleLimits, PointFactorMatchesTheInequality) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int n = 0; n < 2000; ++n) {
    const Eigen::Vector3d a(3 * u(rng), 3 * u(rng), 12 * u(rng)), j(20 * u(rng), 20 * u(rng), 20 * u(rng));
    VehicleLimits<double> vl;
    vl.thrust_max = g * (1.1 + std::abs(u(rng)));
    vl.thrust_min = g * 0.5 * std::abs(u(rng));
    vl.body_rate = 0.2 + 3 * std::abs(u(rng));
    auto ok_at = [&](double f) {
      const Eigen::Vector3d c_W = a / (f * f) + Eigen::Vector3d(0, 0, g);
      const double c = c_W.norm();
      return c <= vl.thrust_max * (1 + 1e-9) && c >= vl.thrust_min * (1 - 1e-9) &&
             j.norm() / (f * f * f) <= vl.body_rate * c * (1 + 1e-9);
    };
    const double f = trajectory::detail::point_factor(vl, a.squaredNorm(), a.z(), j.squaredNorm());
    // feasible at f and everywhere above (a grid up to 100 f), infeasible just below f
    EXPECT_TRUE(ok_at(f)) << n;
    for (int i = 1; i <= 50; ++i) EXPECT_TRUE(ok_at(f * std::pow(100.0, i / 50.0))) << n << " " << i;
    if (f > 1e-6) {
      EXPECT_FALSE(ok_at(f * (1 - 1e-6))) << n;
    }
    // A known factor f_k the caller takes the maximum with (the steering's kinematic factor):
    // max(f_k, result) is max(f_k, f) to the bit, at f_k below, at and above f.
    for (double r : {0.3, 0.9, 1.0, 1.2, 5.0}) {
      const double fk = r * f;
      const double fr = trajectory::detail::point_factor(vl, a.squaredNorm(), a.z(), j.squaredNorm(), 0.0, fk * fk);
      EXPECT_EQ(std::max(fk, fr), std::max(fk, f)) << n << " " << r;
    }
  }
}

// Without vehicle limits nothing changes: the same durations as a Limits without the field.
TEST(VehicleLimits, NoVehicleLimitsIsTodaysPlan) {
  MatX w(3, 4);
  w << 0, 3, 3, -1, 0, 0, 4, 2, 0, 1, -1, 0;
  Limits<double> lim;
  lim.velocity = 2;
  lim.acceleration = 3;
  const PlanResult<11> r = plan<11>(make_waypoint_problem<double>(w), lim);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r.thrust_range[0], 0.0);
  EXPECT_EQ(r.thrust_range[1], 0.0);
  // vehicle limits far away: the same total time up to the certificate's round-off
  lim.vehicle.thrust_max = 100 * g;
  const PlanResult<11> v = plan<11>(make_waypoint_problem<double>(w), lim);
  ASSERT_TRUE(v.ok());
  EXPECT_NEAR(v.trajectory.total_time(), r.trajectory.total_time(), 1e-9 * r.trajectory.total_time());
}

MatX three_points() {
  MatX w(3, 3);
  w << 0, 2, 4, 0, 1, 0, 0, 1, 0;
  return w;
}

void expect_status(const Limits<double>& lim, Status status, const char* words, const Problem<double>* pb = nullptr) {
  const Problem<double> def = make_waypoint_problem<double>(three_points());
  const PlanResult<11> r = plan<11>(pb ? *pb : def, lim);
  EXPECT_EQ(r.status, status) << words << ": " << r.message.c_str();
  EXPECT_NE(std::string(r.message.c_str()).find(words), std::string::npos) << r.message.c_str();
}

TEST(VehicleLimits, BadInput) {
  for (const double bad : {-1.0, double(NAN), double(INFINITY)}) {
    Limits<double> lim;
    lim.velocity = 1;
    lim.vehicle.thrust_max = bad;
    expect_status(lim, Status::kInvalidArgument, "thrust_max");
    lim.vehicle.thrust_max = 0;
    lim.vehicle.thrust_min = bad;
    expect_status(lim, Status::kInvalidArgument, "thrust_min");
    lim.vehicle.thrust_min = 0;
    lim.vehicle.body_rate = bad;
    expect_status(lim, Status::kInvalidArgument, "body_rate");
  }
  Limits<double> lim;
  lim.vehicle.thrust_max = g;  // cannot hover with room
  expect_status(lim, Status::kInfeasible, "thrust limit");
  lim.vehicle.thrust_max = 0.5 * g;
  expect_status(lim, Status::kInfeasible, "thrust limit");
  lim = Limits<double>();
  lim.velocity = 1;
  lim.vehicle.thrust_min = g;
  expect_status(lim, Status::kInfeasible, "minimum thrust");
  lim = Limits<double>();
  lim.vehicle.thrust_min = 0.5 * g;  // alone it does not bound the time
  expect_status(lim, Status::kInvalidArgument, "minimum thrust alone");
  // two dimensions: no z, no thrust
  {
    MatX w2(2, 2);
    w2 << 0, 1, 0, 1;
    const Problem<double> pb = make_waypoint_problem<double>(w2);
    lim = Limits<double>();
    lim.vehicle.thrust_max = 2 * g;
    expect_status(lim, Status::kInvalidArgument, "need x, y, z", &pb);
  }
  // a start state whose fixed acceleration is beyond the thrust or the body rate
  {
    Problem<double> pb = make_waypoint_problem<double>(three_points());
    StartState<double> st;
    st.derivative(2, 1) = 10;  // a_z = 10: c = 19.81
    ASSERT_TRUE(fix_start_state(pb, st).ok());
    lim = Limits<double>();
    lim.vehicle.thrust_max = 1.5 * g;
    expect_status(lim, Status::kInfeasible, "above the vehicle's thrust limit", &pb);
    lim.vehicle.thrust_max = 0;
    lim.velocity = 2;
    lim.vehicle.thrust_min = 0.5 * g;
    st.derivative(2, 1) = -6;  // c = 3.81
    pb = make_waypoint_problem<double>(three_points());
    ASSERT_TRUE(fix_start_state(pb, st).ok());
    expect_status(lim, Status::kInfeasible, "below the vehicle's minimum thrust", &pb);
    st.derivative(2, 1) = 0;
    st.derivative(0, 2) = 20;  // |j| / c = 2 rad/s
    pb = make_waypoint_problem<double>(three_points());
    ASSERT_TRUE(fix_start_state(pb, st).ok());
    lim.vehicle.thrust_min = 0;
    lim.vehicle.body_rate = 1;
    expect_status(lim, Status::kInfeasible, "body-rate limit", &pb);
  }
}

// From the vehicle model: the FireFly's thrust range and rate bound with the default margins,
// planned and sampled against the model's own numbers (not the derived limits).
TEST(VehicleLimits, FromTheVehicleModel) {
  VehicleModelD model;
  ASSERT_TRUE(model.build(make_firefly<double>()).ok());
  EXPECT_EQ(model.thrust_min(), min_thrust(model.geometry()));
  VehicleLimits<double> vl;
  ASSERT_TRUE(vehicle_limits(model, VehicleMargins<double>(), &vl).ok());
  Limits<double> lim;
  lim.vehicle = vl;
  MatX w(3, 3);
  w << 0, 6, 0, 0, 0, 6, 0, 3, 0;
  const PlanResult<11> r = plan<11>(make_waypoint_problem<double>(w), lim);
  ASSERT_TRUE(r.ok()) << r.message.c_str();
  const Sampled s = sample_dense(r.trajectory, lim);
  EXPECT_LE(s.c_max, 0.8 * model.thrust_max() * (1 + 1e-6));
  EXPECT_GE(s.c_min, model.thrust_min() + 0.2 * model.thrust_max() - 1e-6);
  EXPECT_LE(s.rate, 1 + 1e-6);
  // bad margins and models
  VehicleMargins<double> m;
  m.thrust = 1;
  EXPECT_EQ(vehicle_limits(model, m, &vl).status, Status::kInvalidArgument);
  m = VehicleMargins<double>();
  m.body_rate = 0;
  EXPECT_EQ(vehicle_limits(model, m, &vl).status, Status::kInvalidArgument);
  m = VehicleMargins<double>();
  m.thrust = 0.9;  // (1 - 0.9) T_max < g
  const Error e = vehicle_limits(model, m, &vl);
  EXPECT_EQ(e.status, Status::kInfeasible);
  EXPECT_NE(std::string(e.message.c_str()).find("thrust"), std::string::npos);
  EXPECT_EQ(vehicle_limits(VehicleModelD(), VehicleMargins<double>(), &vl).status, Status::kInvalidArgument);
}

}  // namespace
