// step_cost --controller chain|inversion|se3|cascade|indi --steps N [--model FILE.urdf] [--dynamic]
//           [--offset METERS]
//
// A plain program for counting instructions per full control step with callgrind
// (scripts/callgrind-step-cost): builds the FireFly from examples/models/firefly.urdf and
// runs N full steps against a changing reference and state: `chain` is the control chain
// (autopilot/control_chain.hpp: ControlChain<double, 6> on the VehicleModel, what the
// Autopilot and the C controller run); `inversion` the same loops called one by one
// (PositionController + RateController + Allocator); se3 / cascade the baseline's own law +
// the same allocation. --offset moves every state that far from the reference on each axis
// (e.g. 1.5: the allocation saturates on most steps; the count is printed). The inputs are a table of 256 (reference, state) pairs built once
// before the loop, so the cost that grows with N is the control step and the loop only;
// running it for two N and dividing the difference removes start-up (URDF loading, table).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "flatrate/allocation/allocator.hpp"
#include "flatrate/allocation/vehicle_model.hpp"
#include "flatrate/autopilot/control_chain.hpp"
#include "flatrate/baselines/cascaded_controller.hpp"
#include "flatrate/baselines/indi_controller.hpp"
#include "flatrate/baselines/se3_controller.hpp"
#include "flatrate/control/position_controller.hpp"
#include "flatrate/control/rate_controller.hpp"
#include "flatrate/urdf.hpp"
#include "step_inputs.hpp"

namespace {

using namespace flatrate;

constexpr int kTable = bench::kStepTable;

int usage(const char* why) {
  std::fprintf(stderr, "step_cost: %s (usage: step_cost --controller chain|inversion|se3|cascade|indi --steps N [--model F] [--dynamic] [--offset M])\n", why);
  return 2;
}

// N full steps with allocator type Alloc (fixed size 6 for the FireFly by default, the
// runtime-sized one with --dynamic).
template <int R>
int run(const RotorGeometryD& g, const std::string& controller, long steps,
        const std::vector<FlatReference<double>>& refs, const std::vector<VehicleState<double>>& states) {
  Allocator<double, R> alloc;
  if (!alloc.set_geometry(g).ok()) return usage("allocator rejected the geometry");
  PositionController<double> pc;
  RateController<double> rc;
  baselines::Se3Controller<double> se3;
  baselines::CascadedController<double> cas;
  baselines::IndiController<double> indi;
  se3.set_inertia(g.inertia);

  const int which = controller == "inversion" ? 0
                    : controller == "se3"     ? 1
                    : controller == "chain"   ? 3
                    : controller == "indi"    ? 4
                                              : 2;
  VehicleModel<double, R> model;
  if (!model.build(g).ok()) return usage("the vehicle model rejected the geometry");
  ControlChain<double, R> chain;
  if (!chain.configure(model).ok()) return usage("the chain rejected the model");
  double sink = 0;
  long saturated = 0;
  const double dt = 0.001;
  for (long i = 0; i < steps; ++i) {
    const std::size_t k = static_cast<std::size_t>(i & (kTable - 1));
    const FlatReference<double>& r = refs[k];
    const VehicleState<double>& s = states[k];
    if (k == 0) {  // the table does not respond to the commands: integrators restart with it
      pc.reset();
      cas.reset();
      indi.reset();
      chain.reset();
    }
    if (which == 3) {
      const auto c = chain.step(r, s, dt);
      sink += c.n(0);
      saturated += c.saturated != 0u;
      continue;
    }
    VirtualInput<double> u;
    if (which == 0)
      u = rc.update(pc.update(r, s, dt), s.w_B).u_i;
    else if (which == 1)
      u = se3.update(r, s, dt).u_i;
    else if (which == 4)
      u = indi.update(r, s, dt).u_i;
    else
      u = cas.update(r, s, dt).u_i;
    const auto res = alloc.allocate(u);
    if (which == 4) indi.observe_applied(res.achieved);  // INDI's motor model
    sink += res.n(0);
    saturated += res.saturated != 0u;
  }
  std::printf("%s steps %ld saturated %ld checksum %.17g\n", controller.c_str(), steps, saturated, sink);
  return std::isfinite(sink) ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  std::string controller = "inversion";
  double offset = 0;
  long steps = 1000;
  bool dynamic = false;
  std::string model = std::string(FLATRATE_MODELS_DIR) + "/firefly.urdf";
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--controller") == 0 && i + 1 < argc)
      controller = argv[++i];
    else if (std::strcmp(argv[i], "--steps") == 0 && i + 1 < argc)
      steps = std::strtol(argv[++i], nullptr, 10);
    else if (std::strcmp(argv[i], "--offset") == 0 && i + 1 < argc)
      offset = std::strtod(argv[++i], nullptr);
    else if (std::strcmp(argv[i], "--dynamic") == 0)
      dynamic = true;
    else if (std::strcmp(argv[i], "--model") == 0 && i + 1 < argc)
      model = argv[++i];
    else
      return usage("bad argument");
  }
  if (steps < 0) return usage("--steps must be >= 0");
  if (controller != "inversion" && controller != "se3" && controller != "cascade" && controller != "chain" &&
      controller != "indi")
    return usage("unknown controller");
  if (!std::isfinite(offset)) return usage("--offset must be finite");

  RotorGeometryD g;
  const Error loaded = load_urdf_geometry(model, &g);
  if (!loaded.ok()) {
    std::fprintf(stderr, "step_cost: %s\n", loaded.message.c_str());
    return 2;
  }
  if (!dynamic && g.num_rotors != 6) return usage("the fixed-size allocator is for 6 rotors; use --dynamic");

  std::vector<FlatReference<double>> refs;
  std::vector<VehicleState<double>> states;
  bench::make_step_table(&refs, &states);
  for (VehicleState<double>& s : states) s.p_W += Eigen::Vector3d::Constant(offset);

  return dynamic ? run<Eigen::Dynamic>(g, controller, steps, refs, states) : run<6>(g, controller, steps, refs, states);
}
