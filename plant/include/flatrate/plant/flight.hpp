// flatrate — the closed-loop flight runner (issue 6, DESIGN.md section 1).
//
// One call flies a vehicle from a URDF through one of the paper's experiments (Sec. V) on
// the Simbody plant. fly() composes the parts, each with one job:
//
//   Scenario (scenario.hpp: data + timed events) ─► World (world.hpp: plant, sensors, faults)
//   World ──IMU 1 kHz, pose 20 Hz, rotor speeds──► Autopilot (autopilot/autopilot.hpp: EKF,
//   reference, outer loop, rate loop, allocation, failure handling) ──rotor speeds──► World
//   FlightScorer (flight_metrics.hpp) and the CSV log watch truth and the autopilot's output.
//
// Every stage runs once per plant tick (1 kHz). The controllers see the EKF's estimate,
// never the truth (FlightConfig::use_truth_state exists for debugging only). Like the plant
// header, this one includes no Simbody header.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "flatrate/autopilot/autopilot.hpp"
#include "flatrate/autopilot/outer_loop.hpp"
#include "flatrate/control/controller_gains.hpp"
#include "flatrate/plant/excitation_reference.hpp"
#include "flatrate/plant/flight_metrics.hpp"
#include "flatrate/plant/model_error.hpp"
#include "flatrate/plant/scenario.hpp"
#include "flatrate/plant/world.hpp"
#include "flatrate/trajectory/problem.hpp"
#include "flatrate/trajectory/trajectory.hpp"
#include "flatrate/status.hpp"

