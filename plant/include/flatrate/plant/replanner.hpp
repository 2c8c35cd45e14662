// flatrate — the `replan` scenario's goal changes (issue 25 part 5): replanning in flight as a
// local planner does it. Every Scenario::replan_period seconds of the measured part, until
// Scenario::replan_until, a new goal is drawn from the flight's seed inside the scenario's goal
// box; a trajectory to it is planned from the autopilot's reference at that tick
// (Autopilot::reference_at, trajectory::fix_start_state: no step up to snap) and handed over
// there (Autopilot::handover). fly() and flatrate-autopilot call before_tick() before each tick.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <random>

#include "flatrate/autopilot/autopilot.hpp"
#include "flatrate/plant/flight.hpp"
#include "flatrate/plant/scenario.hpp"
#include "flatrate/status.hpp"

namespace flatrate {
namespace plant {

class Replanner {
 public:
  /// For a setup whose autopilot follows setup.trajectory from setup.settle (make_autopilot).
  /// Inactive (before_tick does nothing) unless the scenario has a replan_period. The floor
  /// [m] certifies every plan, as the scenario's first one. `setup` must outlive it.
  Replanner(const FlightSetup& setup, std::uint64_t seed, double floor);

  bool active() const { return period_ > 0.0; }

  /// Before the autopilot's tick at t [s]: when a replan is due, plan to the next goal from
  /// the reference at t and hand it over. A goal that cannot be planned (the planner's error)
  /// or handed over keeps the current trajectory and is counted in refused(), never an error
  /// of the flight; after the current trajectory's end the next one starts from its end at rest.
  void before_tick(double t, AutopilotD& autopilot);

  int replans() const { return replans_; }   ///< hand-overs made
  int refused() const { return refused_; }   ///< goals that could not be planned or handed over
  /// Times of the hand-overs [s] (the first 64): the ticks at which a new trajectory began.
  const std::array<double, 64>& handover_times() const { return times_; }

 private:
  const FlightTrajectory* current_;  // followed by the autopilot, from t_start_
  double t_start_;
  std::array<FlightTrajectory, 2> buffers_;  // the next plan goes into the one not flown
  int next_buffer_ = 0;
  const Scenario& scenario_;
  double period_, until_, floor_;
  double next_time_;
  std::mt19937_64 rng_;
  int replans_ = 0, refused_ = 0;
  std::array<double, 64> times_{};
};

}  // namespace plant
}  // namespace flatrate
