// The rotor-drag feed-forward (control/rotor_drag.hpp, issue 26 part 2): its jerk against a
// central difference of R D R' v along a rotating, accelerating flight; each controller's use
// of it against the closed forms of its thrust and rates; bad settings refused.
#include <gtest/gtest.h>

#include <cmath>

#include "flatrate/autopilot/control_chain.hpp"
#include "flatrate/baselines/cascaded_controller.hpp"
#include "flatrate/baselines/indi_controller.hpp"
#include "flatrate/baselines/se3_controller.hpp"
#include "flatrate/control/position_controller.hpp"
#include "flatrate/control/rotor_drag.hpp"
#include "test_util.hpp"

namespace flatrate {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

// A flight whose body rate varies, R(t) = R0 Rx(0.7 t + 0.9 t^2) Ry(-1.1 t), and whose velocity
// turns and grows. The body rate is taken from a central difference of R itself, so the test
// does not share the formula's R-dot = R [w]x.
Matrix3d attitude(double t) {
  return (Eigen::AngleAxisd(0.4, Vector3d(0.3, -1, 0.5).normalized()) * Eigen::AngleAxisd(0.7 * t + 0.9 * t * t, Vector3d::UnitX()) *
          Eigen::AngleAxisd(-1.1 * t, Vector3d::UnitY()))
      .toRotationMatrix();
}
Vector3d velocity(double t) { return Vector3d(3 * std::sin(1.3 * t), -2 * std::cos(0.8 * t), 0.7 * t * t); }
Vector3d drag_acceleration(const Vector3d& d, double t) {
  const Matrix3d R = attitude(t);
  return R * d.asDiagonal() * R.transpose() * velocity(t);
}

TEST(RotorDrag, FeedForwardIsTheDragAndItsDerivative) {
  const Vector3d d(0.31, 0.22, 0.05);
  const double h = 1e-5;
  for (double t : {0.0, 0.37, 1.2, 2.9}) {
    const Matrix3d R = attitude(t);
    // the body rate: [w]x = R' R-dot (its skew part), R-dot by central difference
    const Matrix3d W = R.transpose() * (attitude(t + h) - attitude(t - h)) / (2 * h);
    const Vector3d w_B = 0.5 * Vector3d(W(2, 1) - W(1, 2), W(0, 2) - W(2, 0), W(1, 0) - W(0, 1));
    const Vector3d a = (velocity(t + h) - velocity(t - h)) / (2 * h);
    const DragFeedForward<double> ff = rotor_drag_feedforward<double>(d, R, w_B, velocity(t), a);
    EXPECT_LT((ff.a - drag_acceleration(d, t)).norm(), 1e-12);
    const Vector3d j_fd = (drag_acceleration(d, t + h) - drag_acceleration(d, t - h)) / (2 * h);
    EXPECT_LT((ff.j - j_fd).norm(), 1e-7 * (1 + j_fd.norm())) << "t = " << t << ": " << ff.j.transpose() << " vs "
                                                             << j_fd.transpose();
  }
  // Isotropic D turns with nothing: then d/dt (d v) = d a whatever the rates.
  const DragFeedForward<double> iso = rotor_drag_feedforward<double>(
      Vector3d::Constant(0.4), attitude(0.5), Vector3d(3, -2, 1), Vector3d(1, 2, 3), Vector3d(-1, 0.5, 2));
  EXPECT_LT((iso.a - 0.4 * Vector3d(1, 2, 3)).norm(), 1e-14);
  EXPECT_LT((iso.j - 0.4 * Vector3d(-1, 0.5, 2)).norm(), 1e-14);
}

// A state on its reference (errors zero), tilted and turning, moving at 4 m/s.
struct OnReference {
  FlatReference<double> ref;
  VehicleState<double> state;
  Matrix3d R;
  OnReference() {
    ref.p = Vector3d(1, 2, 3);
    ref.v = Vector3d(4, -1, 0.5);
    ref.a = Vector3d(1.5, 2, -0.5);
    ref.j = Vector3d(-2, 1, 0.7);
    ref.yaw = 0.3;
    R = testing_util::flat_attitude(ref);
    state.p_W = ref.p;
    state.v_W = ref.v;
    state.a_W = ref.a;
    state.q_WB = Eigen::Quaterniond(R);
    state.w_B = Vector3d(0.2, -0.4, 0.1);
  }
};

TEST(RotorDrag, InversionThrustAndRatesMakeTheDragToo) {
  const OnReference s;
  const Vector3d d(0.3, 0.25, 0.1);
  const Matrix3d D = d.asDiagonal();
  PositionControllerD pc;
  ASSERT_TRUE(pc.set_rotor_drag(d).ok());
  const RateThrustCommand<double> cmd = pc.update(s.ref, s.state, 0.0);
  // eq (13) with the drag: T = z_B . (a_ref + g e_z + R D R' v_ref); eq (14) with the jerk of
  // the thrust vector j_ref + d/dt(R D R' v) (the derivative written out here with R-dot = R [w]x).
  const Vector3d a_drag = s.R * D * s.R.transpose() * s.ref.v;
  const Matrix3d Wx = (Matrix3d() << 0, -s.state.w_B.z(), s.state.w_B.y(), s.state.w_B.z(), 0, -s.state.w_B.x(),
                       -s.state.w_B.y(), s.state.w_B.x(), 0)
                          .finished();
  const Vector3d j_drag = s.R * (Wx * D - D * Wx) * s.R.transpose() * s.ref.v + s.R * D * s.R.transpose() * s.ref.a;
  const double T = s.R.col(2).dot(s.ref.a + kGravity * Vector3d::UnitZ() + a_drag);
  EXPECT_NEAR(cmd.thrust, T, 1e-12);
  EXPECT_NEAR(cmd.w_B.x(), -s.R.col(1).dot(s.ref.j + j_drag) / T, 1e-12);
  EXPECT_NEAR(cmd.w_B.y(), s.R.col(0).dot(s.ref.j + j_drag) / T, 1e-12);
  // without it: the thrust of the kinematic reference alone
  PositionControllerD plain;
  EXPECT_NEAR(plain.update(s.ref, s.state, 0.0).thrust, s.R.col(2).dot(s.ref.a + kGravity * Vector3d::UnitZ()), 1e-12);
}

TEST(RotorDrag, Se3AndCascadeThrustMakeTheDrag) {
  const OnReference s;
  const Vector3d d(0.3, 0.25, 0.1);
  const Vector3d a_drag = s.R * d.asDiagonal() * s.R.transpose() * s.ref.v;
  const double T = s.R.col(2).dot(s.ref.a + kGravity * Vector3d::UnitZ() + a_drag);  // Lee eq 15 on the reference
  baselines::Se3ControllerD se3;
  ASSERT_TRUE(se3.set_rotor_drag(d).ok());
  EXPECT_NEAR(se3.update(s.ref, s.state, 0.0).u_i(3), T, 1e-12);
  baselines::CascadedControllerD cas;
  ASSERT_TRUE(cas.set_rotor_drag(d).ok());
  EXPECT_NEAR(cas.update(s.ref, s.state, 0.0).u_i(3), T, 1e-12);
}

// INDI's thrust measures the drag (the specific-force increment): the setting leaves its thrust
// alone and changes only the flat map's jerk, i.e. its angular acceleration.
TEST(RotorDrag, IndiThrustUnchangedItsRatesTurn) {
  const OnReference s;
  baselines::IndiControllerD with, without;
  ASSERT_TRUE(with.set_rotor_drag(Vector3d(0.3, 0.25, 0.1)).ok());
  const VirtualCommand<double> a = with.update(s.ref, s.state, 0.001);
  const VirtualCommand<double> b = without.update(s.ref, s.state, 0.001);
  EXPECT_EQ(a.u_i(3), b.u_i(3));
  EXPECT_GT((a.u_i.head<3>() - b.u_i.head<3>()).norm(), 1e-3);
}

TEST(RotorDrag, ZeroIsBitForBitNone) {
  const OnReference s;
  PositionControllerD a, b;
  ASSERT_TRUE(b.set_rotor_drag(Vector3d::Zero()).ok());
  const RateThrustCommand<double> ca = a.update(s.ref, s.state, 0.001), cb = b.update(s.ref, s.state, 0.001);
  EXPECT_EQ(ca.thrust, cb.thrust);
  EXPECT_EQ(ca.w_B, cb.w_B);
  EXPECT_EQ(ca.w_dot_B_ff, cb.w_dot_B_ff);
}

TEST(RotorDrag, BadValuesRefusedAndThePreviousKept) {
  PositionControllerD pc;
  ASSERT_TRUE(pc.set_rotor_drag(Vector3d(0.1, 0.1, 0)).ok());
  for (const Vector3d& bad : {Vector3d(-0.1, 0, 0), Vector3d(0, NAN, 0), Vector3d(0, 0, INFINITY), Vector3d(101, 0, 0)}) {
    const Error e = pc.set_rotor_drag(bad);
    EXPECT_EQ(e.status, Status::kInvalidArgument);
    EXPECT_NE(std::string(e.message.c_str()).find("rotor drag"), std::string::npos) << e.message.c_str();
    EXPECT_EQ(pc.rotor_drag(), Vector3d(0.1, 0.1, 0));
  }
  ControlChainOptions<double> o;
  o.settings.rotor_drag = Vector3d(0, -1, 0);
  EXPECT_EQ(o.validate().status, Status::kInvalidArgument);
  o.settings.rotor_drag = Vector3d(0.2, 0.2, 0);
  EXPECT_TRUE(o.validate().ok());
}

}  // namespace
}  // namespace flatrate
