// flatrate — replanning in flight for the `replan` scenario (plant/replanner.hpp, issue 25 part 5).
#include "flatrate/plant/replanner.hpp"

#include <algorithm>
#include <cmath>

namespace flatrate {
namespace plant {

namespace {
constexpr double kHeadroom = 0.9;  // the replans' limits, first tried, as a fraction of the scenario's
}  // namespace

Replanner::Replanner(const FlightSetup& setup, std::uint64_t seed, double floor)
    : current_(setup.has_trajectory ? &setup.trajectory : nullptr),
      t_start_(setup.settle),
      scenario_(setup.scenario),
      period_(setup.has_trajectory ? setup.scenario.replan_period : 0.0),
      until_(setup.settle + setup.scenario.replan_until),
      floor_(floor),
      next_time_(setup.settle + setup.scenario.replan_period),
      rng_(seed ^ 0x7265706c616e0000ull) {}  // "replan": goals apart from the sensors' noise

void Replanner::before_tick(double t, AutopilotD& ap) {
  if (!active() || current_ == nullptr || t + 1e-9 < next_time_ || next_time_ > until_ + 1e-9) return;
  next_time_ += period_;
  // the goal: uniform in the scenario's box
  Eigen::Vector3d goal;
  for (int d = 0; d < 3; ++d) {
    std::uniform_real_distribution<double> u(scenario_.goal_lower(d), scenario_.goal_upper(d));
    goal(d) = u(rng_);
  }
  // the state to plan from: the reference at t, or the current trajectory's end at rest
  const double T = current_->total_time();
  const bool inside = t - t_start_ <= T;
  trajectory::Sample<double> s;
  if (inside) {
    if (!ap.reference_at(t, &s).ok()) {
      ++refused_;
      return;
    }
  } else {
    s = current_->sample(T);
    s.v.setZero();
    s.a.setZero();
    s.j.setZero();
    s.snap.setZero();
  }
  FlightTrajectory& next = buffers_[static_cast<std::size_t>(next_buffer_)];
  const trajectory::StartState<double> start = trajectory::StartState<double>::from_sample(s);
  // With headroom first: a plan that keeps 10 % below the limits leaves the next one room to
  // turn (a start at a limit can rarely be turned on a minimum-snap path, docs/trajectory.md
  // 5a); when it cannot, the limits themselves.
  Error e = plan_flight_trajectory({s.p, goal}, scenario_.cost, kHeadroom * scenario_.vmax, kHeadroom * scenario_.amax,
                                   floor_, &next, &start);
  if (!e.ok())
    e = plan_flight_trajectory({s.p, goal}, scenario_.cost, scenario_.vmax, scenario_.amax, floor_, &next, &start);
  if (!e.ok()) {
    ++refused_;
    return;
  }
  e = inside ? ap.handover(next, t) : ap.follow(next, t);
  if (!e.ok()) {
    ++refused_;
    return;
  }
  if (replans_ < static_cast<int>(times_.size())) times_[static_cast<std::size_t>(replans_)] = t;
  ++replans_;
  current_ = &next;
  t_start_ = t;
  next_buffer_ = 1 - next_buffer_;
}

}  // namespace plant
}  // namespace flatrate
