// flatrate — the world a flight happens in: the Simbody plant, its sensors and the scenario's
// faults (wind step, rotor stop, pose dropout), built from the same geometry the autopilot
// flies with. Issue 9 part 4; the plant itself is multirotor_plant.hpp. No Simbody header.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <vector>

#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/allocation/vehicle_model.hpp"
#include "flatrate/plant/multirotor_plant.hpp"
#include "flatrate/plant/scenario.hpp"
#include "flatrate/status.hpp"

namespace flatrate {
namespace plant {

/// The flights' integrator (issue 27 part 7): the plant's own fixed-step 2-step
/// Adams-Bashforth at the 1 ms tick, one Simbody realization per tick (restarted by a Heun
/// step where the wind or a fault changes), within 1 mm of a tight reference 10 s into the
/// measured part of the hover, fast, gust, rotor-failure and outdoor flights (about 1e-3 mm;
/// bench/README.md, test Flight.DefaultIntegratorWithinAMillimetreOfATightReference), about
/// 1.7x the speed of kHeun and 5x that of RungeKuttaMerson. PlantConfig keeps
/// RungeKuttaMerson as the plant's own default.
constexpr IntegratorType kFlightIntegrator = IntegratorType::kAdamsBashforth2;

/// How the world is set up. Event times here are absolute [s] on the plant's clock.
struct WorldConfig {
  IntegratorType integrator = kFlightIntegrator;  ///< how the plant advances (multirotor_plant.hpp)
  /// 0: fixed steps of one tick; > 0: error control with this relative accuracy, landing on
  /// every tick (Simbody's integrators only: kHeun and kAdamsBashforth2 are fixed-step;
  /// kCPodes needs it).
  double accuracy = 0.0;
  bool noise = true;         ///< the paper's sensor noise (pose 20 Hz sigma 1 cm, IMU, biases); false: none
  std::uint64_t seed = 1;    ///< seeds sensors and gusts
  double pose_latency = 0.0; ///< delay of the pose measurements [s], in [0, 0.2]
  /// Rotor vibration on the IMU, accelerometer RMS per axis [m/s^2] in [0, 100]
  /// (imu_vibration.hpp; the gyroscope's from VibrationConfig::gyro_ratio); 0: none.
  double vibration = 0.0;
  /// The IMU's own low-pass [Hz] and its transport delay [s] (ImuConfig::filter_hz, delay), and
  /// the rotor-speed readings' delay [s] (RotorSpeedSensorConfig::delay); 0: none.
  double imu_filter_hz = 0.0;
  double imu_delay = 0.0;
  double rotor_speed_delay = 0.0;
  double wind_speed = 0.0;   ///< steady wind along +x [m/s] with Dryden gusts (w20 = speed)
  double altitude = 1.0;     ///< altitude for the Dryden intensities [m]
  double gust_airspeed = 2.0;  ///< airspeed for the gust correlation time [m/s]
  double rotor_drag = 8.06428e-5;  ///< RotorS quadrotor value (REFERENCES.md) [N/(rad/s)/(m/s)]
  bool ground = true;        ///< spring-damper ground contact at z = 0
  std::vector<ScenarioEvent> events;  ///< at absolute times
};

/// The plant plus the faults that are not physics (pose dropouts).
class World {
 public:
  /// Build a world; on failure *out is empty and the error says why.
  static Error create(const RotorGeometryD& geometry, const WorldConfig& config, std::unique_ptr<World>* out);

  /// Restart at t = 0 hovering at p_W: level, at rest, every rotor at the speed of the
  /// geometry's hover allocation (eq 17 for u_i = [0, 0, 0, g]).
  Error reset_hover(const Eigen::Vector3d& p_W);
  /// Restart at t = 0 from any state.
  Error reset(const PlantState& state);
  /// The state of the last reset.
  const PlantState& initial_state() const { return initial_; }

  /// One tick with the rotor speed commands [rad/s] (num = rotor count). Poses that fall in a
  /// dropout window are not delivered (has_pose false).
  StepOutput step(const double* commands, int num);

  /// True when a pose at time t would be dropped.
  bool pose_dropped(double t) const;

  const MultirotorPlant& plant() const { return *plant_; }
  const WorldConfig& config() const { return config_; }
  double time() const { return plant_->time(); }
  int num_rotors() const { return plant_->num_rotors(); }

 private:
  World() = default;
  WorldConfig config_;
  std::unique_ptr<MultirotorPlant> plant_;
  VehicleModelD model_;  // the vehicle, derived once: its hover speeds
  PlantState initial_;
};

}  // namespace plant
}  // namespace flatrate
