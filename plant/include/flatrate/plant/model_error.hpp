// flatrate — model error: the plant's vehicle differs from the one the controller knows
// (issue 11 part 1). The autopilot is configured from the URDF as it is; the plant flies the
// URDF's geometry with these errors applied. docs/identification.md, "Model error".
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>

#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/status.hpp"

namespace flatrate {
namespace plant {

/// How the plant's vehicle differs from the nominal one. Every field is a relative error in
/// [-0.5, 0.5] (0: none) except `tilt`, an angle [rad] in [-0.5, 0.5].
struct ModelError {
  double mass = 0.0;     ///< m_plant = (1 + mass) m
  double inertia = 0.0;  ///< J_plant = (1 + inertia) J (the whole matrix)
  double k_n = 0.0;      ///< every rotor's thrust constant: k_n,plant = (1 + k_n) k_n
  double k_m = 0.0;      ///< every rotor's moment constant: k_m,plant = (1 + k_m) k_m
  double tau = 0.0;      ///< both motor time constants: tau_plant = (1 + tau) tau
  /// Centre of mass offset from the geometric centre, body frame, in units of the mean rotor
  /// arm length |p_B,xy| (so 0.05 on a 0.2 m arm is 1 cm): the rotors sit at p_B - d_B
  /// relative to the plant's true CoM. Each component in [-0.5, 0.5].
  Eigen::Vector3d com = Eigen::Vector3d::Zero();
  /// Rotor axis misalignment [rad]: each rotor's thrust axis turned by `tilt` about its arm
  /// (the radial direction from the centre), so the thrust leans tangentially and all rotors
  /// together yaw the vehicle (a net moment of tilt * sum |r_i| F_i about z_B).
  double tilt = 0.0;
  /// Per-rotor misalignment azimuths drawn from the seed instead (random:FRACTION): rotor i's
  /// axis leans by tilt_i towards azimuth phi_i. Not settable from a SPEC by hand.
  bool random_tilt = false;
  std::array<double, kMaxRotors> tilt_rotor{};      ///< random_tilt: angle per rotor [rad]
  std::array<double, kMaxRotors> tilt_azimuth{};    ///< random_tilt: direction per rotor [rad]

  /// True when nothing differs.
  bool none() const;
};

/// Parse a model error SPEC: comma-separated items, each `NAME=FRACTION` with NAME one of
/// mass, inertia, kn, km, tau, com_x, com_y, com_z, tilt (tilt in rad), or `random:FRACTION`:
/// mass, inertia, k_n, k_m and tau each uniform in [-F, F], the CoM offset uniform in a ball
/// of radius F/5 arm lengths, and every rotor's axis tilted by up to F/10 rad towards a
/// uniform azimuth, drawn from `seed` (a stream of its own, not the sensors'). Named items
/// after random override what it drew. An empty SPEC or "none" is no error. Out of [-0.5, 0.5]
/// (or F outside [0, 0.5]): kInvalidArgument naming the quantity and the value.
Error parse_model_error(const std::string& spec, std::uint64_t seed, ModelError* out);

/// Check the ranges of a ModelError built in code (the same message as the parser's).
Error validate(const ModelError& e);

/// The plant's vehicle: `nominal` with `error` applied (as documented on ModelError). Fails
/// when the error is out of range or the result is no valid geometry.
Error apply_model_error(const RotorGeometryD& nominal, const ModelError& error, RotorGeometryD* plant);

/// The model error as one JSON object (keys mass, inertia, k_n, k_m, tau, com, tilt).
std::string model_error_json(const ModelError& e);

}  // namespace plant
}  // namespace flatrate
