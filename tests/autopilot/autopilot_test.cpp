// Autopilot (include/flatrate/autopilot/autopilot.hpp, issue 9): modes, events, bad input and
// rotor failure, flown on a rigid body driven by the wrench of the commanded rotor speeds
// (body_sim.hpp: independent of the allocator's model of what it achieved), float and double.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <cstring>
#include <limits>
#include <memory>
#include <string>
#include <type_traits>

#include "body_sim.hpp"
#include "flatrate/allocation/allocation_matrix.hpp"
#include "flatrate/autopilot/autopilot.hpp"
#include "flatrate/control/position_controller.hpp"
#include "flatrate/control/rate_controller.hpp"
#include "flatrate/trajectory/circle.hpp"
#include "flatrate/trajectory/planner.hpp"

namespace flatrate {
namespace {

using testing_util::BodySim;
constexpr double kDt = 1e-3;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// Hover speeds of the geometry (eq 17 for u_i = [0, 0, 0, g]).
template <class S>
Eigen::Matrix<double, Eigen::Dynamic, 1> hover_speeds(const RotorGeometryD& g) {
  Allocator<double> a;
  EXPECT_TRUE(a.set_geometry(g).ok());
  return a.allocate(Eigen::Vector4d(0, 0, 0, kGravity)).n.template cast<double>();
}

/// A sim and an autopilot flying it: IMU every tick, a pose every 50 ms (while poses_on),
/// rotor speeds every tick.
template <class S>
struct Flight {
  using AP = Autopilot<S>;
  RotorGeometryD g = make_firefly<double>();
  BodySim body{g};
  std::unique_ptr<AP> ap = std::make_unique<AP>();
  Eigen::Matrix<double, Eigen::Dynamic, 1> n_cmd;
  bool poses_on = true;
  bool rotor_speeds_on = true;
  bool imu_on = true;
  double clock_offset = 0.0;  // added to every time the autopilot is given (a clock jump) [s]
  // rotor-like vibration on the IMU [m/s^2 RMS per axis]: a 85 Hz tone and white noise, half
  // the variance each; the gyroscope 0.01 (rad/s)/(m/s^2) of it (0: none, nothing drawn)
  double vibration = 0.0;
  std::mt19937_64 vib_rng{7};
  std::normal_distribution<double> vib_n{0.0, 1.0};
  long k = 0;
  AutopilotOutput<S> out;

  explicit Flight(AutopilotOptions<S> o = AutopilotOptions<S>(), bool init = true) {
    EXPECT_TRUE(ap->configure(g.cast<S>(), o).ok());
    n_cmd = hover_speeds<S>(g);
    for (int i = 0; i < g.num_rotors; ++i) body.n[i] = n_cmd(i);
    if (init) {
      EXPECT_TRUE(ap->initialize(0.0, body.p.cast<S>(), body.q().cast<S>()).ok());
    }
  }

