// Internal to the C ABI: what the autopilot needs of a trajectory handle (c_api_trajectory.cpp).
#pragma once

#include <memory>

#include "flatrate/flatrate.h"
#include "flatrate/trajectory/trajectory.hpp"

namespace flatrate {
namespace c_api {

/// A deep copy of the handle's trajectory, shared by whoever holds it.
std::shared_ptr<const flatrate_trajectory> share_trajectory(const flatrate_trajectory* t);
trajectory::Sample<double> sample_trajectory(const flatrate_trajectory& t, double time);
double trajectory_total_time(const flatrate_trajectory& t);
int trajectory_dims(const flatrate_trajectory& t);

}  // namespace c_api
}  // namespace flatrate
