// flatrate — the vehicle limits of a trajectory (trajectory/vehicle_limits.hpp) from a
// VehicleModel (issue 25 part 6, from the onboard issue's part 1): the one place that turns a
// vehicle's thrust range and rate bound into planning limits, with margins for control. The
// C ABI (flatrate_plan_options_set_vehicle), flatrate-plan --vehicle and Python use it.
#pragma once

#include <cmath>

#include "flatrate/allocation/vehicle_model.hpp"
#include "flatrate/control/types.hpp"
#include "flatrate/trajectory/vehicle_limits.hpp"

namespace flatrate {
namespace trajectory {

/// The share of the vehicle's range a plan leaves to the controller. docs/trajectory.md says
/// why these defaults.
template <class Scalar = double>
struct VehicleMargins {
  /// Fraction of thrust_max kept for feedback at both ends of the thrust range:
  /// thrust in [T_min + thrust T_max, (1 - thrust) T_max], in [0, 1).
  Scalar thrust = Scalar(0.2);
  /// Fraction of the rate bound w_max (VehicleModel::rate_max_xy) the reference may use for its
  /// body rate: body_rate = this * w_max, in (0, 1].
  Scalar body_rate = Scalar(0.5);

  Error validate() const {
    if (!(thrust >= Scalar(0) && thrust < Scalar(1)))
      return make_error(Status::kInvalidArgument, "vehicle margins: thrust must be in [0, 1), got %g",
                        static_cast<double>(thrust));
    if (!(body_rate > Scalar(0) && body_rate <= Scalar(1)))
      return make_error(Status::kInvalidArgument, "vehicle margins: body_rate must be in (0, 1], got %g",
                        static_cast<double>(body_rate));
    return ok_error();
  }
};

/// The planning limits of a built vehicle: thrust in [T_min + m T_max, (1 - m) T_max] (the
/// lower end 0 when it is 0 and m is 0), body rate m_w w_max. kInvalidArgument for a model not
/// built or bad margins; kInfeasible (thrust named) when the thrust range with its margins does
/// not contain g (the vehicle cannot hover with room for control). *out unchanged on error.
template <class Scalar, int Rotors>
Error vehicle_limits(const VehicleModel<Scalar, Rotors>& model, const VehicleMargins<Scalar>& margins,
                     VehicleLimits<Scalar>* out) {
  if (!model.built()) return make_error(Status::kInvalidArgument, "vehicle limits: the vehicle model is not built");
  Error e = margins.validate();
  if (!e.ok()) return e;
  VehicleLimits<Scalar> v;
  v.thrust_max = (Scalar(1) - margins.thrust) * model.thrust_max();
  v.thrust_min = model.thrust_min() + margins.thrust * model.thrust_max();
  v.body_rate = margins.body_rate * model.rate_max_xy();
  const Scalar g = Scalar(kGravity);
  if (!(v.thrust_max > g) || !(v.thrust_min < g))
    return make_error(Status::kInfeasible,
                      "vehicle limits: the thrust range [%g, %g] m/s^2 with a margin of %g of T_max = %g m/s^2 does "
                      "not contain g = %g m/s^2 (the vehicle cannot hover with room for control)",
                      static_cast<double>(v.thrust_min), static_cast<double>(v.thrust_max),
                      static_cast<double>(margins.thrust), static_cast<double>(model.thrust_max()),
                      static_cast<double>(g));
  e = v.validate();
  if (!e.ok()) return e;
  *out = v;
  return ok_error();
}

}  // namespace trajectory
}  // namespace flatrate
