// flatrate — the rotor geometry of a multicopter: the one description of a vehicle
// that the allocator, the controller, the URDF loader and the plant all share.
//
// Frames and conventions (DESIGN.md section 3): body frame B is x forward, y left,
// z up, with its origin at the vehicle's centre of mass. A rotor spinning
// counter-clockwise seen from above its thrust axis (spin = +1) produces a
// reaction moment of -k_m F about its thrust axis (paper eq 15, row 3).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>

#include "flatrate/status.hpp"

namespace flatrate {

/// Largest number of rotors a geometry can hold. Storage is fixed so that a
/// geometry (and everything built from it) lives without heap memory.
///
/// FLATRATE_ROTOR_CAPACITY (default 16, the C ABI's FLATRATE_MAX_ROTORS) sets it for a build
/// that flies smaller airframes only: firmware for quadrotors and hexacopters defines 6, and
/// every runtime-sized type (RotorGeometry, Allocator<Scalar>, ControlChain<Scalar>, the
/// Autopilot's chain) then holds, computes and stacks for 6 rotors, not 16 (docs/embedded.md).
/// Define it the same in every translation unit that includes flatrate, as FLATRATE_BASELINES.
#ifndef FLATRATE_ROTOR_CAPACITY
#define FLATRATE_ROTOR_CAPACITY 16
#endif
constexpr int kMaxRotors = FLATRATE_ROTOR_CAPACITY;
static_assert(kMaxRotors >= 4 && kMaxRotors <= 32, "FLATRATE_ROTOR_CAPACITY: 4 to 32 rotors (masks are 32 bits)");

/// The range of vehicle masses validate() accepts [kg]: below a gram or above ten tonnes a
/// "multicopter" is a typing error (mass 1e-300 once loaded and crashed at t = 0), and the
/// plant's fixed step and the controller's limits are not made for it.
constexpr double kMinVehicleMass = 1e-3;
constexpr double kMaxVehicleMass = 1e4;

/// How far validate() lets the largest principal moment of inertia exceed the sum of the
/// other two (the triangle inequality J_3 <= J_1 + J_2 of every rigid body: along principal
/// axes J_1 + J_2 - J_3 = 2 * integral of r_3^2 dm >= 0). RotorS's FireFly, the paper's
/// vehicle, exceeds it by 21 % (diag(0.0347563, 0.0458929, 0.0977) kg m^2 for the body, 20.7 %
/// with the rotors; docs/plant.md says how the plant flies it), so the bound is J_3 <= 1.25 (J_1 + J_2):
/// it refuses inertias far from any rigid body, not that one.
constexpr double kInertiaTriangleSlack = 0.25;

/// One rotor: where it is, where it pushes, how it spins and its constants.
template <class Scalar = double>
struct Rotor {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;

  Vector3 p_B = Vector3::Zero();     ///< rotor hub position relative to the CoM, body frame [m]
  Vector3 axis_B = Vector3::UnitZ();  ///< unit thrust axis, body frame (tilted allowed)
  int spin = 1;                       ///< +1 counter-clockwise seen from above, -1 clockwise
  Scalar k_n = Scalar(0);             ///< thrust constant, F = k_n n^2 [N/(rad/s)^2]
  Scalar k_m = Scalar(0);             ///< moment constant, M = k_m F [m]
  Scalar n_min = Scalar(0);           ///< lowest commandable speed [rad/s]
  Scalar n_max = Scalar(0);           ///< highest commandable speed [rad/s]
  Scalar tau_up = Scalar(0.0125);     ///< motor time constant, speeding up [s]
  Scalar tau_down = Scalar(0.025);    ///< motor time constant, slowing down [s]
};

/// A rigid multicopter: mass, inertia about the CoM, and up to kMaxRotors rotors.
template <class Scalar = double>
struct RotorGeometry {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;

  Scalar mass = Scalar(0);                    ///< total mass [kg]
  Matrix3 inertia = Matrix3::Zero();          ///< inertia about the CoM, body frame [kg m^2]
  int num_rotors = 0;                         ///< rotors in use, 0..kMaxRotors
  std::array<Rotor<Scalar>, kMaxRotors> rotors{};  ///< the first num_rotors are valid
  /// CoM position in the frame of the source model's root link (URDF base_link) [m];
  /// informative only: everything above is already expressed about the CoM.
  Vector3 p_com_root = Vector3::Zero();

