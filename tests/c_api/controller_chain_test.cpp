// The C ABI's controller is a thin door to the Autopilot's control chain (issue 23, part 3):
// fed the same external state and reference over a whole flight (a planned trajectory, a push
// that saturates the rotors, a rotor failure, the hold after the end), flatrate_controller_step
// and Autopilot::tick(t, state) give bit-identical rotor commands at every tick. The state is
// recorded from a rigid body (tests/autopilot/body_sim.hpp) flown by the Autopilot's commands.
// The comparison can fail: a controller whose options differ in one default (no height
// integral, as flatrate_controller_* had before) is shown to differ on the same flight.
#include <gtest/gtest.h>

#include <cstring>
#include <limits>
#include <vector>

#include "../autopilot/body_sim.hpp"
#include "flatrate/autopilot/autopilot.hpp"
#include "flatrate/flatrate.h"
#include "flatrate/trajectory/planner.hpp"

namespace flatrate {
namespace {

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

struct CController {
  flatrate_vehicle* vehicle = nullptr;
  flatrate_controller* controller = nullptr;
  explicit CController(const flatrate_controller_options* o = nullptr) {
    EXPECT_EQ(flatrate_vehicle_create_firefly(&vehicle), FLATRATE_OK);
    EXPECT_EQ(flatrate_controller_create(vehicle, o, &controller), FLATRATE_OK) << flatrate_last_error();
  }
  ~CController() {
    flatrate_controller_destroy(controller);
    flatrate_vehicle_destroy(vehicle);
  }
  int step(const trajectory::Sample<double>& s, bool inside, const VehicleState<double>& x, double dt,
           flatrate_command* c) {
    flatrate_reference r{};
    r.struct_size = sizeof r;
    for (int k = 0; k < 3; ++k) {
      r.p[k] = s.p(k);
      r.v[k] = inside ? s.v(k) : 0.0;
      r.a[k] = inside ? s.a(k) : 0.0;
      r.j[k] = inside ? s.j(k) : 0.0;
      r.snap[k] = inside ? s.snap(k) : 0.0;
    }
    flatrate_state st{};
    st.struct_size = sizeof st;
    for (int k = 0; k < 3; ++k) {
      st.p_W[k] = x.p_W(k);
      st.v_W[k] = x.v_W(k);
      st.a_W[k] = x.a_W(k);
      st.w_B[k] = x.w_B(k);
    }
    st.q_WB[0] = x.q_WB.w();
    st.q_WB[1] = x.q_WB.x();
    st.q_WB[2] = x.q_WB.y();
    st.q_WB[3] = x.q_WB.z();
    c->struct_size = sizeof *c;
    return flatrate_controller_step(controller, &r, &st, dt, c);
  }
};

// One flight of both with the outer loop `outer` (INDI: fed the body's rotor speeds, read
// with indi.measured_rotors), and a C controller `other` whose options `differ` changes; both
// with the rotor drag `drag` fed forward.
void fly_both(OuterLoopType outer, void (*differ)(flatrate_controller_options*),
              const Eigen::Vector3d& drag = Eigen::Vector3d::Zero()) {
  const RotorGeometryD g = make_firefly<double>();
  Eigen::Matrix<double, 3, 3> W;
  W << 0, 1.5, 2.0, 0, 0.5, 1.5, 1, 1.3, 1;
  const auto pb = trajectory::make_waypoint_problem<double>(W, trajectory::Cost::kSnap);
  trajectory::Limits<double> lim;
  lim.velocity = 1.5;
  lim.acceleration = 2.0;
  const auto pr = trajectory::plan<11, double>(pb, lim);
  ASSERT_TRUE(usable(pr.status)) << pr.message.c_str();
  const auto& traj = pr.trajectory;
  const double t0 = 0.2, T = traj.total_time();

  const bool indi = outer == OuterLoopType::kIndi;
  AutopilotOptions<double> ao;
  ao.outer_loop = outer;
  ao.indi_measured_rotors = indi;
  ao.rotor_drag = drag;
  AutopilotD ap;
  ASSERT_TRUE(ap.configure(g, ao).ok());
  ASSERT_TRUE(ap.follow(traj, t0).ok());
  flatrate_controller_options so;
  so.struct_size = sizeof so;
  ASSERT_EQ(flatrate_controller_options_init(&so), FLATRATE_OK);
  so.outer_loop = static_cast<int32_t>(outer);
  so.indi.measured_rotors = indi ? 1 : 0;
  for (int i = 0; i < 3; ++i) so.rotor_drag[i] = drag(i);
  CController same(&so);
  flatrate_controller_options changed = so;
  differ(&changed);  // the one difference
  CController other(&changed);

  testing_util::BodySim body(g);
  body.p = Eigen::Vector3d(0.0, 0.0, 0.98);  // 2 cm below the start: the height integral works
  const double t_push = t0 + 0.4 * T, t_fail = t0 + 0.7 * T, t_end = t0 + T + 1.5;
  long ticks = 0, saturated = 0, after_failure = 0, differ_other = 0, limited = 0;

  for (long k = 0;; ++k) {
    const double t = 1e-3 * static_cast<double>(k);
    if (t > t_end) break;
    if (k > 0 && std::abs(t - t_fail) < 5e-4) {
      body.stopped = 1u;  // rotor 1 stops; both controllers are told
      ASSERT_EQ(static_cast<int>(ap.set_failure_mask(1u).status), static_cast<int>(Status::kLimited));
      ASSERT_EQ(flatrate_controller_set_failure_mask(same.controller, 1u), FLATRATE_LIMITED);
      ASSERT_EQ(flatrate_controller_set_failure_mask(other.controller, 1u), FLATRATE_LIMITED);
    }
    // a hard push for 0.15 s: the commands saturate the rotors
    body.a_ext = t >= t_push && t < t_push + 0.15 ? Eigen::Vector3d(14.0, -9.0, -6.0) : Eigen::Vector3d::Zero();
    VehicleState<double> x;
    x.p_W = body.p;
    x.v_W = body.v;
    x.q_WB = body.q();
    x.a_W = body.a;
    x.w_B = body.w;
    if (indi && k > 0) {  // the rotor speeds the body has now, to both
      ASSERT_EQ(static_cast<int>(ap.on_rotor_speeds(t, body.n, 6)), static_cast<int>(Status::kOk));
      ASSERT_EQ(flatrate_controller_rotor_speeds(same.controller, body.n, 6), FLATRATE_OK);
      ASSERT_EQ(flatrate_controller_rotor_speeds(other.controller, body.n, 6), FLATRATE_OK);
    }
    const AutopilotD::Output out = ap.tick(t, x);
    // The reference the Autopilot flies (its sample, held at the ends; a 3D trajectory: yaw 0).
    // (its clock: integer microseconds, the time since the start as their difference)
    Time start;
    ASSERT_TRUE(Time::from_seconds(t0, &start));
    const double tau = span_seconds<double>(Time(1000 * k), start);
    const bool inside = tau > 0 && tau < T;
    const auto s = traj.sample(tau > 0 ? (tau < T ? tau : T) : 0.0);
    // dt as the Autopilot forms it: the difference of its integer-microsecond stamps
    const double dt = k == 0 ? 0.0 : diff_seconds<double>(Time(1000 * k), Time(1000 * (k - 1)));
    flatrate_command c{}, o{};
    const int rc = same.step(s, inside, x, dt, &c);
    other.step(s, inside, x, dt, &o);
    ASSERT_EQ(c.num_rotors, 6);
    for (int i = 0; i < 6; ++i)
      ASSERT_TRUE(same_bits(c.n[i], out.n(i))) << "tick " << k << " rotor " << i << ": " << c.n[i] << " vs "
                                               << out.n(i);
    for (int i = 0; i < 4; ++i) ASSERT_TRUE(same_bits(c.u_i[i], out.u_i(i))) << "tick " << k;
    ASSERT_EQ(c.flags, out.flags) << "tick " << k;
    ASSERT_EQ(c.saturated, out.saturated) << "tick " << k;
    ASSERT_EQ(c.dropped, out.dropped) << "tick " << k;
    // The status: the chain's one rule; the Autopilot adds its own limits (a rotor failed).
    if (out.failure_mask == 0u) {
      ASSERT_EQ(rc, static_cast<int>(out.status)) << "tick " << k;
    }
    ASSERT_GE(rc, 0) << flatrate_last_error();
    limited += rc == FLATRATE_LIMITED;
    bool differ = false;
    for (int i = 0; i < 6; ++i) differ = differ || !same_bits(o.n[i], c.n[i]);
    differ_other += differ;
    saturated += out.saturated != 0u;
    after_failure += out.failure_mask != 0u;
    ++ticks;

    body.step(out.n, 1e-3);
  }
  // The flight had what the test is about, and the vehicle flew it (no crash).
  EXPECT_GT(saturated, 10);
  EXPECT_GT(after_failure, 500);
  EXPECT_GT(limited, 100);
  EXPECT_LT((body.p - traj.sample(T).p).norm(), 0.3);
  // The check can fail: with the one option changed the commands differ (almost) everywhere.
  EXPECT_GT(differ_other, ticks / 2);
}

TEST(ControllerChain, CControllerAndAutopilotGiveBitIdenticalCommandsOverAFlight) {
  // other: without the height integral, the C controller before issue 23
  fly_both(OuterLoopType::kInversion, [](flatrate_controller_options* o) { o->gains.accel_k_i = 0; });
}

TEST(ControllerChain, IndiTooWithMeasuredRotorSpeeds) {
  // other: INDI's filter at another cutoff
  fly_both(OuterLoopType::kIndi, [](flatrate_controller_options* o) { o->indi.filter_hz = 20; });
}

TEST(ControllerChain, RotorDragTooInEveryOuterLoop) {
  // the rotor drag fed forward (ABI 0.8) reaches both the same way; other: without it
  const Eigen::Vector3d d(0.2, 0.18, 0.05);
  auto no_drag = [](flatrate_controller_options* o) { o->rotor_drag[0] = o->rotor_drag[1] = o->rotor_drag[2] = 0; };
  fly_both(OuterLoopType::kInversion, no_drag, d);
  fly_both(OuterLoopType::kIndi, no_drag, d);
  fly_both(OuterLoopType::kSe3, no_drag, d);
  fly_both(OuterLoopType::kCascade, no_drag, d);
}

TEST(ControllerChain, RotorDragOptionChecked) {
  flatrate_vehicle* v = nullptr;
  ASSERT_EQ(flatrate_vehicle_create_firefly(&v), FLATRATE_OK);
  flatrate_controller_options o;
  o.struct_size = sizeof o;
  ASSERT_EQ(flatrate_controller_options_init(&o), FLATRATE_OK);
  EXPECT_EQ(o.rotor_drag[0], 0.0);
  EXPECT_EQ(o.rotor_drag[2], 0.0);
  flatrate_autopilot_options a;
  a.struct_size = sizeof a;
  ASSERT_EQ(flatrate_autopilot_options_init(&a), FLATRATE_OK);
  EXPECT_EQ(a.rotor_drag[1], 0.0);
  flatrate_controller* c = nullptr;
  flatrate_autopilot* ap = nullptr;
  for (double bad : {-0.1, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(), 101.0}) {
    flatrate_controller_options ob = o;
    ob.rotor_drag[1] = bad;
    EXPECT_EQ(flatrate_controller_create(v, &ob, &c), FLATRATE_INVALID_ARGUMENT);
    EXPECT_NE(std::strstr(flatrate_last_error(), "rotor drag"), nullptr) << flatrate_last_error();
    flatrate_autopilot_options ab = a;
    ab.rotor_drag[2] = bad;
    EXPECT_EQ(flatrate_autopilot_create(v, &ab, &ap), FLATRATE_INVALID_ARGUMENT);
    EXPECT_NE(std::strstr(flatrate_last_error(), "rotor drag"), nullptr) << flatrate_last_error();
  }
  // a 0.7 caller's struct (376 / 432 bytes) ends before rotor_drag: whatever lies beyond is not read
  flatrate_controller_options o7 = o;
  o7.rotor_drag[0] = -5;
  o7.struct_size = 376;
  ASSERT_EQ(flatrate_controller_create(v, &o7, &c), FLATRATE_OK) << flatrate_last_error();
  flatrate_controller_destroy(c);
  flatrate_autopilot_options a7 = a;
  a7.rotor_drag[0] = -5;
  a7.rate_brake_angle = -5;
  a7.struct_size = 432;
  ASSERT_EQ(flatrate_autopilot_create(v, &a7, &ap), FLATRATE_OK) << flatrate_last_error();
  flatrate_autopilot_destroy(ap);
  // the Autopilot's rate_brake_angle (ABI 0.8): 0.25 rad by default, checked as the controller's
  EXPECT_EQ(a.rate_brake_angle, 0.25);
  flatrate_autopilot_options ar = a;
  ar.rate_brake_angle = 3;
  EXPECT_EQ(flatrate_autopilot_create(v, &ar, &ap), FLATRATE_INVALID_ARGUMENT);
  EXPECT_NE(std::strstr(flatrate_last_error(), "rate_brake_angle"), nullptr) << flatrate_last_error();
  flatrate_vehicle_destroy(v);
}



TEST(ControllerChain, OptionsOfEarlierCallersAndTheirNewNamesAgree) {
  // struct_size 104 (before issue 23): the appended fields take their defaults.
  flatrate_controller_options o;
  o.struct_size = sizeof o;
  ASSERT_EQ(flatrate_controller_options_init(&o), FLATRATE_OK);
  EXPECT_EQ(o.thrust_max, 0.0);
  EXPECT_EQ(o.gains.accel_k_i, 16.0);
  EXPECT_EQ(o.rate_brake_angle, 0.25);
  flatrate_vehicle* v = nullptr;
  ASSERT_EQ(flatrate_vehicle_create_firefly(&v), FLATRATE_OK);
  flatrate_controller* c = nullptr;
  flatrate_controller_options old = o;
  old.struct_size = 104;
  EXPECT_EQ(flatrate_controller_create(v, &old, &c), FLATRATE_OK) << flatrate_last_error();
  flatrate_controller_destroy(c);
  // A first-name field and its gain set to different values: refused, with both names.
  o.acceleration_bandwidth = 5;
  o.gains.accel_omega = 6;
  EXPECT_EQ(flatrate_controller_create(v, &o, &c), FLATRATE_INVALID_ARGUMENT);
  EXPECT_NE(std::strstr(flatrate_last_error(), "gains.accel_omega"), nullptr) << flatrate_last_error();
  o.gains.accel_omega = 5;  // the same value: accepted
  EXPECT_EQ(flatrate_controller_create(v, &o, &c), FLATRATE_OK) << flatrate_last_error();
  flatrate_controller_destroy(c);
  o.outer_loop = 7;
  EXPECT_EQ(flatrate_controller_create(v, &o, &c), FLATRATE_INVALID_ARGUMENT);
  o.outer_loop = 4;
  EXPECT_EQ(flatrate_controller_create(v, &o, &c), FLATRATE_INVALID_ARGUMENT);
  // struct_size 304 (ABI 0.6, before INDI's gains): their defaults; INDI flies on them.
  flatrate_controller_options o6;
  o6.struct_size = sizeof o6;
  ASSERT_EQ(flatrate_controller_options_init(&o6), FLATRATE_OK);
  EXPECT_EQ(o6.indi.k_rate, 32.0);
  EXPECT_EQ(o6.indi.measured_rotors, 0);
  o6.outer_loop = FLATRATE_OUTER_LOOP_INDI;
  flatrate_controller_options in6 = o6;
  in6.struct_size = 304;
  ASSERT_EQ(flatrate_controller_create(v, &in6, &c), FLATRATE_OK) << flatrate_last_error();
  const double speeds[6] = {500, 500, 500, 500, 500, 500};
  EXPECT_EQ(flatrate_controller_rotor_speeds(c, speeds, 6), FLATRATE_OK);
  EXPECT_EQ(flatrate_controller_rotor_speeds(c, speeds, 4), FLATRATE_INVALID_ARGUMENT);
  EXPECT_EQ(flatrate_controller_rotor_speeds(c, nullptr, 6), FLATRATE_INVALID_ARGUMENT);
  const double bad[6] = {500, 500, -1, 500, 500, 500};
  EXPECT_EQ(flatrate_controller_rotor_speeds(c, bad, 6), FLATRATE_INVALID_ARGUMENT);
  EXPECT_NE(std::strstr(flatrate_last_error(), "rotor 2"), nullptr) << flatrate_last_error();
  flatrate_controller_destroy(c);
  EXPECT_EQ(flatrate_controller_rotor_speeds(c, speeds, 6), FLATRATE_INVALID_ARGUMENT);  // destroyed
  in6 = o6;
  in6.indi.k_att = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(flatrate_controller_create(v, &in6, &c), FLATRATE_INVALID_ARGUMENT);
  in6 = o6;
  in6.indi.filter_hz = 5000;  // beyond (0, 1000] Hz
  EXPECT_EQ(flatrate_controller_create(v, &in6, &c), FLATRATE_INVALID_ARGUMENT);
  EXPECT_NE(std::strstr(flatrate_last_error(), "filter_hz"), nullptr) << flatrate_last_error();
  o.outer_loop = FLATRATE_OUTER_LOOP_SE3;
  o.rate_brake_angle = -1;
  EXPECT_EQ(flatrate_controller_create(v, &o, &c), FLATRATE_INVALID_ARGUMENT);
  flatrate_vehicle_destroy(v);
}

}  // namespace
}  // namespace flatrate
