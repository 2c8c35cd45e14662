// Closed-loop checks on the library's own model: a rigid body (with the gyroscopic term
// the allocation model leaves out) driven by the wrench of the rotor speeds the Allocator
// commands, flown by each controller through the rate loop (where it has one), FireFly
// geometry. Not the Simbody plant: this checks
// the control laws and their signs, fast.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "flatrate/allocation/allocator.hpp"
#include "flatrate/baselines/cascaded_controller.hpp"
#include "flatrate/baselines/indi_controller.hpp"
#include "flatrate/baselines/se3_controller.hpp"
#include "flatrate/control/position_controller.hpp"
#include "flatrate/control/rate_controller.hpp"
#include "test_util.hpp"

namespace flatrate {
namespace {

enum class Kind { kInversion, kSe3, kCascade, kIndi };

struct Body {
  Eigen::Vector3d p = Eigen::Vector3d::Zero(), v = Eigen::Vector3d::Zero(), w = Eigen::Vector3d::Zero();
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  // What the controllers do not know: an external force per unit mass (W) and torque (B), a
  // thrust constant off by a factor, and first-order motor lag of the rotor speeds.
  Eigen::Vector3d f_ext = Eigen::Vector3d::Zero();
  Eigen::Vector3d tau_ext = Eigen::Vector3d::Zero();
  double k_n_scale = 1.0;
  double motor_tau = 0.0;  // [s]; 0: the speeds are the commands
  // Linear rotor drag a_drag = -R diag(drag) R' v [1/s] (Faessler et al. 2018, eq 2).
  Eigen::Vector3d drag = Eigen::Vector3d::Zero();
  Eigen::VectorXd n;       // the rotors' speeds (with lag)

  // Start on the reference r: its position, velocity, acceleration and flat attitude.
  void start_on(const FlatReference<double>& r) {
    p = r.p;
    v = r.v;
    a = r.a;
    R = testing_util::flat_attitude(r);
  }
};

template <class S>
struct Loop {
  PositionController<S> pc;
  RateController<S> rc;
  baselines::Se3Controller<S> se3;
  baselines::CascadedController<S> cas;
  baselines::IndiController<S> indi;
  Allocator<S> alloc;
  RotorGeometryD geometry = make_firefly<double>();
  Kind kind;

  // Every controller told the rotor drag d (control/rotor_drag.hpp).
  void set_rotor_drag(const Eigen::Vector3d& d) {
    const Eigen::Matrix<S, 3, 1> ds = d.cast<S>();
    EXPECT_TRUE(pc.set_rotor_drag(ds).ok());
    EXPECT_TRUE(se3.set_rotor_drag(ds).ok());
    EXPECT_TRUE(cas.set_rotor_drag(ds).ok());
    EXPECT_TRUE(indi.set_rotor_drag(ds).ok());
  }

  // INDI's motor model: the body's lag (0 by default, as the body's).
  explicit Loop(Kind k, double indi_motor_tau = 0.0) : kind(k) {
    EXPECT_TRUE(alloc.set_geometry(geometry.cast<S>()).ok());
    EXPECT_TRUE(se3.set_inertia(geometry.inertia.cast<S>()).ok());
    typename baselines::IndiController<S>::Gains g;
    g.motor_tau = S(indi_motor_tau);
    EXPECT_TRUE(indi.set_gains(g).ok());
  }