  /// Append a rotor. Fails (kInvalidArgument) when kMaxRotors are already held.
  Status add_rotor(const Rotor<Scalar>& rotor) {
    if (num_rotors >= kMaxRotors) return Status::kInvalidArgument;
    rotors[static_cast<std::size_t>(num_rotors++)] = rotor;
    return Status::kOk;
  }

  const Rotor<Scalar>& rotor(int i) const { return rotors[static_cast<std::size_t>(i)]; }
  Rotor<Scalar>& rotor(int i) { return rotors[static_cast<std::size_t>(i)]; }

  /// The same geometry in another scalar type (e.g. double -> float).
  template <class Other>
  RotorGeometry<Other> cast() const {
    RotorGeometry<Other> g;
    g.mass = Other(mass);
    g.inertia = inertia.template cast<Other>();
    g.p_com_root = p_com_root.template cast<Other>();
    g.num_rotors = num_rotors;
    for (int i = 0; i < num_rotors; ++i) {
      const Rotor<Scalar>& r = rotor(i);
      Rotor<Other>& o = g.rotor(i);
      o.p_B = r.p_B.template cast<Other>();
      o.axis_B = r.axis_B.template cast<Other>();
      o.spin = r.spin;
      o.k_n = Other(r.k_n);
      o.k_m = Other(r.k_m);
      o.n_min = Other(r.n_min);
      o.n_max = Other(r.n_max);
      o.tau_up = Other(r.tau_up);
      o.tau_down = Other(r.tau_down);
    }
    return g;
  }
};

using RotorD = Rotor<double>;
using RotorGeometryD = RotorGeometry<double>;
using RotorGeometryF = RotorGeometry<float>;

namespace detail {
template <class Scalar>
bool finite3(const Eigen::Matrix<Scalar, 3, 1>& v) {
  return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
}
}  // namespace detail

/// Check a geometry for physical sense: a finite mass in [kMinVehicleMass, kMaxVehicleMass],
/// symmetric positive-definite inertia, at least one rotor, unit axes, spins of +-1, positive constants and
/// 0 <= n_min < n_max. Says which rotor and which field is wrong. Whether the
/// rotors can control all four axes is the allocator's check (rank), not this one.
template <class Scalar>
FLATRATE_COLD Error validate(const RotorGeometry<Scalar>& g) {
  using std::abs;
  using std::isfinite;
  if (!(isfinite(g.mass) && g.mass > Scalar(0)))
    return make_error(Status::kInvalidArgument, "vehicle mass must be positive and finite, got %g",
                      message_arg(g.mass));
  if (!(g.mass >= Scalar(kMinVehicleMass) && g.mass <= Scalar(kMaxVehicleMass)))
    return make_error(Status::kInvalidArgument, "vehicle mass %g kg is outside [%g, %g] kg",
                      message_arg(g.mass), kMinVehicleMass, kMaxVehicleMass);
  // (the 3 x 3 checks as plain loops: configuration code, compiled for size on a
  // microcontroller, where Eigen's unrolled expressions were 0.6 KB of it; docs/embedded.md)
  const auto& J = g.inertia;
  Scalar asym = Scalar(0), largest = Scalar(0);  // max |J - J^T|, max |J|
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      if (!isfinite(J(i, j))) return make_error(Status::kInvalidArgument, "vehicle inertia is not finite");
      asym = std::max(asym, abs(J(i, j) - J(j, i)));
      largest = std::max(largest, abs(J(i, j)));
    }
  if (asym > Scalar(1e-6) * largest)
    return make_error(Status::kInvalidArgument, "vehicle inertia is not symmetric");
  // Sylvester's criterion: leading principal minors positive.
  const Scalar m1 = J(0, 0);
  const Scalar m2 = J(0, 0) * J(1, 1) - J(0, 1) * J(1, 0);
  const Scalar m3 = J(0, 0) * (J(1, 1) * J(2, 2) - J(1, 2) * J(2, 1)) -
                    J(0, 1) * (J(1, 0) * J(2, 2) - J(1, 2) * J(2, 0)) +
                    J(0, 2) * (J(1, 0) * J(2, 1) - J(1, 1) * J(2, 0));
  if (!(m1 > Scalar(0) && m2 > Scalar(0) && m3 > Scalar(0)))
    return make_error(Status::kInvalidArgument, "vehicle inertia is not positive definite");
  {
    // J_max <= (1 + s)(trace - J_max)  <=>  J_max <= c trace, c = (1 + s) / (2 + s)  <=>
    // M = c trace I - J positive semidefinite: every principal minor >= 0 (with round-off slack).
    const Scalar c = Scalar((1.0 + kInertiaTriangleSlack) / (2.0 + kInertiaTriangleSlack));
    const Scalar t = c * J.trace();
    Scalar M[3][3];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) M[i][j] = (i == j ? t : Scalar(0)) - J(i, j);
    const Scalar eps = Scalar(64) * Eigen::NumTraits<Scalar>::epsilon();
    bool psd = std::min(M[0][0], std::min(M[1][1], M[2][2])) >= -eps * t;
    for (int i = 0; i < 3 && psd; ++i) {
      const int a = (i + 1) % 3, b = (i + 2) % 3;
      psd = M[a][a] * M[b][b] - M[a][b] * M[b][a] >= -eps * t * t;
    }
    // the determinant by cofactors: this header includes only Eigen/Core (no LU's determinant())
    const Scalar det = M[0][0] * (M[1][1] * M[2][2] - M[1][2] * M[2][1]) -
                       M[0][1] * (M[1][0] * M[2][2] - M[1][2] * M[2][0]) +
                       M[0][2] * (M[1][0] * M[2][1] - M[1][1] * M[2][0]);
    if (psd) psd = det >= -eps * t * t * t;
    if (!psd)
      return make_error(Status::kInvalidArgument,
                        "vehicle inertia is not a rigid body's: the largest principal moment exceeds the sum of "
                        "the other two by over %g %% (diagonal %g, %g, %g kg m^2)",
                        100.0 * kInertiaTriangleSlack, message_arg(J(0, 0)), message_arg(J(1, 1)),
                        message_arg(J(2, 2)));
  }
  if (g.num_rotors <= 0)
    return make_error(Status::kInvalidArgument, "vehicle has no rotors");
  if (g.num_rotors > kMaxRotors)
    return make_error(Status::kInvalidArgument, "vehicle has %d rotors, at most %d are supported",
                      g.num_rotors, kMaxRotors);
  for (int i = 0; i < g.num_rotors; ++i) {
    const Rotor<Scalar>& r = g.rotor(i);
    const int n = i + 1;  // rotors are numbered from 1 in messages
    if (!detail::finite3(r.p_B))
      return make_error(Status::kInvalidArgument, "rotor %d: position is not finite", n);
    if (!detail::finite3(r.axis_B) || abs(r.axis_B.norm() - Scalar(1)) > Scalar(1e-4))
      return make_error(Status::kInvalidArgument, "rotor %d: thrust axis is not a unit vector", n);
    if (r.spin != 1 && r.spin != -1)
      return make_error(Status::kInvalidArgument, "rotor %d: spin must be +1 (ccw) or -1 (cw), got %d",
                        n, r.spin);
    if (!(isfinite(r.k_n) && r.k_n > Scalar(0)))
      return make_error(Status::kInvalidArgument, "rotor %d: thrust constant k_n must be positive, got %g",
                        n, message_arg(r.k_n));
    if (!(isfinite(r.k_m) && r.k_m > Scalar(0)))
      return make_error(Status::kInvalidArgument, "rotor %d: moment constant k_m must be positive, got %g",
                        n, message_arg(r.k_m));
    if (!(isfinite(r.n_min) && isfinite(r.n_max) && r.n_min >= Scalar(0) && r.n_max > r.n_min))
      return make_error(Status::kInvalidArgument,
                        "rotor %d: speed range must satisfy 0 <= n_min < n_max, got [%g, %g]", n,
                        message_arg(r.n_min), message_arg(r.n_max));
    if (!(isfinite(r.tau_up) && isfinite(r.tau_down) && r.tau_up > Scalar(0) && r.tau_down > Scalar(0)))
      return make_error(Status::kInvalidArgument, "rotor %d: motor time constants must be positive", n);
  }
  return ok_error();
}

