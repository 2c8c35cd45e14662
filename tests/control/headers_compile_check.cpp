// Compiled with -fno-exceptions -fno-rtti under C++17 and C++20 (tests/control/CMakeLists.txt):
// every control, allocation and baseline header, every component instantiated and run
// once in float and double. Exit code 0 when every output is finite.
#include <cstdio>

#include "flatrate/allocation/allocation_matrix.hpp"
#include "flatrate/allocation/allocator.hpp"
#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/allocation/vehicle_model.hpp"
#include "flatrate/autopilot/control_chain.hpp"
#include "flatrate/baselines/cascaded_controller.hpp"
#include "flatrate/baselines/se3_controller.hpp"
#include "flatrate/control/gain_design.hpp"
#include "flatrate/control/math.hpp"
#include "flatrate/control/position_controller.hpp"
#include "flatrate/control/rate_controller.hpp"
#include "flatrate/control/types.hpp"

template <class S>
bool run() {
  using namespace flatrate;
  PositionController<S> pc;
  RateController<S> rc;
  Allocator<S> alloc;
  Allocator<S, 6> alloc6;
  baselines::Se3Controller<S> se3;
  baselines::CascadedController<S> cas;
  const RotorGeometry<S> g = make_firefly<S>();
  if (!alloc.set_geometry(g).ok() || !alloc6.set_geometry(g).ok()) return false;
  FlatReference<S> r;
  r.p << S(1), S(2), S(3);
  VehicleState<S> s;
  const VirtualCommand<S> u = rc.update(pc.update(r, s, S(0.001)), s.w_B);
  const auto a = alloc.allocate(u.u_i);
  const auto b = alloc6.allocate(se3.update(r, s, S(0.001)).u_i);
  const auto c = alloc6.allocate(cas.update(r, s, S(0.001)).u_i);
  const GainDesign<S> d = lqr_jerk_channel<S>(S(10), S(1), S(0), S(1));
  VehicleModel<S, 6> model;
  ControlChain<S, 6> chain;
  if (!model.build(g).ok() || !chain.configure(model).ok()) return false;
  const auto e = chain.step(r, s, S(0.001));
  return a.n.allFinite() && b.n.allFinite() && c.n.allFinite() && e.n.allFinite() && d.status == Status::kOk &&
         allocation_matrix(g).allFinite();
}

int main() {
  const bool ok = run<float>() && run<double>();
  std::printf("control headers (C++%ld): %s\n", static_cast<long>(__cplusplus), ok ? "ok" : "FAILED");
  return ok ? 0 : 1;
}