  void tick() {
    body.step(n_cmd, kDt);
    ++k;
    const double t = static_cast<double>(k) * kDt + clock_offset;
    Eigen::Vector3d w_m = body.w, f_m = body.f_B();
    if (vibration > 0.0) {
      for (int j = 0; j < 3; ++j) {
        const double tone = std::sin(2.0 * M_PI * 85.0 * t + 2.1 * j);
        const double va = vibration * std::sqrt(0.5) * (std::sqrt(2.0) * tone + vib_n(vib_rng));
        f_m[j] += va;
        w_m[j] += 0.01 * va;
      }
    }
    if (imu_on) ap->on_imu(t, w_m.cast<S>(), f_m.cast<S>());
    if (poses_on && k % 50 == 0) ap->on_pose(t, body.p.cast<S>(), body.q().cast<S>());
    if (rotor_speeds_on) {
      S n[kMaxRotors];
      for (int i = 0; i < g.num_rotors; ++i) n[i] = S(body.n[i]);
      ap->on_rotor_speeds(t, n, g.num_rotors);
    }
    out = ap->tick(t);
    ASSERT_TRUE(out.n.allFinite());
    for (int i = 0; i < g.num_rotors; ++i) n_cmd(i) = static_cast<double>(out.n(i));
  }
  void fly(double seconds) {
    const long n = static_cast<long>(seconds / kDt + 0.5);
    for (long i = 0; i < n; ++i) tick();
  }
  double t() const { return static_cast<double>(k) * kDt; }
  double clock() const { return t() + clock_offset; }  // the autopilot's clock [s]
};

template <class S>
class AutopilotTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(AutopilotTest, Scalars);

// Rotor vibration of 6 m/s^2 RMS on the IMU (issue 27 part 4): the EKF raises its noise
// model instead of gating the poses, the tick says so (kApNoiseAdapted, the status not lowered
// for it), no degraded mode, and the counters tell the story; without vibration no flag.
TYPED_TEST(AutopilotTest, VibrationRaisesTheNoiseModelAndKeepsThePoses) {
  using S = TypeParam;
  Flight<S> calm;
  calm.fly(3.0);
  EXPECT_FALSE(calm.out.autopilot_flags & kApNoiseAdapted);
  EXPECT_EQ(calm.ap->counters().noise_adaptations, 0u);
  Flight<S> f;
  f.vibration = 6.0;
  bool degraded = false, flagged = false;
  for (int i = 0; i < 10000; ++i) {
    f.tick();
    degraded = degraded || f.out.mode == AutopilotMode::kDegradedHold || f.out.mode == AutopilotMode::kDegradedDescent;
    flagged = flagged || (f.out.autopilot_flags & kApNoiseAdapted) != 0u;
  }
  const AutopilotCounters c = f.ap->counters();
  EXPECT_TRUE(flagged);
  EXPECT_TRUE(f.out.autopilot_flags & kApNoiseAdapted);
  EXPECT_TRUE(f.ap->ekf().noise_adapted());
  EXPECT_GE(c.noise_adaptations, 1u);
  EXPECT_FALSE(degraded);
  EXPECT_LE(double(c.poses_gated), 0.05 * double(c.poses_gated + c.poses_fused)) << c.poses_gated;
  EXPECT_LT((f.ap->estimate().p_W.template cast<double>() - f.body.p).norm(), 0.1);
  EXPECT_LT((f.body.p - Eigen::Vector3d(0, 0, 1)).norm(), 0.3);
}

TYPED_TEST(AutopilotTest, WaitsWithRotorsIdleUntilAnEstimateExists) {
  using S = TypeParam;
  Flight<S> f(AutopilotOptions<S>(), /*init=*/false);
  f.poses_on = false;
  f.rotor_speeds_on = false;
  f.ap->on_imu(0.001, Eigen::Matrix<S, 3, 1>::Zero(), Eigen::Matrix<S, 3, 1>(0, 0, S(kGravity)));
  const AutopilotOutput<S> o = f.ap->tick(0.001);
  EXPECT_EQ(o.mode, AutopilotMode::kWaiting);
  EXPECT_EQ(o.status, Status::kNotAvailable);
  EXPECT_TRUE(o.autopilot_flags & kApNoEstimate);
  for (int i = 0; i < f.g.num_rotors; ++i) EXPECT_EQ(static_cast<double>(o.n(i)), f.g.rotor(i).n_min);
  EXPECT_GT(std::strlen(o.reason), 0u);
  // The first pose starts the estimate; with nothing to fly it holds where it is.
  EXPECT_EQ(f.ap->on_pose(0.001, Eigen::Matrix<S, 3, 1>(S(0.5), S(-0.25), S(1)), Eigen::Quaternion<S>::Identity()),
            Status::kOk);
  f.ap->on_imu(0.002, Eigen::Matrix<S, 3, 1>::Zero(), Eigen::Matrix<S, 3, 1>(0, 0, S(kGravity)));
  const AutopilotOutput<S> h = f.ap->tick(0.002);
  EXPECT_EQ(h.mode, AutopilotMode::kHolding);
  EXPECT_TRUE(h.autopilot_flags & kApNoTrajectory);
  EXPECT_NEAR(static_cast<double>(h.reference.p.x()), 0.5, 1e-5);
  EXPECT_NEAR(static_cast<double>(h.reference.p.y()), -0.25, 1e-5);
}

TYPED_TEST(AutopilotTest, HoldsAPointFromAnOffset) {
  using S = TypeParam;
  Flight<S> f;
  const Eigen::Vector3d target(0.3, -0.2, 1.2);
  ASSERT_TRUE(f.ap->hold(target.cast<S>(), S(0.5)).ok());
  f.fly(8.0);
  EXPECT_EQ(f.out.mode, AutopilotMode::kHolding);
  EXPECT_LT((f.body.p - target).norm(), 0.01);
  EXPECT_NEAR(std::atan2(f.body.R(1, 0), f.body.R(0, 0)), 0.5, 0.01);
  EXPECT_LT(f.body.v.norm(), 0.01);
  EXPECT_EQ(f.ap->failure_mask(), 0u);  // no false failure detection
}

// A hold() point 7 m away (the hostile-input finding of issue 13: the reference used to step
// there, so the vehicle flew off at its limits). The reference now brakes, then follows a
// trapezoidal speed profile along the line: speed <= approach_speed, |a| <= brake_acceleration,
// arriving at L / V + V / A (closed form); the body follows it and stops at the point.
TYPED_TEST(AutopilotTest, AFarHoldPointIsApproachedAtBoundedSpeedNotStepped) {
  using S = TypeParam;
  const double tol = std::is_same<S, float>::value ? 1e-4 : 1e-9;
  AutopilotOptions<S> o;
  Flight<S> f(o);
  f.fly(0.5);
  const Eigen::Vector3d target(6, -3, 2);
  const double L = (target - f.body.p).norm(), V = 1.0, A = 2.0;  // the defaults
  ASSERT_TRUE(f.ap->hold(target.cast<S>(), S(0)).ok());
  const double t0 = f.t();
  const double T = L / V + V / A;
  Eigen::Vector3d last_p = f.body.p;
  double max_ref_speed = 0, max_ref_accel = 0, max_body_speed = 0, max_step = 0, t_arrive = -1;
  bool said_approaching = false;
  while (f.t() < t0 + T + 4.0) {
    f.tick();
    const Eigen::Vector3d p = f.out.reference.p.template cast<double>();
    max_ref_speed = std::max(max_ref_speed, f.out.reference.v.template cast<double>().norm());
    max_ref_accel = std::max(max_ref_accel, f.out.reference.a.template cast<double>().norm());
    max_body_speed = std::max(max_body_speed, f.body.v.norm());
    if (f.t() > t0 + 1.5 * kDt) max_step = std::max(max_step, (p - last_p).norm());
    if (t_arrive < 0 && (p - target).norm() < 1e-6) t_arrive = f.t();
    said_approaching = said_approaching || std::strstr(f.out.reason, "approaching") != nullptr;
    last_p = p;
    ASSERT_EQ(f.out.mode, AutopilotMode::kHolding);
  }
  EXPECT_TRUE(said_approaching);
  EXPECT_LE(max_ref_speed, V * (1 + tol));
  EXPECT_LE(max_ref_accel, A * (1 + tol));
  EXPECT_LE(max_step, V * kDt * (1 + 1e-3));  // continuous: no jump of the reference
  EXPECT_NEAR(t_arrive - t0, T, 0.02);        // the braking phase from a hover is ~0
  EXPECT_LT(max_body_speed, 1.25 * V);
  EXPECT_LT((f.body.p - target).norm(), 0.02);
  EXPECT_LT(f.body.v.norm(), 0.02);

  // The same hold with the approach switched off is the old step: the body is flung at
  // several times the speed (what the bound above guards against).
  AutopilotOptions<S> step;
  step.approach_distance = S(100);
  Flight<S> g(step);
  g.fly(0.5);
  ASSERT_TRUE(g.ap->hold(target.cast<S>(), S(0)).ok());
  g.tick();
  EXPECT_LT((g.out.reference.p.template cast<double>() - target).norm(), 1e-5);
  double fastest = 0;
  for (int i = 0; i < 3000; ++i) {
    g.tick();
    fastest = std::max(fastest, g.body.v.norm());
  }
  EXPECT_GT(fastest, 2.0 * V);
}

// The roll/pitch rate bound (AutopilotOptions::rate_brake_angle): braking one rate-loop time
// constant tau = 1 / rate_kp_xy late, the vehicle stops within the angle, w tau + w^2 / (2 alpha)
// = angle, with alpha the smallest of the largest +-roll / +-pitch angular accelerations at hover.
// alpha here comes from an independent brute-force LP over the rotor-speed box of the exact
// control effectiveness B (allocation_matrix.hpp): maximize B_axis x subject to B_other x = 0,
// x_i = n_i^2 in [n_min^2, n_max^2] (thrust and yaw free: roll/pitch come first in eq 17's
// priorities). The optimum is a vertex: every x_i at a bound but at most one.
double brute_force_authority(const RotorGeometryD& g) {
  const auto B = control_effectiveness(g);
  const int n = g.num_rotors;
  double alpha = 1e300;
  for (int axis = 0; axis < 2; ++axis) {
    for (int sign = -1; sign <= 1; sign += 2) {
      const int other = 1 - axis;
      double best = -1e300;
      for (int free = -1; free < n; ++free) {
        for (unsigned corner = 0; corner < (1u << n); ++corner) {
          Eigen::VectorXd x(n);
          for (int i = 0; i < n; ++i) {
            const Rotor<double>& r = g.rotor(i);
            x(i) = (corner >> i) & 1u ? r.n_max * r.n_max : r.n_min * r.n_min;
          }
          if (free >= 0) {  // solve B_other x = 0 for x_free
            if (std::abs(B(other, free)) < 1e-12) continue;
            x(free) = 0;
            x(free) = -B.row(other).dot(x) / B(other, free);
            const Rotor<double>& r = g.rotor(free);
            if (x(free) < r.n_min * r.n_min - 1e-9 || x(free) > r.n_max * r.n_max + 1e-9) continue;
          } else if (std::abs(B.row(other).dot(x)) > 1e-9) {
            continue;
          }
          best = std::max(best, sign * B.row(axis).dot(x));
        }
      }
      alpha = std::min(alpha, best);
    }
  }
  return alpha;
}

TEST(Autopilot, RollPitchRatesAreBoundedByTheBrakingAuthority) {
  for (const char* name : {"firefly", "x-quadrotor"}) {
    RotorGeometryD g = make_firefly<double>();
    if (std::string(name) == "x-quadrotor") {
      // a symmetric X quadrotor from the FireFly's rotor constants
      g.num_rotors = 4;
      for (int i = 0; i < 4; ++i) {
        const double a = M_PI / 4 + i * M_PI / 2;
        g.rotor(i) = make_firefly<double>().rotor(i);
        g.rotor(i).p_B = Eigen::Vector3d(0.2 * std::cos(a), 0.2 * std::sin(a), 0);
        g.rotor(i).spin = (i % 2) ? -1 : 1;
      }
    }
    const double alpha = brute_force_authority(g);
    for (double kp : {20.0, 40.0}) {  // the default rate gain, and a faster rate loop
      for (double angle : {0.1, 0.25, 1.0, 2.0}) {
        AutopilotOptions<double> o;
        o.rate_brake_angle = angle;
        o.gains.rate_kp_xy = kp;
        AutopilotD ap;
        ASSERT_TRUE(ap.configure(g, o).ok()) << name;
        EXPECT_NEAR(ap.roll_pitch_authority(), alpha, 1e-6 * alpha) << name;
        const double tau = 1 / kp;  // the quadratic's positive root
        const double w = alpha * (-tau + std::sqrt(tau * tau + 2 * angle / alpha));
        EXPECT_NEAR(ap.rate_limit_xy(), std::min(10.0, w), 1e-9) << name << " " << angle << " " << kp;
      }
    }
  }
  // The FireFly's: alpha ~ 48 rad/s^2 (pitch), so 10 rad/s would take 1.04 rad to stop (and
  // 0.5 rad more while the rate loop turns); the default 0.25 rad gives ~3.0 rad/s.
  AutopilotD ap;
  ASSERT_TRUE(ap.configure(make_firefly<double>()).ok());
  EXPECT_GT(ap.rate_limit_xy(), 2.5);
  EXPECT_LT(ap.rate_limit_xy(), 3.5);
  // And the commands respect it: a hold 0.45 m away (a step, below approach_distance) with a
  // strong push on the body.
  Flight<double> f;
  f.body.a_ext = Eigen::Vector3d(6, -3, 0);
  ASSERT_TRUE(f.ap->hold(Eigen::Vector3d(0.3, -0.3, 1.2), 0.0).ok());
  double w_max = 0;
  for (int i = 0; i < 3000; ++i) {
    f.tick();
    w_max = std::max({w_max, std::abs(f.out.rate_thrust.w_B.x()), std::abs(f.out.rate_thrust.w_B.y())});
  }
  EXPECT_LE(w_max, f.ap->rate_limit_xy() * (1 + 1e-12));
  EXPECT_GT(w_max, 0.5 * f.ap->rate_limit_xy());  // the bound was reached: the check means something
  EXPECT_LT((f.body.p - Eigen::Vector3d(0.3, -0.3, 1.2)).norm(), 0.05);
}

TEST(Autopilot, ApproachOptionsAreValidated) {
  AutopilotOptions<double> o;
  o.approach_speed = 0;
  EXPECT_EQ(o.validate().status, Status::kInvalidArgument);
  o = AutopilotOptions<double>();
  o.approach_distance = -1;
  EXPECT_EQ(o.validate().status, Status::kInvalidArgument);
  o = AutopilotOptions<double>();
  o.approach_speed = kNaN;
  EXPECT_EQ(o.validate().status, Status::kInvalidArgument);
  o = AutopilotOptions<double>();
  o.rate_brake_angle = 0;
  EXPECT_EQ(o.validate().status, Status::kInvalidArgument);
  EXPECT_TRUE(AutopilotOptions<double>().validate().ok());
}

// Issue 11 part 2. The body the autopilot flies differs from the model it was configured
// with: `mass_factor` times heavier, rotors `k_n_factor` times the thrust constant, and a
// constant horizontal push (a steady wind's drag, which eq 13's projection z_B . (u_a + g e_z)
// under-compensates once the body tilts against it). The mean height error over the last 5 s
// of a 20 s hold.
double mean_height_error(double accel_k_i, double mass_factor, double k_n_factor, const Eigen::Vector3d& a_ext) {
  AutopilotOptions<double> o;
  o.gains.accel_k_i = accel_k_i;
  Flight<double> f(o);
  f.body.g.mass *= mass_factor;
  for (int i = 0; i < f.body.g.num_rotors; ++i) f.body.g.rotor(i).k_n *= k_n_factor;
  f.body.a_ext = a_ext;
  const Eigen::Vector3d target(0, 0, 1);
  EXPECT_TRUE(f.ap->hold(target, 0.0).ok());
  f.fly(15.0);
  double sum = 0;
  long n = 0;
  while (f.t() < 20.0 - 0.5 * kDt) {
    f.tick();
    sum += f.body.p.z() - target.z();
    ++n;
  }
  return sum / static_cast<double>(n);
}

TEST(Autopilot, DefaultIntegralActionLeavesNoSteadyHeightErrorUnderModelErrorAndPush) {
  const double k_i = ControllerGains().accel_k_i;
  ASSERT_GT(k_i, 0.0);
  const Eigen::Vector3d none = Eigen::Vector3d::Zero(), push(1.5, 0, 0);
  struct Case {
    double mass, k_n;
    Eigen::Vector3d a_ext;
  };
  for (const Case& c : {Case{1.2, 0.85, none}, Case{0.8, 1.15, none}, Case{1.0, 1.0, push}, Case{1.2, 0.85, push}}) {
    EXPECT_LT(std::abs(mean_height_error(k_i, c.mass, c.k_n, c.a_ext)), 2e-3)
        << "mass x" << c.mass << " k_n x" << c.k_n << " push " << c.a_ext.x();
    // without the integral the same case leaves a steady error (what the default fixes)
    EXPECT_GT(std::abs(mean_height_error(0.0, c.mass, c.k_n, c.a_ext)), 5e-3)
        << "mass x" << c.mass << " k_n x" << c.k_n << " push " << c.a_ext.x();
  }
}

// Issue 11 part 5: the circle scenario's reference (1.5 m radius, 4.3 m/s, 51 deg of tilt,
// constant yaw 0), its speed-up ramp and 3 s at full speed, on the exact body sim. Holding the
// heading atan2(R_10, R_00) there takes a yaw acceleration of up to 9.7 rad/s^2 (docs/flight.md),
// J_z w_dot_z = 0.95 N m on the FireFly, about five times what its rotors' moment constant
// gives at 1.6 g: here the vehicle has a moment constant ten times the FireFly's, so the yaw
// axis does not saturate and the heading rate map alone decides. Target: <= 0.05 rad RMS
// (with the paper's eq 8 for w_z the pitch rate's coupling, about 2.8 rad/s, is left to the
// yaw P loop: errors of the order of 1 rad).
TEST(Autopilot, CircleHoldsTheHeadingWhenTheYawAxisHasTheAuthority) {
  RotorGeometryD g = make_firefly<double>();
  for (int i = 0; i < g.num_rotors; ++i) g.rotor(i).k_m *= 10.0;
  Flight<double> f(AutopilotOptions<double>(), false);
  ASSERT_TRUE(f.ap->configure(g, AutopilotOptions<double>()).ok());
  f.g = g;
  f.body = BodySim(g);
  trajectory::Circle<double> circle;
  circle.center = Eigen::Vector3d(0, 0, 1);
  circle.cruise_time = 3.0;
  f.body.p = circle.start();
  f.n_cmd = hover_speeds<double>(g);
  for (int i = 0; i < g.num_rotors; ++i) f.body.n[i] = f.n_cmd(i);
  ASSERT_TRUE(f.ap->initialize(0.0, f.body.p, f.body.q()).ok());
  const double t0 = 0.5;
  ASSERT_TRUE(f.ap->follow(&trajectory::Circle<double>::sample_thunk, &circle, 2 * circle.ramp_time, true, t0).ok());
  double sum_h2 = 0, sum_p2 = 0, max_tilt = 0;
  long n = 0;
  while (f.t() < t0 + 2 * circle.ramp_time) {
    f.tick();
    if (f.t() < t0) continue;
    const double heading = std::atan2(f.body.R(1, 0), f.body.R(0, 0));
    sum_h2 += heading * heading;
    sum_p2 += (f.body.p - circle.sample(f.t() - t0).p).squaredNorm();
    max_tilt = std::max(max_tilt, std::acos(f.body.R(2, 2)));
    ++n;
  }
  EXPECT_GT(max_tilt, 0.85);  // the flight reached the tilt it is about
  EXPECT_LE(std::sqrt(sum_h2 / n), 0.05);
  EXPECT_LE(std::sqrt(sum_p2 / n), 0.05);
}

TEST(Autopilot, TracksAPlannedTrajectoryThenHoldsItsEnd) {
  Flight<double> f;
  Eigen::Matrix<double, 3, 3> W;
  W << 0, 1.5, 2.0, 0, 0.5, 1.5, 1, 1.3, 1;
  const auto pb = trajectory::make_waypoint_problem<double>(W, trajectory::Cost::kSnap);
  trajectory::Limits<double> lim;
  lim.velocity = 1.5;
  lim.acceleration = 2.0;
  const auto pr = trajectory::plan<11, double>(pb, lim);
  ASSERT_TRUE(usable(pr.status)) << pr.message.c_str();
  const trajectory::Trajectory<11, double>& traj = pr.trajectory;
  const double t0 = 0.5, T = pr.trajectory.total_time();
  ASSERT_TRUE(f.ap->follow(traj, t0).ok());
  double sum2 = 0;
  long n = 0;
  bool saw_tracking = false;
  while (f.t() < t0 + T + 2.0) {
    f.tick();
    const double tau = f.t() - t0;
    const auto s = pr.trajectory.sample(std::max(0.0, std::min(tau, T)));
    // the reference is the trajectory's sample (held at the ends)
    ASSERT_LT((f.out.reference.p - s.p).norm(), 1e-12);
    if (tau > 0 && tau < T) {
      saw_tracking = saw_tracking || f.out.mode == AutopilotMode::kTracking;
      sum2 += (f.body.p - s.p).squaredNorm();
      ++n;
    }
  }
  EXPECT_TRUE(saw_tracking);
  EXPECT_LT(std::sqrt(sum2 / n), 0.02);
  EXPECT_EQ(f.out.mode, AutopilotMode::kHolding);
  EXPECT_TRUE(f.out.autopilot_flags & kApTrajectoryFinished);
  EXPECT_LT((f.body.p - W.col(2)).norm(), 0.01);
  EXPECT_EQ(f.ap->failure_mask(), 0u);
}

TYPED_TEST(AutopilotTest, PoseOutageHoldsThenDescendsThenHoldsWhenPosesReturn) {
  using S = TypeParam;
  AutopilotOptions<S> o;
  o.pose_timeout = micros(500000);
  o.descent_timeout = micros(2000000);
  o.descent_rate = S(0.4);
  Flight<S> f(o);
  ASSERT_TRUE(f.ap->hold(Eigen::Matrix<S, 3, 1>(0, 0, S(1.5)), S(0)).ok());
  f.fly(4.0);
  f.poses_on = false;
  const double t_off = f.t();  // last pose fused at t_off
  // until pose_timeout: still holding
  f.fly(0.45);
  EXPECT_EQ(f.out.mode, AutopilotMode::kHolding);
  f.fly(0.1);
  ASSERT_EQ(f.out.mode, AutopilotMode::kDegradedHold);
  EXPECT_TRUE(f.out.autopilot_flags & kApPoseStale);
  EXPECT_EQ(f.out.status, Status::kLimited);
  const Eigen::Vector3d held = f.out.reference.p.template cast<double>();
  EXPECT_LT((held - Eigen::Vector3d(0, 0, 1.5)).norm(), 0.02);  // where it was
  f.fly(1.0);
  EXPECT_EQ(f.out.mode, AutopilotMode::kDegradedHold);
  EXPECT_LT((f.out.reference.p.template cast<double>() - held).norm(), 1e-4);
  // descent: v_ref = -rate e_z, z_ref = held.z - rate (t - t_descent)
  while (f.t() <= t_off + 2.0 + 1e-9) f.tick();
  ASSERT_EQ(f.out.mode, AutopilotMode::kDegradedDescent);
  const double t_d = f.t();
  f.fly(1.0);
  EXPECT_EQ(f.out.mode, AutopilotMode::kDegradedDescent);
  EXPECT_NEAR(static_cast<double>(f.out.reference.v.z()), -0.4, 1e-6);
  EXPECT_NEAR(static_cast<double>(f.out.reference.p.z()), held.z() - 0.4 * (f.t() - t_d), 2e-3);
  EXPECT_NEAR(f.body.v.z(), -0.4, 0.05);  // the vehicle descends at the rate
  // poses are back: hold where the reference was, no jump back into the old plan
  f.poses_on = true;
  f.fly(0.2);
  EXPECT_EQ(f.out.mode, AutopilotMode::kHolding);
  EXPECT_NEAR(static_cast<double>(f.out.reference.p.x()), held.x(), 1e-6);
}

// The stop distance of a braking from speed s0 whose deceleration ramps up at jerk J to A, then
// stays at A: the distance at constant A, s0^2 / (2 A), plus what the ramp's T_r = A / J adds,
// s0 T_r / 2 - A T_r^2 / 24 (integrating the two phases: s0 T_r - A T_r^2 / 6 on the ramp, then
// (s0 - A T_r / 2)^2 / (2 A)); it needs s0 >= A T_r / 2.
double ramped_stop_distance(double s0, double A, double J) {
  const double Tr = A / J;
  return s0 * s0 / (2 * A) + s0 * Tr / 2 - A * Tr * Tr / 24;
}

// A pose outage at speed: the reference brakes from the estimated velocity (no velocity step),
// its deceleration ramping up at g w_max / 2 to brake_acceleration (no acceleration step), and
// stops where ramped_stop_distance says.
TEST(Autopilot, PoseOutageAtSpeedBrakesSmoothlyToAStop) {
  Flight<double> f;
  Eigen::Matrix<double, 3, 2> W;
  W << 0, 6, 0, 0, 1, 1;
  const auto pb = trajectory::make_waypoint_problem<double>(W, trajectory::Cost::kSnap);
  trajectory::Limits<double> lim;
  lim.velocity = 1.5;
  lim.acceleration = 2.0;
  const auto pr = trajectory::plan<11, double>(pb, lim);
  ASSERT_TRUE(usable(pr.status));
  ASSERT_TRUE(f.ap->follow(pr.trajectory, 0.2).ok());
  while (f.body.v.x() < 1.2) f.tick();
  f.poses_on = false;
  AutopilotOutput<double> last_tracking = f.out;
  while (f.out.mode == AutopilotMode::kTracking) {
    last_tracking = f.out;
    f.tick();
  }
  ASSERT_EQ(f.out.mode, AutopilotMode::kDegradedHold);
  const Eigen::Vector3d v0 = f.out.state.v_W, p0 = f.out.state.p_W;
  // continuous velocity and acceleration: the braking reference starts at the estimated
  // velocity, its deceleration at 0 and growing by J per second
  const double J = 0.5 * kGravity * f.ap->rate_limit_xy();
  EXPECT_LT((f.out.reference.v - last_tracking.reference.v).norm(), 0.1);
  EXPECT_LE(f.out.reference.a.norm(), J * kDt * (1 + 1e-9));
  const Eigen::Vector3d stop = p0 + v0.normalized() * ramped_stop_distance(v0.norm(), 2.0, J);
  double a_max = 0;
  Eigen::Vector3d a_prev = f.out.reference.a;
  for (int i = 0; i < 1500; ++i) {
    f.tick();
    EXPECT_LE((f.out.reference.a - a_prev).norm(), std::max(J * kDt, 2.0) * (1 + 1e-9)) << i;
    if (i < 100) {  // the ramp, against the motion
      EXPECT_LE((f.out.reference.a - a_prev).norm(), J * kDt * (1 + 1e-9)) << i;
      EXPECT_LT(f.out.reference.v.dot(f.out.reference.a), 0.0) << i;
    }
    a_prev = f.out.reference.a;
    a_max = std::max(a_max, f.out.reference.a.norm());
  }
  EXPECT_NEAR(a_max, 2.0, 1e-9);  // brake_acceleration reached
  f.fly(1.5);
  EXPECT_EQ(f.out.mode, AutopilotMode::kDegradedHold);
  EXPECT_LT((f.out.reference.p - stop).norm(), 1e-9);
  EXPECT_EQ(f.out.reference.v.norm(), 0.0);
  EXPECT_LT((f.body.p - stop).norm(), 0.05);
  EXPECT_LT(f.body.v.norm(), 0.05);
}

TYPED_TEST(AutopilotTest, DetectsAStoppedRotorFromItsSpeedAndKeepsFlying) {
  using S = TypeParam;
  Flight<S> f;
  ASSERT_TRUE(f.ap->hold(Eigen::Matrix<S, 3, 1>(0, 0, S(1)), S(0)).ok());
  f.fly(1.0);
  ASSERT_EQ(f.ap->failure_mask(), 0u);
  f.body.stopped = 1u << 3;  // rotor 4 stops
  const double t_stop = f.t();
  double t_detect = -1;
  double z_min = 10, lateral = 0;
  while (f.t() < t_stop + 5.0) {
    f.tick();
    if (t_detect < 0 && f.ap->failure_mask() != 0u) t_detect = f.t();
    if (f.t() > t_stop) {
      z_min = std::min(z_min, f.body.p.z());
      lateral = std::max(lateral, f.body.p.template head<2>().norm());
    }
  }
  ASSERT_GT(t_detect, 0);
  EXPECT_EQ(f.ap->failure_mask(), 1u << 3);
  EXPECT_EQ(f.ap->detected_failures(), 1u << 3);
  // spin-down (tau_down) below half the command, then the detection time
  EXPECT_GE(t_detect - t_stop, 0.05);
  EXPECT_LE(t_detect - t_stop, 0.15);
  EXPECT_EQ(f.out.mode, AutopilotMode::kRotorFailure);
  EXPECT_TRUE(f.out.autopilot_flags & kApRotorFailed);
  EXPECT_TRUE(f.out.autopilot_flags & kApFailureDetected);
  EXPECT_EQ(static_cast<double>(f.out.n(3)), 0.0);
  // A PNPNPN hexacopter without a rotor cannot hold zero yaw moment with margin: yaw is given
  // up and the heading followed (issue 9 part 2), and it still holds position.
  EXPECT_TRUE(f.out.dropped & kAxisYaw);
  EXPECT_TRUE(f.out.autopilot_flags & kApYawDropped);
  EXPECT_TRUE(f.out.reference.follow_heading);
  EXPECT_GT(z_min, 1.0 - 0.1);
  EXPECT_LT(lateral, 0.1);
}

TYPED_TEST(AutopilotTest, BadEventsAreRejectedCountedAndTheCommandStaysFinite) {
  using S = TypeParam;
  using V3 = Eigen::Matrix<S, 3, 1>;
  Flight<S> f;
  f.fly(0.2);
  const S nan = std::numeric_limits<S>::quiet_NaN(), inf = std::numeric_limits<S>::infinity();
  const double t = f.t();
  // IMU: NaN, Inf, the same time again, a time in the past
  EXPECT_EQ(f.ap->on_imu(t + 1e-3, V3(nan, 0, 0), V3(0, 0, S(9.81))), Status::kInvalidArgument);
  EXPECT_EQ(f.ap->on_imu(t + 1e-3, V3(0, 0, 0), V3(0, inf, S(9.81))), Status::kInvalidArgument);
  EXPECT_EQ(f.ap->on_imu(t, V3(0, 0, 0), V3(0, 0, S(9.81))), Status::kInvalidArgument);
  EXPECT_EQ(f.ap->on_imu(t - 0.5, V3(0, 0, 0), V3(0, 0, S(9.81))), Status::kInvalidArgument);
  EXPECT_EQ(f.ap->on_imu(kNaN, V3(0, 0, 0), V3(0, 0, S(9.81))), Status::kInvalidArgument);
  // beyond the IMU's range (max_gyro 35 rad/s, max_specific_force 160 m/s^2): corrupt
  EXPECT_EQ(f.ap->on_imu(t + 1e-3, V3(0, S(-36), 0), V3(0, 0, S(9.81))), Status::kInvalidArgument);
  EXPECT_EQ(f.ap->on_imu(t + 1e-3, V3(0, 0, 0), V3(0, 0, S(1e30))), Status::kInvalidArgument);
  EXPECT_EQ(f.ap->counters().imu_rejected, 7u);
  // pose: NaN, zero quaternion, NaN time, from the future
  EXPECT_LT(static_cast<int>(f.ap->on_pose(t, V3(nan, 0, 1), Eigen::Quaternion<S>::Identity())), 0);
  EXPECT_LT(static_cast<int>(f.ap->on_pose(t, V3(0, 0, 1), Eigen::Quaternion<S>(0, 0, 0, 0))), 0);
  EXPECT_LT(static_cast<int>(f.ap->on_pose(kNaN, V3(0, 0, 1), Eigen::Quaternion<S>::Identity())), 0);
  EXPECT_LT(static_cast<int>(f.ap->on_pose(t + 10.0, V3(0, 0, 1), Eigen::Quaternion<S>::Identity())), 0);
  EXPECT_LT(static_cast<int>(f.ap->on_position(t, V3(0, inf, 1))), 0);
  EXPECT_EQ(f.ap->counters().poses_rejected, 5u);
  // rotor speeds: wrong count, NaN, negative, NULL
  S n[kMaxRotors] = {};
  for (int i = 0; i < 6; ++i) n[i] = S(500);
  EXPECT_EQ(f.ap->on_rotor_speeds(t, n, 4), Status::kInvalidArgument);
  n[2] = nan;
  EXPECT_EQ(f.ap->on_rotor_speeds(t, n, 6), Status::kInvalidArgument);
  n[2] = S(-1);
  EXPECT_EQ(f.ap->on_rotor_speeds(t, n, 6), Status::kInvalidArgument);
  EXPECT_EQ(f.ap->on_rotor_speeds(t, nullptr, 6), Status::kInvalidArgument);
  EXPECT_EQ(f.ap->counters().rotor_speeds_rejected, 4u);
  // the next tick says inputs were rejected, and flies on
  f.tick();
  EXPECT_TRUE(f.out.autopilot_flags & kApRejectedInput);
  EXPECT_EQ(f.out.status, Status::kLimited);
  f.tick();
  EXPECT_FALSE(f.out.autopilot_flags & kApRejectedInput);
  // tick: the same time twice, backwards, NaN: dt = 0, flagged, finite
  const double tt = f.t();
  for (double bad : {tt, tt - 1.0, kNaN}) {
    const AutopilotOutput<S> o = f.ap->tick(bad);
    EXPECT_TRUE(o.autopilot_flags & kApTimeNotIncreasing);
    EXPECT_TRUE(o.n.allFinite());
    EXPECT_TRUE(usable(o.status));
  }
  f.fly(1.0);
  EXPECT_LT((f.body.p - Eigen::Vector3d(0, 0, 1)).norm(), 0.01);  // nothing of it reached the vehicle
}

TYPED_TEST(AutopilotTest, BadCallsGetAStatusAndChangeNothing) {
  using S = TypeParam;
  Flight<S> f;
  EXPECT_EQ(f.ap->set_failure_mask(1u << 6).status, Status::kInvalidArgument);  // FireFly has 6 rotors
  EXPECT_EQ(f.ap->set_failure_mask(1u << 31).status, Status::kInvalidArgument);
  EXPECT_EQ(f.ap->failure_mask(), 0u);
  EXPECT_EQ(f.ap->hold(Eigen::Matrix<S, 3, 1>(S(kNaN), 0, 1), S(0)).status, Status::kInvalidArgument);
  EXPECT_EQ(f.ap->hold(Eigen::Matrix<S, 3, 1>(0, 0, 1), S(kNaN)).status, Status::kInvalidArgument);
  EXPECT_EQ(f.ap->hold(Eigen::Matrix<S, 3, 1>(S(2e6), 0, 1), S(0)).status, Status::kInvalidArgument);
  EXPECT_EQ(f.ap->hold(Eigen::Matrix<S, 3, 1>(0, S(-1e30), 1), S(0)).status, Status::kInvalidArgument);
  trajectory::Trajectory<11, S> empty;
  EXPECT_EQ(f.ap->follow(empty, 0.0).status, Status::kInvalidArgument);
  trajectory::Trajectory<11, S> one(3, std::vector<S>{S(1)});
  EXPECT_EQ(f.ap->follow(one, kNaN).status, Status::kInvalidArgument);
  // options
  AutopilotOptions<S> o;
  o.descent_timeout = o.pose_timeout;
  Autopilot<S> b;
  EXPECT_EQ(b.configure(f.g.template cast<S>(), o).status, Status::kInvalidArgument);
  o = AutopilotOptions<S>();
  o.gains.jerk_omega = -1;
  EXPECT_EQ(b.configure(f.g.template cast<S>(), o).status, Status::kInvalidArgument);
  RotorGeometry<S> bad = f.g.template cast<S>();
  bad.mass = S(0);
  EXPECT_LT(static_cast<int>(b.configure(bad).status), 0);
  EXPECT_FALSE(b.configured());
  // not configured: every call refuses, tick says so
  EXPECT_EQ(b.on_imu(0.001, Eigen::Matrix<S, 3, 1>::Zero(), Eigen::Matrix<S, 3, 1>::Zero()), Status::kInvalidArgument);
  const AutopilotOutput<S> nc = b.tick(0.001);
  EXPECT_EQ(nc.status, Status::kNotAvailable);
  EXPECT_TRUE(nc.autopilot_flags & kApNotConfigured);
}

TYPED_TEST(AutopilotTest, FailingEveryRotorGivesZeroCommandsAndInfeasible) {
  using S = TypeParam;
  Flight<S> f;
  f.fly(0.1);
  EXPECT_EQ(f.ap->set_failure_mask(0x3fu).status, Status::kInfeasible);
  f.rotor_speeds_on = false;
  f.tick();
  EXPECT_EQ(f.out.status, Status::kInfeasible);
  EXPECT_TRUE(f.out.autopilot_flags & kApInfeasible);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(static_cast<double>(f.out.n(i)), 0.0);
  // and back
  EXPECT_TRUE(usable(f.ap->set_failure_mask(0u).status));
  f.tick();
  EXPECT_TRUE(usable(f.out.status));
  EXPECT_GT(static_cast<double>(f.out.n(0)), 100.0);
}

TEST(Autopilot, DeterministicBitForBit) {
  Flight<double> a, b;
  ASSERT_TRUE(a.ap->hold(Eigen::Vector3d(0.2, 0.1, 1.1), 0.3).ok());
  ASSERT_TRUE(b.ap->hold(Eigen::Vector3d(0.2, 0.1, 1.1), 0.3).ok());
  for (int i = 0; i < 2000; ++i) {
    a.tick();
    b.tick();
    ASSERT_EQ(std::memcmp(a.out.n.data(), b.out.n.data(), sizeof(double) * 6), 0) << "tick " << i;
  }
}

// The Autopilot is the composition of the paper's parts: the same events through a PoseEkf,
// the PositionController (eq 9-14), the RateController and the Allocator (eq 17), wired by
// hand, give the same rotor speeds to the last bit.
TEST(Autopilot, EqualsThePartsComposedByHand) {
  Flight<double> f;
  const Eigen::Vector3d target(0.4, 0.0, 1.2);
  ASSERT_TRUE(f.ap->hold(target, 0.2).ok());
  const AutopilotOptions<double> o;
  auto ekf = std::make_unique<PoseEkf<double>>();
  PoseEkfInitialState<double> init;
  init.p_W = f.body.p;
  init.q_WB = f.body.q();
  init.sigma_position = init.sigma_velocity = init.sigma_attitude = 0.05;
  ASSERT_TRUE(ekf->initialize(o.ekf, init).ok());
  PositionController<double> pc;
  ASSERT_TRUE(pc.set_gains(PositionGains<double>::from(o.gains)).ok());
  PositionLimits<double> pl;
  double tmax = 0;
  for (int i = 0; i < 6; ++i) tmax += f.g.rotor(i).k_n * f.g.rotor(i).n_max * f.g.rotor(i).n_max;
  pl.thrust_max = tmax / f.g.mass;
  // the braking rule's bound (RollPitchRatesAreBoundedByTheBrakingAuthority checks its value)
  pl.rate_max_xy = f.ap->rate_limit_xy();
  ASSERT_TRUE(pc.set_limits(pl).ok());
  RateController<double> rc;
  Allocator<double> alloc;
  ASSERT_TRUE(alloc.set_geometry(f.g).ok());
  double last_t = 0;
  for (int i = 0; i < 1500; ++i) {
    f.tick();
    const double t = f.t();
    // the Autopilot's clock is integer microseconds: periods and dt are differences of those
    Time now, before;
    ASSERT_TRUE(Time::from_seconds(t, &now) && Time::from_seconds(last_t, &before));
    ASSERT_TRUE(ekf->predict(f.body.w, f.body.f_B(), now - before).ok());
    if (f.k % 50 == 0) ekf->update_pose(f.body.p, f.body.q(), t);
    const PoseEkfEstimate<double> e = ekf->estimate();
    VehicleState<double> s;
    s.p_W = e.p_W;
    s.v_W = e.v_W;
    s.q_WB = e.q_WB;
    s.a_W = e.a_W;
    s.w_B = e.w_B;
    FlatReference<double> r;
    r.p = target;
    r.yaw = 0.2;
    const double dt = i == 0 ? 0.0 : diff_seconds<double>(now, before);
    const auto u = rc.update(pc.update(r, s, dt), s.w_B);
    const auto n = alloc.allocate(u.u_i).n;
    last_t = t;
    for (int j = 0; j < 6; ++j) ASSERT_EQ(f.out.n(j), n(j)) << "tick " << i << " rotor " << j;
  }
}

}  // namespace
}  // namespace flatrate