/// A planar multicopter with rotors on a circle: rotor i at angle angles_deg[i]
/// from the body x axis (counter-clockwise seen from above), radius arm [m],
/// height h above the CoM [m], thrust along +z_B. All rotors share constants.
template <class Scalar = double>
RotorGeometry<Scalar> make_planar_multirotor(Scalar mass, const Eigen::Matrix<Scalar, 3, 1>& inertia_diag,
                                             Scalar arm, Scalar h, int num_rotors, const Scalar* angles_deg,
                                             const int* spins, Scalar k_n, Scalar k_m, Scalar n_max,
                                             Scalar tau_up, Scalar tau_down, Scalar n_min = Scalar(0)) {
  RotorGeometry<Scalar> g;
  g.mass = mass;
  g.inertia = inertia_diag.asDiagonal();
  const Scalar deg = Scalar(3.14159265358979323846) / Scalar(180);
  for (int i = 0; i < num_rotors && i < kMaxRotors; ++i) {
    Rotor<Scalar> r;
    using std::cos;
    using std::sin;
    r.p_B << arm * cos(angles_deg[i] * deg), arm * sin(angles_deg[i] * deg), h;
    r.spin = spins[i];
    r.k_n = k_n;
    r.k_m = k_m;
    r.n_min = n_min;
    r.n_max = n_max;
    r.tau_up = tau_up;
    r.tau_down = tau_down;
    g.add_rotor(r);
  }
  return g;
}

