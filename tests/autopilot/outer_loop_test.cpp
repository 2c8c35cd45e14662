// The outer loops behind one interface (include/flatrate/autopilot/outer_loop.hpp): each type
// equals its controller used alone, with the gains of ControllerGains; follow_heading equals
// a reference whose yaw is the current heading, computed here independently (atan2).
#include <gtest/gtest.h>

#include <cmath>

#include "../control/test_util.hpp"
#include "flatrate/autopilot/control_chain.hpp"
#include "flatrate/autopilot/outer_loop.hpp"

namespace flatrate {
namespace {

VehicleState<double> perturbed(const FlatReference<double>& r) {
  VehicleState<double> s = testing_util::state_on<double>(r, testing_util::flat_attitude(r));
  s.p_W += Eigen::Vector3d(0.05, -0.03, 0.02);
  s.v_W += Eigen::Vector3d(-0.1, 0.05, 0.0);
  s.w_B = Eigen::Vector3d(0.1, -0.2, 0.3);
  // a yawed attitude, so the heading is not the reference's
  s.q_WB = Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ())) * s.q_WB;
  return s;
}

TEST(OuterLoop, EachTypeEqualsItsControllerAlone) {
  const RotorGeometryD g = make_firefly<double>();
  const ControllerGains k;
  const testing_util::SineReference sine;
  double tmax = 0;
  for (int i = 0; i < g.num_rotors; ++i) tmax += g.rotor(i).k_n * g.rotor(i).n_max * g.rotor(i).n_max;
  tmax /= g.mass;

  OuterLoop<double> inv, se3, cas;
  ASSERT_TRUE(inv.configure(OuterLoopType::kInversion, g, k).ok());
  ASSERT_TRUE(se3.configure(OuterLoopType::kSe3, g, k).ok());
  ASSERT_TRUE(cas.configure(OuterLoopType::kCascade, g, k).ok());

  PositionController<double> pc;
  ASSERT_TRUE(pc.set_gains(PositionGains<double>::from(k)).ok());
  PositionLimits<double> pl;
  pl.thrust_max = tmax;
  ASSERT_TRUE(pc.set_limits(pl).ok());
  RateController<double> rc;
  RateGains<double> rg;
  rg.k_w = Eigen::Vector3d(k.rate_kp_xy, k.rate_kp_xy, k.rate_kp_z);
  ASSERT_TRUE(rc.set_gains(rg).ok());
  baselines::Se3Controller<double> s3;
  ASSERT_TRUE(s3.set_inertia(g.inertia).ok());
  baselines::Se3Gains<double> sg;
  sg.k_x = k.se3_k_x;
  sg.k_v = k.se3_k_v;
  sg.k_R = k.se3_k_R;
  sg.k_W = k.se3_k_W;
  sg.thrust_max = tmax;
  ASSERT_TRUE(s3.set_gains(sg).ok());
  baselines::CascadedController<double> cc;
  baselines::CascadedGains<double> cg;
  cg.k_p.setConstant(k.cas_k_p);
  cg.k_vp.setConstant(k.cas_k_vp);
  cg.k_vi.setConstant(k.cas_k_vi);
  cg.k_vd.setConstant(k.cas_k_vd);
  cg.k_att = Eigen::Vector3d(k.cas_k_att, k.cas_k_att, 0.5 * k.cas_k_att);
  cg.k_wp = Eigen::Vector3d(k.cas_k_wp, k.cas_k_wp, 0.5 * k.cas_k_wp);
  cg.k_wi = Eigen::Vector3d(k.cas_k_wi, k.cas_k_wi, 0.5 * k.cas_k_wi);
  cg.k_wd = Eigen::Vector3d(k.cas_k_wd, k.cas_k_wd, 0.0);
  cg.thrust_max = tmax;
  ASSERT_TRUE(cc.set_gains(cg).ok());

  for (int i = 0; i < 200; ++i) {
    const double t = 0.01 * i;
    const FlatReference<double> r = sine.at(t);
    const VehicleState<double> s = perturbed(r);
    const auto a = inv.update(r, s, 0.01);
    const auto rt = pc.update(r, s, 0.01);
    EXPECT_EQ(a.virtual_input.u_i, rc.update(rt, s.w_B).u_i);
    EXPECT_EQ(a.rate_thrust.w_B, rt.w_B);
    const auto b = se3.update(r, s, 0.01);
    EXPECT_EQ(b.virtual_input.u_i, s3.update(r, s, 0.01).u_i);
    EXPECT_EQ(b.rate_thrust.thrust, b.virtual_input.u_i(3));
    EXPECT_EQ(cas.update(r, s, 0.01).virtual_input.u_i, cc.update(r, s, 0.01).u_i);
  }
}

