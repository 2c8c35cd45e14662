// The C ABI's flatrate_gains <-> flatrate::ControllerGains, shared by the controller
// (c_api_vehicle.cpp) and the autopilot (c_api_autopilot.cpp). Not installed.
#pragma once

#include <cmath>

#include "flatrate/control/controller_gains.hpp"
#include "flatrate/flatrate.h"

namespace flatrate {
namespace c_api {

static_assert(sizeof(flatrate_gains) == ControllerGains::kCount * sizeof(double), "flatrate_gains layout");

/// The gains into flatrate_gains, field by field in the order of flatrate.h.
inline void gains_to_c(const ControllerGains& k, flatrate_gains* g) {
  double* out = &g->jerk_omega;
  for (int i = 0; i < ControllerGains::kCount; ++i) k.get(ControllerGains::name(i), out + i);
}

/// flatrate_gains into the gains; a non-finite value keeps the default (check gains_finite).
inline ControllerGains gains_from_c(const flatrate_gains& g) {
  ControllerGains k;
  const double* in = &g.jerk_omega;
  for (int i = 0; i < ControllerGains::kCount; ++i) k.set(ControllerGains::name(i), in[i]);
  return k;
}

inline bool gains_finite(const flatrate_gains& g) {
  const double* in = &g.jerk_omega;
  for (int i = 0; i < ControllerGains::kCount; ++i)
    if (!std::isfinite(in[i])) return false;
  return true;
}

}  // namespace c_api
}  // namespace flatrate
