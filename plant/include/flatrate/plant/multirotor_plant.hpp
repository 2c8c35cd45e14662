// flatrate — the Simbody multicopter plant and its sensors (DESIGN.md 4.6, issue 5).
//
// This header includes no Simbody header (pimpl): consumers and the C ABI include it
// without Simbody's -UNDEBUG rule. All Simbody code lives in plant/src/*.cpp.
//
// Physics (frames and conventions of DESIGN.md section 3, W z-up, B x forward / z up,
// body origin at the centre of mass):
// - one free rigid body with the geometry's mass and inertia, gravity -g e_z;
// - rotor i: thrust F_i = k_n n_i^2 along axis_B at p_B, reaction moment
//   -spin_i k_m F_i about axis_B (paper eq 15 and 16, generalised to any geometry);
// - first-order motor lag with separate up/down time constants, solved exactly over
//   each tick for the held command (docs/plant.md);
// - rotor drag F = -c_d n v_perp (REFERENCES.md), body drag, wind (steady, gusts,
//   step), optional spring-damper ground contact at landing points, rotor faults;
// - sensors: IMU, pose (motion capture) with latency, quantized rotor speeds (eq 19).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/plant/imu_vibration.hpp"
#include "flatrate/status.hpp"

namespace flatrate {
namespace plant {

/// Integrators the plant can advance with: Simbody's, and kHeun and kAdamsBashforth2 (the
/// plant's own fixed steps on Simbody's state derivatives; kAdamsBashforth2, one realization
/// per tick, is what flights use: kFlightIntegrator in world.hpp).
enum class IntegratorType : int {
  kRungeKuttaMerson = 0,  ///< 4th order, 5 stages (Simbody RungeKuttaMersonIntegrator)
  kRungeKutta3,           ///< 3rd order (RungeKutta3Integrator)
  kRungeKutta2,           ///< 2nd order, explicit trapezoid (RungeKutta2Integrator)
  kRungeKuttaFeldberg,    ///< 4th/5th order (RungeKuttaFeldbergIntegrator)
  kExplicitEuler,         ///< 1st order (ExplicitEulerIntegrator)
  kSemiExplicitEuler,     ///< 1st order, symplectic-ish (SemiExplicitEulerIntegrator)
  kSemiExplicitEuler2,    ///< SemiExplicitEuler2Integrator
  kVerlet,                ///< VerletIntegrator
  kCPodes,                ///< variable-order BDF (CPodesIntegrator); error-controlled only
  /// 2nd order explicit trapezoid (Heun) stepped by the plant itself: two Simbody
  /// realizations per tick (the end-of-tick one is also the next tick's first stage), no
  /// Simbody Integrator (no error norm, no step bookkeeping); quaternion normalized after
  /// every step as Simbody's projection does. Fixed step only (docs/plant.md).
  kHeun,
  /// 2nd order, 2-step Adams-Bashforth stepped by the plant itself:
  /// y1 = y0 + h (3/2 f(t0, y0) - 1/2 f(t-1, y-1)), one Simbody realization per tick (the
  /// end-of-tick one, which truth() needs anyway). A Heun step starts it and restarts it
  /// whenever the previous derivative does not belong to the same smooth history: after a
  /// reset, a changed step, a changed wind or rotor fault. Quaternion normalized after every
  /// step. Fixed step only (docs/plant.md).
  kAdamsBashforth2,
};

/// The last IntegratorType (for loops over all of them).
constexpr IntegratorType kLastIntegrator = IntegratorType::kAdamsBashforth2;

/// Short static name of an integrator (never null).
const char* integrator_name(IntegratorType type);

/// The integrator whose integrator_name() is `name` (case-insensitive); false (and *type
/// untouched) for an unknown or null name.
bool parse_integrator(const char* name, IntegratorType* type);

/// Aerodynamic drag (REFERENCES.md, "Aerodynamics commonly used in multicopter simulators").
struct DragConfig {
  /// Rotor drag coefficient c_d [N/(rad/s)/(m/s)]: F_i = -c_d n_i v_perp,i with v_perp the
  /// rotor hub's airspeed perpendicular to its axis. RotorS quadrotors use 8.06428e-5.
  double rotor_drag = 0.0;
  /// Linear body drag, body axes [N/(m/s)]: F_B = -diag(body_linear_B) v_air,B.
  Eigen::Vector3d body_linear_B = Eigen::Vector3d::Zero();
  /// Quadratic body drag [N/(m/s)^2]: F = -body_quadratic |v_air| v_air.
  double body_quadratic = 0.0;
};

/// Wind: steady + gusts + one step. Air velocity in W is steady_W + gust + (t >= step_time ? step_W : 0).
struct WindConfig {
  Eigen::Vector3d steady_W = Eigen::Vector3d::Zero();  ///< mean wind, world frame [m/s]
  /// Gusts: per world axis a first-order Gauss-Markov process (the exact Dryden shaping
  /// filter of the longitudinal component, MIL-F-8785C, used for all three axes; see
  /// docs/plant.md) with stationary std gust_sigma_W [m/s] and scale length
  /// gust_length_W [m] at airspeed gust_airspeed [m/s]: correlation time L / V.
  /// Gusts are updated once per tick and held over it. Zero sigma disables an axis.
  Eigen::Vector3d gust_sigma_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d gust_length_W = Eigen::Vector3d(200.0, 200.0, 50.0);  ///< [m]
  double gust_airspeed = 5.0;                                          ///< V [m/s], > 0
  double step_time = -1.0;                         ///< time of the wind step [s]; < 0: none
  Eigen::Vector3d step_W = Eigen::Vector3d::Zero();  ///< wind added at step_time [m/s]