TEST(OuterLoop, FollowHeadingEqualsTheCurrentHeadingAsReference) {
  const RotorGeometryD g = make_firefly<double>();
  const testing_util::SineReference sine;
  for (OuterLoopType type : {OuterLoopType::kInversion, OuterLoopType::kSe3, OuterLoopType::kCascade}) {
    OuterLoop<double> a, b;
    ASSERT_TRUE(a.configure(type, g, ControllerGains()).ok());
    ASSERT_TRUE(b.configure(type, g, ControllerGains()).ok());
    for (int i = 0; i < 50; ++i) {
      FlatReference<double> r = sine.at(0.03 * i);
      const VehicleState<double> s = perturbed(r);
      const Eigen::Matrix3d R = s.q_WB.normalized().toRotationMatrix();
      FlatReference<double> free = r, explicit_heading = r;
      free.follow_heading = true;
      free.yaw = 123.0;  // ignored
      explicit_heading.yaw = std::atan2(R(1, 0), R(0, 0));
      explicit_heading.yaw_rate = 0.0;
      explicit_heading.yaw_acceleration = 0.0;
      const auto x = a.update(free, s, 0.01), y = b.update(explicit_heading, s, 0.01);
      EXPECT_LT((x.virtual_input.u_i - y.virtual_input.u_i).norm(), 1e-9) << outer_loop_name(type) << " " << i;
    }
  }
}

// OuterLoopSettings::accel_filter_hz: the inversion's measured acceleration through a
// second-order Butterworth low-pass. A steady acceleration passes unchanged (DC gain 1); a
// 200 Hz one (rotor vibration) reaches the body-rate command attenuated by the filter's gain,
// in closed form for the bilinear transform: |H| = 1 / sqrt(1 + (f_a / f_c)^4) at the analog
// frequency f_a = tan(pi f h) / (pi h) that 200 Hz maps to at h = 1 ms.
TEST(OuterLoop, AccelerometerFilterPassesSteadyAccelerationAndAttenuatesVibration) {
  const RotorGeometryD g = make_firefly<double>();
  VehicleModel<double> model;
  ASSERT_TRUE(usable(model.build(g).status));
  OuterLoopSettings<double> st;
  st.accel_filter_hz = 50;
  const double h = 1e-3, f = 200, pi = 3.14159265358979323846;
  FlatReference<double> r;
  r.p = Eigen::Vector3d(0, 0, 1);
  for (int kind = 0; kind < 2; ++kind) {  // 0: steady, 1: vibration
    OuterLoop<double> raw, filt;
    ASSERT_TRUE(raw.configure(OuterLoopType::kInversion, model, ControllerGains()).ok());
    ASSERT_TRUE(filt.configure(OuterLoopType::kInversion, model, ControllerGains(), st).ok());
    double lo[2] = {1e9, 1e9}, hi[2] = {-1e9, -1e9}, last[2] = {0, 0};
    for (int i = 0; i < 1000; ++i) {
      VehicleState<double> s;
      s.p_W = r.p;
      s.a_W.x() = kind == 0 ? 0.5 : 0.5 * std::sin(2 * pi * f * h * i);
      const double y[2] = {raw.update(r, s, h).rate_thrust.w_B.y(), filt.update(r, s, h).rate_thrust.w_B.y()};
      for (int k = 0; k < 2; ++k) {
        last[k] = y[k];
        if (i < 500) continue;
        lo[k] = std::min(lo[k], y[k]);
        hi[k] = std::max(hi[k], y[k]);
      }
    }
    if (kind == 0) {
      EXPECT_NE(last[0], 0.0);
      EXPECT_NEAR(last[1], last[0], 1e-9 * std::abs(last[0]));
    } else {
      const double fa = std::tan(pi * f * h) / (pi * h);
      const double gain = 1 / std::sqrt(1 + std::pow(fa / 50, 4));
      EXPECT_NEAR((hi[1] - lo[1]) / (hi[0] - lo[0]), gain, 0.1 * gain);
    }
  }
  // Out of range: refused by the chain's options
  ControlChainOptions<double> o;
  for (double bad : {-1.0, 2000.0, std::nan("")}) {
    o.settings.accel_filter_hz = bad;
    EXPECT_EQ(o.validate().status, Status::kInvalidArgument) << bad;
  }
}