  // One 1 kHz step: controller, allocation, then the rigid body (semi-implicit Euler).
  AllocationResult<S> step(const FlatReference<double>& r, Body* b, double dt) {
    VehicleState<S> s;
    s.p_W = b->p.cast<S>();
    s.v_W = b->v.cast<S>();
    s.a_W = b->a.cast<S>();
    s.w_B = b->w.cast<S>();
    s.q_WB = Eigen::Quaterniond(b->R).cast<S>();
    const FlatReference<S> rs = testing_util::cast_reference<S>(r);
    VirtualCommand<S> u;
    switch (kind) {
      case Kind::kInversion: u = rc.update(pc.update(rs, s, S(dt)), s.w_B); break;
      case Kind::kSe3: u = se3.update(rs, s, S(dt)); break;
      case Kind::kCascade: u = cas.update(rs, s, S(dt)); break;
      case Kind::kIndi: u = indi.update(rs, s, S(dt)); break;
    }
    const AllocationResult<S> res = alloc.allocate(u.u_i);
    indi.observe_applied(res.achieved);
    // The body is driven by the wrench of the commanded rotor speeds, computed here from the
    // geometry alone (thrust k_n n^2 along each axis, its moment arm, the reaction moment
    // -spin k_m F; eq 15-16 generalised), not by the allocator's `achieved`: a wrong
    // allocation makes the flight fail.
    Eigen::Vector3d F_B = Eigen::Vector3d::Zero(), tau_B = b->tau_ext;
    if (b->n.size() != geometry.num_rotors) b->n = res.n.template cast<double>();
    for (int i = 0; i < geometry.num_rotors; ++i) {
      const Rotor<double>& r = geometry.rotor(i);
      const double cmd = static_cast<double>(res.n(i));
      b->n(i) = b->motor_tau > 0 ? b->n(i) + (cmd - b->n(i)) * (1.0 - std::exp(-dt / b->motor_tau)) : cmd;
      const double n = b->n(i);
      const Eigen::Vector3d f = b->k_n_scale * r.k_n * n * n * r.axis_B;
      F_B += f;
      tau_B += r.p_B.cross(f) - r.spin * r.k_m * f;
    }
    const Eigen::Matrix3d& J = geometry.inertia;
    const Eigen::Vector3d w_dot = J.inverse() * (tau_B - b->w.cross(J * b->w));
    const Eigen::Matrix3d D = b->drag.asDiagonal();
    b->a = b->R * F_B / geometry.mass + b->f_ext - kGravity * Eigen::Vector3d::UnitZ() - b->R * D * b->R.transpose() * b->v;
    b->v += b->a * dt;
    b->p += b->v * dt;
    b->w += w_dot * dt;
    const double wn = b->w.norm();
    if (wn > 0) b->R = (b->R * Eigen::AngleAxisd(wn * dt, b->w / wn).toRotationMatrix()).eval();
    return res;
  }
};

template <class Scalar>
class ClosedLoopTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(ClosedLoopTest, Scalars);

TYPED_TEST(ClosedLoopTest, EveryControllerReturnsToHoverFromAnOffset) {
  using S = TypeParam;
  for (Kind k : {Kind::kInversion, Kind::kSe3, Kind::kCascade, Kind::kIndi}) {
    Loop<S> loop(k);
    Body b;
    b.p << 1.0, -0.8, 0.5;
    b.R = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix();
    FlatReference<double> r;
    r.yaw = 0.4;
    for (int i = 0; i < 8000; ++i) {
      const AllocationResult<S> res = loop.step(r, &b, 0.001);
      ASSERT_TRUE(res.n.allFinite());
    }
    EXPECT_LT(b.p.norm(), 0.02) << "controller " << static_cast<int>(k);
    EXPECT_LT(b.v.norm(), 0.02) << "controller " << static_cast<int>(k);
    const double yaw = std::atan2(b.R(1, 0), b.R(0, 0));
    EXPECT_NEAR(yaw, 0.4, 0.02) << "controller " << static_cast<int>(k);
  }
}

// Started on the reference, the inversion controller follows an aggressive sine (up to
// ~3 m/s^2) closely: the feed-forward of eq (12)-(14) does the work.
TYPED_TEST(ClosedLoopTest, InversionTracksTrajectoryWithFeedForward) {
  using S = TypeParam;
  testing_util::SineReference traj;
  Loop<S> loop(Kind::kInversion);
  Body b;
  b.start_on(traj.at(0));
  double max_err = 0;
  for (int i = 0; i < 6000; ++i) {
    const double t = i * 0.001;
    loop.step(traj.at(t), &b, 0.001);
    max_err = std::max(max_err, (b.p - traj.at(t + 0.001).p).norm());
  }
  EXPECT_LT(max_err, 0.05);
}

// INDI's point (Tal & Karaman; Smeur et al.): a steady external force and torque, and a thrust
// constant 20 % low, are removed by the increments without an integrator, where SE(3) without
// one (Lee et al. as published) keeps the closed-form steady error of a PD law under the force,
// e = d / k_x.
TYPED_TEST(ClosedLoopTest, IndiRemovesUnknownForceTorqueAndThrustErrorWithoutAnIntegrator) {
  using S = TypeParam;
  const Eigen::Vector3d d(1.5, -1.0, 0.8);  // [m/s^2], W
  for (Kind k : {Kind::kSe3, Kind::kIndi}) {
    Loop<S> loop(k);
    Body b;
    b.f_ext = d;
    // [N m], a CoM offset's worth (INDI only: SE(3)'s closed form below is for the force alone)
    if (k == Kind::kIndi) b.tau_ext = Eigen::Vector3d(0.02, -0.015, 0.01);
    FlatReference<double> r;
    for (int i = 0; i < 10000; ++i) ASSERT_TRUE(loop.step(r, &b, 0.001).n.allFinite());
    if (k == Kind::kIndi) {
      EXPECT_LT(b.p.norm(), 1e-3) << b.p.transpose();
      // What it removed is the disturbance: d, plus gravity's share of the thrust error.
      const Eigen::Matrix<S, 3, 1> f = loop.indi.external_specific_force();
      EXPECT_NEAR(double(f.x()), d.x(), 0.02);
      EXPECT_NEAR(double(f.y()), d.y(), 0.02);
      EXPECT_NEAR(double(f.z()), d.z(), 0.02);
    } else {
      // the steady error of the PD law: k_x e = d (the position's own sign convention)
      const double k_x = double(loop.se3.gains().k_x);
      EXPECT_NEAR((b.p - d / k_x).norm(), 0.0, 0.02 * d.norm() / k_x) << b.p.transpose();
    }
  }
  Loop<S> loop(Kind::kIndi);
  Body b;
  b.k_n_scale = 0.8;
  b.p << 0.3, 0.2, -0.2;
  FlatReference<double> r;
  for (int i = 0; i < 10000; ++i) loop.step(r, &b, 0.001);
  EXPECT_LT(b.p.norm(), 1e-3) << b.p.transpose();
}

// With motor lag in the body, INDI's motor model of the same time constant tracks the sine as
// closely as the inversion does without lag; a model without the lag is worse.
TYPED_TEST(ClosedLoopTest, IndiTracksTrajectoryThroughMotorLag) {
  using S = TypeParam;
  testing_util::SineReference traj;
  double err[2] = {0, 0};
  for (int m = 0; m < 2; ++m) {
    Loop<S> loop(Kind::kIndi, m == 0 ? 0.025 : 0.0);
    Body b;
    b.motor_tau = 0.025;
    b.start_on(traj.at(0));
    for (int i = 0; i < 6000; ++i) {
      const double t = i * 0.001;
      ASSERT_TRUE(loop.step(traj.at(t), &b, 0.001).n.allFinite());
      if (t > 1.0) err[m] = std::max(err[m], (b.p - traj.at(t + 0.001).p).norm());
    }
  }
  EXPECT_LT(err[0], 0.05);
  EXPECT_LT(err[0], err[1]) << err[0] << " " << err[1];
}

// Rotor drag (issue 26 part 2): a body with strong linear drag, d = (0.5, 0.5, 0.2) 1/s (about
// 3x the FireFly's in our plant), flies the sine (up to 1.6 m/s) started on the reference.
// Told the true d (control/rotor_drag.hpp), every controller flies it as it flies the body
// without drag (within 15 %), and the inversion, SE(3) and INDI at most 0.3x their error with
// the drag not known. The cascade's error is its own lag (6 cm; the drag's damping even
// lowers it to 5.7): there the feed-forward can only bring back the drag-free flight.
// Printed: the RMS error after the first second [cm], per controller, no drag / drag not
// known / drag fed forward (measured: 0.085 / 1.27 / 0.093, 1.49 / 10.0 / 1.40,
// 6.06 / 5.75 / 5.91, 0.053 / 0.54 / 0.019).
TYPED_TEST(ClosedLoopTest, RotorDragFeedForwardRemovesTheDragsError) {
  using S = TypeParam;
  const Eigen::Vector3d d(0.5, 0.5, 0.2);
  testing_util::SineReference traj;
  for (Kind k : {Kind::kInversion, Kind::kSe3, Kind::kCascade, Kind::kIndi}) {
    double rms[3] = {0, 0, 0};
    for (int c = 0; c < 3; ++c) {  // 0: no drag, 1: drag not known, 2: fed forward
      Loop<S> loop(k);
      if (c == 2) loop.set_rotor_drag(d);
      Body b;
      if (c > 0) b.drag = d;
      b.start_on(traj.at(0));
      double sum = 0;
      int count = 0;
      for (int i = 0; i < 8000; ++i) {
        const double t = i * 0.001;
        ASSERT_TRUE(loop.step(traj.at(t), &b, 0.001).n.allFinite());
        if (t >= 1.0) {
          sum += (b.p - traj.at(t + 0.001).p).squaredNorm();
          ++count;
        }
      }
      rms[c] = std::sqrt(sum / count);
    }
    std::printf("controller %d: RMS %.3f / %.3f / %.3f cm (no drag / unknown / fed forward)\n",
                static_cast<int>(k), 100 * rms[0], 100 * rms[1], 100 * rms[2]);
    EXPECT_LT(rms[2], 1.15 * rms[0]) << "controller " << static_cast<int>(k);
    if (k != Kind::kCascade) {
      EXPECT_LT(rms[2], 0.3 * rms[1]) << "controller " << static_cast<int>(k);
    }
  }
}

}  // namespace
}  // namespace flatrate