namespace flatrate {
namespace plant {

/// Which outer loop flies the vehicle (the Autopilot's OuterLoopType).
using ControllerType = OuterLoopType;

/// "inversion", "se3", "cascade" or "indi".
const char* controller_name(ControllerType type);
/// Parse a controller name; kInvalidArgument for an unknown one.
Error parse_controller(const std::string& name, ControllerType* type);

/// What to fly and how. Negative numbers mean "the scenario's default".
struct FlightConfig {
  std::string urdf_path;          ///< vehicle (and plant) model
  std::string scenario = "hover"; ///< one of scenario_names(), or "waypoints" with waypoints_file
  /// A user's own waypoints (CSV or whitespace separated "x, y, z" lines, '#' comments); when
  /// set, the scenario's waypoints are replaced (scenario limits and cost kept; "hover" then
  /// flies them with the diagonal flight's limits).
  std::string waypoints_file;
  ControllerType controller = ControllerType::kInversion;
  bool noise = true;       ///< true: the paper's noise (pose 20 Hz sigma 1 cm, IMU, biases); false: none
  std::uint64_t seed = 1;  ///< seeds the plant's sensors and gusts
  double wind_speed = -1;  ///< steady wind along +x [m/s] with Dryden gusts (w20 = speed); < 0: default
  double duration = -1;    ///< flight time measured [s] after the settle phase; < 0: default
  double settle_time = -1; ///< hover before the measured part, the EKF converges [s]; < 0: default
  std::string log_path;    ///< CSV log file; empty: no log
  int log_decimation = 10; ///< log every n-th tick (10: 100 Hz)
  bool use_truth_state = false;  ///< debugging only: feed the controller the true state
  /// Debugging only: the true acceleration a_W and rates w_B, the rest from the EKF
  /// (separates the accelerometer/gyro noise path from the pose noise path, docs/flight.md).
  bool use_truth_inertial = false;
  double pose_latency = 0.0;     ///< delay of the pose measurements [s]
  /// Rotor vibration on the IMU (WorldConfig::vibration): accelerometer RMS per axis [m/s^2],
  /// in [0, 100]; 0 (default): none.
  double vibration = 0.0;
  /// A rotor fault in any scenario (issue 27 part 6): rotor `fault_rotor` (0-based, below the
  /// vehicle's number of rotors) stops `fault_time` [s] into the measured part, on top of the
  /// scenario's own events; the recovery metrics (event_time, altitude_loss, ...) then refer to
  /// it. fault_rotor < 0 (default): none, and fault_time must be < 0 too. fault_time must be
  /// finite and in [0, the measured time); kInvalidArgument otherwise.
  int fault_rotor = -1;
  double fault_time = -1.0;
  /// The EKF adapts its IMU noise model and restarts from the pose after a run of gated ones
  /// (PoseEkfOptions::noise_adaptation_limit, reinit_after_gated; the default). false: the
  /// nominal model throughout, neither (for comparisons, bench/README.md).
  bool ekf_adaptation = true;
  /// INDI (controller indi): its rotors' side corrected towards the plant's rotor-speed
  /// readings (AutopilotOptions::indi_measured_rotors); false (default): its motor model alone.
  bool indi_measured_rotors = false;
  /// The inversion loop's accelerometer low-pass [Hz] (AutopilotOptions::accel_filter_hz); 0: off.
  double accel_filter_hz = AutopilotOptions<double>().accel_filter_hz;
  /// The rotor drag d [1/s] the autopilot's outer loop feeds forward (AutopilotOptions::
  /// rotor_drag, e.g. flatrate-identify's "drag"); 0 (default): none.
  Eigen::Vector3d rotor_drag_feedforward = Eigen::Vector3d::Zero();
  /// The planned reference must stay above this height [m]: certified from the exact
  /// extrema of the plan (trajectory::PositionBox), a plan that dips below is refused
  /// (kInfeasible) before flight. Default 0: the plant's ground. -inf: no check.
  double floor = 0.0;
  /// The reference keeps at least this much above the floor [m] (issue 27 part 2): the plan is
  /// certified above floor + floor_margin, so tracking errors and gusts do not meet the ground
  /// (at 0, three random flights dipped to 0.15 m and hit it). In [0, 10]; 0: the floor itself.
  double floor_margin = 0.3;
  /// How the sensors and commands travel (transport.hpp): "direct" (in-process, the
  /// default) or "lcm" (the bridge's messages over lcm_url; both give the same flight).
  std::string transport = "direct";
  std::string lcm_url = "memq://";  ///< for transport "lcm"
  std::string lcm_prefix;           ///< channel prefix for transport "lcm"
  /// Truth trace file (truth_trace.hpp; every tick, exact); empty: none.
  std::string truth_path;
  /// Model error of the plant's vehicle (model_error.hpp, issue 11): a SPEC such as
  /// "mass=0.2,kn=-0.15" or "random:0.1" (drawn from `seed`); empty: the plant is the URDF.
  /// The autopilot always flies the URDF as it is.
  std::string model_error;
  /// The plant's rotor drag coefficient c_d [N/(rad/s)/(m/s)] (WorldConfig::rotor_drag, the
  /// RotorS value by default): a switch for diagnosis, e.g. 0 to fly without rotor drag
  /// (docs/identification.md, "Yaw bias"). Finite and >= 0.
  double rotor_drag = 8.06428e-5;
  /// Realistic sensing (issue 26 part 3; docs/flight.md, "Realistic sensing"): the IMU's own
  /// low-pass [Hz] (0: none; below half the IMU rate), its transport delay [s] in [0, 0.05],
  /// and the rotor-speed readings' delay [s] in [0, 0.1] (WorldConfig); 0: none.
  double imu_filter_hz = 0.0;
  double imu_delay = 0.0;
  double rotor_speed_delay = 0.0;
  /// Sensor log of the measured part for identification (docs/identification.md: one row per
  /// IMU sample, bias-corrected gyro and specific force, quantized rotor speeds, the plant's
  /// true k in the header); empty: none.
  std::string sensor_log_path;
  /// Lumped parameters k = [k_wx, k_wy, k_wz, k_T] (eq 18) the autopilot allocates with, e.g.
  /// identified by flatrate-identify; all zero: the URDF's own.
  Eigen::Vector4d lumped_k = Eigen::Vector4d::Zero();
  /// How the plant advances (WorldConfig::integrator; default kFlightIntegrator, the plant's
  /// fixed-step Adams-Bashforth 2). flatrate-sim takes the same option (--integrator), so the
  /// LCM programs fly the same plant as fly() does.
  IntegratorType integrator = kFlightIntegrator;
  /// 0: fixed steps of one tick; > 0: error control with this relative accuracy (a tight
  /// reference: RungeKuttaMerson at 1e-10; WorldConfig::accuracy).
  double integrator_accuracy = 0.0;
};

/// The gains every controller runs with: the core's ControllerGains, the one source of the
/// tuned defaults (control/controller_gains.hpp; docs/flight.md says how they were chosen).
using FlightGains = ControllerGains;

/// Polynomial order of the scenarios' trajectories (the paper's, Sec. IV).
constexpr int kFlightOrder = 11;
using FlightTrajectory = trajectory::Trajectory<kFlightOrder, double>;

/// Plan a trajectory through waypoints (Sec. IV, eq 22-27: the cost's derivative, the limits
/// on |v| [m/s] and |a| [m/s^2], time allocation), starting and ending at rest, as fly() plans
/// its scenarios; the reference certified above `floor` [m] (-inf: no check). kInfeasible (the
/// planner's message) when it cannot be planned or dips below the floor. `start`: replan from
/// that state at the first waypoint instead of rest (issue 25 part 5; fix_start_state).
Error plan_flight_trajectory(const std::vector<Eigen::Vector3d>& waypoints, trajectory::Cost cost, double vmax,
                             double amax, double floor, FlightTrajectory* trajectory,
                             const trajectory::StartState<double>* start = nullptr);

/// A flight set up as fly() sets it up: what the world and the autopilot are made of. The
/// LCM programs (flatrate-sim, flatrate-autopilot) build their half from it.
struct FlightSetup {
  Scenario scenario;             ///< with the configuration's overrides
  RotorGeometryD geometry;       ///< from the URDF: the autopilot's model
  /// The plant's vehicle: the URDF with FlightConfig::model_error applied (issue 11; equal to
  /// `geometry` without one).
  RotorGeometryD plant_geometry;
  ModelError model_error;        ///< what was applied
  bool has_trajectory = false;   ///< false: hover at scenario.hover_point
  FlightTrajectory trajectory;   ///< planned (Sec. IV, eq 26-27), starts at `settle`
  /// The identification manoeuvre when scenario.excitation.enabled (flown from `settle`).
  ExcitationReference excitation;
  double settle = 0.0;           ///< hover before the measured part [s]
  /// What every plan of the flight is certified above: FlightConfig::floor + floor_margin (-inf
  /// without a floor). The scenario's trajectory, the replan scenario's and flatrate-autopilot's.
  double plan_floor = 0.0;
  double floor_margin = 0.0;     ///< the margin in plan_floor, for the messages
  double t_end = 0.0;            ///< end of the flight [s]
  WorldConfig world;             ///< event times shifted by settle
  AutopilotOptions<double> autopilot;
};

/// Everything fly() does before its first tick, without building the world or the
/// autopilot. The errors of fly().
Error prepare_flight(const FlightConfig& config, const FlightGains& gains, FlightSetup* setup);
/// How fly() scores a setup's flight in its world (the measured part, the tick, the ground, the
/// disturbance); flatrate-sim scores the same way from the bus.
FlightScorer::Settings scorer_settings(const FlightSetup& setup, const World& world);
/// The world of a setup, reset to hover at the scenario's point.
Error make_world(const FlightSetup& setup, std::unique_ptr<World>* world);
/// Configure the autopilot for a setup, start its estimate at p_W, q_WB (the world's initial
/// state; the hover point, level, when not given) and give it the scenario's trajectory, its
/// identification manoeuvre or its hover point. `setup` must outlive the autopilot's flight
/// (it follows setup.trajectory or setup.excitation).
Error make_autopilot(const FlightSetup& setup, AutopilotD* autopilot);
Error make_autopilot(const FlightSetup& setup, const Eigen::Vector3d& p_W, const Eigen::Quaterniond& q_WB,
                     AutopilotD* autopilot);

/// Fly one scenario. kInvalidArgument for an unknown scenario or a bad option, the loader's
/// errors for a bad URDF, kInfeasible when the trajectory cannot be planned, kIoError when the
/// log or waypoints file cannot be used. A crash is a result (metrics->crashed), not an error.
Error fly(const FlightConfig& config, FlightMetrics* metrics);

/// The same with explicit gains (tuning, tests).
Error fly(const FlightConfig& config, const FlightGains& gains, FlightMetrics* metrics);

/// The metrics as one JSON object (the keys of issue 6 plus scenario, controller, seed).
std::string metrics_json(const FlightConfig& config, const FlightMetrics& metrics);

}  // namespace plant
}  // namespace flatrate