TEST(OuterLoop, NamesParseAndBadConfigurationsAreRefused) {
  OuterLoopType t = OuterLoopType::kInversion;
  EXPECT_TRUE(parse_outer_loop("se3", &t));
  EXPECT_EQ(t, OuterLoopType::kSe3);
  EXPECT_TRUE(parse_outer_loop("cascade", &t));
  EXPECT_EQ(t, OuterLoopType::kCascade);
  EXPECT_FALSE(parse_outer_loop("pid", &t));
  EXPECT_FALSE(parse_outer_loop(nullptr, &t));
  EXPECT_EQ(t, OuterLoopType::kCascade);
  EXPECT_STREQ(outer_loop_name(OuterLoopType::kInversion), "inversion");
  OuterLoop<double> o;
  RotorGeometryD g = make_firefly<double>();
  ControllerGains k;
  k.se3_k_R = -1;
  EXPECT_EQ(o.configure(OuterLoopType::kSe3, g, k).status, Status::kInvalidArgument);
  EXPECT_EQ(o.configure(static_cast<OuterLoopType>(7), g, ControllerGains()).status, Status::kInvalidArgument);
  g.mass = -1;
  EXPECT_LT(static_cast<int>(o.configure(OuterLoopType::kInversion, g, ControllerGains()).status), 0);
  EXPECT_FALSE(o.configured());
  const auto out = o.update(FlatReference<double>(), VehicleState<double>(), 0.001);
  EXPECT_TRUE(out.virtual_input.flags & kFlagNotConfigured);
  EXPECT_TRUE(out.virtual_input.u_i.allFinite());
}

TEST(ControllerGains, SetGetByNameAndOneSourceOfDefaults) {
  ControllerGains k;
  double v = 0;
  for (int i = 0; i < ControllerGains::kCount; ++i) EXPECT_TRUE(k.get(ControllerGains::name(i), &v));
  EXPECT_EQ(ControllerGains::name(ControllerGains::kCount), nullptr);
  EXPECT_TRUE(k.set("se3_k_R", 300).ok());
  EXPECT_TRUE(k.get("se3_k_R", &v));
  EXPECT_EQ(v, 300);
  EXPECT_EQ(k.set("nope", 1).status, Status::kInvalidArgument);
  EXPECT_EQ(k.set("yaw_p", std::nan("")).status, Status::kInvalidArgument);
  EXPECT_EQ(k.yaw_p, 2.0);
  // PositionGains::defaults() is ControllerGains' inversion part (docs/flight.md)
  const PositionGains<double> d = PositionGains<double>::defaults();
  const PositionGains<double> f = PositionGains<double>::from(ControllerGains());
  EXPECT_EQ(d.k_p_j, f.k_p_j);
  EXPECT_EQ(d.k_a_j, f.k_a_j);
  EXPECT_EQ(d.k_v_a, f.k_v_a);
  // the closed-loop poles of the jerk channel are the designed ones: w = 4, zeta = 0.8, 2w
  const auto jc = place_jerk_channel<double>(4.0, 0.8, 2.0).gains;
  EXPECT_NEAR(d.k_p_j.x(), jc.k_p, 1e-12);
  EXPECT_NEAR(jc.k_p, 4.0 * 4.0 * 8.0, 1e-9);  // product of the poles: w^2 * 2w
}

}  // namespace
}  // namespace flatrate
