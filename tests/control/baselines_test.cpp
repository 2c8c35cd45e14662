#include <gtest/gtest.h>

#include <limits>
#include <random>

#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/baselines/cascaded_controller.hpp"
#include "flatrate/baselines/indi_controller.hpp"
#include "flatrate/baselines/se3_controller.hpp"
#include "test_util.hpp"

namespace flatrate {
namespace {

// The random inputs of the sweeps: case i's entries uniform in [-1, 1] times 5, or on odd cases
// times 10^U(-30, 30) (overflow and underflow on purpose); a random, possibly tiny quaternion.
template <class S>
struct RandomInputs {
  std::mt19937 rng;
  std::uniform_real_distribution<double> uni{-1, 1}, ex{-30, 30};
  explicit RandomInputs(unsigned seed) : rng(seed) {}
  void operator()(int i, FlatReference<S>* r, VehicleState<S>* st) {
    const double sc = (i % 2) ? std::pow(10.0, ex(rng)) : 5.0;
    auto rnd = [&]() { return Eigen::Matrix<S, 3, 1>(S(uni(rng) * sc), S(uni(rng) * sc), S(uni(rng) * sc)); };
    r->p = rnd(); r->v = rnd(); r->a = rnd(); r->j = rnd(); r->snap = rnd();
    r->yaw = S(uni(rng) * 10); r->yaw_rate = S(uni(rng));
    st->p_W = rnd(); st->v_W = rnd(); st->a_W = rnd(); st->w_B = rnd();
    st->q_WB.coeffs() << S(uni(rng)), S(uni(rng)), S(uni(rng)), S(uni(rng));
  }
};

template <class Scalar>
class BaselinesTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(BaselinesTest, Scalars);

TYPED_TEST(BaselinesTest, HoverEquilibriumGivesGravity) {
  using S = TypeParam;
  baselines::Se3Controller<S> se3;
  baselines::CascadedController<S> cas;
  const VirtualCommand<S> a = se3.update(FlatReference<S>(), VehicleState<S>(), S(0.001));
  const VirtualCommand<S> b = cas.update(FlatReference<S>(), VehicleState<S>(), S(0.001));
  for (const auto* u : {&a, &b}) {
    EXPECT_EQ(u->status, Status::kOk);
    EXPECT_NEAR(u->u_i(3), S(kGravity), 1e-5);
    EXPECT_NEAR(u->u_i.template head<3>().norm(), 0.0, 1e-5);
  }
}

TYPED_TEST(BaselinesTest, Se3AttitudeErrorRestoresLevel) {
  using S = TypeParam;
  baselines::Se3Controller<S> se3;
  VehicleState<S> s;
  s.q_WB = Eigen::Quaternion<S>(Eigen::AngleAxis<S>(S(0.2), Eigen::Matrix<S, 3, 1>::UnitX()));
  const VirtualCommand<S> u = se3.update(FlatReference<S>(), s, S(0.001));
  EXPECT_LT(u.u_i(0), S(0));  // rolled +x: accelerate back
  EXPECT_NEAR(u.u_i(0), -se3.gains().k_R * std::sin(0.2), 1e-4);  // e_R = sin(angle) axis
}

// On the sine reference with its yaw, the state exactly on it: attitude from flatness with the
// library's heading (atan2(R_10, R_00) = yaw, built in test_util from its definition) and the
// body rates of that attitude by central differences. SE(3) must see no attitude and no rate
// error there: with unit inertia its angular acceleration is zero, its thrust |a + g e_z|.
// (Lee et al.'s own b2d = b3d x b1d construction fails this: its x axis leaves the heading.)
TYPED_TEST(BaselinesTest, Se3SeesNoErrorOnTheFlatReference) {
  using S = TypeParam;
  testing_util::SineReference traj;
  baselines::Se3Controller<S> se3;  // unit inertia
  for (double t = 0.0; t < 6.0; t += 0.37) {
    const FlatReference<double> r = traj.at(t);
    VehicleState<S> st = testing_util::state_on<S>(r, testing_util::flat_attitude_heading(r));
    const Eigen::Vector3d w_fd =
        testing_util::body_rates_fd([&](double tt) { return testing_util::flat_attitude_heading(traj.at(tt)); }, t, 1e-5);
    st.w_B = w_fd.cast<S>();
    const VirtualCommand<S> u = se3.update(testing_util::cast_reference<S>(r), st, S(0.001));
    ASSERT_EQ(u.status, Status::kOk) << "t=" << t;
    const double tol = sizeof(S) == 4 ? 2e-2 : 1e-4;
    EXPECT_LT(u.u_i.template head<3>().template cast<double>().norm(), tol) << "t=" << t;
    EXPECT_NEAR(u.u_i(3), (r.a + kGravity * Eigen::Vector3d::UnitZ()).norm(), 100 * testing_util::tol<S>() * 10);
  }
}

// The SE(3) integral (k_i, 0 by default): a constant height error ramps the thrust at
// k_i e per second until the bound integral_max; reset() clears it.
TYPED_TEST(BaselinesTest, Se3IntegralRampsAndIsBounded) {
  using S = TypeParam;
  baselines::Se3Controller<S> se3;
  typename baselines::Se3Controller<S>::Gains g;
  g.k_i = S(2);
  ASSERT_TRUE(se3.set_gains(g).ok());
  FlatReference<S> r;
  r.p.z() = S(0.1);  // 10 cm above the vehicle
  const S T0 = se3.update(r, VehicleState<S>(), S(0)).u_i(3);
  EXPECT_NEAR(T0, S(kGravity) + g.k_x * S(0.1), 1e-4);
  S T = T0;
  for (int i = 0; i < 1000; ++i) T = se3.update(r, VehicleState<S>(), S(0.001)).u_i(3);
  EXPECT_NEAR(T - T0, S(2 * 0.1 * 1.0), 1e-3);  // k_i e t
  for (int i = 0; i < 100000; ++i) T = se3.update(r, VehicleState<S>(), S(0.01)).u_i(3);
  EXPECT_NEAR(T - T0, g.integral_max, 1e-3);
  se3.reset();
  EXPECT_NEAR(se3.update(r, VehicleState<S>(), S(0)).u_i(3), T0, 1e-5);
  g.k_i = S(-1);
  EXPECT_EQ(se3.set_gains(g).status, Status::kInvalidArgument);
}

TYPED_TEST(BaselinesTest, NonFiniteAndRandomInputsStayFinite) {
  using S = TypeParam;
  baselines::Se3Controller<S> se3;
  baselines::CascadedController<S> cas;
  ASSERT_TRUE(se3.set_inertia(make_firefly<double>().inertia.cast<S>()).ok());
  const S nan = std::numeric_limits<S>::quiet_NaN();
  VehicleState<S> s;
  s.q_WB.coeffs().setZero();
  for (int pass = 0; pass < 3; ++pass) {
    FlatReference<S> r;
    VehicleState<S> st;
    if (pass == 0) st = s;
    if (pass == 1) r.p.x() = nan;
    if (pass == 2) st.w_B.z() = std::numeric_limits<S>::infinity();
    for (const VirtualCommand<S>& u : {se3.update(r, st, S(0.001)), cas.update(r, st, S(0.001))}) {
      EXPECT_EQ(u.status, Status::kInvalidArgument);
      EXPECT_TRUE(u.u_i.allFinite());
    }
  }
  RandomInputs<S> draw(7);
  const int n = testing_util::test_cases(1000);
  for (int i = 0; i < n; ++i) {
    FlatReference<S> r;
    VehicleState<S> st;
    draw(i, &r, &st);
    const VirtualCommand<S> a = se3.update(r, st, S(0.001));
    const VirtualCommand<S> b = cas.update(r, st, S(0.001));
    ASSERT_TRUE(a.u_i.allFinite()) << i;
    ASSERT_TRUE(b.u_i.allFinite()) << i;
    EXPECT_GE(a.u_i(3), se3.gains().thrust_min);
    EXPECT_LE(b.u_i(3), cas.gains().thrust_max);
  }
  typename baselines::Se3Controller<S>::Gains g;
  g.k_R = nan;
  EXPECT_EQ(se3.set_gains(g).status, Status::kInvalidArgument);
  typename baselines::CascadedController<S>::Gains cg;
  cg.k_wp(1) = -1;
  EXPECT_EQ(cas.set_gains(cg).status, Status::kInvalidArgument);
}

// INDI's filter against the closed form of H(s) = w^2 / (s^2 + 2 zeta w s + w^2): the step
// response y = 1 - e^(-zeta w t) (cos w_d t + zeta / sqrt(1 - zeta^2) sin w_d t) and its
// derivative y' = w / sqrt(1 - zeta^2) e^(-zeta w t) sin w_d t, w_d = w sqrt(1 - zeta^2). The
// bilinear transform's error is O(h^2): 1e-4 s steps at 30 Hz.
TYPED_TEST(BaselinesTest, IndiFilterFollowsTheSecondOrderClosedForm) {
  using S = TypeParam;
  const double w = 2 * 3.14159265358979323846 * 30, zeta = 0.70710678118654752, h = 1e-4;
  const double wd = w * std::sqrt(1 - zeta * zeta);
  SecondOrderLowPass<S, 1> f;
  f.reset(Eigen::Matrix<S, 1, 1>(S(0)));
  const Eigen::Matrix<S, 1, 1> one(S(1));
  double worst_y = 0, worst_dy = 0;
  // The input steps at t = 0: the trapezoid averages it over the first step, i.e. the discrete
  // response lags the continuous one by h / 2; compare at t - h / 2.
  for (int k = 1; k <= 2000; ++k) {
    f.step(one, S(w), S(zeta), S(h));
    const double t = k * h - 0.5 * h;
    const double e = std::exp(-zeta * w * t);
    const double y = 1 - e * (std::cos(wd * t) + zeta / std::sqrt(1 - zeta * zeta) * std::sin(wd * t));
    const double dy = w / std::sqrt(1 - zeta * zeta) * e * std::sin(wd * t);
    worst_y = std::max(worst_y, std::abs(double(f.y(0)) - y));
    worst_dy = std::max(worst_dy, std::abs(double(f.y_dot(0)) - dy) / w);
  }
  const double tol = std::is_same<S, float>::value ? 2e-3 : 1e-3;
  EXPECT_LT(worst_y, tol);
  EXPECT_LT(worst_dy, tol);
  // Any step is stable (A-stable): 1 s steps at 1 kHz cutoff settle on the input.
  SecondOrderLowPass<S, 1> g;
  g.reset(Eigen::Matrix<S, 1, 1>(S(0)));
  for (int k = 0; k < 200; ++k) g.step(one, S(2 * 3.14159265 * 1000), S(zeta), S(1));
  EXPECT_NEAR(double(g.y(0)), 1.0, 1e-3);
}

TYPED_TEST(BaselinesTest, IndiHoversOnTheReferenceAndRefusesBadGains) {
  using S = TypeParam;
  baselines::IndiController<S> indi;
  // At rest on the reference, rotors making hover: hover thrust, no angular acceleration, with
  // the filters started and after steps.
  for (int k = 0; k < 100; ++k) {
    const VirtualCommand<S> u = indi.update(FlatReference<S>(), VehicleState<S>(), S(0.001));
    EXPECT_EQ(u.status, Status::kOk);
    EXPECT_NEAR(double(u.u_i(3)), kGravity, 1e-4);
    EXPECT_NEAR(double(u.u_i.template head<3>().norm()), 0.0, 1e-5);
    indi.observe_applied(u.u_i);
  }
  EXPECT_NEAR(double(indi.external_specific_force().norm()), 0.0, 1e-4);
  using G = typename baselines::IndiController<S>::Gains;
  const S nan = std::numeric_limits<S>::quiet_NaN();
  G bad[6];
  bad[0].k_p = nan;
  bad[1].k_rate = S(-1);
  bad[2].filter_hz = S(0);
  bad[3].filter_hz = S(2000);
  bad[4].motor_tau = S(-0.01);
  bad[5].thrust_max = S(0.1);
  for (const G& g : bad) EXPECT_EQ(indi.set_gains(g).status, Status::kInvalidArgument);
}

TYPED_TEST(BaselinesTest, IndiStaysFiniteOnNonFiniteAndRandomInputs) {
  using S = TypeParam;
  baselines::IndiController<S> indi;
  const S nan = std::numeric_limits<S>::quiet_NaN();
  for (int pass = 0; pass < 4; ++pass) {
    FlatReference<S> r;
    VehicleState<S> st;
    if (pass == 0) st.q_WB.coeffs().setZero();
    if (pass == 1) r.snap.x() = nan;
    if (pass == 2) st.a_W.z() = std::numeric_limits<S>::infinity();
    if (pass == 3) r.yaw = S(1e7);
    const VirtualCommand<S> u = indi.update(r, st, S(0.001));
    EXPECT_EQ(u.status, Status::kInvalidArgument) << pass;
    EXPECT_TRUE(u.u_i.allFinite());
  }
  indi.observe_applied(Eigen::Matrix<S, 4, 1>::Constant(nan));  // ignored
  indi.observe_rotor_output(Eigen::Matrix<S, 4, 1>::Constant(nan));
  RandomInputs<S> draw(11);
  const int n = testing_util::test_cases(1000);
  for (int i = 0; i < n; ++i) {
    FlatReference<S> r;
    VehicleState<S> st;
    draw(i, &r, &st);
    const VirtualCommand<S> u = indi.update(r, st, S(i % 3 == 0 ? 0.001 : 0.01));
    ASSERT_TRUE(u.u_i.allFinite()) << i;
    ASSERT_TRUE(indi.external_specific_force().allFinite()) << i;
    EXPECT_GE(u.u_i(3), indi.gains().thrust_min);
    EXPECT_LE(u.u_i(3), indi.gains().thrust_max);
    Eigen::Matrix<S, 4, 1> applied;
    applied << st.a_W, S(draw.uni(draw.rng) * 40);  // random too, at the case's scale
    indi.observe_applied(applied);
  }
}

}  // namespace
}  // namespace flatrate
