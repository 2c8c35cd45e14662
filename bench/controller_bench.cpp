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

namespace {

using namespace flatrate;

constexpr int kTable = 256;

struct Inputs {
  RotorGeometryD geometry;
  std::vector<FlatReference<double>> refs;
  std::vector<VehicleState<double>> states;
};

// The same figure and offsets as bench/step_cost.cpp.
const Inputs& inputs() {
  static const Inputs in = [] {
    Inputs r;
    const std::string path = std::string(FLATRATE_MODELS_DIR) + "/firefly.urdf";
    if (!load_urdf_geometry(path, &r.geometry).ok()) {
      std::fprintf(stderr, "controller_bench: cannot load %s\n", path.c_str());
      std::abort();
    }
    r.refs.resize(kTable);
    r.states.resize(kTable);
    for (int i = 0; i < kTable; ++i) {
      const double t = 0.001 * 37 * i;
      FlatReference<double>& f = r.refs[static_cast<std::size_t>(i)];
      const double w[3] = {1.3, 1.7, 2.1}, A[3] = {1.2, 0.8, 0.5};
      for (int k = 0; k < 3; ++k) {
        const double s = std::sin(w[k] * t), c = std::cos(w[k] * t), w2 = w[k] * w[k];
        f.p(k) = A[k] * s;
        f.v(k) = A[k] * w[k] * c;
        f.a(k) = -A[k] * w2 * s;
        f.j(k) = -A[k] * w2 * w[k] * c;
        f.snap(k) = A[k] * w2 * w2 * s;
      }
      f.yaw = 0.6 * std::sin(0.9 * t);
      f.yaw_rate = 0.54 * std::cos(0.9 * t);
      f.yaw_acceleration = -0.486 * std::sin(0.9 * t);
      VehicleState<double>& s = r.states[static_cast<std::size_t>(i)];
      const Eigen::Vector3d z = (f.a + 9.81 * Eigen::Vector3d::UnitZ()).normalized();
      const Eigen::Vector3d y = z.cross(Eigen::Vector3d(std::cos(f.yaw), std::sin(f.yaw), 0.0)).normalized();
      Eigen::Matrix3d R;
      R << y.cross(z), y, z;
      const double T = z.dot(f.a + 9.81 * Eigen::Vector3d::UnitZ());
      const Eigen::Vector3d w_flat(-R.col(1).dot(f.j) / T, R.col(0).dot(f.j) / T, f.yaw_rate * R(2, 2));
      s.p_W = f.p + Eigen::Vector3d(0.03 * std::sin(3.0 * t), -0.02, 0.01 * std::cos(2.0 * t));
      s.v_W = f.v + Eigen::Vector3d(0.05, 0.02 * std::sin(t), -0.03);
      s.a_W = f.a + Eigen::Vector3d(0.1 * std::cos(t), 0.05, -0.1);
      s.q_WB = Eigen::Quaterniond(R * Eigen::AngleAxisd(0.02 * std::sin(t), Eigen::Vector3d::UnitX()) *
                                  Eigen::AngleAxisd(0.015 * std::cos(t), Eigen::Vector3d::UnitY()));
      s.w_B = w_flat + Eigen::Vector3d(0.05 * std::sin(2 * t), -0.03, 0.02 * std::cos(t));
    }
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
