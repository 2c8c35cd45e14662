// flatrate — what the controllers read and write: the flat reference, the state
// estimate it is compared with, and the command handed to the rate loop.
//
// Frames and units follow DESIGN.md section 3: world W z-up, body B x forward / y left /
// z up, thrust mass-normalized [m/s^2], angular velocity in body coordinates [rad/s].
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <cstring>
#include <limits>
#include <utility>

#include "flatrate/control/math.hpp"
#include "flatrate/status.hpp"

namespace flatrate {

/// Standard gravity used by all controllers [m/s^2] (DESIGN.md section 3).
constexpr double kGravity = 9.81;

/// One sample of a flat-output reference trajectory (paper Sec. IV): position and its
/// first four derivatives in W, yaw and its first two derivatives.
template <class Scalar = double>
struct FlatReference {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  Vector3 p = Vector3::Zero();     ///< position, W [m]
  Vector3 v = Vector3::Zero();     ///< velocity, W [m/s]
  Vector3 a = Vector3::Zero();     ///< acceleration, W, gravity not included [m/s^2]
  Vector3 j = Vector3::Zero();     ///< jerk, W [m/s^3]
  Vector3 snap = Vector3::Zero();  ///< snap, W [m/s^4] (angular-acceleration feed-forward)
  Scalar yaw = Scalar(0);               ///< heading [rad], any finite value (wrapped inside)
  Scalar yaw_rate = Scalar(0);          ///< [rad/s]
  Scalar yaw_acceleration = Scalar(0);  ///< [rad/s^2]
  /// Yaw is not controlled (e.g. given up by the allocation after a rotor failure): every
  /// outer loop then follows the vehicle's current heading, and yaw, yaw_rate and
  /// yaw_acceleration are ignored (issue 9). No extra transcendental call.
  bool follow_heading = false;
};

/// The state estimate the controllers compare with the reference (paper Sec. II-A, III-B).
template <class Scalar = double>
struct VehicleState {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Quaternion = Eigen::Quaternion<Scalar>;
  Vector3 p_W = Vector3::Zero();  ///< position of the CoM, W [m]
  Vector3 v_W = Vector3::Zero();  ///< velocity, W [m/s]
  /// Attitude, Hamilton quaternion rotating B into W. Need not be exactly unit: it is
  /// normalized inside; a zero or non-finite quaternion is reported, never used.
  Quaternion q_WB = Quaternion::Identity();
  /// Measured acceleration, W, bias-corrected accelerometer rotated into W with gravity
  /// removed (at rest it is zero) [m/s^2].
  Vector3 a_W = Vector3::Zero();
  Vector3 w_B = Vector3::Zero();  ///< angular velocity, body frame [rad/s]
};

/// Bits of `flags` in the commands and results of the control path.
enum ControlFlag : std::uint32_t {
  kFlagNone = 0,
  kFlagNonFiniteReference = 1u << 0,  ///< the reference had NaN/inf or |yaw| too large
  kFlagNonFiniteState = 1u << 1,      ///< the state had NaN/inf
  kFlagInvalidAttitude = 1u << 2,     ///< zero or non-finite quaternion
  kFlagThrustLimited = 1u << 3,       ///< thrust was clamped to [thrust_min, thrust_max]
  kFlagRateLimited = 1u << 4,         ///< a body rate was clamped to its limit
  kFlagNotConfigured = 1u << 5,       ///< gains or geometry never set successfully
  kFlagNonFiniteOutput = 1u << 6,     ///< an intermediate overflowed; safe command sent
  kFlagYawIntegratorLimited = 1u << 7,  ///< the yaw integrator hit its bound
};

/// Output of an outer loop and input of the rate loop: body rates and mass-normalized
/// thrust (paper eq 13-14). Always finite, whatever the inputs.
template <class Scalar = double>
struct RateThrustCommand {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  Vector3 w_B = Vector3::Zero();         ///< commanded body rates [rad/s]
  Vector3 w_dot_B_ff = Vector3::Zero();  ///< angular-acceleration feed-forward [rad/s^2]
  Scalar thrust = Scalar(kGravity);      ///< mass-normalized collective thrust [m/s^2]
  Status status = Status::kOk;           ///< kOk, kLimited, or kInvalidArgument (safe command)
  std::uint32_t flags = kFlagNone;       ///< ControlFlag bits
};

/// The virtual input of the allocation, u_i = [w_dot_B; T] (paper eq 15): angular
/// acceleration [rad/s^2] and mass-normalized thrust [m/s^2].
template <class Scalar = double>
using VirtualInput = Eigen::Matrix<Scalar, 4, 1>;

/// Output of the rate loop (and of the baselines): u_i for the allocator.
template <class Scalar = double>
struct VirtualCommand {
  VirtualInput<Scalar> u_i = VirtualInput<Scalar>(Scalar(0), Scalar(0), Scalar(0), Scalar(kGravity));
  Status status = Status::kOk;      ///< kOk, kLimited, or kInvalidArgument (safe command)
  std::uint32_t flags = kFlagNone;  ///< ControlFlag bits
};

namespace detail {

/// Finite check of a fixed-size Eigen expression without library calls.
template <class Derived>
inline bool all_finite(const Eigen::MatrixBase<Derived>& m) {
  using Scalar = typename Derived::Scalar;
  return m.unaryExpr([](const Scalar& x) { return ::flatrate::is_finite(x); }).all();  // flatrate/finite.hpp
}

/// 0 when every entry is finite, NaN otherwise (a sum of such probes is 0 or NaN): many
/// inputs are checked with one branch at the end. A bit test per entry (flatrate/finite.hpp):
/// the former (m - m).sum() was folded to 0 by -fassociative-math (part of -ffast-math).
template <class Derived>
inline typename Derived::Scalar nan_probe(const Eigen::MatrixBase<Derived>& m) {
  using Scalar = typename Derived::Scalar;
  return all_finite(m) ? Scalar(0) : std::numeric_limits<Scalar>::quiet_NaN();
}

/// A finiteness test over many entries with one branch at the end and none per entry (the
/// control step's input and output guards). An IEEE 754 entry is non-finite iff its exponent
/// field is all ones E, i.e. iff (bits & E) + (lowest exponent bit) carries into the sign bit
/// (binary64: E = 0x7FF0..., 2^52, bit 63; binary32: 0x7F800000, 2^23, bit 31); the sums are
/// OR-ed. A bit test, so it survives -ffast-math like flatrate::is_finite.
template <class Scalar>
struct FiniteAccumulator {  // other scalar types: flatrate::is_finite per entry
  bool all = true;
  void add(const Scalar& x) { all = all && ::flatrate::is_finite(x); }
  bool ok() const { return all; }
};
// The bit test of one IEEE 754 format: Bits the same-size unsigned integer, kExponent the
// exponent field, kLowest its lowest bit; the carry lands in the top bit.
template <class Real, class Bits, Bits kExponent, Bits kLowest>
struct ExponentAccumulator {
  Bits acc = 0;
  void add(Real x) {
    Bits b;
    std::memcpy(&b, &x, sizeof b);
    acc |= (b & kExponent) + kLowest;
  }
  bool ok() const { return (acc >> (8 * sizeof(Bits) - 1)) == 0u; }
};
template <>
struct FiniteAccumulator<double>
    : ExponentAccumulator<double, std::uint64_t, 0x7FF0000000000000ull, (std::uint64_t{1} << 52)> {};
template <>
struct FiniteAccumulator<float> : ExponentAccumulator<float, std::uint32_t, 0x7F800000u, (std::uint32_t{1} << 23)> {};

template <class Scalar, class Derived, int... I>
inline void finite_add_fixed(FiniteAccumulator<Scalar>* f, const Eigen::MatrixBase<Derived>& m,
                             std::integer_sequence<int, I...>) {
  (f->add(m.coeff(I)), ...);
}

/// True when every entry of every argument (fixed-size Eigen vectors or scalars) is finite.
template <class Scalar>
inline void finite_add(FiniteAccumulator<Scalar>* f, const Scalar& x) {
  f->add(x);
}
template <class Scalar, class Derived>
inline void finite_add(FiniteAccumulator<Scalar>* f, const Eigen::MatrixBase<Derived>& m) {
  if constexpr (Derived::SizeAtCompileTime != Eigen::Dynamic) {  // unrolled (-O2 leaves it a loop)
    finite_add_fixed(f, m, std::make_integer_sequence<int, Derived::SizeAtCompileTime>());
  } else {
    for (Eigen::Index i = 0; i < m.size(); ++i) f->add(m.coeff(i));
  }
}
template <class Scalar, class... Args>
inline bool all_finite_of(const Args&... args) {
  FiniteAccumulator<Scalar> f;
  (finite_add(&f, args), ...);
  return f.ok();
}

/// nan_probe of one scalar.
template <class Scalar>
inline Scalar nan_probe_scalar(Scalar x) {
  return ::flatrate::is_finite(x) ? Scalar(0) : std::numeric_limits<Scalar>::quiet_NaN();
}

/// Normalized rotation matrix from a possibly non-unit quaternion; identity and false
/// when the quaternion is zero, tiny or non-finite.
template <class Scalar>
inline bool rotation_from_quaternion(const Eigen::Quaternion<Scalar>& q, Eigen::Matrix<Scalar, 3, 3>* R) {
  const Scalar n2 = q.coeffs().squaredNorm();
  if (!(n2 > Scalar(1e-12) && n2 < Scalar(1e12))) {  // also false for NaN
    R->setIdentity();
    return false;
  }
  // R = (1/|q|^2) * (the unnormalized quaternion-to-matrix formula): one division, no sqrt.
  const Scalar s = Scalar(2) / n2;
  const Scalar w = q.w(), x = q.x(), y = q.y(), z = q.z();
  const Scalar xx = s * x * x, yy = s * y * y, zz = s * z * z;
  const Scalar xy = s * x * y, xz = s * x * z, yz = s * y * z;
  const Scalar wx = s * w * x, wy = s * w * y, wz = s * w * z;
  Eigen::Matrix<Scalar, 3, 3>& M = *R;
  M(0, 0) = Scalar(1) - (yy + zz);
  M(0, 1) = xy - wz;
  M(0, 2) = xz + wy;
  M(1, 0) = xy + wz;
  M(1, 1) = Scalar(1) - (xx + zz);
  M(1, 2) = yz - wx;
  M(2, 0) = xz - wy;
  M(2, 1) = yz + wx;
  M(2, 2) = Scalar(1) - (xx + yy);
  return true;
}

/// The body x axis projected on the horizontal plane and normalized: the direction of the
/// current heading (cos yaw, sin yaw, 0) without a transcendental call. Straight up or
/// down (|x_B . e_z| ~ 1) it falls back to the projection of -z_B or +z_B (the direction the
/// nose would tip), and to e_x when even that is degenerate.
template <class Scalar>
inline Eigen::Matrix<Scalar, 3, 1> heading_direction(const Eigen::Matrix<Scalar, 3, 3>& R_WB) {
  using std::sqrt;
  Eigen::Matrix<Scalar, 3, 1> h(R_WB(0, 0), R_WB(1, 0), Scalar(0));
  Scalar n2 = h.squaredNorm();
  if (!(n2 > Scalar(1e-12))) {
    const Scalar s = R_WB(2, 0) > Scalar(0) ? Scalar(-1) : Scalar(1);
    h = Eigen::Matrix<Scalar, 3, 1>(s * R_WB(0, 2), s * R_WB(1, 2), Scalar(0));
    n2 = h.squaredNorm();
    if (!(n2 > Scalar(1e-12))) return Eigen::Matrix<Scalar, 3, 1>::UnitX();
  }
  return h / sqrt(n2);
}

}  // namespace detail
}  // namespace flatrate
