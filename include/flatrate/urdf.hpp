// flatrate — vehicles from URDF files (compiled component flatrate::urdf, urdfdom).
//
// Not part of the header-only core: link flatrate::urdf to use it. The core headers
// never include this one. docs/urdf.md describes the loader's semantics: which links
// form the rigid assembly, how rotors are found, and the two accepted ways to give rotor
// constants (the RotorS motor-model plugin block and the flatrate:rotor element).
#pragma once

#include <string>
#include <vector>

#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/status.hpp"

namespace flatrate {

/// What a URDF says about one rotor beyond the RotorGeometry fields: names, and the
/// RotorS aerodynamic coefficients a plant may use (zero when the file has none).
struct UrdfRotorInfo {
  std::string joint;                       ///< name of the continuous joint that spins the rotor
  std::string link;                        ///< name of the rotor link (the joint's child)
  double rotor_drag_coefficient = 0.0;     ///< RotorS rotorDragCoefficient [N s/m per rad/s]
  double rolling_moment_coefficient = 0.0; ///< RotorS rollingMomentCoefficient [N m s/m per rad/s]
};

/// A vehicle loaded from URDF: the geometry the controller and allocator use, plus the
/// names that tie it back to the file (for a plant built from the same URDF).
struct UrdfVehicle {
  RotorGeometryD geometry;            ///< body frame at the assembly CoM, root link axes
  std::string name;                   ///< the robot's name attribute
  std::string root_link;              ///< name of the root link
  std::vector<UrdfRotorInfo> rotors;  ///< one entry per geometry rotor, same order
};

/// Load a multicopter from a URDF file into `geometry` (body frame at the CoM of the
/// rigid assembly, axes of the root link). See docs/urdf.md for how rotors and their
/// constants are found. On failure `geometry` is left unchanged and the Error says
/// what was wrong and where (kIoError: unreadable file; kParseError: malformed XML or
/// URDF; kInvalidArgument: physically wrong content; kInfeasible: rotors that cannot
/// control roll, pitch, yaw and thrust).
Error load_urdf_geometry(const std::string& path, RotorGeometryD* geometry);

/// The same from URDF text held in memory.
Error parse_urdf_geometry(const std::string& xml, RotorGeometryD* geometry);

/// Load a URDF file into a UrdfVehicle (geometry plus rotor joint and link names).
/// Same semantics and errors as load_urdf_geometry; `vehicle` is unchanged on failure.
Error load_urdf_vehicle(const std::string& path, UrdfVehicle* vehicle);

/// The same from URDF text held in memory.
Error parse_urdf_vehicle(const std::string& xml, UrdfVehicle* vehicle);

/// Rank of the 4 x n map from rotor forces to [roll, pitch, yaw moment; thrust along
/// z_B] of a geometry, with each row scaled to unit maximum so that units do not
/// matter; singular values below 1e-9 times the largest count as zero. The loader
/// rejects geometries with a rank below 4.
int control_rank(const RotorGeometryD& geometry);

}  // namespace flatrate