  /// Dryden low-altitude intensities and scale lengths (MIL-F-8785C, MIL-HDBK-1797) for
  /// altitude h [m] (clamped to >= 1 m) and wind speed at 6 m (20 ft) w20 [m/s]:
  /// sigma_w = 0.1 w20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h_ft)^0.4,
  /// L_w = h_ft, L_u = L_v = h_ft / (0.177 + 0.000823 h_ft)^1.2 (lengths in ft, then m).
  /// x, y take the horizontal (u, v) values, z the vertical (w) ones.
  void set_dryden_low_altitude(double altitude_m, double w20_mps);
};

/// Spring-damper ground contact at landing points (a unilateral penalty model).
struct GroundConfig {
  bool enabled = false;         ///< off: the vehicle can fall through z = ground_z
  double ground_z = 0.0;        ///< height of the flat ground [m]
  double stiffness = 2000.0;    ///< normal stiffness per contact point [N/m]
  double damping = 60.0;        ///< normal damping per contact point [N/(m/s)]
  double friction_damping = 40.0;  ///< tangential viscous coefficient per point [N/(m/s)]
  double friction_mu = 0.8;     ///< tangential force is at most mu * normal force
  /// Landing points in the body frame, relative to the CoM [m]; empty: four points at
  /// (+-0.12, +-0.12, -0.1).
  std::vector<Eigen::Vector3d> contact_points_B;
};

/// A rotor fault: from `time` on, rotor `rotor` (0-based) either stops (its command is
/// forced to 0 and it spins down with tau_down) or keeps `thrust_fraction` of its
/// thrust and reaction moment.
struct RotorFault {
  int rotor = 0;                 ///< 0-based rotor index
  double time = 0.0;             ///< when the fault starts [s]
  bool stop = false;             ///< true: the motor stops
  double thrust_fraction = 1.0;  ///< remaining fraction of thrust, in [0, 1] (if !stop)
};

/// IMU model (defaults: Analog Devices ADIS16448 data sheet values, as listed in
/// REFERENCES.md). Per sample: x_meas = x_true + bias + sigma_d w, sigma_d = density *
/// sqrt(rate); bias: first-order Gauss-Markov with correlation time tau and random-walk
/// density q (pure random walk for tau = inf), b_k+1 = phi b_k + sigma_b w,
/// phi = exp(-dt/tau), sigma_b = q sqrt(tau/2 (1 - phi^2)) (-> q sqrt(dt) for tau -> inf).
struct ImuConfig {
  bool enabled = true;
  double rate = 1000.0;                        ///< [Hz]; at most the tick rate
  double gyro_noise_density = 3.39e-4;         ///< [rad/s/sqrt(Hz)]
  double gyro_bias_random_walk = 3.88e-5;      ///< [rad/s^2/sqrt(Hz)]
  double gyro_bias_correlation_time = 1000.0;  ///< [s]
  double gyro_turn_on_bias_sigma = 8.7e-3;     ///< [rad/s]
  double accel_noise_density = 4.0e-3;         ///< [m/s^2/sqrt(Hz)]
  double accel_bias_random_walk = 6.0e-3;      ///< [m/s^3/sqrt(Hz)]
  double accel_bias_correlation_time = 300.0;  ///< [s]
  double accel_turn_on_bias_sigma = 0.196;     ///< [m/s^2]
  /// Rotor vibration added to both sensors (imu_vibration.hpp), also without sensor_noise;
  /// off by default.
  VibrationConfig vibration;
  /// The IMU's own digital low-pass (its anti-aliasing filter, e.g. the MPU-6000's DLPF at 98 Hz
  /// with 2.8 ms of delay, or 188 Hz with 1.9 ms; docs/flight.md, "Realistic sensing"): a
  /// second-order Butterworth at the sample rate on every measured sample (truth, bias, noise
  /// and vibration together), prewarped so that its -3 dB point is at filter_hz [Hz], below
  /// rate / 2; 0 (default): none.
  double filter_hz = 0.0;
  /// Transport delay of each sample (the bus read, the driver's FIFO) [s], in [0, 0.05], whole
  /// samples: the sample delivered at a tick, stamped with that tick, was measured `delay`
  /// earlier (the receiver cannot tell). 0 (default): none.
  double delay = 0.0;
};

/// Pose sensor (motion capture): position and attitude sampled at `rate`, delivered
/// `latency` seconds later (paper's tests: 20 Hz, sigma = 1 cm).
struct PoseSensorConfig {
  bool enabled = true;
  double rate = 20.0;              ///< [Hz]; at most the tick rate
  double sigma_position = 0.01;    ///< per axis [m]
  double sigma_attitude = 0.01;    ///< per body axis, small-angle rotation [rad]
  double latency = 0.0;            ///< delivery delay [s], >= 0
};

/// Rotor speed readings quantized as on the FireFly (paper eq 19): reading = integer
/// step s in [min_step, max_step], speed = s * c_rpm * 2 pi / 60 [rad/s].
struct RotorSpeedSensorConfig {
  bool enabled = true;
  double rate = 1000.0;  ///< [Hz]; at most the tick rate
  double c_rpm = 50.75;  ///< rpm per step (eq 19)
  int min_step = 1;
  int max_step = 200;
  /// Delay of the readings (an ESC's telemetry: about 1 ms for bidirectional DShot, 10-30 ms
  /// over a telemetry UART) [s], in [0, 0.1], whole samples: the reading delivered at a tick,
  /// stamped with that tick, is the speed `delay` earlier. 0 (default): none.
  double delay = 0.0;
};

/// Everything about a plant except the vehicle.
struct PlantConfig {
  IntegratorType integrator = IntegratorType::kRungeKuttaMerson;
  /// true: setFixedStepSize(step_size) (Simbody ignores the accuracy); false: error
  /// control with `accuracy`, landing exactly on every tick.
  bool fixed_step = true;
  double step_size = 1e-3;  ///< tick [s], > 0 (1 kHz default)
  double accuracy = 1e-6;   ///< relative accuracy for error-controlled integration
  double gravity = 9.81;    ///< [m/s^2]
  DragConfig drag;
  WindConfig wind;
  GroundConfig ground;
  std::vector<RotorFault> faults;
  ImuConfig imu;
  PoseSensorConfig pose;
  RotorSpeedSensorConfig rotor_speed;
  bool sensor_noise = true;  ///< false: sensors report truth (quantization still applies)
  std::uint64_t seed = 1;    ///< seed of the std::mt19937_64 used by gusts and sensors

