// The C ABI's flatrate_gains <-> flatrate::ControllerGains, shared by the controller
// (c_api_vehicle.cpp) and the autopilot (c_api_autopilot.cpp). Not installed.
#pragma once

#include <cmath>

#include "flatrate/control/controller_gains.hpp"
#include "flatrate/flatrate.h"

namespace flatrate {
namespace c_api {

/// flatrate_gains holds the first 23 gains of ControllerGains::name() in their order;
/// flatrate_indi_gains (ABI 0.7) the 7 INDI gains after them.
constexpr int kGainsInStruct = 23;
constexpr int kIndiGains = 7;
static_assert(sizeof(flatrate_gains) == kGainsInStruct * sizeof(double), "flatrate_gains layout");
static_assert(kGainsInStruct + kIndiGains == ControllerGains::kCount, "every gain in a C struct");
static_assert(sizeof(flatrate_indi_gains) == kIndiGains * sizeof(double) + 2 * sizeof(int32_t), "indi layout");

/// The gains into flatrate_gains and flatrate_indi_gains, field by field in the order of
/// flatrate.h (measured_rotors: `measured_rotors`).
inline void gains_to_c(const ControllerGains& k, bool measured_rotors, flatrate_gains* g, flatrate_indi_gains* indi) {
  double* out = &g->jerk_omega;
  for (int i = 0; i < kGainsInStruct; ++i) k.get(ControllerGains::name(i), out + i);
  double* out_indi = &indi->k_p;
  for (int i = 0; i < kIndiGains; ++i) k.get(ControllerGains::name(kGainsInStruct + i), out_indi + i);
  indi->measured_rotors = measured_rotors ? 1 : 0;
  indi->reserved = 0;
}

/// The two structs into the gains; a non-finite value keeps the default (check gains_finite).
inline ControllerGains gains_from_c(const flatrate_gains& g, const flatrate_indi_gains& indi) {
  ControllerGains k;
  const double* in = &g.jerk_omega;
  for (int i = 0; i < kGainsInStruct; ++i) k.set(ControllerGains::name(i), in[i]);
  const double* in_indi = &indi.k_p;
  for (int i = 0; i < kIndiGains; ++i) k.set(ControllerGains::name(kGainsInStruct + i), in_indi[i]);
  return k;
}

inline bool gains_finite(const flatrate_gains& g, const flatrate_indi_gains& indi) {
  const double* in = &g.jerk_omega;
  for (int i = 0; i < kGainsInStruct; ++i)
    if (!std::isfinite(in[i])) return false;
  const double* in_indi = &indi.k_p;
  for (int i = 0; i < kIndiGains; ++i)
    if (!std::isfinite(in_indi[i])) return false;
  return true;
}

}  // namespace c_api
}  // namespace flatrate
