#include "flatrate/control/rate_controller.hpp"

#include <gtest/gtest.h>

#include <limits>

namespace flatrate {
namespace {

template <class Scalar>
class RateControllerTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(RateControllerTest, Scalars);

TYPED_TEST(RateControllerTest, ProportionalLawWithFeedForward) {
  using S = TypeParam;
  using V3 = Eigen::Matrix<S, 3, 1>;
  RateController<S> rc;
  RateThrustCommand<S> c;
  c.w_B << S(1), S(-0.5), S(0.25);
  c.w_dot_B_ff << S(2), S(0), S(-1);
  c.thrust = S(11);
  const V3 w(S(0.5), S(0.5), S(0));
  const VirtualCommand<S> u = rc.update(c, w);
  EXPECT_EQ(u.status, Status::kOk);
  const V3 k = rc.gains().k_w;
  EXPECT_NEAR(u.u_i(0), k(0) * 0.5 + 2, 1e-5);
  EXPECT_NEAR(u.u_i(1), k(1) * -1.0, 1e-5);
  EXPECT_NEAR(u.u_i(2), k(2) * 0.25 - 1, 1e-5);
  EXPECT_EQ(u.u_i(3), S(11));
}

TYPED_TEST(RateControllerTest, ClampsAndGuards) {
  using S = TypeParam;
  using V3 = Eigen::Matrix<S, 3, 1>;
  RateController<S> rc;
  RateThrustCommand<S> c;
  c.w_B << S(1e6), S(-1e6), S(0);
  VirtualCommand<S> u = rc.update(c, V3::Zero());
  EXPECT_EQ(u.status, Status::kLimited);
  EXPECT_EQ(u.u_i(0), rc.gains().w_dot_max(0));
  EXPECT_EQ(u.u_i(1), -rc.gains().w_dot_max(1));
  const S nan = std::numeric_limits<S>::quiet_NaN();
  u = rc.update(RateThrustCommand<S>(), V3(nan, 0, 0));
  EXPECT_EQ(u.status, Status::kInvalidArgument);
  EXPECT_TRUE(u.u_i.allFinite());
  EXPECT_EQ(u.u_i.template head<3>().norm(), S(0));
  c = RateThrustCommand<S>();
  c.thrust = nan;
  u = rc.update(c, V3::Zero());
  EXPECT_TRUE(u.u_i.allFinite());
  EXPECT_EQ(u.status, Status::kInvalidArgument);
  RateGains<S> g;
  g.k_w(2) = nan;
  EXPECT_EQ(rc.set_gains(g).status, Status::kInvalidArgument);
  g = RateGains<S>();
  g.w_dot_max(0) = 0;
  EXPECT_EQ(rc.set_gains(g).status, Status::kInvalidArgument);
}

}  // namespace
}  // namespace flatrate
