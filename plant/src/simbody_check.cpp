// Placeholder until the plant lands (issue 5); replaced in the same session.
#include "Simbody.h"
namespace flatrate {
namespace plant {
double simbody_gravity_check() {
  SimTK::MultibodySystem system;
  SimTK::SimbodyMatterSubsystem matter(system);
  SimTK::GeneralForceSubsystem forces(system);
  SimTK::Force::Gravity gravity(forces, matter, -SimTK::ZAxis, 9.81);
  system.realizeTopology();
  return gravity.getDefaultMagnitude();
}
}  // namespace plant
}  // namespace flatrate
