// flatrate — vehicles from URDF files (compiled component flatrate::urdf, urdfdom).
//
// Not part of the header-only core: link flatrate::urdf to use it. The core headers
// never include this one.
#pragma once

#include <string>

#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/status.hpp"

namespace flatrate {

/// Load a multicopter from a URDF file into `geometry` (body frame at the CoM of the
/// rigid assembly, axes of the root link). See docs/urdf.md for how rotors and their
/// constants are found. On failure `geometry` is left unchanged and the Error says
/// what was wrong and where.
Error load_urdf_geometry(const std::string& path, RotorGeometryD* geometry);

/// The same from URDF text held in memory.
Error parse_urdf_geometry(const std::string& xml, RotorGeometryD* geometry);

}  // namespace flatrate
