// flatrate — control allocation, part 1 of 3: the effectiveness (paper eq 15-18; PX4's
// control_allocation keeps the same split: effectiveness | method | policy).
//
// Pure functions of the vehicle: the nominal matrices of a geometry (built once, in the
// VehicleModel), and the effectiveness in use for given lumped parameters k (eq 18) and a
// failure mask:
//   B  = diag(k) A                 (eq 18, lumped parameters)   or
//   B  = diag(J^-1, 1/m) W         (the geometry's own parameters, exact for any inertia)
//   B(:, i) = 0, n_i^2 in [0, 0]   for a failed rotor i
//   An = diag(k)^-1 B              (dimensionless: its singular values decide the rank)
// plus the scales the method's linear programs use (rows of An to max |entry| 1, n^2 by the
// largest n_max^2, so that their tolerances are relative). No heap, no transcendental call.
// The method (allocation_method.hpp) and the policy (allocation_policy.hpp) read these.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>

#include "flatrate/allocation/allocation_matrix.hpp"
#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/status.hpp"

namespace flatrate {

/// Bits naming the axes of u_i in `saturated`, `dropped` and axis sets.
enum AxisBit : std::uint32_t {
  kAxisRoll = 1u << 0,    ///< w_dot_x
  kAxisPitch = 1u << 1,   ///< w_dot_y
  kAxisYaw = 1u << 2,     ///< w_dot_z
  kAxisThrust = 1u << 3,  ///< T
  kAxesAll = 15u,
};

/// The nominal allocation data of a geometry (no failure, no lumped parameters): what the
/// rest of the allocation derives from. Rotors: the rotor count when fixed at compile time,
/// or Eigen::Dynamic for up to kMaxRotors.
template <class Scalar = double, int Rotors = Eigen::Dynamic>
struct NominalEffectiveness {
  static_assert(Rotors == Eigen::Dynamic || (Rotors >= 1 && Rotors <= kMaxRotors),
                "a fixed rotor count must be within 1..kMaxRotors (FLATRATE_ROTOR_CAPACITY)");
  static constexpr int kCapacity = Rotors == Eigen::Dynamic ? kMaxRotors : Rotors;
  using Vector4 = Eigen::Matrix<Scalar, 4, 1>;
  using Matrix = Eigen::Matrix<Scalar, 4, Rotors, Eigen::ColMajor, 4, kCapacity>;
  using Speeds = Eigen::Matrix<Scalar, Rotors, 1, Eigen::ColMajor, kCapacity, 1>;

  int num = 0;                       ///< rotors
  Matrix A;                          ///< eq (15), dimensionless (allocation_matrix)
  Matrix B_geometry;                 ///< diag(J^-1, 1/m) W (control_effectiveness) [per (rad/s)^2]
  Vector4 k_geometry = Vector4::Zero();  ///< eq (18) from the geometry (lumped_parameters)
  Speeds lo = Speeds::Zero(kCapacity);   ///< n_min^2 per rotor [(rad/s)^2]
  Speeds hi = Speeds::Zero(kCapacity);   ///< n_max^2 per rotor [(rad/s)^2]
};

/// The nominal effectiveness of a geometry the caller has validated (validate()).
/// kInvalidArgument when a fixed Rotors differs from the geometry's rotor count.
template <class Scalar, int Rotors>
Error make_nominal_effectiveness(const RotorGeometry<Scalar>& g, NominalEffectiveness<Scalar, Rotors>* out) {
  if (Rotors != Eigen::Dynamic && g.num_rotors != Rotors)
    return make_error(Status::kInvalidArgument, "allocator built for %d rotors, geometry has %d", Rotors,
                      g.num_rotors);
  out->num = g.num_rotors;
  out->A = allocation_matrix(g);
  out->B_geometry = control_effectiveness(g);
  out->k_geometry = lumped_parameters(g);
  for (int i = 0; i < g.num_rotors; ++i) {
    out->lo(i) = g.rotor(i).n_min * g.rotor(i).n_min;
    out->hi(i) = g.rotor(i).n_max * g.rotor(i).n_max;
  }
  return ok_error();
}

/// The effectiveness in use: for lumped parameters k (or the geometry's) and a failure mask.
template <class Scalar = double, int Rotors = Eigen::Dynamic>
struct Effectiveness {
  using Nominal = NominalEffectiveness<Scalar, Rotors>;
  static constexpr int kCapacity = Nominal::kCapacity;
  using Vector4 = typename Nominal::Vector4;
  using Matrix = typename Nominal::Matrix;
  using Speeds = typename Nominal::Speeds;

