// Controller benchmark (issue 4): time per full control step on the FireFly
// (examples/models/firefly.urdf) for the inversion controller (PositionController +
// RateController) and the two comparison controllers (Lee et al. 2010 SE(3), cascaded
// attitude), each followed by the same Allocator (eq 17). The inputs cycle through a table
// of 256 (reference, state) pairs built before timing, as in bench/step_cost.cpp.
// Instruction counts per step: scripts/callgrind-step-cost.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "flatrate/allocation/allocator.hpp"
#include "flatrate/baselines/cascaded_controller.hpp"
#include "flatrate/baselines/se3_controller.hpp"
#include "flatrate/control/position_controller.hpp"
#include "flatrate/control/rate_controller.hpp"
#include "flatrate/urdf.hpp"
#include "step_inputs.hpp"

namespace {

using namespace flatrate;

constexpr int kTable = bench::kStepTable;

struct Inputs {
  RotorGeometryD geometry;
  std::vector<FlatReference<double>> refs;
  std::vector<VehicleState<double>> states;
};

// The FireFly and the table of bench/step_inputs.hpp.
const Inputs& inputs() {
  static const Inputs in = [] {
    Inputs r;
    const std::string path = std::string(FLATRATE_MODELS_DIR) + "/firefly.urdf";
    if (!load_urdf_geometry(path, &r.geometry).ok()) {
      std::fprintf(stderr, "controller_bench: cannot load %s\n", path.c_str());
      std::abort();
    }
    bench::make_step_table(&r.refs, &r.states);
    return r;
  }();
  return in;
}

// reset() is called whenever the table starts over: the inputs do not respond to the
// commands, so integrators (the cascade's velocity PID, the inversion's yaw I) restart.
template <class Step, class Reset>
void run(benchmark::State& state, Step step, Reset reset) {
  const Inputs& in = inputs();
  Allocator<double, 6> alloc;  // the FireFly's six rotors, fixed size (as step_cost)
  if (!alloc.set_geometry(in.geometry).ok()) {
    state.SkipWithError("allocator rejected the FireFly");
    return;
  }
  std::size_t i = 0;
  for (auto _ : state) {
    const std::size_t k = i++ & (kTable - 1);
    if (k == 0) reset();
    const VirtualInput<double> u = step(in.refs[k], in.states[k]);
    AllocationResult<double, 6> res = alloc.allocate(u);
    benchmark::DoNotOptimize(res);
  }
}

void BM_Inversion(benchmark::State& state) {
  PositionController<double> pc;
  RateController<double> rc;
  run(state, [&](const FlatReference<double>& r, const VehicleState<double>& s) {
    return rc.update(pc.update(r, s, 0.001), s.w_B).u_i;
  }, [&] { pc.reset(); });
}

void BM_Se3(benchmark::State& state) {
  baselines::Se3Controller<double> se3;
  se3.set_inertia(inputs().geometry.inertia);
  run(state, [&](const FlatReference<double>& r, const VehicleState<double>& s) { return se3.update(r, s, 0.001).u_i; },
      [] {});
}

void BM_Cascade(benchmark::State& state) {
  baselines::CascadedController<double> cas;
  run(state, [&](const FlatReference<double>& r, const VehicleState<double>& s) { return cas.update(r, s, 0.001).u_i; },
      [&] { cas.reset(); });
}

}  // namespace

BENCHMARK(BM_Inversion);
BENCHMARK(BM_Se3);
BENCHMARK(BM_Cascade);
BENCHMARK_MAIN();
