// Geometries for the allocation tests: the FireFly, a quadrotor X and +, a hexacopter with
// tilted rotors (all built in code), and the shipped URDF models when the loader has them.
#pragma once

#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

#include "flatrate/allocation/rotor_geometry.hpp"

namespace flatrate {
namespace test_geometries {

inline RotorGeometryD quad_x() {
  const double angles[4] = {45, 135, 225, 315};
  const int spins[4] = {1, -1, 1, -1};
  return make_planar_multirotor<double>(1.0, Eigen::Vector3d(0.01, 0.012, 0.02), 0.17, 0.02, 4, angles, spins,
                                        8.5e-6, 0.016, 900, 0.0125, 0.025, 50);
}

inline RotorGeometryD quad_plus() {
  const double angles[4] = {0, 90, 180, 270};
  const int spins[4] = {1, -1, 1, -1};
  return make_planar_multirotor<double>(0.8, Eigen::Vector3d(0.008, 0.008, 0.015), 0.2, 0.0, 4, angles, spins,
                                        7e-6, 0.02, 1000, 0.0125, 0.025);
}

/// Hexacopter whose rotors are tilted by +-20 deg about their arms, alternately, and with
/// a non-diagonal inertia.
inline RotorGeometryD tilted_hexa() {
  const double angles[6] = {0, 60, 120, 180, 240, 300};
  const int spins[6] = {1, -1, 1, -1, 1, -1};
  RotorGeometryD g = make_planar_multirotor<double>(2.0, Eigen::Vector3d(0.03, 0.035, 0.06), 0.25, 0.05, 6, angles,
                                                    spins, 9e-6, 0.017, 850, 0.0125, 0.025, 30);
  for (int i = 0; i < 6; ++i) {
    const double a = angles[i] * M_PI / 180.0, tilt = (i % 2 ? -20.0 : 20.0) * M_PI / 180.0;
    const Eigen::Vector3d arm(std::cos(a), std::sin(a), 0.0);
    g.rotor(i).axis_B = Eigen::AngleAxisd(tilt, arm).toRotationMatrix() * Eigen::Vector3d::UnitZ();
  }
  g.inertia(0, 1) = g.inertia(1, 0) = 0.002;
  g.inertia(0, 2) = g.inertia(2, 0) = -0.001;
  return g;
}

/// Every geometry built in code, with a name.
inline std::vector<std::pair<std::string, RotorGeometryD>> built_in() {
  return {{"firefly", make_firefly<double>()},
          {"quad_x", quad_x()},
          {"quad_plus", quad_plus()},
          {"tilted_hexa", tilted_hexa()}};
}

}  // namespace test_geometries
}  // namespace flatrate
