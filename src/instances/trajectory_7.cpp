// The one compiled copy of the planner and the solver for N = 7 in double, for the
// project's own binaries (FLATRATE_EXTERN_TEMPLATES; see the end of solver.hpp).
#include "flatrate/trajectory/planner.hpp"

namespace flatrate {
namespace trajectory {

FLATRATE_TRAJECTORY_SOLVE_INSTANCES(, 7)
FLATRATE_TRAJECTORY_PLAN_INSTANCES(, 7)

}  // namespace trajectory
}  // namespace flatrate
