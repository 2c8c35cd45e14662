// Fuzz target: the URDF loader (src/urdf_geometry.cpp, urdfdom + tinyxml2). Properties:
// no crash, no sanitizer report, no exception escapes; a vehicle that loads passes
// validate(), has a finite positive mass, a positive definite inertia, full rank and
// finite rotors; a failure carries a known status and a message.
#include <Eigen/Eigenvalues>
#include <cstdint>
#include <string>

#include "flatrate/urdf.hpp"
#include "fuzz_util.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using flatrate::Status;
  const std::string xml(reinterpret_cast<const char*>(data), size);
  flatrate::UrdfVehicle v;
  const flatrate::Error e = flatrate::parse_urdf_vehicle(xml, &v);
  if (!e.ok()) {
    FLATRATE_FUZZ_CHECK(e.status == Status::kParseError || e.status == Status::kInvalidArgument ||
                        e.status == Status::kInfeasible);
    FLATRATE_FUZZ_CHECK(e.message.c_str()[0] != '\0');
    FLATRATE_FUZZ_CHECK(v.geometry.num_rotors == 0);  // untouched on failure
    return 0;
  }
  const flatrate::RotorGeometryD& g = v.geometry;
  FLATRATE_FUZZ_CHECK(flatrate::validate(g).ok());
  FLATRATE_FUZZ_CHECK(std::isfinite(g.mass) && g.mass > 0);
  FLATRATE_FUZZ_CHECK(g.inertia.allFinite());
  FLATRATE_FUZZ_CHECK(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(g.inertia).eigenvalues().minCoeff() > 0);
  FLATRATE_FUZZ_CHECK(flatrate::control_rank(g) == 4);
  FLATRATE_FUZZ_CHECK(g.num_rotors >= 4 && g.num_rotors <= flatrate::kMaxRotors);
  FLATRATE_FUZZ_CHECK(static_cast<int>(v.rotors.size()) == g.num_rotors);
  bool lifts = false;
  for (int i = 0; i < g.num_rotors; ++i) {
    const flatrate::RotorD& r = g.rotor(i);
    FLATRATE_FUZZ_CHECK(r.p_B.allFinite() && r.axis_B.allFinite() && std::abs(r.axis_B.norm() - 1) < 1e-9);
    FLATRATE_FUZZ_CHECK(r.spin == 1 || r.spin == -1);
    lifts = lifts || r.axis_B.z() > 0;
  }
  FLATRATE_FUZZ_CHECK(lifts);
  return 0;
}