  /// Check every field; says which one is wrong. Needs the rotor count for faults.
  Error validate(int num_rotors) const;
};

/// Rigid-body state and rotor speeds (initial condition of a run).
struct PlantState {
  Eigen::Vector3d p_W = Eigen::Vector3d::Zero();  ///< CoM position [m]
  Eigen::Vector3d v_W = Eigen::Vector3d::Zero();  ///< CoM velocity [m/s]
  Eigen::Quaterniond q_WB = Eigen::Quaterniond::Identity();  ///< attitude (normalized on use)
  Eigen::Vector3d w_B = Eigen::Vector3d::Zero();  ///< angular velocity, body frame [rad/s]
  /// Rotor speeds [rad/s]; also taken as the held commands (steady motors).
  std::array<double, kMaxRotors> rotor_speeds{};
};

/// Ground truth at the plant's current time.
struct GroundTruth {
  double t = 0.0;  ///< [s]
  Eigen::Vector3d p_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d v_W = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q_WB = Eigen::Quaterniond::Identity();
  Eigen::Vector3d w_B = Eigen::Vector3d::Zero();    ///< [rad/s]
  Eigen::Vector3d a_W = Eigen::Vector3d::Zero();    ///< CoM acceleration [m/s^2]
  Eigen::Vector3d dw_B = Eigen::Vector3d::Zero();   ///< angular acceleration, body [rad/s^2]
  std::array<double, kMaxRotors> rotor_speeds{};    ///< [rad/s]
  Eigen::Vector3d wind_W = Eigen::Vector3d::Zero(); ///< air velocity at the vehicle [m/s]
  Eigen::Vector3d gyro_bias = Eigen::Vector3d::Zero();   ///< current IMU biases
  Eigen::Vector3d accel_bias = Eigen::Vector3d::Zero();
};

/// One IMU sample.
struct ImuMeasurement {
  double t = 0.0;                                  ///< sample time [s]
  Eigen::Vector3d f_B = Eigen::Vector3d::Zero();   ///< specific force a - g, body [m/s^2]
  Eigen::Vector3d w_B = Eigen::Vector3d::Zero();   ///< angular rate, body [rad/s]
};

/// One pose sample, delivered `latency` after it was taken.
struct PoseMeasurement {
  double t_sample = 0.0;     ///< when the pose was true [s]
  double t_delivered = 0.0;  ///< the tick at which it was delivered [s]
  Eigen::Vector3d p_W = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q_WB = Eigen::Quaterniond::Identity();
};

/// One set of rotor speed readings (eq 19).
struct RotorSpeedMeasurement {
  double t = 0.0;
  int num_rotors = 0;
  std::array<int, kMaxRotors> steps{};        ///< integer readings
  std::array<double, kMaxRotors> speeds{};    ///< steps * c_rpm * 2 pi / 60 [rad/s]
};

/// What one tick returns.
struct StepOutput {
  /// kOk; kLimited when a command was non-finite (see message, nonfinite_mask);
  /// kInvalidArgument (nothing advanced) for a bad call; kInternalError if Simbody failed.
  Status status = Status::kOk;
  Message message;
  std::uint32_t nonfinite_mask = 0;  ///< bit i: command i was NaN/inf and was replaced
  std::uint32_t saturated_mask = 0;  ///< bit i: command i was clamped to [n_min, n_max]
  GroundTruth truth;                 ///< at the end of the tick
  bool has_imu = false;
  ImuMeasurement imu;
  bool has_pose = false;
  PoseMeasurement pose;
  bool has_rotor_speeds = false;
  RotorSpeedMeasurement rotor_speeds;
};

/// A simulated multicopter: Simbody rigid body + rotors + aerodynamics + sensors.
/// Not copyable; create with create() or from_urdf(). Deterministic: the same geometry,
/// configuration (seed included), initial state and commands give identical outputs.
class MultirotorPlant {
 public:
  /// Build a plant. Validates geometry and config; on failure *out is left empty.
  static Error create(const RotorGeometryD& geometry, const PlantConfig& config,
                      std::unique_ptr<MultirotorPlant>* out);
  ~MultirotorPlant();
  MultirotorPlant(const MultirotorPlant&) = delete;
  MultirotorPlant& operator=(const MultirotorPlant&) = delete;

