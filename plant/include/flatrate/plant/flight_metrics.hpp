// flatrate — what a flight is scored by (issue 6) and the accumulator that scores it tick by
// tick: truth against the reference the autopilot flew. Issue 9 part 4.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/control/types.hpp"
#include "flatrate/plant/multirotor_plant.hpp"

namespace flatrate {
namespace plant {

/// What issue 6 asks of every flight. Errors are truth minus reference over the measured part.
struct FlightMetrics {
  double rms_position_error = 0;               ///< sqrt(mean |e_p|^2) [m]
  double max_position_error = 0;               ///< max |e_p| [m]
  std::array<double, 3> rms_position_error_xyz{};  ///< per axis [m]
  double max_z_error = 0;                      ///< max |e_z| [m]
  /// RMS of the angle between the true attitude and the one the reference's acceleration
  /// and yaw imply (z_B along a_ref + g e_z, Mellinger & Kumar 2011) [rad].
  double rms_attitude_error = 0;
  /// Max over time and live rotors of the commanded speed over the rotor's n_max (1 = at the limit).
  double max_rotor_saturation = 0;
  /// RMS of the heading error: the reference yaw against the true heading atan2(R_10, R_00)
  /// (the direction of x_B projected on the horizontal plane), wrapped to (-pi, pi] [rad].
  double rms_heading_error = 0;
  /// Mean of the height error z - z_ref over the last 10 s of the measured part (all of it
  /// when shorter): the steady error a wrong model or a steady wind leaves [m].
  double mean_z_error_last_10s = 0;
  double duration = 0;                         ///< measured flight time [s]
  bool crashed = false;  ///< |e_p| > 1 m, an unplanned ground hit, or a non-finite value
  std::string crash_reason;                    ///< empty when not crashed
  double rms_estimation_error = 0;             ///< sqrt(mean |p_est - p_true|^2) [m]
  double max_speed = 0;                        ///< max |v_ref| [m/s]
  double max_tilt = 0;                         ///< max angle of z_B from vertical [rad]
  // rotor-failure and gust scenarios (disturbance at t_event; zero otherwise)
  bool has_event = false;          ///< true when the scenario has a failure or a gust
  double altitude_loss = 0;        ///< max(z_ref - z) after the event [m]
  double lateral_deviation = 0;    ///< max horizontal error after the event [m]
  double recovery_time = 0;        ///< from the event until |e_p| stays < 0.1 m [s]; -1: never
  /// Replanning in flight (scenario `replan`; -1 for other scenarios): hand-overs made, and
  /// goals refused (not plannable from the reference, or not handed over).
  int replans = -1;
  int replans_refused = -1;
  double event_time = 0;           ///< time of the event, from the start of the measured part [s]
  // The estimator over the whole flight (settle included; fly() fills them in):
  long poses_fused = 0;        ///< poses the EKF fused
  long poses_gated = 0;        ///< poses its chi-square gate rejected
  long noise_adaptations = 0;  ///< times it raised its noise model (kApNoiseAdapted)
  long pose_reinits = 0;       ///< restarts of its position and velocity from the next pose
  double degraded_time = 0;    ///< time in kDegradedHold or kDegradedDescent [s]
  double descent_time = 0;     ///< of degraded_time, the time in kDegradedDescent [s] (issue 27 part 6)
  /// The autopilot's mode at the last tick flown (autopilot_mode_name: "tracking", "holding",
  /// "degraded-descent", ...): a flight that ends descending did not finish its mission.
  std::string final_mode;
};

/// Scores a flight tick by tick.
class FlightScorer {
 public:
  struct Settings {
    double measured_from = 0.0;  ///< start of the measured part [s]
    double dt = 1e-3;            ///< tick [s]
    double ground_z = 0.0;       ///< a true height below ground_z + 0.15 m is a ground hit [m]
    double gravity = kGravity;   ///< [m/s^2]
    bool has_event = false;      ///< a disturbance (failure or gust) at event_time
    double event_time = 0.0;     ///< absolute [s]
    int stopped_rotor = -1;      ///< a rotor stopped at event_time: left out of the saturation
  };

  FlightScorer(const RotorGeometryD& geometry, const Settings& settings);

  /// One tick: truth, the estimate the autopilot used, its reference and its rotor commands.
  /// Returns true when the flight crashed at this tick (metrics().crash_reason says why).
  bool add(const GroundTruth& truth, const VehicleState<double>& estimate, const FlatReference<double>& reference,
           const double* n_cmd, int num);

  /// True when t lies in the measured part.
  bool measured(double t) const { return t > s_.measured_from + 0.5 * s_.dt; }

  /// The metrics so far; t_end is the planned end of the flight (for the recovery time).
  FlightMetrics finish(double t_end) const;

 private:
  RotorGeometryD geometry_;
  Settings s_;
  FlightMetrics m_;
  double sum_e2_ = 0, sum_a2_ = 0, sum_est2_ = 0, sum_h2_ = 0;
  std::vector<double> e_z_;  // z - z_ref per measured tick
  Eigen::Vector3d sum_e2_xyz_ = Eigen::Vector3d::Zero();
  long count_ = 0;
  double last_outside_ = -1.0;  // last time after the event with |e_p| >= 0.1 m
};

}  // namespace plant
}  // namespace flatrate
