// flatrate — internal to the flight runner: the comparison controllers behind one
// interface (SE(3), Lee et al. 2010; cascaded PID). They produce u_i for the same
// allocator the inversion controller uses.
#pragma once

#include <cstdint>
#include <memory>

#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/control/types.hpp"
#include "flatrate/plant/flight.hpp"
#include "flatrate/status.hpp"

namespace flatrate {
namespace plant {

/// A comparison controller: reference and estimated state in, u_i = [w_dot; T] out.
class BaselineController {
 public:
  virtual ~BaselineController() = default;
  /// One step at the control rate; *rc receives the body-rate/thrust command when the
  /// controller has one (for the log), else zero rates and the thrust.
  virtual VirtualCommand<double> update(const FlatReference<double>& ref, const VehicleState<double>& state,
                                        double dt, RateThrustCommand<double>* rc) = 0;
  /// Rotors known to have failed (bit i: rotor i+1); the allocator is told separately.
  virtual void set_failure_mask(std::uint32_t) {}
};

/// Build the baseline for `type` (kSe3 or kCascade) with the gains of docs/flight.md.
Error make_baseline(ControllerType type, const RotorGeometryD& geometry, const FlightGains& gains,
                    std::unique_ptr<BaselineController>* out);

}  // namespace plant
}  // namespace flatrate
