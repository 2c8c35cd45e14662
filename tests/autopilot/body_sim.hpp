// A rigid body for the autopilot tests, driven by the wrench of the rotor speeds it is
// commanded (computed from the geometry here, independent of the allocator), with a first-
// order motor lag, producing the sensor events the Autopilot eats: IMU at 1 kHz (exact), poses
// at 20 Hz (exact) and rotor speed readings. Not the Simbody plant: fast and exact.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/control/types.hpp"

namespace flatrate {
namespace testing_util {

struct BodySim {
  RotorGeometryD g;
  Eigen::Vector3d p = Eigen::Vector3d(0, 0, 1), v = Eigen::Vector3d::Zero(), w = Eigen::Vector3d::Zero();
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d a = Eigen::Vector3d::Zero();  // last acceleration, W [m/s^2]
  double n[kMaxRotors] = {};                    // actual rotor speeds [rad/s]
  std::uint32_t stopped = 0;                    // rotors that do not turn
  Eigen::Vector3d a_ext = Eigen::Vector3d::Zero();  // external acceleration, W (a steady push) [m/s^2]
  double t = 0.0;

  explicit BodySim(const RotorGeometryD& geometry) : g(geometry) {}

  Eigen::Quaterniond q() const { return Eigen::Quaterniond(R); }
  /// Specific force in the body frame (what an accelerometer measures) [m/s^2].
  Eigen::Vector3d f_B() const { return R.transpose() * (a + kGravity * Eigen::Vector3d::UnitZ()); }

  /// Advance by dt with the commands held (semi-implicit Euler, exact motor lag).
  template <class Vec>
  void step(const Vec& n_cmd, double dt) {
    Eigen::Vector3d F_B = Eigen::Vector3d::Zero(), tau_B = Eigen::Vector3d::Zero();
    for (int i = 0; i < g.num_rotors; ++i) {
      const Rotor<double>& r = g.rotor(i);
      const double target = ((stopped >> i) & 1u) ? 0.0 : static_cast<double>(n_cmd(i));
      const double tau = target > n[i] ? r.tau_up : r.tau_down;
      n[i] = target + (n[i] - target) * std::exp(-dt / tau);
      const Eigen::Vector3d f = r.k_n * n[i] * n[i] * r.axis_B;
      F_B += f;
      tau_B += r.p_B.cross(f) - r.spin * r.k_m * f;
    }
    const Eigen::Matrix3d& J = g.inertia;
    const Eigen::Vector3d w_dot = J.inverse() * (tau_B - w.cross(J * w));
    a = R * F_B / g.mass - kGravity * Eigen::Vector3d::UnitZ() + a_ext;
    v += a * dt;
    p += v * dt;
    w += w_dot * dt;
    const double wn = w.norm();
    if (wn > 0) R = (R * Eigen::AngleAxisd(wn * dt, w / wn).toRotationMatrix()).eval();
    t += dt;
  }
};

}  // namespace testing_util
}  // namespace flatrate
