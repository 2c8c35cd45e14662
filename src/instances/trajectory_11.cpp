// The one compiled copy of the planner and the solver for N = 11 in double, for the
// project's own binaries (FLATRATE_EXTERN_TEMPLATES; see the end of solver.hpp).
#include "flatrate/trajectory/planner.hpp"

namespace flatrate {
namespace trajectory {

FLATRATE_TRAJECTORY_SOLVE_INSTANCES(, 11)
FLATRATE_TRAJECTORY_PLAN_INSTANCES(, 11)

}  // namespace trajectory
}  // namespace flatrate
