// flatrate — the world of a flight (plant/include/flatrate/plant/world.hpp).
#include "flatrate/plant/world.hpp"

#include <algorithm>
#include <cmath>

#include "flatrate/allocation/vehicle_model.hpp"
#include "flatrate/control/types.hpp"

namespace flatrate {
namespace plant {

Error World::create(const RotorGeometryD& geometry, const WorldConfig& c, std::unique_ptr<World>* out) {
  out->reset();
  if (!(std::isfinite(c.wind_speed) && c.wind_speed >= 0.0 && c.wind_speed <= 30.0))
    return make_error(Status::kInvalidArgument, "wind speed must be in [0, 30] m/s");
  if (!(std::isfinite(c.pose_latency) && c.pose_latency >= 0.0 && c.pose_latency <= 0.2))
    return make_error(Status::kInvalidArgument, "pose latency must be in [0, 0.2] s");
  if (!(std::isfinite(c.vibration) && c.vibration >= 0.0 && c.vibration <= 100.0))
    return make_error(Status::kInvalidArgument, "world: vibration must be in [0, 100] m/s^2 RMS per axis, got %g",
                      c.vibration);
  if (!(std::isfinite(c.altitude) && std::isfinite(c.gust_airspeed) && c.gust_airspeed > 0.0))
    return make_error(Status::kInvalidArgument, "world: altitude and gust airspeed must be finite (airspeed > 0)");
  if (!(c.altitude > 0.0))
    return make_error(Status::kInvalidArgument, "world: altitude must be > 0 (the Dryden gust model's), got %g",
                      c.altitude);
  // Every event, from every caller (the flight runner, the C ABI, Python): a NaN time used to be
  // dropped or never to happen (issue 24).
  for (const ScenarioEvent& e : c.events) {
    if (!(std::isfinite(e.time) && e.time >= 0.0))
      return make_error(Status::kInvalidArgument, "world: an event time must be finite and >= 0 [s], got %g", e.time);
    if (e.type == ScenarioEvent::Type::kWindStep && !e.wind_W.allFinite())
      return make_error(Status::kInvalidArgument, "world: the wind step is not finite");
    if (e.type == ScenarioEvent::Type::kPoseDropout && !(std::isfinite(e.length) && e.length > 0.0))
      return make_error(Status::kInvalidArgument, "world: a pose dropout's length must be finite and > 0 [s], got %g",
                        e.length);
    if (e.type == ScenarioEvent::Type::kRotorStop && !(e.rotor >= 0 && e.rotor < geometry.num_rotors))
      return make_error(Status::kInvalidArgument, "world: rotor stop of rotor %d, the vehicle has rotors 0..%d",
                        e.rotor, geometry.num_rotors - 1);
  }
  if (!(std::isfinite(c.accuracy) && c.accuracy >= 0.0 && c.accuracy < 1.0))
    return make_error(Status::kInvalidArgument, "world: integrator accuracy must be 0 (fixed step) or in (0, 1)");
  if (c.accuracy > 0.0 && (c.integrator == IntegratorType::kHeun || c.integrator == IntegratorType::kAdamsBashforth2))
    return make_error(Status::kInvalidArgument,
                      "world: %s steps at the fixed tick; an accuracy (error control) is for Simbody's integrators",
                      integrator_name(c.integrator));
  PlantConfig pc;
  pc.integrator = c.integrator;
  pc.fixed_step = c.accuracy == 0.0;
  if (c.accuracy > 0.0) pc.accuracy = c.accuracy;
  pc.seed = c.seed;
  pc.sensor_noise = c.noise;
  pc.pose.rate = 20.0;  // paper Sec. V: Vicon reduced to 20 Hz, sigma = 1 cm
  pc.pose.sigma_position = 0.01;
  pc.pose.sigma_attitude = 0.01;
  pc.pose.latency = c.pose_latency;
  pc.imu.vibration.rms = c.vibration;
  pc.imu.filter_hz = c.imu_filter_hz;
  pc.imu.delay = c.imu_delay;
  pc.rotor_speed.delay = c.rotor_speed_delay;
  pc.drag.rotor_drag = c.rotor_drag;
  pc.ground.enabled = c.ground;
  if (c.wind_speed > 0.0) {
    pc.wind.steady_W = Eigen::Vector3d(c.wind_speed, 0, 0);
    pc.wind.set_dryden_low_altitude(c.altitude, c.wind_speed);
    pc.wind.gust_airspeed = c.gust_airspeed;
  }
  bool have_step = false;
  for (const ScenarioEvent& e : c.events) {
    if (!(std::isfinite(e.time) && e.time >= 0.0))
      return make_error(Status::kInvalidArgument, "world: event time must be finite and >= 0");
    switch (e.type) {
      case ScenarioEvent::Type::kWindStep:
        if (have_step) return make_error(Status::kInvalidArgument, "world: at most one wind step");
        if (!e.wind_W.allFinite() || e.wind_W.norm() > 30.0)
          return make_error(Status::kInvalidArgument, "world: wind step must be finite and at most 30 m/s");
        pc.wind.step_time = e.time;
        pc.wind.step_W = e.wind_W;
        have_step = true;
        break;
      case ScenarioEvent::Type::kRotorStop: {
        if (e.rotor < 0 || e.rotor >= geometry.num_rotors)
          return make_error(Status::kInvalidArgument, "world: rotor %d of a stop event does not exist (%d rotors)",
                            e.rotor, geometry.num_rotors);
        RotorFault f;
        f.rotor = e.rotor;
        f.time = e.time;
        f.stop = true;
        pc.faults.push_back(f);
        break;
      }
      case ScenarioEvent::Type::kPoseDropout:
        if (!(std::isfinite(e.length) && e.length > 0.0))
          return make_error(Status::kInvalidArgument, "world: a pose dropout needs a finite length > 0");
        break;
      default:
        return make_error(Status::kInvalidArgument, "world: unknown event type %d", static_cast<int>(e.type));
    }
  }
  std::unique_ptr<World> w(new World());
  w->config_ = c;
  Error e = MultirotorPlant::create(geometry, pc, &w->plant_);
  if (!e.ok()) return e;
  e = w->model_.build(w->plant_->geometry());
  if (!usable(e.status)) return e;
  *out = std::move(w);
  return ok_error();
}

Error World::reset_hover(const Eigen::Vector3d& p_W) {
  if (!p_W.allFinite()) return make_error(Status::kInvalidArgument, "world: hover point not finite");
  if (config_.ground && !(p_W.z() > 0.0))
    return make_error(Status::kInvalidArgument,
                      "world: hover point z = %g m is at or below the ground (z = 0): start above it", p_W.z());
  PlantState s;
  s.p_W = p_W;
  for (int i = 0; i < plant_->num_rotors(); ++i) s.rotor_speeds[static_cast<std::size_t>(i)] = model_.hover_speeds()(i);
  return reset(s);
}

Error World::reset(const PlantState& state) {
  Error e = plant_->reset(state);
  if (e.ok()) initial_ = state;
  return e;
}

bool World::pose_dropped(double t) const {
  for (const ScenarioEvent& e : config_.events)
    if (e.type == ScenarioEvent::Type::kPoseDropout && t >= e.time && t < e.time + e.length) return true;
  return false;
}

StepOutput World::step(const double* commands, int num) {
  StepOutput out = plant_->step(commands, num);
  if (out.has_pose && pose_dropped(out.truth.t)) out.has_pose = false;
  return out;
}

}  // namespace plant
}  // namespace flatrate