namespace flatrate {
namespace {

// A caller's reference stream (set_reference every tick along a circle in closed form): the
// vehicle tracks it; the reference flown is the one given, field for field; when the stream
// stops, the reference brakes from the last one's position and velocity (velocity continuous,
// the deceleration ramping up to brake_acceleration) to the stop point of ramped_stop_distance
// and holds there.
TEST(Autopilot, FliesTheCallersReferenceThenBrakesToAHoldWhenItStops) {
  Flight<double> f;
  const double r = 0.5, w = 1.5, zc = 1.0;  // circle radius [m], rate [rad/s], height [m]
  const Eigen::Vector3d c = f.body.p + Eigen::Vector3d(-r, 0, zc - f.body.p.z());
  auto circle = [&](double t) {
    FlatReference<double> ref;
    const double a = w * t, s = std::sin(a), co = std::cos(a);
    ref.p = c + Eigen::Vector3d(r * co, r * s, 0);
    ref.v = Eigen::Vector3d(-r * w * s, r * w * co, 0);
    ref.a = Eigen::Vector3d(-r * w * w * co, -r * w * w * s, 0);
    ref.j = Eigen::Vector3d(r * w * w * w * s, -r * w * w * w * co, 0);
    ref.snap = Eigen::Vector3d(r * w * w * w * w * co, r * w * w * w * w * s, 0);
    ref.yaw = 0.1;
    return ref;
  };
  // fly to the circle's start first
  ASSERT_TRUE(f.ap->hold(circle(0).p, 0.1).ok());
  f.fly(4.0);
  double err2 = 0;
  int n = 0;
  const double t0 = f.t();
  for (int i = 0; i < 6000; ++i) {
    const double tau = f.t() + kDt - t0;
    const FlatReference<double> ref = circle(tau);
    ASSERT_TRUE(f.ap->set_reference(f.t() + kDt, ref).ok());
    f.tick();
    ASSERT_EQ(f.out.mode, AutopilotMode::kTracking) << i;
    EXPECT_STREQ(f.out.reason, "following the caller's reference");
    ASSERT_EQ(f.out.reference.p, ref.p);
    ASSERT_EQ(f.out.reference.snap, ref.snap);
    ASSERT_EQ(f.out.reference.yaw, ref.yaw);
    if (i >= 2000) {
      err2 += (f.body.p - ref.p).squaredNorm();
      ++n;
    }
  }
  EXPECT_LT(std::sqrt(err2 / n), 0.02);  // tracks the stream (measured: see the log)
  std::printf("[autopilot] caller's circle r %.1f m at %.2f m/s: RMS %.4f m\n", r, r * w, std::sqrt(err2 / n));
  // The stream stops: within the timeout the last reference is flown, then braking.
  const FlatReference<double> last = circle(f.t() - t0);
  f.tick();
  EXPECT_STREQ(f.out.reason, "following the caller's reference");
  const AutopilotOptions<double> o;
  f.fly(o.reference_timeout.seconds());
  EXPECT_EQ(f.out.mode, AutopilotMode::kHolding);
  const double A = o.brake_acceleration;
  const double J = 0.5 * kGravity * f.ap->rate_limit_xy();  // the deceleration's ramp
  const double T = last.v.norm() / A + A / J / 2;
  Eigen::Vector3d v_prev = f.out.reference.v;
  for (int i = 0; i < static_cast<int>(T / kDt) + 200; ++i) {
    f.tick();
    const Eigen::Vector3d dv = f.out.reference.v - v_prev;
    EXPECT_LE(dv.norm(), A * kDt * (1 + 1e-9) + 1e-12) << i;  // continuous, bounded deceleration
    v_prev = f.out.reference.v;
  }
  EXPECT_EQ(f.out.reference.v, Eigen::Vector3d::Zero());
  // the stop point of a braking from the last reference's state, +- two ticks of travel
  const Eigen::Vector3d stop = last.p + last.v.normalized() * ramped_stop_distance(last.v.norm(), A, J);
  EXPECT_LT((f.out.reference.p - stop).norm(), last.v.norm() * 2 * kDt + 1e-9);
  EXPECT_EQ(f.out.reference.yaw, last.yaw);
}

// Replanning in flight (issue 25 part 5): at t_h the autopilot hands over to a trajectory
// planned from reference_at(t_h) to a new goal. The reference flown continues with no step up
// to snap, and the rotor commands at the hand-over change by no more than the largest
// tick-to-tick change of the same flight without one (the target).
TEST(Autopilot, HandsOverToATrajectoryPlannedFromItsReferenceWithoutAStep) {
  Eigen::Matrix<double, 3, 3> W;
  W << 0, 1.5, 2.0, 0, 0.5, 1.5, 1, 1.3, 1;
  trajectory::Limits<double> lim;
  lim.velocity = 1.5;
  lim.acceleration = 2.0;
  const auto first = trajectory::plan<11, double>(trajectory::make_waypoint_problem<double>(W), lim);
  ASSERT_TRUE(first.ok()) << first.message.c_str();
  const double t0 = 0.5, T = first.trajectory.total_time();
  auto max_step = [](const Eigen::VectorXd& a, const Eigen::VectorXd& b) { return (a - b).cwiseAbs().maxCoeff(); };
  // The same flight without a hand-over: the largest tick-to-tick change of the commands.
  double largest = 0;
  {
    Flight<double> f;
    ASSERT_TRUE(f.ap->follow(first.trajectory, t0).ok());
    Eigen::VectorXd prev = f.n_cmd;
    while (f.t() < t0 + T + 1.0) {
      f.tick();
      largest = std::max(largest, max_step(f.n_cmd, prev));
      prev = f.n_cmd;
    }
  }
  for (double frac : {0.3, 0.55, 0.8}) {
    Flight<double> f;
    ASSERT_TRUE(f.ap->follow(first.trajectory, t0).ok());
    const double t_h = t0 + frac * T;
    while (f.t() + kDt < t_h - 1e-9) f.tick();
    trajectory::Sample<double> s;
    // refused before it: outside the trajectory, before the last tick, a hold
    EXPECT_EQ(f.ap->reference_at(t0 - 0.1, &s).status, Status::kInvalidArgument);
    EXPECT_EQ(f.ap->reference_at(t0 + T + 0.1, &s).status, Status::kInvalidArgument);
    ASSERT_TRUE(f.ap->reference_at(f.t() + kDt, &s).ok());
    const Eigen::Vector3d goal(-0.5, 1.0, 1.4);
    Eigen::Matrix<double, 3, 2> W2;
    W2.col(0) = s.p;
    W2.col(1) = goal;
    auto pb = trajectory::make_waypoint_problem<double>(W2);
    ASSERT_TRUE(trajectory::fix_start_state(pb, trajectory::StartState<double>::from_sample(s)).ok());
    const auto next = trajectory::plan<11, double>(pb, lim);
    ASSERT_TRUE(next.ok()) << next.message.c_str();
    // a trajectory that starts at rest where the reference is: its velocity steps
    const auto rest = trajectory::plan<11, double>(trajectory::make_waypoint_problem<double>(W2), lim);
    ASSERT_TRUE(rest.ok());
    const Error stepped = f.ap->handover(rest.trajectory, f.t() + kDt);
    EXPECT_EQ(stepped.status, Status::kInvalidArgument);
    EXPECT_NE(std::string(stepped.message.c_str()).find("velocity"), std::string::npos) << stepped.message.c_str();
    EXPECT_EQ(f.ap->handover(next.trajectory, f.t() - kDt).status, Status::kInvalidArgument);  // before the last tick
    EXPECT_EQ(f.ap->handover(next.trajectory, t0 + T + 1.0).status, Status::kInvalidArgument);  // after the end
    ASSERT_TRUE(f.ap->handover(next.trajectory, f.t() + kDt).ok());
    const Eigen::VectorXd before = f.n_cmd;
    f.tick();
    const double jump = max_step(f.n_cmd, before);
    EXPECT_LE(jump, largest) << "hand-over at " << frac << " of the trajectory";
    // the reference flown at t_h is both trajectories' sample there
    const trajectory::Sample<double> old_s = first.trajectory.sample(f.t() - t0);
    EXPECT_LT((f.out.reference.p - old_s.p).norm(), 1e-9);
    EXPECT_LT((f.out.reference.v - old_s.v).norm(), 1e-9);
    EXPECT_LT((f.out.reference.a - old_s.a).norm(), 1e-9);
    EXPECT_LT((f.out.reference.j - old_s.j).norm(), 1e-8);
    EXPECT_LT((f.out.reference.snap - old_s.snap).norm(), 1e-7);
    std::printf("[autopilot] hand-over at %.2f of the trajectory: command step %.3f rad/s, largest without %.3f\n",
                frac, jump, largest);
    while (f.t() < t_h + next.trajectory.total_time() + 2.0) f.tick();
    EXPECT_EQ(f.out.mode, AutopilotMode::kHolding);
    EXPECT_LT((f.body.p - goal).norm(), 0.01);
  }
  // nothing to hand over from
  Flight<double> h;
  ASSERT_TRUE(h.ap->hold(Eigen::Vector3d(0, 0, 1), 0.0).ok());
  h.tick();
  trajectory::Sample<double> s;
  EXPECT_EQ(h.ap->reference_at(h.t(), &s).status, Status::kNotAvailable);
  EXPECT_EQ(h.ap->handover(first.trajectory, h.t() + kDt).status, Status::kNotAvailable);
}

// Bad references are refused with a status and change nothing: the reference flown stays.
TEST(Autopilot, BadCallersReferencesAreRefused) {
  Flight<double> f;
  FlatReference<double> ref;
  ref.p = f.body.p;
  ASSERT_TRUE(f.ap->set_reference(f.t(), ref).ok());
  f.tick();
  const Eigen::Vector3d flown = f.out.reference.p;
  auto refused = [&](FlatReference<double> bad, double t, const char* what) {
    const Error e = f.ap->set_reference(t, bad);
    EXPECT_EQ(e.status, Status::kInvalidArgument) << what;
    EXPECT_GT(std::strlen(e.message.c_str()), 0u) << what;
  };
  FlatReference<double> b = ref;
  b.v.x() = kNaN;
  refused(b, f.t(), "NaN velocity");
  b = ref;
  b.snap.z() = std::numeric_limits<double>::infinity();
  refused(b, f.t(), "inf snap");
  b = ref;
  b.yaw_acceleration = kNaN;
  refused(b, f.t(), "NaN yaw acceleration");
  b = ref;
  b.p.x() = 2e6;
  refused(b, f.t(), "beyond 1e6 m");
  refused(ref, f.t() - 0.5, "time going backwards");
  refused(ref, kNaN, "NaN time");
  f.tick();
  EXPECT_EQ(f.out.reference.p, flown);
  Autopilot<double> unconfigured;
  EXPECT_EQ(unconfigured.set_reference(0.0, ref).status, Status::kNotAvailable);
}

// An Autopilot with an ExternalEstimator holds no EKF (a tenth of the size), refuses sensor
// events, and flies the caller's state exactly as the EKF Autopilot does on the same state.
TEST(Autopilot, ExternalEstimatorHoldsNoEkfAndFliesTheSame) {
  using External = Autopilot<double, Eigen::Dynamic, ExternalEstimator>;
  static_assert(sizeof(Autopilot<double>) - sizeof(External) >= sizeof(PoseEkf<double>), "no EKF memory");
  std::printf("[autopilot] sizeof Autopilot<double>: %zu B, with ExternalEstimator %zu B\n", sizeof(Autopilot<double>),
              sizeof(External));
  Flight<double> f;
  auto ext = std::make_unique<External>();
  ASSERT_TRUE(ext->configure(f.g, AutopilotOptions<double>()).ok());
  EXPECT_EQ(ext->on_imu(0.001, Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, kGravity)), Status::kNotAvailable);
  EXPECT_EQ(ext->on_pose(0.001, Eigen::Vector3d::Zero(), Eigen::Quaterniond::Identity()), Status::kNotAvailable);
  EXPECT_EQ(ext->tick(0.001).mode, AutopilotMode::kWaiting);  // no estimate of its own
  const Eigen::Vector3d target = f.body.p + Eigen::Vector3d(0.3, -0.2, 0.4);
  ASSERT_TRUE(f.ap->hold(target, 0.3).ok());
  ASSERT_TRUE(ext->hold(target, 0.3).ok());
  for (int i = 0; i < 2000; ++i) {
    f.body.step(f.n_cmd, kDt);
    ++f.k;
    VehicleState<double> s;
    s.p_W = f.body.p;
    s.v_W = f.body.v;
    s.q_WB = f.body.q();
    s.w_B = f.body.w;
    s.a_W = f.body.q() * f.body.f_B() - Eigen::Vector3d(0, 0, kGravity);  // a perfect accelerometer
    const auto a = f.ap->tick(f.t(), s);
    const auto b = ext->tick(f.t(), s);
    for (int j = 0; j < f.g.num_rotors; ++j) ASSERT_EQ(a.n(j), b.n(j)) << i;
    for (int j = 0; j < f.g.num_rotors; ++j) f.n_cmd(j) = a.n(j);
  }
  EXPECT_LT((f.body.p - target).norm(), 0.05);
}

// Poses 250 ms late through the Autopilot (told the latency): the flight holds as well as with
// poses on time, and no pose is refused.
TEST(Autopilot, PosesLateBy250MsAreFusedAtTheirCaptureTime) {
  AutopilotOptions<double> o;
  o.ekf.pose_latency = 0.25;
  Flight<double> f(o);
  f.poses_on = false;
  const Eigen::Vector3d target = f.body.p + Eigen::Vector3d(0.5, 0.2, 0.3);
  ASSERT_TRUE(f.ap->hold(target, 0.0).ok());
  struct Pose {
    double t;
    Eigen::Vector3d p;
    Eigen::Quaterniond q;
  };
  std::vector<Pose> sent;
  std::size_t next = 0;
  double err2 = 0;
  int n = 0;
  for (int i = 0; i < 8000; ++i) {
    f.tick();
    if (f.k % 50 == 0) sent.push_back({f.t(), f.body.p, f.body.q()});
    while (next < sent.size() && sent[next].t + 0.25 <= f.t() + 1e-9) {
      EXPECT_EQ(f.ap->on_pose(sent[next].t, sent[next].p, sent[next].q), Status::kOk) << i;
      ++next;
    }
    if (i > 4000) {
      err2 += (f.body.p - target).squaredNorm();
      ++n;
    }
  }
  EXPECT_EQ(f.ap->counters().poses_rejected, 0u);
  EXPECT_EQ(f.ap->counters().poses_fused, next);  // every pose sent (the start was initialize())
  EXPECT_NE(f.out.mode, AutopilotMode::kDegradedHold);
  EXPECT_LT(std::sqrt(err2 / n), 0.01);
}


// --- time over a link and the IMU watchdog (issue 27, N10) ---------------------------------

// One IMU sample stamped 1e6 s ahead (and one at the largest stamp there is) used to move the
// autopilot's clock: every real sample after it was refused as "not after the last", the
// estimate froze and the flight with it. Now it is refused and counted, the tick on it runs at
// the previous tick's time, and the real samples that follow fly on: the body (BodySim, not
// the estimate) stays at the hold point.
TYPED_TEST(AutopilotTest, OneFutureStampedImuSampleIsRefusedAndCannotFreezeTheEstimate) {
  using S = TypeParam;
  using V3 = Eigen::Matrix<S, 3, 1>;
  Flight<S> f;
  const Eigen::Vector3d target(0, 0, 1.2);
  ASSERT_TRUE(f.ap->hold(target.cast<S>(), S(0)).ok());
  f.fly(3.0);
  const V3 g(0, 0, S(kGravity));
  for (const Time bogus : {Time(f.ap->imu_time().us + 1000000000000), Time(INT64_MAX)}) {
    EXPECT_EQ(f.ap->on_imu(bogus, V3::Zero(), g), Status::kInvalidArgument);
    // the flight loop ticks on the sample's stamp: that tick runs at the previous one's time
    const AutopilotOutput<S> o = f.ap->tick(bogus);
    EXPECT_TRUE(o.autopilot_flags & kApRejectedInput);
    EXPECT_TRUE(o.autopilot_flags & kApTimeNotIncreasing);
    EXPECT_NE(o.mode, AutopilotMode::kWaiting);
    f.fly(2.0);
    EXPECT_EQ(f.out.mode, AutopilotMode::kHolding);
    EXPECT_FALSE(f.out.autopilot_flags & (kApRejectedInput | kApClockJump | kApImuStale));
  }
  const AutopilotCounters c = f.ap->counters();
  EXPECT_EQ(c.imu_rejected, 2u);   // the two bogus samples, none of the real ones
  EXPECT_EQ(c.time_rejected, 1u);  // INT64_MAX is no time at all (invalid), 1e6 s ahead is
  EXPECT_EQ(c.clock_resyncs, 0u);
  EXPECT_NEAR(f.ap->imu_time().seconds(), f.t(), 1e-6);
  EXPECT_LT((f.body.p - target).norm(), 0.01);
  EXPECT_LT(f.body.v.norm(), 0.01);
  // a pose and rotor speeds from the future are refused too (counted, nothing fused)
  const double t = f.t();
  EXPECT_LT(static_cast<int>(f.ap->on_pose(t + 1e6, V3(0, 0, 5), Eigen::Quaternion<S>::Identity())), 0);
  S n[kMaxRotors] = {};
  EXPECT_EQ(f.ap->on_rotor_speeds(t + 1e6, n, f.g.num_rotors), Status::kInvalidArgument);
  EXPECT_EQ(f.ap->counters().time_rejected, 3u);
  f.fly(1.0);
  EXPECT_EQ(f.ap->failure_mask(), 0u);
  EXPECT_LT((f.body.p - target).norm(), 0.01);
}

// A legitimate jump of the sender's clock (forward by 1000 s, then back by 2000 s: a plant
// restarted): clock_resync_samples consistent samples on the new clock restart the estimate
// there, the tick says so (kApClockResync), and the vehicle keeps holding where it was.
TYPED_TEST(AutopilotTest, AClockJumpIsTakenAfterARunOfConsistentSamples) {
  using S = TypeParam;
  Flight<S> f;
  const Eigen::Vector3d target(0.2, 0, 1.0);
  ASSERT_TRUE(f.ap->hold(target.cast<S>(), S(0)).ok());
  f.fly(3.0);
  const int n = f.ap->options().clock_resync_samples;
  for (const double jump : {1000.0, -2000.0}) {
    const std::uint64_t resyncs = f.ap->counters().clock_resyncs;
    const std::uint64_t rejected = f.ap->counters().imu_rejected;
    f.clock_offset += jump;
    for (int i = 1; i < n; ++i) {
      f.tick();
      EXPECT_TRUE(f.out.autopilot_flags & kApClockJump) << i;
      EXPECT_FALSE(f.out.autopilot_flags & kApClockResync) << i;
    }
    f.tick();  // the n-th: the new clock
    EXPECT_TRUE(f.out.autopilot_flags & kApClockResync);
    EXPECT_EQ(f.out.status, Status::kLimited);
    EXPECT_EQ(f.ap->counters().clock_resyncs, resyncs + 1);
    EXPECT_EQ(f.ap->counters().imu_rejected, rejected + static_cast<std::uint64_t>(n - 1));
    EXPECT_NEAR(f.ap->imu_time().seconds(), f.clock(), 1e-6);
    f.tick();
    EXPECT_FALSE(f.out.autopilot_flags & (kApClockResync | kApClockJump | kApRejectedInput));
    f.fly(3.0);
    EXPECT_EQ(f.out.mode, AutopilotMode::kHolding);
    EXPECT_EQ(f.out.status, Status::kOk);
    EXPECT_LT((f.body.p - target).norm(), 0.02);  // it held where it was, through the jump
    EXPECT_LT(f.body.v.norm(), 0.02);
  }
}

// The watchdog: no IMU sample accepted for 50 ms (imu_timeout) while the ticks go on: a
// controlled descent, said in the mode and flags, open loop on the vehicle model; when samples
// come back it brakes to a hold.
TYPED_TEST(AutopilotTest, NoImuFor50MsGivesTheControlledDescentUntilSamplesReturn) {
  using S = TypeParam;
  Flight<S> f;
  ASSERT_TRUE(f.ap->hold(Eigen::Matrix<S, 3, 1>(0, 0, S(2)), S(0)).ok());
  f.fly(4.0);
  ASSERT_LT((f.body.p - Eigen::Vector3d(0, 0, 2)).norm(), 0.01);
  f.imu_on = false;
  f.fly(0.049);
  EXPECT_EQ(f.out.mode, AutopilotMode::kHolding);
  f.fly(0.002);
  ASSERT_EQ(f.out.mode, AutopilotMode::kDegradedDescent);
  EXPECT_TRUE(f.out.autopilot_flags & kApImuStale);
  EXPECT_EQ(f.out.status, Status::kLimited);
  EXPECT_NE(std::string(f.out.reason).find("IMU"), std::string::npos);
  // 0.25 s to reach descent_rate at brake_acceleration (0.5 / 2), then it sinks at 0.5 m/s
  f.fly(0.7);
  EXPECT_EQ(f.out.mode, AutopilotMode::kDegradedDescent);
  EXPECT_NEAR(f.body.v.z(), -0.5, 0.05);
  EXPECT_LT(f.body.v.template head<2>().norm(), 0.05);
  // samples are back (a 0.75 s gap: bridged after the run that confirms it): brake, hold
  f.imu_on = true;
  f.fly(2.0);
  EXPECT_EQ(f.out.mode, AutopilotMode::kHolding);
  EXPECT_FALSE(f.out.autopilot_flags & kApImuStale);
  f.fly(3.0);
  EXPECT_LT(f.body.v.norm(), 0.02);
  EXPECT_GT(f.body.p.z(), 1.2);
}

// --- the floor (issue 27, N9) --------------------------------------------------------------

TYPED_TEST(AutopilotTest, HoldsAndReferencesBelowTheFloorAreRefused) {
  using S = TypeParam;
  using V3 = Eigen::Matrix<S, 3, 1>;
  Flight<S> f;
  f.fly(0.1);
  EXPECT_EQ(static_cast<double>(f.ap->options().floor), 0.0);  // the ground of a z-up world
  const Error e = f.ap->hold(V3(0, 0, S(-10)), S(0));
  EXPECT_EQ(e.status, Status::kInvalidArgument);
  EXPECT_NE(std::string(e.message.c_str()).find("below the floor"), std::string::npos) << e.message.c_str();
  EXPECT_EQ(f.ap->hold(V3(0, 0, S(-1e-3)), S(0)).status, Status::kInvalidArgument);
  FlatReference<S> r;
  r.p = V3(0, 0, S(-0.5));
  EXPECT_EQ(f.ap->set_reference(f.t(), r).status, Status::kInvalidArgument);
  // a trajectory that ends below the floor
  trajectory::Trajectory<11, S> down(3, std::vector<S>{S(2)});
  down.normalized(0, 2).coefficients()(0) = S(1);
  down.normalized(0, 2).coefficients()(1) = S(-2);  // z = 1 - 2 tau = 1 - t: -1 at t = 2
  EXPECT_EQ(f.ap->follow(down, f.t()).status, Status::kInvalidArgument);
  // nothing of it reached the vehicle: it holds where it was
  f.fly(1.0);
  EXPECT_EQ(f.out.mode, AutopilotMode::kHolding);
  EXPECT_LT((f.body.p - Eigen::Vector3d(0, 0, 1)).norm(), 0.01);
  // on the floor is allowed; a lower floor (or none) allows lower points
  EXPECT_TRUE(f.ap->hold(V3(0, 0, 0), S(0)).ok());
  AutopilotOptions<S> o;
  o.floor = -std::numeric_limits<S>::infinity();
  Flight<S> g(o);
  EXPECT_TRUE(g.ap->hold(V3(0, 0, S(-10)), S(0)).ok());
  o.floor = std::numeric_limits<S>::quiet_NaN();
  Autopilot<S> b;
  EXPECT_EQ(b.configure(f.g.template cast<S>(), o).status, Status::kInvalidArgument);
}

TEST(Autopilot, TimeAndWatchdogOptionsAreValidated) {
  const RotorGeometryD g = make_firefly<double>();
  Autopilot<double> a;
  // integer microseconds: zero, negative and above 10 s refused (a NaN cannot be given here;
  // the C ABI refuses it when it converts seconds, c_api_autopilot_floor_test.c)
  for (Time bad : {micros(0), micros(-1000000), micros(10000001)}) {
    AutopilotOptions<double> o;
    o.max_time_jump = bad;
    EXPECT_EQ(a.configure(g, o).status, Status::kInvalidArgument) << bad.us;
    o = AutopilotOptions<double>();
    o.imu_timeout = bad;
    EXPECT_EQ(a.configure(g, o).status, Status::kInvalidArgument) << bad.us;
  }
  for (int bad : {0, -1, 1001}) {
    AutopilotOptions<double> o;
    o.clock_resync_samples = bad;
    EXPECT_EQ(a.configure(g, o).status, Status::kInvalidArgument) << bad;
  }
}

}  // namespace
}  // namespace flatrate
