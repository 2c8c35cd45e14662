#include "flatrate/control/position_controller.hpp"

#include <gtest/gtest.h>

#include <limits>
#include <random>

#include "test_util.hpp"

namespace flatrate {
namespace {

using testing_util::cast_reference;
using testing_util::finite_command;
using testing_util::body_rates_fd;
using testing_util::flat_attitude_heading;
using testing_util::state_on;
using testing_util::tol;

template <class Scalar>
class PositionControllerTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(PositionControllerTest, Scalars);

TYPED_TEST(PositionControllerTest, HoverAtRestGivesGravityAndZeroRates) {
  using S = TypeParam;
  PositionController<S> pc;
  const RateThrustCommand<S> c = pc.update(FlatReference<S>(), VehicleState<S>(), S(0.001));
  EXPECT_EQ(c.status, Status::kOk);
  EXPECT_EQ(c.flags, kFlagNone);
  EXPECT_NEAR(c.thrust, S(kGravity), 1e-5);
  EXPECT_NEAR(c.w_B.norm(), 0.0, 1e-7);
  EXPECT_NEAR(c.w_dot_B_ff.norm(), 0.0, 1e-7);
}

// Along a reference with the attitude from flatness (heading atan2(R_10, R_00) = yaw_ref) and
// the state exactly on it, the feed-forward reproduces the flat model (eq 2-7):
// T z_B - g e_z = a_ref, and all three commanded rates equal the body rates of the flat
// attitude (central differences of R), so that the jerk R (w x T e_z) + T_dot z_B built from
// them equals j_ref. w_z is where the paper's eq (8), psi_dot z_W.z_B, is only approximate:
// at these samples it is off by up to 0.098 rad/s (checked below), the exact map is not.
TYPED_TEST(PositionControllerTest, InversionReproducesFlatModel) {
  using S = TypeParam;
  testing_util::SineReference traj;
  PositionController<S> pc;  // default gains: on the reference every error is zero
  const double h = 1e-5;
  double worst_eq8 = 0;
  for (double t = 0.0; t < 6.0; t += 0.37) {
    const FlatReference<double> r = traj.at(t);
    const Eigen::Matrix3d R = flat_attitude_heading(r);
    const RateThrustCommand<S> c = pc.update(cast_reference<S>(r), state_on<S>(r, R), S(0.001));
    ASSERT_EQ(c.status, Status::kOk) << "t=" << t << " flags=" << c.flags;
    // eq (2)
    const Eigen::Vector3d a_model = double(c.thrust) * R.col(2) - kGravity * Eigen::Vector3d::UnitZ();
    EXPECT_LT((a_model - r.a).norm(), 20 * tol<S>() * (1 + r.a.norm())) << "t=" << t;
    // body rates of the flat attitude by central differences
    const Eigen::Vector3d w_true =
        body_rates_fd([&](double tt) { return flat_attitude_heading(traj.at(tt)); }, t, h);
    EXPECT_NEAR(c.w_B.x(), w_true.x(), 1e-6 + 50 * tol<S>()) << "t=" << t;
    EXPECT_NEAR(c.w_B.y(), w_true.y(), 1e-6 + 50 * tol<S>()) << "t=" << t;
    EXPECT_NEAR(c.w_B.z(), w_true.z(), 1e-6 + 50 * tol<S>()) << "t=" << t;
    // jerk rebuilt from the commanded rates (eq 3)
    const double T = double(c.thrust);
    const auto Tp = (traj.at(t + h).a + kGravity * Eigen::Vector3d::UnitZ()).norm();
    const auto Tm = (traj.at(t - h).a + kGravity * Eigen::Vector3d::UnitZ()).norm();
    const Eigen::Vector3d w_cmd = c.w_B.template cast<double>();
    const Eigen::Vector3d j_rebuilt = R * w_cmd.cross(Eigen::Vector3d(0, 0, T)) + (Tp - Tm) / (2 * h) * R.col(2);
    EXPECT_LT((j_rebuilt - r.j).norm(), 1e-5 + 200 * tol<S>() * (1 + r.j.norm())) << "t=" << t;
    worst_eq8 = std::max(worst_eq8, std::abs(r.yaw_rate * R(2, 2) - w_true.z()));
  }
  EXPECT_GT(worst_eq8, 0.05);  // the reference exercises what eq (8) leaves out (0.098 rad/s here)
}

// On the 3D reference with its yaw, the state exactly on it: the angular-acceleration
// feed-forward equals the time derivative of the commanded rates (central differences), on
// all three axes (w_dot_z through the exact heading rate).
TYPED_TEST(PositionControllerTest, AngularAccelerationFeedForwardIsDerivativeOfRates) {
  using S = TypeParam;
  testing_util::SineReference traj;
  PositionController<S> pc;
  const double h = sizeof(S) == 4 ? 1e-2 : 1e-4;
  for (double t = 0.1; t < 6.0; t += 0.41) {
    auto cmd_at = [&](double tt) {
      const FlatReference<double> r = traj.at(tt);
      return pc.update(cast_reference<S>(r), state_on<S>(r, flat_attitude_heading(r)), S(0));
    };
    const RateThrustCommand<S> c = cmd_at(t), cp = cmd_at(t + h), cm = cmd_at(t - h);
    ASSERT_EQ(c.status, Status::kOk);
    const double ftol = sizeof(S) == 4 ? 2e-2 : 1e-6;
    for (int k = 0; k < 3; ++k) {
      const double wd = (double(cp.w_B(k)) - double(cm.w_B(k))) / (2 * h);
      EXPECT_NEAR(c.w_dot_B_ff(k), wd, ftol * (1 + std::abs(wd))) << "t=" << t << " axis " << k;
    }
  }
}

TYPED_TEST(PositionControllerTest, ErrorFeedbackPushesTowardsReference) {
  using S = TypeParam;
  PositionController<S> pc;
  VehicleState<S> s;
  FlatReference<S> r;
  r.p << S(0.5), S(0), S(0.2);  // ahead in x, above
  const RateThrustCommand<S> c = pc.update(r, s, S(0.001));
  EXPECT_GT(c.thrust, S(kGravity));  // climb
  EXPECT_GT(c.w_B.y(), S(0));        // pitch so that z_B tilts towards +x
  EXPECT_NEAR(c.w_B.x(), 0.0, 1e-6);
  r.p << S(0), S(0.5), S(0);  // to the left: roll negative tilts z_B towards +y
  EXPECT_LT(pc.update(r, s, S(0.001)).w_B.x(), S(0));
}

TYPED_TEST(PositionControllerTest, YawErrorTakesTheShortWayAndWraps) {
  using S = TypeParam;
  PositionController<S> pc;
  VehicleState<S> s;
  const double psi = -3.04;  // close to -pi
  s.q_WB = Eigen::Quaternion<S>(Eigen::AngleAxis<S>(S(psi), Eigen::Matrix<S, 3, 1>::UnitZ()));
  FlatReference<S> r;
  r.yaw = S(3.04);  // the short way is -0.2 rad... through +-pi: error = 3.04-(-3.04)-2pi = -0.203
  const S k = pc.gains().k_yaw;
  RateThrustCommand<S> c = pc.update(r, s, S(0.001));
  EXPECT_NEAR(c.w_B.z(), k * S(6.08 - 2 * M_PI), 1e-4);
  r.yaw = S(3.04 + 20 * M_PI);  // same heading, many turns away
  c = pc.update(r, s, S(0.001));
  EXPECT_NEAR(c.w_B.z(), k * S(6.08 - 2 * M_PI), sizeof(S) == 4 ? 2e-3 : 1e-9);
}

TYPED_TEST(PositionControllerTest, YawIntegratorIsBounded) {
  using S = TypeParam;
  PositionController<S> pc;
  PositionGains<S> g = PositionGains<S>::defaults();
  g.k_yaw_i = S(1);
  ASSERT_TRUE(pc.set_gains(g).ok());
  FlatReference<S> r;
  r.yaw = S(1);
  RateThrustCommand<S> c;
  for (int i = 0; i < 5000; ++i) c = pc.update(r, VehicleState<S>(), S(0.01));
  EXPECT_TRUE(c.flags & kFlagYawIntegratorLimited);
  EXPECT_NEAR(c.w_B.z(), g.k_yaw * 1 + 1 * pc.limits().yaw_integral_max, 1e-4);
  pc.reset();
  EXPECT_NEAR(pc.update(r, VehicleState<S>(), S(0)).w_B.z(), g.k_yaw, 1e-5);
}

// Integral action on the position error (k_i_a): a constant height error ramps the thrust at
// k_i e per second, up to position_integral_max; frozen while the thrust is limited; reset()
// clears it. Horizontal gains 0: a horizontal error adds nothing.
TYPED_TEST(PositionControllerTest, PositionIntegralRampsIsBoundedAndFreezesWhenLimited) {
  using S = TypeParam;
  PositionController<S> pc;
  PositionGains<S> g = PositionGains<S>::defaults();
  g.k_i_a = Eigen::Matrix<S, 3, 1>(S(0), S(0), S(4));
  ASSERT_TRUE(pc.set_gains(g).ok());
  FlatReference<S> r;
  r.p << S(0.05), S(0), S(0.1);
  const S T0 = pc.update(r, VehicleState<S>(), S(0)).thrust;
  S T = T0;
  for (int i = 0; i < 500; ++i) T = pc.update(r, VehicleState<S>(), S(0.001)).thrust;
  // the last step's integral is applied from the next step on: 499 steps of 4 * 0.1 * dt
  EXPECT_NEAR(T - T0, S(4 * 0.1 * 0.499), 2e-3);
  EXPECT_NEAR(pc.position_integral_term().x(), 0.0, 0.0);
  for (int i = 0; i < 100000; ++i) pc.update(r, VehicleState<S>(), S(0.01));
  EXPECT_NEAR(pc.position_integral_term().z(), pc.limits().position_integral_max, 1e-4);
  pc.reset();
  EXPECT_EQ(pc.position_integral_term().norm(), S(0));
  // thrust at its upper limit: the integral does not wind up
  r.p.z() = S(100);
  for (int i = 0; i < 1000; ++i) EXPECT_TRUE(pc.update(r, VehicleState<S>(), S(0.001)).flags & kFlagThrustLimited);
  EXPECT_EQ(pc.position_integral_term().norm(), S(0));
  g.k_i_a.z() = S(-1);
  EXPECT_EQ(pc.set_gains(g).status, Status::kInvalidArgument);
}

// Non-finite reference or state, zero or NaN quaternion: safe command and a status.
TYPED_TEST(PositionControllerTest, NonFiniteInputsGiveSafeCommand) {
  using S = TypeParam;
  const S bad[3] = {std::numeric_limits<S>::quiet_NaN(), std::numeric_limits<S>::infinity(),
                    -std::numeric_limits<S>::infinity()};
  PositionController<S> pc;
  for (S b : bad) {
    for (int field = 0; field < 13; ++field) {
      for (int k = 0; k < 3; ++k) {
        FlatReference<S> r;
        VehicleState<S> s;
        switch (field) {
          case 0: r.p(k) = b; break;
          case 1: r.v(k) = b; break;
          case 2: r.a(k) = b; break;
          case 3: r.j(k) = b; break;
          case 4: r.snap(k) = b; break;
          case 5: r.yaw = b; break;
          case 6: r.yaw_rate = b; break;
          case 7: r.yaw_acceleration = b; break;
          case 8: s.p_W(k) = b; break;
          case 9: s.v_W(k) = b; break;
          case 10: s.a_W(k) = b; break;
          case 11: s.w_B(k) = b; break;
          case 12: s.q_WB.coeffs()(k) = b; break;
        }
        const RateThrustCommand<S> c = pc.update(r, s, S(0.001));
        EXPECT_TRUE(finite_command(c)) << "field " << field;
        EXPECT_EQ(c.status, Status::kInvalidArgument) << "field " << field;
        EXPECT_NE(c.flags, 0u);
        EXPECT_EQ(c.thrust, S(kGravity));
        EXPECT_EQ(c.w_B.norm(), S(0));
      }
    }
  }
  VehicleState<S> s;
  s.q_WB.coeffs().setZero();
  const RateThrustCommand<S> c = pc.update(FlatReference<S>(), s, S(0.001));
  EXPECT_EQ(c.status, Status::kInvalidArgument);
  EXPECT_TRUE(c.flags & kFlagInvalidAttitude);
  EXPECT_TRUE(finite_command(c));
  // the controller recovers at once
  EXPECT_EQ(pc.update(FlatReference<S>(), VehicleState<S>(), S(0.001)).status, Status::kOk);
}

// Finite inputs whose difference overflows (|p| near the largest finite value): the error
// is infinite, and the step ends in the safe command with kFlagNonFiniteOutput instead of a
// command clamped from an infinity. The integrators are left as they were.
TYPED_TEST(PositionControllerTest, FiniteInputsThatOverflowGiveTheSafeCommand) {
  using S = TypeParam;
  const S big = std::numeric_limits<S>::max() / S(2) * S(1.5);  // 0.75 of the largest
  for (int k = 0; k < 3; ++k) {
    PositionController<S> pc;
    FlatReference<S> r;
    VehicleState<S> s;
    r.p(k) = big;
    s.p_W(k) = -big;  // e_p(k) = 1.5 max: +inf
    const RateThrustCommand<S> c = pc.update(r, s, S(0.001));
    EXPECT_EQ(c.status, Status::kInvalidArgument) << "axis " << k;
    EXPECT_TRUE(c.flags & kFlagNonFiniteOutput) << "axis " << k;
    EXPECT_FALSE(c.flags & (kFlagNonFiniteReference | kFlagNonFiniteState)) << "axis " << k;
    EXPECT_EQ(c.thrust, S(kGravity));
    EXPECT_EQ(c.w_B.norm(), S(0));
    EXPECT_EQ(c.w_dot_B_ff.norm(), S(0));
    EXPECT_EQ(pc.position_integral_term().norm(), S(0)) << "axis " << k;
    // and the next ordinary step is an ordinary command
    EXPECT_EQ(pc.update(FlatReference<S>(), VehicleState<S>(), S(0.001)).status, Status::kOk);
  }
}

// Upside down (T <= 0) and free fall (T = 0): thrust floor, bounded rates, kLimited.
TYPED_TEST(PositionControllerTest, NonPositiveThrustIsBounded) {
  using S = TypeParam;
  PositionController<S> pc;
  VehicleState<S> s;
  s.q_WB = Eigen::Quaternion<S>(Eigen::AngleAxis<S>(S(M_PI), Eigen::Matrix<S, 3, 1>::UnitX()));
  FlatReference<S> r;
  r.j << S(3), S(-2), S(0);
  RateThrustCommand<S> c = pc.update(r, s, S(0.001));
  EXPECT_EQ(c.status, Status::kLimited);
  EXPECT_TRUE(c.flags & kFlagThrustLimited);
  EXPECT_EQ(c.thrust, pc.limits().thrust_min);
  EXPECT_TRUE(finite_command(c));
  EXPECT_LE(c.w_B.cwiseAbs().maxCoeff(), pc.limits().rate_max_xy);
  // free fall: a_ref = -g e_z, level attitude, large jerk demand
  FlatReference<S> f;
  f.a << 0, 0, S(-kGravity);
  f.j << S(100), S(100), S(0);
  c = pc.update(f, VehicleState<S>(), S(0.001));
  EXPECT_TRUE(c.flags & kFlagThrustLimited);
  EXPECT_TRUE(c.flags & kFlagRateLimited);
  EXPECT_TRUE(finite_command(c));
  EXPECT_LE(std::abs(c.w_B.x()), pc.limits().rate_max_xy);
}

TYPED_TEST(PositionControllerTest, NonFiniteOrNegativeGainsAreRejected) {
  using S = TypeParam;
  PositionController<S> pc;
  const PositionGains<S> before = pc.gains();
  PositionGains<S> g = before;
  g.k_v_j.y() = std::numeric_limits<S>::quiet_NaN();
  const Error e = pc.set_gains(g);
  EXPECT_EQ(e.status, Status::kInvalidArgument);
  EXPECT_NE(std::string(e.message.c_str()).find("k_v_j"), std::string::npos);
  g = before;
  g.k_yaw = -1;
  EXPECT_EQ(pc.set_gains(g).status, Status::kInvalidArgument);
  g = before;
  g.k_p_a.x() = std::numeric_limits<S>::infinity();
  EXPECT_EQ(pc.set_gains(g).status, Status::kInvalidArgument);
  EXPECT_EQ(pc.gains().k_v_j, before.k_v_j);
  FlatReference<S> r;
  r.p << 1, 2, 3;
  EXPECT_TRUE(finite_command(pc.update(r, VehicleState<S>(), S(0.001))));
  PositionLimits<S> l;
  l.thrust_min = 0;
  EXPECT_EQ(pc.set_limits(l).status, Status::kInvalidArgument);
}

// Random and extreme (finite) inputs: always finite, always within the limits.
TYPED_TEST(PositionControllerTest, RandomAndExtremeInputsStayBounded) {
  using S = TypeParam;
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> uni(-1, 1), ex(-30, 30);
  PositionController<S> pc;
  const int n = testing_util::test_cases(2000);
  for (int i = 0; i < n; ++i) {
    const double scale = std::pow(10.0, ex(rng));  // 1e-30 .. 1e30
    FlatReference<S> r;
    VehicleState<S> s;
    auto rnd = [&](double sc) { return Eigen::Matrix<S, 3, 1>(S(uni(rng) * sc), S(uni(rng) * sc), S(uni(rng) * sc)); };
    const double sc = (i % 3 == 0) ? scale : 10.0;
    r.p = rnd(sc); r.v = rnd(sc); r.a = rnd(sc); r.j = rnd(sc); r.snap = rnd(sc);
    r.yaw = S(uni(rng) * 100); r.yaw_rate = S(uni(rng) * sc); r.yaw_acceleration = S(uni(rng) * sc);
    s.p_W = rnd(sc); s.v_W = rnd(sc); s.a_W = rnd(sc); s.w_B = rnd(sc);
    s.q_WB.coeffs() << S(uni(rng) * sc), S(uni(rng) * sc), S(uni(rng) * sc), S(uni(rng) * sc);
    const RateThrustCommand<S> c = pc.update(r, s, S(0.001));
    ASSERT_TRUE(finite_command(c)) << "case " << i;
    EXPECT_LE(c.thrust, pc.limits().thrust_max);
    EXPECT_GE(c.thrust, pc.limits().thrust_min);
    EXPECT_LE(std::abs(c.w_B.x()), pc.limits().rate_max_xy);
    EXPECT_LE(std::abs(c.w_B.z()), pc.limits().rate_max_z);
    EXPECT_LE(c.w_dot_B_ff.cwiseAbs().maxCoeff(), pc.limits().angular_acceleration_ff_max);
  }
}

}  // namespace
}  // namespace flatrate