  /// Restart at t = 0 from `state` (sensors and gusts re-seeded from config.seed).
  /// Rotor speeds are clamped to [n_min, n_max] and held as commands.
  Error reset(const PlantState& state);

  /// Advance one tick of config.step_size with the rotor speed commands [rad/s]
  /// (`num` must equal the rotor count). Commands are held over the tick.
  StepOutput step(const double* commands, int num);
  /// The same for an Eigen vector of rotor count size.
  StepOutput step(const Eigen::VectorXd& commands);
  /// Advance by `dt` [s] instead of the configured tick; dt must be finite and > 0.
  StepOutput step(const double* commands, int num, double dt);

  /// Ground truth at the current time (accelerations for the held commands).
  GroundTruth truth() const;
  double time() const;
  int num_rotors() const;
  const RotorGeometryD& geometry() const;
  const PlantConfig& config() const;

  /// A state resting on the ground (config.ground): level, landing points at ground_z,
  /// minus the static spring compression, rotors at n_min, at horizontal position xy.
  PlantState state_on_ground(const Eigen::Vector2d& xy = Eigen::Vector2d::Zero()) const;

 private:
  struct Impl;
  explicit MultirotorPlant(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

/// Build a plant from a URDF file via flatrate::load_urdf_geometry (the same loader the
/// controller uses: one source of truth). Errors of the loader are passed through.
Error from_urdf(const std::string& path, const PlantConfig& config,
                std::unique_ptr<MultirotorPlant>* out);

}  // namespace plant
}  // namespace flatrate