  int num = 0;                         ///< rotors (failed ones included)
  std::uint32_t failed = 0;            ///< bit i: rotor i+1 removed
  Vector4 k = Vector4::Ones();         ///< lumped parameters in use (eq 18)
  Matrix B;                            ///< u_i = B n^2; failed rotors' columns zero
  Matrix An;                           ///< diag(k)^-1 B, dimensionless
  Speeds lo = Speeds::Zero(kCapacity);  ///< n^2 box, [0, 0] for a failed rotor
  Speeds hi = Speeds::Zero(kCapacity);
  Vector4 row_scale = Vector4::Ones();  ///< 1 / (max |An row| n2_scale) (the LPs' rows)
  Scalar n2_scale = Scalar(1);          ///< largest hi (the LPs' variables)
};

/// An Effectiveness seen without its compile-time rotor count (pointers into it): what the
/// allocation's configuration and saturation code takes, so that one body serves every rotor
/// count (issue 23: a firmware with a quadrotor and a hexacopter held two copies). Matrices are
/// 4 x num, column-major (entry (a, i) at [a + 4 i]).
template <class Scalar>
struct EffectivenessView {
  int num = 0;
  std::uint32_t failed = 0;
  const Scalar* k = nullptr;          ///< 4
  const Scalar* B = nullptr;          ///< 4 x num
  const Scalar* An = nullptr;         ///< 4 x num
  const Scalar* lo = nullptr;         ///< num
  const Scalar* hi = nullptr;         ///< num
  const Scalar* row_scale = nullptr;  ///< 4
  Scalar n2_scale = Scalar(1);
  Scalar b(int a, int i) const { return B[a + 4 * i]; }
  Scalar an(int a, int i) const { return An[a + 4 * i]; }
};

template <class Scalar, int Rotors>
EffectivenessView<Scalar> view_of(const Effectiveness<Scalar, Rotors>& e) {
  EffectivenessView<Scalar> v;
  v.num = e.num;
  v.failed = e.failed;
  v.k = e.k.data();
  v.B = e.B.data();
  v.An = e.An.data();
  v.lo = e.lo.data();
  v.hi = e.hi.data();
  v.row_scale = e.row_scale.data();
  v.n2_scale = e.n2_scale;
  return v;
}

namespace allocation {

/// The storage capacity (rotors) the rotor-count-independent code is compiled for: one body
/// for every rotor count up to 6, one for 7 and 8, one up to kMaxRotors (and Eigen::Dynamic);
/// never above kMaxRotors (a build with FLATRATE_ROTOR_CAPACITY 6 has one class).
constexpr int capacity_class(int rotors) {
  const int c = rotors == Eigen::Dynamic || rotors > 8 ? kMaxRotors : (rotors > 6 ? 8 : 6);
  return c < kMaxRotors ? c : kMaxRotors;
}

/// make_effectiveness() on pointers (num rotors; A, B_geometry, B, An 4 x num column-major).
template <class Scalar>
FLATRATE_COLD void fill_effectiveness(int num, const Scalar* A, const Scalar* B_geometry, const Scalar* lo_nominal,
                                      const Scalar* hi_nominal, const Scalar* k, bool lumped, std::uint32_t failed,
                                      Scalar* B, Scalar* An, Scalar* lo, Scalar* hi, Scalar* row_scale,
                                      Scalar* n2_scale) {
  for (int i = 0; i < num; ++i) {
    const bool f = (failed >> i) & 1u;
    for (int a = 0; a < 4; ++a) B[a + 4 * i] = f ? Scalar(0) : (lumped ? k[a] * A[a + 4 * i] : B_geometry[a + 4 * i]);
    lo[i] = f ? Scalar(0) : lo_nominal[i];
    hi[i] = f ? Scalar(0) : hi_nominal[i];
  }
  Scalar inverse_k[4];
  for (int a = 0; a < 4; ++a) inverse_k[a] = Scalar(1) / k[a];
  for (int i = 0; i < num; ++i)
    for (int a = 0; a < 4; ++a) An[a + 4 * i] = inverse_k[a] * B[a + 4 * i];
  Scalar scale = Scalar(0);
  for (int i = 0; i < num; ++i) scale = std::max(scale, hi[i]);
  if (!(scale > Scalar(0))) scale = Scalar(1);
  *n2_scale = scale;
  for (int a = 0; a < 4; ++a) {
    Scalar m = Scalar(0);
    for (int i = 0; i < num; ++i) m = std::max(m, An[a + 4 * i] < Scalar(0) ? -An[a + 4 * i] : An[a + 4 * i]);
    m *= scale;
    row_scale[a] = m > Scalar(0) ? Scalar(1) / m : Scalar(1);
  }
}

}  // namespace allocation

/// The effectiveness for k (lumped: B = diag(k) A; else the geometry's B, with k the
/// geometry's) and the failure mask `failed` (bits beyond the rotors ignored by the caller).
template <class Scalar, int Rotors>
Effectiveness<Scalar, Rotors> make_effectiveness(const NominalEffectiveness<Scalar, Rotors>& nominal,
                                                 const Eigen::Matrix<Scalar, 4, 1>& k, bool lumped,
                                                 std::uint32_t failed) {
  Effectiveness<Scalar, Rotors> e;
  const int num = nominal.num;
  e.num = num;
  e.failed = failed;
  e.k = k;
  e.B.resize(4, num);
  e.An.resize(4, num);
  allocation::fill_effectiveness<Scalar>(num, nominal.A.data(), nominal.B_geometry.data(), nominal.lo.data(),
                                         nominal.hi.data(), e.k.data(), lumped, failed, e.B.data(), e.An.data(),
                                         e.lo.data(), e.hi.data(), e.row_scale.data(), &e.n2_scale);
  return e;
}

}  // namespace flatrate
