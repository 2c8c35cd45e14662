// Placeholder until the URDF loader lands (issue 4); replaced in the same session.
#include "flatrate/urdf.hpp"

namespace flatrate {
Error load_urdf_geometry(const std::string&, RotorGeometryD*) {
  return make_error(Status::kNotAvailable, "URDF loading is not implemented yet");
}
Error parse_urdf_geometry(const std::string&, RotorGeometryD*) {
  return make_error(Status::kNotAvailable, "URDF loading is not implemented yet");
}
}  // namespace flatrate
