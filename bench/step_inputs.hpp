// The inputs of the controller benchmarks (bench/step_cost.cpp, bench/controller_bench.cpp):
// a table of kStepTable (reference, state) pairs built once before the loop, so that both
// programs measure the same steps.
#pragma once

#include <cmath>
#include <vector>

#include <Eigen/Geometry>

#include "flatrate/control/types.hpp"

namespace flatrate {
namespace bench {

constexpr int kStepTable = 256;

// A smooth 3D figure with a slowly turning heading, sampled at 1 kHz, and a state that is
// near it (see below): every term is active, the allocation does not saturate.
inline void make_step_table(std::vector<FlatReference<double>>* refs, std::vector<VehicleState<double>>* states) {
  refs->resize(kStepTable);
  states->resize(kStepTable);
  for (int i = 0; i < kStepTable; ++i) {
    const double t = 0.001 * 37 * i;  // spread over ~9.5 s of the figure
    FlatReference<double>& r = (*refs)[static_cast<std::size_t>(i)];
    const double w[3] = {1.3, 1.7, 2.1}, A[3] = {1.2, 0.8, 0.5};
    for (int k = 0; k < 3; ++k) {
      const double s = std::sin(w[k] * t), c = std::cos(w[k] * t), w2 = w[k] * w[k];
      r.p(k) = A[k] * s;
      r.v(k) = A[k] * w[k] * c;
      r.a(k) = -A[k] * w2 * s;
      r.j(k) = -A[k] * w2 * w[k] * c;
      r.snap(k) = A[k] * w2 * w2 * s;
    }
    r.yaw = 0.6 * std::sin(0.9 * t);
    r.yaw_rate = 0.54 * std::cos(0.9 * t);
    r.yaw_acceleration = -0.486 * std::sin(0.9 * t);
    // The state near the reference: attitude from flatness (z_B along a + g e_z, heading
    // yaw; Mellinger & Kumar 2011) tilted by ~1 deg, body rates from eq (14) and (8) plus
    // a little, position/velocity/acceleration a few cm, cm/s, cm/s^2 off.
    VehicleState<double>& s = (*states)[static_cast<std::size_t>(i)];
    const Eigen::Vector3d z = (r.a + 9.81 * Eigen::Vector3d::UnitZ()).normalized();
    const Eigen::Vector3d y = z.cross(Eigen::Vector3d(std::cos(r.yaw), std::sin(r.yaw), 0.0)).normalized();
    Eigen::Matrix3d R;
    R << y.cross(z), y, z;
    const double T = z.dot(r.a + 9.81 * Eigen::Vector3d::UnitZ());
    const Eigen::Vector3d w_flat(-R.col(1).dot(r.j) / T, R.col(0).dot(r.j) / T, r.yaw_rate * R(2, 2));
    s.p_W = r.p + Eigen::Vector3d(0.03 * std::sin(3.0 * t), -0.02, 0.01 * std::cos(2.0 * t));
    s.v_W = r.v + Eigen::Vector3d(0.05, 0.02 * std::sin(t), -0.03);
    s.a_W = r.a + Eigen::Vector3d(0.1 * std::cos(t), 0.05, -0.1);
    s.q_WB = Eigen::Quaterniond(R * Eigen::AngleAxisd(0.02 * std::sin(t), Eigen::Vector3d::UnitX()) *
                                Eigen::AngleAxisd(0.015 * std::cos(t), Eigen::Vector3d::UnitY()));
    s.w_B = w_flat + Eigen::Vector3d(0.05 * std::sin(2 * t), -0.03, 0.02 * std::cos(t));
  }
}

}  // namespace bench
}  // namespace flatrate
