// FLATRATE_BASELINES=0 (include/flatrate/autopilot/outer_loop.hpp; docs/embedded.md): the
// onboard stack built with the inversion controller alone, as the firmware is. SE(3) and the
// cascade are refused with kNotAvailable, in the OuterLoop and in the Autopilot; the inversion
// still flies: hovering on the true state, the rotors' thrust sum k_n n^2 is the weight m g
// (computed here from the geometry, not from the controller). This file is compiled without
// the library's explicit instances (they are built with the baselines).
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "flatrate/autopilot/autopilot.hpp"

#if FLATRATE_BASELINES
#error "this test is compiled with FLATRATE_BASELINES=0"
#endif

namespace flatrate {
namespace {

TEST(InversionOnly, TheBaselinesAreRefusedByName) {
  const RotorGeometry<double> g = make_firefly<double>();
  const ControllerGains k;
  for (OuterLoopType t : {OuterLoopType::kSe3, OuterLoopType::kCascade}) {
    OuterLoop<double> ol;
    const Error e = ol.configure(t, g, k);
    EXPECT_EQ(e.status, Status::kNotAvailable) << outer_loop_name(t);
    EXPECT_NE(std::string(e.message.c_str()).find("FLATRATE_BASELINES=0"), std::string::npos) << e.message.c_str();
    EXPECT_NE(std::string(e.message.c_str()).find(outer_loop_name(t)), std::string::npos) << e.message.c_str();
    EXPECT_FALSE(ol.configured());

    Autopilot<double, 6, ExternalEstimator> ap;
    AutopilotOptions<double> o;
    o.outer_loop = t;
    EXPECT_EQ(ap.configure(g, o).status, Status::kNotAvailable) << outer_loop_name(t);
    EXPECT_FALSE(ap.configured());
  }
}

template <class Scalar, int Rotors>
void hover_carries_the_weight(const RotorGeometry<Scalar>& g) {
  Autopilot<Scalar, Rotors, ExternalEstimator> ap;
  ASSERT_TRUE(ap.configure(g).ok());
  const Eigen::Matrix<Scalar, 3, 1> p(Scalar(0.5), Scalar(-0.2), Scalar(1.5));
  ASSERT_TRUE(ap.hold(p, Scalar(0)).ok());
  VehicleState<Scalar> s;
  s.p_W = p;
  typename Autopilot<Scalar, Rotors, ExternalEstimator>::Output out;
  for (int i = 0; i < 10; ++i) out = ap.tick(Time(1000 * (i + 1)), s);
  ASSERT_EQ(out.status, Status::kOk) << out.reason;
  double thrust = 0;
  for (int i = 0; i < g.num_rotors; ++i) {
    const double n = static_cast<double>(out.n(i));
    thrust += static_cast<double>(g.rotor(i).k_n) * n * n;
  }
  const double weight = static_cast<double>(g.mass) * kGravity;
  EXPECT_NEAR(thrust, weight, 1e-4 * weight);
}

TEST(InversionOnly, TheInversionHoversOnTheTrueState) {
  hover_carries_the_weight<double, 6>(make_firefly<double>());
  hover_carries_the_weight<float, 6>(make_firefly<float>());
}

}  // namespace
}  // namespace flatrate
