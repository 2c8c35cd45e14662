// The control chain alone (autopilot/control_chain.hpp), float and double: the Autopilot's
// rotor commands for the same external state, the model's rate bound, yaw given up after a
// failure (the heading followed), the status rule at its ends.
#include <gtest/gtest.h>

#include <string>

#include <cmath>
#include <cstring>

#include "flatrate/autopilot/autopilot.hpp"
#include "flatrate/autopilot/control_chain.hpp"

namespace flatrate {
namespace {

template <class S>
class ControlChainTyped : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(ControlChainTyped, Scalars);

template <class S>
VehicleState<S> state_at(int k) {
  VehicleState<S> x;
  const double t = 1e-3 * k;
  x.p_W = Eigen::Matrix<S, 3, 1>(S(0.2 * std::sin(3 * t)), S(-0.1), S(1.0 + 0.05 * std::cos(2 * t)));
  x.v_W = Eigen::Matrix<S, 3, 1>(S(0.1), S(0.05 * std::sin(t)), S(0));
  x.q_WB = Eigen::Quaternion<S>(Eigen::AngleAxis<S>(S(0.3), Eigen::Matrix<S, 3, 1>::UnitZ()) *
                                Eigen::AngleAxis<S>(S(0.05 * std::sin(t)), Eigen::Matrix<S, 3, 1>::UnitX()));
  x.w_B = Eigen::Matrix<S, 3, 1>(S(0.1 * std::cos(t)), S(0), S(0.02));
  return x;
}

TYPED_TEST(ControlChainTyped, EqualsTheAutopilotOnTheSameState) {
  using S = TypeParam;
  const RotorGeometry<S> g = make_firefly<S>();
  Autopilot<S, 6> ap;
  ASSERT_TRUE(ap.configure(g).ok());
  const Eigen::Matrix<S, 3, 1> hold(S(0), S(0), S(1));
  ASSERT_TRUE(ap.hold(hold, S(0)).ok());
  VehicleModel<S, 6> model;
  ASSERT_TRUE(model.build(g).ok());
  ControlChain<S, 6> chain;
  ASSERT_TRUE(chain.configure(model).ok());
  EXPECT_EQ(chain.rate_limit_xy(), ap.rate_limit_xy());
  FlatReference<S> ref;
  ref.p = hold;
  for (int k = 0; k < 400; ++k) {
    if (k == 200) {
      ASSERT_EQ(ap.set_failure_mask(2u).status, Status::kLimited);
      ASSERT_EQ(chain.set_failure_mask(2u).status, Status::kLimited);
    }
    const VehicleState<S> x = state_at<S>(k);
    const auto out = ap.tick(1e-3 * k, x);
    // dt as the Autopilot forms it: the difference of its integer-microsecond stamps
    const auto c = chain.step(ref, x, k == 0 ? S(0) : diff_seconds<S>(Time(1000 * k), Time(1000 * (k - 1))));
    for (int i = 0; i < 6; ++i) ASSERT_EQ(std::memcmp(&c.n(i), &out.n(i), sizeof(S)), 0) << k << " " << i;
    ASSERT_EQ(c.flags, out.flags);
    ASSERT_EQ(c.dropped, out.dropped);
  }
}

TYPED_TEST(ControlChainTyped, RatesStayWithinTheModelsBound) {
  using S = TypeParam;
  VehicleModel<S> model;
  ASSERT_TRUE(model.build(make_firefly<S>()).ok());
  ControlChain<S> chain;
  ASSERT_TRUE(chain.configure(model).ok());
  FlatReference<S> ref;
  ref.p = Eigen::Matrix<S, 3, 1>(S(3), S(-2), S(1));  // far: the jerk channel asks for more
  VehicleState<S> x;
  x.p_W = Eigen::Matrix<S, 3, 1>(S(0), S(0), S(1));
  const auto c = chain.step(ref, x, S(0.001));
  const S w = model.rate_max_xy();
  EXPECT_LT(w, S(3.5));  // FireFly: ~3.0 rad/s, well below the 10 rad/s cap
  EXPECT_LE(std::abs(c.rate_thrust.w_B.x()), w);
  EXPECT_LE(std::abs(c.rate_thrust.w_B.y()), w);
  EXPECT_GE(std::max(std::abs(c.rate_thrust.w_B.x()), std::abs(c.rate_thrust.w_B.y())), S(0.999) * w);
  EXPECT_TRUE(c.flags & kFlagRateLimited);
  EXPECT_EQ(c.status, Status::kLimited);
}

TYPED_TEST(ControlChainTyped, AfterAFailureTheHeadingIsFollowed) {
  using S = TypeParam;
  VehicleModel<S> model;
  ASSERT_TRUE(model.build(make_firefly<S>()).ok());
  ControlChain<S> a, b;
  ASSERT_TRUE(a.configure(model).ok());
  ASSERT_TRUE(b.configure(model).ok());
  ASSERT_EQ(a.set_failure_mask(1u).status, Status::kLimited);  // the FireFly gives yaw up
  ASSERT_EQ(b.set_failure_mask(1u).status, Status::kLimited);
  FlatReference<S> r0, r1;
  r0.p = r1.p = Eigen::Matrix<S, 3, 1>(S(0), S(0), S(1));
  r1.yaw = S(1.2);  // a yaw error the chain must not fight for
  const VehicleState<S> x = state_at<S>(10);
  const auto c0 = a.step(r0, x, S(0.001)), c1 = b.step(r1, x, S(0.001));
  EXPECT_TRUE(c0.dropped & kAxisYaw);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(c0.n(i), c1.n(i));
  EXPECT_EQ(c0.n(0), S(0));
}

// The FireFly with its rotors tilted by +-20 deg about their arms (ccw +, cw -), as
// examples/models/hexacopter_tilted.urdf: axis_B = Rz(arm angle) Rx(tilt) e_z.
template <class S>
RotorGeometry<S> tilted_hexacopter() {
  RotorGeometry<S> g = make_firefly<S>();
  for (int i = 0; i < g.num_rotors; ++i) {
    Rotor<S>& r = g.rotors[static_cast<std::size_t>(i)];
    const S arm = std::atan2(r.p_B.y(), r.p_B.x()), tilt = S(r.spin) * S(20.0 * M_PI / 180.0);
    r.axis_B = (Eigen::AngleAxis<S>(arm, Eigen::Matrix<S, 3, 1>::UnitZ()) *
                Eigen::AngleAxis<S>(tilt, Eigen::Matrix<S, 3, 1>::UnitX()) * Eigen::Matrix<S, 3, 1>::UnitZ());
  }
  return g;
}

// After a rotor failure the inversion loop slows to what the rotors left can do (the tilted
// hexacopter's yaw spin, bench/README.md "A rotor lost at a random time"): its rate bound is the
// braking rule (w tau + w^2 / (2 alpha) = 0.25 with tau = 1 / 20 s, the rate loop's lag) and its bandwidths scale by sqrt(alpha / alpha_0), with the
// authorities found here by asking an allocator of our own for +-1e4 rad/s^2 at hover thrust,
// whether yaw is kept (the tilted hexacopter) or given up (the FireFly); clearing the mask
// restores both.
TYPED_TEST(ControlChainTyped, AfterAFailureTheLoopSlowsToTheRotorsLeft) {
  using S = TypeParam;
  for (const bool tilted : {true, false}) {
    SCOPED_TRACE(tilted ? "tilted hexacopter" : "FireFly");
    VehicleModel<S> model;
    ASSERT_TRUE(model.build(tilted ? tilted_hexacopter<S>() : make_firefly<S>()).ok());
    std::uint32_t dropped = 0;
    auto authority = [&](std::uint32_t mask) {
      Allocator<S> a;
      EXPECT_TRUE(usable(a.configure(model.nominal(), model.options().allocation).status));
      a.set_failure_mask(mask);
      dropped = a.dropped_axes();
      S best = S(1e30);
      for (int axis = 0; axis < 2; ++axis)
        for (int sign = -1; sign <= 1; sign += 2) {
          Eigen::Matrix<S, 4, 1> u(S(0), S(0), S(0), S(kGravity));
          u(axis) = S(sign) * S(1e4);
          best = std::min(best, S(sign) * a.allocate(u).achieved(axis));
        }
      return best;
    };
    const S a0 = authority(0u), a1 = authority(1u);
    ASSERT_EQ((dropped & kAxisYaw) != 0u, !tilted);  // the tilted one keeps yaw, the FireFly gives it up
    ASSERT_GT(a0, S(40));
    ASSERT_LT(a1, S(0.75) * a0);
    ControlChain<S> chain;
    ASSERT_TRUE(chain.configure(model).ok());
    EXPECT_EQ(chain.bandwidth_scale(), S(1));
    // the positive root of w tau + w^2 / (2 alpha) = 0.25, tau = 1 / rate_kp_xy
    auto brake = [](S alpha) { return alpha * (-S(0.05) + std::sqrt(S(0.05) * S(0.05) + S(0.5) / alpha)); };
    EXPECT_NEAR(chain.rate_limit_xy(), brake(a0), S(1e-4));
    ASSERT_TRUE(usable(chain.set_failure_mask(1u).status));
    EXPECT_NEAR(chain.bandwidth_scale(), std::sqrt(a1 / a0), S(1e-5));
    const S w1 = brake(a1);
    EXPECT_NEAR(chain.rate_limit_xy(), w1, S(1e-4));
    FlatReference<S> ref;
    ref.p = Eigen::Matrix<S, 3, 1>(S(3), S(-2), S(1));  // far: the commanded rates hit the bound
    VehicleState<S> x;
    x.p_W = Eigen::Matrix<S, 3, 1>(S(0), S(0), S(1));
    const auto c = chain.step(ref, x, S(0.001));
    const S m = std::max(std::abs(c.rate_thrust.w_B.x()), std::abs(c.rate_thrust.w_B.y()));
    EXPECT_LE(m, w1 * S(1.0001));
    EXPECT_GE(m, S(0.999) * w1);
    ASSERT_TRUE(chain.set_failure_mask(0u).ok());
    EXPECT_EQ(chain.bandwidth_scale(), S(1));
    EXPECT_EQ(chain.rate_limit_xy(), model.rate_max_xy());
    // INDI by the same rule on its own loops: attitude and rate gains by s, position by s^2 and s,
    // its rate bound the braking rule's (without it, 193 of 205 random rotor losses on the
    // tilted hexacopter crashed in issue 27's campaign); where yaw is kept (the tilted
    // hexacopter) s is the ratio itself, not its square root (37 of 105 crashed in 15-25 m/s).
    ControlChainOptions<S> io;
    io.outer_loop = OuterLoopType::kIndi;
    ControlChain<S> indi;
    ASSERT_TRUE(indi.configure(model, io).ok());
    const ControllerGains k;
    ASSERT_TRUE(usable(indi.set_failure_mask(1u).status));
    const S s = tilted ? a1 / a0 : std::sqrt(a1 / a0);
    const auto& g = indi.outer_loop().indi().gains();
    EXPECT_NEAR(indi.bandwidth_scale(), s, S(1e-5));
    EXPECT_NEAR(g.k_rate, S(k.indi_k_rate) * s, S(1e-3));
    EXPECT_NEAR(g.k_att_z, S(k.indi_k_att_z) * s, S(1e-4));
    EXPECT_NEAR(g.k_p, S(k.indi_k_p) * s * s, S(1e-3));
    EXPECT_NEAR(g.k_v, S(k.indi_k_v) * s, S(1e-4));
    EXPECT_NEAR(g.rate_max_xy, w1, S(1e-4));
    ASSERT_TRUE(indi.set_failure_mask(0u).ok());
    EXPECT_EQ(indi.outer_loop().indi().gains().k_rate, S(k.indi_k_rate));
    EXPECT_EQ(indi.outer_loop().indi().gains().rate_max_xy, model.rate_max_xy());
  }
}

TYPED_TEST(ControlChainTyped, StatusAtTheEnds) {
  using S = TypeParam;
  ControlChain<S> chain;
  VehicleState<S> x;
  FlatReference<S> ref;
  const auto nc = chain.step(ref, x, S(0.001));
  EXPECT_EQ(nc.status, Status::kNotAvailable);
  EXPECT_TRUE(nc.flags & kFlagNotConfigured);
  EXPECT_EQ(chain.configure(VehicleModel<S>()).status, Status::kInvalidArgument);  // not built
  VehicleModel<S> model;
  ASSERT_TRUE(model.build(make_firefly<S>()).ok());
  ControlChainOptions<S> o;
  o.gains.accel_k_i = -1;
  EXPECT_EQ(chain.configure(model, o).status, Status::kInvalidArgument);
  ASSERT_TRUE(chain.configure(model).ok());
  EXPECT_EQ(chain.set_failure_mask(1u << 6).status, Status::kInvalidArgument);  // beyond the 6 rotors
  x.v_W.x() = std::numeric_limits<S>::quiet_NaN();
  const auto bad = chain.step(ref, x, S(0.001));
  EXPECT_EQ(bad.status, Status::kInvalidArgument);
  EXPECT_TRUE(bad.n.allFinite());
  x.v_W.x() = S(0);
  ASSERT_EQ(chain.set_failure_mask(63u).status, Status::kInfeasible);
  const auto none = chain.step(ref, x, S(0.001));
  EXPECT_EQ(none.status, Status::kInfeasible);
  EXPECT_EQ(none.n.cwiseAbs().maxCoeff(), S(0));
  // rotors 1 and 2 failed: 7.85 of 9.81 m/s^2 left (issue 27, N2). The mask is in use, every
  // step says kInfeasible, and the rotors left still push (the best they can do)
  EXPECT_EQ(chain.set_failure_mask(3u).status, Status::kInfeasible);
  EXPECT_EQ(chain.allocator().failure_mask(), 3u);
  x.q_WB.setIdentity();
  ref.p = x.p_W;
  const auto weak = chain.step(ref, x, S(0.001));
  EXPECT_EQ(weak.status, Status::kInfeasible);
  EXPECT_GT(weak.n.maxCoeff(), S(0));
  EXPECT_EQ(weak.n(0), S(0));
  EXPECT_EQ(weak.n(1), S(0));
  // a vehicle model that cannot hover at all (three times the mass) is refused by the chain
  RotorGeometry<S> heavy = make_firefly<S>();
  heavy.mass *= S(3);
  VehicleModel<S> overloaded;
  ASSERT_TRUE(overloaded.build(heavy).ok());
  ControlChain<S> other;
  const Error e = other.configure(overloaded);
  EXPECT_EQ(e.status, Status::kInfeasible);
  EXPECT_NE(std::string(e.message.c_str()).find("cannot hover"), std::string::npos) << e.message.c_str();
  EXPECT_FALSE(other.configured());
}

}  // namespace
}  // namespace flatrate