/// The AscTec FireFly as modelled by RotorS (REFERENCES.md): 1.5 kg body plus six
/// 5 g rotors, arm 0.215 m, rotors 0.037 m above the body origin, rotor 1 front-left
/// at 30 deg then counter-clockwise, spins ccw, cw, ccw, cw, ccw, cw (paper eq 15).
/// The CoM shift and inertia contribution of the rotors are included, so this is
/// the same vehicle that examples/models/firefly.urdf describes.
template <class Scalar = double>
RotorGeometry<Scalar> make_firefly() {
  const Scalar angles[6] = {30, 90, 150, 210, 270, 330};
  const int spins[6] = {1, -1, 1, -1, 1, -1};
  const Scalar m_body = Scalar(1.5), m_rotor = Scalar(0.005), arm = Scalar(0.215), h = Scalar(0.037);
  const Scalar mass = m_body + 6 * m_rotor;
  // CoM rises by the rotors' share of mass at height h; rotor height above the CoM:
  const Scalar z_com = 6 * m_rotor * h / mass;
  Eigen::Matrix<Scalar, 3, 1> body_inertia(Scalar(0.0347563), Scalar(0.0458929), Scalar(0.0977));
  RotorGeometry<Scalar> g = make_planar_multirotor<Scalar>(
      mass, body_inertia, arm, h - z_com, 6, angles, spins, Scalar(8.54858e-6), Scalar(0.016), Scalar(838),
      Scalar(0.025), Scalar(0.025));
  // Parallel-axis contributions: body point at -z_com, rotors as point masses.
  Eigen::Matrix<Scalar, 3, 3> I = g.inertia;
  auto point = [](Scalar m, const Eigen::Matrix<Scalar, 3, 1>& r) {
    return (m * (r.squaredNorm() * Eigen::Matrix<Scalar, 3, 3>::Identity() - r * r.transpose())).eval();
  };
  I += point(m_body, Eigen::Matrix<Scalar, 3, 1>(0, 0, -z_com));
  for (int i = 0; i < 6; ++i) I += point(m_rotor, g.rotor(i).p_B);
  g.inertia = I;
  g.p_com_root << 0, 0, z_com;
  return g;
}

}  // namespace flatrate
