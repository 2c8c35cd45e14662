// The core under -ffast-math (issue 13, finding 16). This file is compiled with
// `-ffast-math -fno-finite-math-only`, the mode flatrate/finite.hpp asks fast-math users
// for: NaN and inf inputs must still be caught by the guards of the control path, the
// allocation, and the finiteness helpers. (Plain -ffast-math is refused at compile time:
// ctest fast_math_refused builds tests/core/fast_math_refused.cpp and expects the #error.)
#include <gtest/gtest.h>

#include <limits>

#include "flatrate/allocation/allocator.hpp"
#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/control/position_controller.hpp"
#include "flatrate/control/rate_controller.hpp"
#include "flatrate/polynomial.hpp"

#if !defined(__NO_MATH_ERRNO__)  // set by -ffast-math (-fno-math-errno); __FAST_MATH__ is not, with -fno-finite-math-only
#error "fast_math_test.cpp must be compiled with -ffast-math (tests/core/CMakeLists.txt)"
#endif

namespace flatrate {
namespace {

const double kNan = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();

TEST(FastMath, FinitenessHelpersStillSeeNanAndInf) {
  // Through a volatile, so that the compiler cannot see the value.
  volatile double nan_v = kNan, inf_v = kInf, one_v = 1.0;
  EXPECT_FALSE(is_finite(static_cast<double>(nan_v)));
  EXPECT_FALSE(is_finite(static_cast<double>(inf_v)));
  EXPECT_TRUE(is_finite(static_cast<double>(one_v)));
  EXPECT_FALSE(math::finite(static_cast<double>(nan_v)));
  EXPECT_FALSE(detail::all_finite(Eigen::Vector3d(1, static_cast<double>(nan_v), 2)));
  EXPECT_FALSE(math::finite(static_cast<float>(inf_v)));
}

TEST(FastMath, PositionControllerCatchesNanAndInfInputs) {
  PositionControllerD pc;
  FlatReference<double> ref;
  VehicleState<double> st;
  const auto ok = pc.update(ref, st, 0.001);
  ASSERT_EQ(ok.status, Status::kOk);
  EXPECT_NEAR(ok.thrust, kGravity, 1e-12);  // hover at rest
  for (int i = 0; i < 3; ++i) {
    for (double bad : {kNan, kInf, -kInf}) {
      VehicleState<double> s = st;
      s.v_W(i) = bad;
      const auto c = pc.update(ref, s, 0.001);
      EXPECT_EQ(c.status, Status::kInvalidArgument) << "state v_W(" << i << ") = " << bad;
      EXPECT_TRUE(c.flags & kFlagNonFiniteState);
      EXPECT_EQ(c.thrust, kGravity);  // the safe command
      EXPECT_TRUE(c.w_B.isZero());
      FlatReference<double> r = ref;
      r.a(i) = bad;
      const auto d = pc.update(r, st, 0.001);
      EXPECT_EQ(d.status, Status::kInvalidArgument) << "reference a(" << i << ") = " << bad;
      EXPECT_TRUE(d.flags & kFlagNonFiniteReference);
    }
  }
  VehicleState<double> q = st;
  q.q_WB.coeffs() << kNan, 0, 0, 1;
  EXPECT_TRUE(pc.update(ref, q, 0.001).flags & kFlagInvalidAttitude);
}

TEST(FastMath, RateControllerAndAllocatorCatchNan) {
  RateControllerD rc;
  RateThrustCommand<double> cmd;
  cmd.thrust = kGravity;
  const auto ok = rc.update(cmd, Eigen::Vector3d::Zero());
  EXPECT_EQ(ok.status, Status::kOk);
  const auto bad = rc.update(cmd, Eigen::Vector3d(kNan, 0, 0));
  EXPECT_NE(bad.status, Status::kOk);
  EXPECT_TRUE(bad.u_i.allFinite());

  AllocatorD a;
  ASSERT_TRUE(usable(a.set_geometry(make_firefly<double>()).status));
  const auto hover = a.allocate(Eigen::Vector4d(0, 0, 0, kGravity));
  ASSERT_EQ(hover.status, Status::kOk);
  const auto r = a.allocate(Eigen::Vector4d(kNan, 0, 0, kGravity));
  EXPECT_NE(r.status, Status::kOk);
  for (int i = 0; i < r.n.size(); ++i) EXPECT_TRUE(is_finite(r.n(i))) << i;
}

TEST(FastMath, RotorGeometryValidationCatchesNan) {
  RotorGeometryD g = make_firefly<double>();
  ASSERT_TRUE(validate(g).ok());
  g.mass = kNan;
  EXPECT_FALSE(validate(g).ok());
}

}  // namespace
}  // namespace flatrate
