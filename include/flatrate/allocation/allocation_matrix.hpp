// flatrate — the allocation matrix as a pure function of the rotor geometry (paper eq
// 15-16, 18; DESIGN.md 4.3; derivation in docs/control.md).
//
// Rotor i at p_i with unit thrust axis a_i, spin s_i (+1 ccw), constants k_n, k_m pushes
// F_i = k_n n_i^2 along a_i and gives the body the torque
//   tau_i = p_i x (F_i a_i) - s_i k_m F_i a_i
// (a ccw rotor yaws the body by -k_m F, eq 15 row 3). The allocation controls four axes:
// the three torques and the force along z_B (a tilted rotor's sideways force is not
// allocated; it shows up as a disturbance the outer loop's acceleration feedback sees).
//   W  = [tau; F_z] per n^2       (the "wrench matrix", physical units)
//   K  = diag(l k_n, l k_n, k_n k_m, k_n)                                  (eq 16)
//   A  = K^-1 W                   (dimensionless; for the FireFly exactly eq 15)
//   k  = [l k_n / I_xx, l k_n / I_yy, k_n k_m / I_zz, k_n / m]             (eq 18)
// with l the mean horizontal arm length and k_n, k_m the rotors' means. Then, for an
// inertia matrix that is diagonal, u_i = [w_dot; T] = diag(k) A n^2 (eq 18). The
// effectiveness matrix B = diag(J^-1, 1/m) W is exact for any inertia.
#pragma once

#include <Eigen/Core>
#include <Eigen/LU>

#include "flatrate/allocation/rotor_geometry.hpp"

namespace flatrate {

/// A 4 x num_rotors matrix with storage for kMaxRotors columns (no heap).
template <class Scalar = double>
using AllocationMatrix = Eigen::Matrix<Scalar, 4, Eigen::Dynamic, Eigen::ColMajor, 4, kMaxRotors>;

/// Mean horizontal arm length l of the rotors [m] (the l of eq 16).
template <class Scalar>
Scalar mean_arm_length(const RotorGeometry<Scalar>& g) {
  using std::sqrt;
  Scalar sum = Scalar(0);
  for (int i = 0; i < g.num_rotors; ++i) sum += sqrt(g.rotor(i).p_B.template head<2>().squaredNorm());
  return g.num_rotors > 0 ? sum / Scalar(g.num_rotors) : Scalar(0);
}

/// Wrench matrix W (4 x num_rotors): column i maps n_i^2 [(rad/s)^2] to the body torque
/// [N m] (rows 0-2) and the force along z_B [N] (row 3).
template <class Scalar>
AllocationMatrix<Scalar> wrench_matrix(const RotorGeometry<Scalar>& g) {
  AllocationMatrix<Scalar> W(4, g.num_rotors);
  for (int i = 0; i < g.num_rotors; ++i) {
    const Rotor<Scalar>& r = g.rotor(i);
    const Eigen::Matrix<Scalar, 3, 1> tau = r.k_n * (r.p_B.cross(r.axis_B) - Scalar(r.spin) * r.k_m * r.axis_B);
    W.col(i) << tau, r.k_n * r.axis_B.z();
  }
  return W;
}

/// The factors of eq (16), diag(K) = [l k_n, l k_n, k_n k_m, k_n] with l, k_n, k_m the
/// rotors' means.
template <class Scalar>
Eigen::Matrix<Scalar, 4, 1> allocation_factors(const RotorGeometry<Scalar>& g) {
  Scalar k_n = Scalar(0), k_m = Scalar(0);
  for (int i = 0; i < g.num_rotors; ++i) {
    k_n += g.rotor(i).k_n;
    k_m += g.rotor(i).k_m;
  }
  if (g.num_rotors > 0) {
    k_n /= Scalar(g.num_rotors);
    k_m /= Scalar(g.num_rotors);
  }
  const Scalar l = mean_arm_length(g);
  return Eigen::Matrix<Scalar, 4, 1>(l * k_n, l * k_n, k_n * k_m, k_n);
}

/// The dimensionless allocation matrix A = K^-1 W of eq (15): for the FireFly numbering
/// (DESIGN.md section 3) the rows are [s 1 s -s -1 -s; -c 0 c c 0 -c; -1 1 -1 1 -1 1; 1...].
template <class Scalar>
AllocationMatrix<Scalar> allocation_matrix(const RotorGeometry<Scalar>& g) {
  const Eigen::Matrix<Scalar, 4, 1> K = allocation_factors(g);
  AllocationMatrix<Scalar> A = wrench_matrix(g);
  for (int r = 0; r < 4; ++r)
    if (K(r) != Scalar(0)) A.row(r) /= K(r);
  return A;
}

/// Lumped parameters k = [k_wx, k_wy, k_wz, k_T] of eq (18) from the geometry, using the
/// diagonal of the inertia: k = diag(J_xx, J_yy, J_zz, m)^-1 K.
template <class Scalar>
Eigen::Matrix<Scalar, 4, 1> lumped_parameters(const RotorGeometry<Scalar>& g) {
  const Eigen::Matrix<Scalar, 4, 1> K = allocation_factors(g);
  return Eigen::Matrix<Scalar, 4, 1>(K(0) / g.inertia(0, 0), K(1) / g.inertia(1, 1), K(2) / g.inertia(2, 2),
                                     K(3) / g.mass);
}

/// Control effectiveness B = diag(J^-1, 1/m) W: u_i = [w_dot; T] = B n^2 exactly (the
/// paper's model, without the gyroscopic term w x J w), for any inertia matrix.
template <class Scalar>
AllocationMatrix<Scalar> control_effectiveness(const RotorGeometry<Scalar>& g) {
  AllocationMatrix<Scalar> B = wrench_matrix(g);
  const Eigen::Matrix<Scalar, 3, 3> J_inv = g.inertia.inverse();
  for (int i = 0; i < g.num_rotors; ++i) {
    B.col(i).template head<3>() = (J_inv * B.col(i).template head<3>()).eval();
    B(3, i) /= g.mass;
  }
  return B;
}

}  // namespace flatrate
