// flatrate — the closed-loop flight runner (plant/include/flatrate/plant/flight.hpp): a
// composition of the scenario, the world, the Autopilot, the scorer and the log.
// Scenarios, timing and gains are documented in docs/flight.md.
#include "flatrate/plant/flight.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>

#include "flatrate/autopilot/autopilot.hpp"
#include "flatrate/plant/replanner.hpp"
#include "flatrate/plant/transport.hpp"
#include "flatrate/plant/truth_trace.hpp"
#include "flatrate/plant/world.hpp"
#include "flatrate/trajectory/planner.hpp"
#include "flatrate/urdf.hpp"
#include "flatrate/allocation/allocation_matrix.hpp"
#include "flight_log.hpp"
#include "sensor_log.hpp"

namespace flatrate {
namespace plant {

namespace {

constexpr int kOrder = kFlightOrder;
using TrajectoryD = FlightTrajectory;

/// The scenario with the configuration's overrides applied, and the options checked.
Error scenario_for(const FlightConfig& cfg, Scenario* sc) {
  Error e = make_scenario(cfg.scenario, sc);
  if (!e.ok()) return e;
  if (!cfg.waypoints_file.empty()) {
    e = read_waypoints(cfg.waypoints_file, &sc->waypoints);
    if (!e.ok()) return e;
    sc->hover_point = sc->waypoints.front();
    sc->has_circle = false;
    if (sc->duration > 10.0 || sc->duration <= 0.0) sc->duration = 2.0;
  }
  if (!std::isfinite(cfg.wind_speed) || cfg.wind_speed > 30.0)
    return make_error(Status::kInvalidArgument, "wind speed must be in [0, 30] m/s");
  if (cfg.wind_speed >= 0.0) sc->wind_speed = cfg.wind_speed;
  // Shorter than one tick there is nothing to measure (an RMS over zero samples is no result).
  if (!(cfg.duration < 0.0 || (std::isfinite(cfg.duration) && cfg.duration >= 0.01 && cfg.duration <= 3600.0)))
    return make_error(Status::kInvalidArgument, "duration must be in [0.01, 3600] s");
  if (!(cfg.settle_time < 0.0 || (std::isfinite(cfg.settle_time) && cfg.settle_time <= 60.0)))
    return make_error(Status::kInvalidArgument, "settle time must be in [0, 60] s");
  if (cfg.log_decimation < 1) return make_error(Status::kInvalidArgument, "log decimation must be >= 1");
  if (std::isnan(cfg.floor) || cfg.floor == INFINITY)
    return make_error(Status::kInvalidArgument, "floor must be a height [m] or -inf (no check)");
  if (!(std::isfinite(cfg.floor_margin) && cfg.floor_margin >= 0.0 && cfg.floor_margin <= 10.0))
    return make_error(Status::kInvalidArgument, "floor margin must be in [0, 10] m, got %g", cfg.floor_margin);
  if (!(std::isfinite(cfg.pose_latency) && cfg.pose_latency >= 0.0 && cfg.pose_latency <= 0.2))
    return make_error(Status::kInvalidArgument, "pose latency must be in [0, 0.2] s");
  if (!(std::isfinite(cfg.vibration) && cfg.vibration >= 0.0 && cfg.vibration <= 100.0))
    return make_error(Status::kInvalidArgument, "vibration must be in [0, 100] m/s^2 RMS per axis");
  return ok_error();
}

/// The configuration's rotor fault (FlightConfig::fault_rotor, fault_time) checked against the
/// vehicle and the measured time, and put first among the scenario's events (so that the
/// recovery metrics refer to it).
Error add_fault(const FlightConfig& cfg, int num_rotors, double measured, Scenario* sc) {
  if (std::isnan(cfg.fault_time))
    return make_error(Status::kInvalidArgument, "fault time must be a time [s] into the measured part, not NaN");
  if (cfg.fault_rotor < 0) {
    if (cfg.fault_time >= 0.0)
      return make_error(Status::kInvalidArgument, "fault time %g s given without a fault rotor", cfg.fault_time);
    return ok_error();
  }
  if (cfg.fault_rotor >= num_rotors)
    return make_error(Status::kInvalidArgument, "fault rotor %d is beyond the vehicle's %d rotors (0-based: 0..%d)",
                      cfg.fault_rotor, num_rotors, num_rotors - 1);
  if (!(std::isfinite(cfg.fault_time) && cfg.fault_time >= 0.0 && cfg.fault_time < measured))
    return make_error(Status::kInvalidArgument,
                      "fault time %g s is outside the flight: it must be in [0, %g) s, the measured part", cfg.fault_time,
                      measured);
  ScenarioEvent e;
  e.type = ScenarioEvent::Type::kRotorStop;
  e.time = cfg.fault_time;
  e.rotor = cfg.fault_rotor;
  sc->events.insert(sc->events.begin(), e);
  return ok_error();
}

/// The scenario's trajectory (Sec. IV), planned with time allocation (eq 26-27).
Error plan_scenario(const Scenario& sc, double floor, TrajectoryD* traj) {
  return plan_flight_trajectory(sc.waypoints, sc.cost, sc.vmax, sc.amax, floor, traj);
}

/// The sensors' noise per sample as the plant makes it (ImuConfig densities times sqrt(rate));
/// small positive values without noise (the estimators need a positive sigma).
void sensor_sigmas(const PlantConfig& pc, bool noise, double* sigma_gyro, double* sigma_accel) {
  *sigma_gyro = noise ? pc.imu.gyro_noise_density * std::sqrt(pc.imu.rate) : 1e-4;
  *sigma_accel = noise ? pc.imu.accel_noise_density * std::sqrt(pc.imu.rate) : 1e-3;
}

/// The world of the scenario; its event times shifted by the settle phase.
WorldConfig world_config(const Scenario& sc, const FlightConfig& cfg, double settle) {
  WorldConfig w;
  w.integrator = cfg.integrator;
  w.accuracy = cfg.integrator_accuracy;
  w.noise = cfg.noise;
  w.seed = cfg.seed;
  w.pose_latency = cfg.pose_latency;
  w.vibration = cfg.vibration;
  w.rotor_drag = cfg.rotor_drag;
  w.imu_filter_hz = cfg.imu_filter_hz;
  w.imu_delay = cfg.imu_delay;
  w.rotor_speed_delay = cfg.rotor_speed_delay;
  w.wind_speed = sc.wind_speed;
  w.altitude = sc.hover_point.z();
  w.gust_airspeed = std::max(sc.vmax, 1.0);
  for (ScenarioEvent e : sc.events) {
    e.time += settle;
    w.events.push_back(e);
  }
  return w;
}

/// The autopilot's options for this flight: the gains, the outer loop, and an EKF told how
/// good the sensors are (noise-free sensors: almost exact).
AutopilotOptions<double> autopilot_options(const FlightConfig& cfg, const FlightGains& gains) {
  AutopilotOptions<double> o;
  o.outer_loop = cfg.controller;
  o.gains = gains;
  o.ekf.gravity = kGravity;
  o.lumped_k = cfg.lumped_k;
  o.floor = cfg.floor;  // holds and references below it are refused, as in flatrate-autopilot
  o.indi_measured_rotors = cfg.indi_measured_rotors;
  o.accel_filter_hz = cfg.accel_filter_hz;
  o.rotor_drag = cfg.rotor_drag_feedforward;
  if (!cfg.ekf_adaptation) {
    o.ekf.noise_adaptation_limit = 1.0;
    o.ekf.reinit_after_gated = 0;
  }
  if (!cfg.noise) {
    o.ekf.position_sigma = 1e-3;
    o.ekf.attitude_sigma = 1e-3;
    o.ekf.gyro_noise_density = 1e-6;
    o.ekf.accel_noise_density = 1e-5;
    o.ekf.gyro_bias_random_walk = 1e-7;
    o.ekf.accel_bias_random_walk = 1e-6;
  }
  return o;
}

VehicleState<double> truth_state(const GroundTruth& tr) {
  VehicleState<double> s;
  s.p_W = tr.p_W;
  s.v_W = tr.v_W;
  s.q_WB = tr.q_WB;
  s.a_W = tr.a_W;
  s.w_B = tr.w_B;
  return s;
}

}  // namespace

const char* controller_name(ControllerType type) { return outer_loop_name(type); }

Error plan_flight_trajectory(const std::vector<Eigen::Vector3d>& waypoints, trajectory::Cost cost, double vmax,
                             double amax, double floor, FlightTrajectory* traj,
                             const trajectory::StartState<double>* start) {
  Eigen::MatrixXd W(3, static_cast<Eigen::Index>(waypoints.size()));
  for (std::size_t i = 0; i < waypoints.size(); ++i) W.col(static_cast<Eigen::Index>(i)) = waypoints[i];
  trajectory::Problem<double> pb = trajectory::make_waypoint_problem<double>(W, cost);
  if (start != nullptr) {
    const Error e = trajectory::fix_start_state(pb, *start);
    if (!e.ok()) return e;
  }
  trajectory::Limits<double> lim;
  lim.velocity = vmax;
  lim.acceleration = amax;
  lim.box = trajectory::PositionBox<double>::floor(floor);
  const trajectory::PlanResult<kOrder, double> pr = trajectory::plan<kOrder, double>(pb, lim);
  if (!usable(pr.status)) return make_error(Status::kInfeasible, "trajectory: %s", pr.message.c_str());
  *traj = pr.trajectory;
  return ok_error();
}

Error parse_controller(const std::string& name, ControllerType* type) {
  if (!parse_outer_loop(name.c_str(), type))
    return make_error(Status::kInvalidArgument, "unknown controller '%s' (inversion, se3, cascade, indi)", name.c_str());
  return ok_error();
}

Error fly(const FlightConfig& config, FlightMetrics* metrics) { return fly(config, FlightGains(), metrics); }

Error prepare_flight(const FlightConfig& cfg, const FlightGains& gains, FlightSetup* f) {
  Scenario& sc = f->scenario;
  Error e = scenario_for(cfg, &sc);
  if (!e.ok()) return e;
  e = load_urdf_geometry(cfg.urdf_path, &f->geometry);  // one URDF for the autopilot's model and the plant
  if (!e.ok()) return e;
  // the plant's vehicle: the URDF with the model error applied (issue 11)
  if (!(e = parse_model_error(cfg.model_error, cfg.seed, &f->model_error)).ok()) return e;
  if (!(e = apply_model_error(f->geometry, f->model_error, &f->plant_geometry)).ok()) return e;
  f->has_trajectory = !sc.waypoints.empty();
  f->floor_margin = std::isfinite(cfg.floor) ? cfg.floor_margin : 0.0;
  f->plan_floor = cfg.floor + f->floor_margin;
  if (f->has_trajectory && !(e = plan_scenario(sc, f->plan_floor, &f->trajectory)).ok()) {
    if (f->floor_margin > 0.0 && std::string(e.message.c_str()).find("position box") != std::string::npos)
      return make_error(e.status, "%s (the floor %g m plus the margin %g m: --floor-margin)", e.message.c_str(),
                        cfg.floor, f->floor_margin);
    return e;
  }
  f->settle = cfg.settle_time >= 0.0 ? cfg.settle_time : (cfg.noise ? 5.0 : 1.0);
  const double reference_time = sc.replan_period > 0.0 && f->has_trajectory ? sc.replan_until  // then `duration`
                                : f->has_trajectory ? f->trajectory.total_time()
                                : (sc.has_circle ? sc.circle.duration() : 0.0);
  const double measured = cfg.duration > 0.0 ? cfg.duration : reference_time + sc.duration;
  f->t_end = f->settle + measured;
  if (!(e = add_fault(cfg, f->geometry.num_rotors, measured, &sc)).ok()) return e;
  f->excitation = excitation_reference(sc.excitation, sc.hover_point);
  f->world = world_config(sc, cfg, f->settle);
  f->autopilot = autopilot_options(cfg, gains);
  return ok_error();
}

FlightScorer::Settings scorer_settings(const FlightSetup& f, const World& world) {
  FlightScorer::Settings ss;
  ss.measured_from = f.settle;
  ss.dt = world.plant().config().step_size;
  ss.ground_z = world.plant().config().ground.ground_z;
  if (const ScenarioEvent* d = f.scenario.disturbance()) {
    ss.has_event = true;
    ss.event_time = f.settle + d->time;
    if (d->type == ScenarioEvent::Type::kRotorStop) ss.stopped_rotor = d->rotor;
  }
  return ss;
}

Error make_world(const FlightSetup& f, std::unique_ptr<World>* world) {
  Error e = World::create(f.plant_geometry, f.world, world);
  if (e.ok()) e = (*world)->reset_hover(f.scenario.hover_point);
  return e;
}

Error make_autopilot(const FlightSetup& f, AutopilotD* ap) {
  // The world starts level and at rest at the hover point (World::reset_hover).
  return make_autopilot(f, f.scenario.hover_point, Eigen::Quaterniond::Identity(), ap);
}

Error make_autopilot(const FlightSetup& f, const Eigen::Vector3d& p_W, const Eigen::Quaterniond& q_WB,
                     AutopilotD* ap) {
  Error e = ap->configure(f.geometry, f.autopilot);
  if (e.ok()) e = ap->initialize(0.0, p_W, q_WB);
  if (!e.ok()) return e;
  if (f.scenario.excitation.enabled)  // the identification manoeuvre (issue 11), from the end of the settle phase
    return ap->follow(&ExcitationReference::sample, &f.excitation, f.t_end - f.settle, true, f.settle);
  if (f.has_trajectory) return ap->follow(f.trajectory, f.settle);
  if (f.scenario.has_circle)  // the closed-form circle (issue 11 part 5)
    return ap->follow(&trajectory::Circle<double>::sample_thunk, &f.scenario.circle, f.scenario.circle.duration(), true,
                      f.settle);
  return ap->hold(f.scenario.hover_point, 0.0);
}

Error fly(const FlightConfig& cfg, const FlightGains& gains, FlightMetrics* metrics) {
  *metrics = FlightMetrics();
  auto setup = std::make_unique<FlightSetup>();
  Error e = prepare_flight(cfg, gains, setup.get());
  if (!e.ok()) return e;
  const FlightSetup& f = *setup;
  const RotorGeometryD& geometry = f.geometry;
  const double settle = f.settle;
  const double t_end = f.t_end;

  std::unique_ptr<World> world;
  if (!(e = make_world(f, &world)).ok()) return e;
  auto ap = std::make_unique<AutopilotD>();
  if (!(e = make_autopilot(f, world->initial_state().p_W, world->initial_state().q_WB, ap.get())).ok()) return e;
  std::unique_ptr<Transport> transport;  // direct, or LCM (memq://: one process)
  if (!(e = make_transport(cfg.transport, cfg.lcm_url, cfg.lcm_prefix, geometry.num_rotors, &transport)).ok()) return e;
  WorldLink& world_end = transport->world();
  OnboardLink& onboard_end = transport->onboard();

  const FlightScorer::Settings ss = scorer_settings(f, *world);
  FlightScorer scorer(geometry, ss);
  FlightLog log;
  if (!cfg.log_path.empty() && !(e = log.open(cfg.log_path, geometry.num_rotors)).ok()) return e;
  TruthTrace trace;
  if (!cfg.truth_path.empty() && !(e = trace.open(cfg.truth_path)).ok()) return e;
  SensorLogWriter sensor_log;  // identification readings (issue 11); truth k of the plant's vehicle
  if (!cfg.sensor_log_path.empty()) {
    double sg = 0.0, sa = 0.0;
    sensor_sigmas(world->plant().config(), cfg.noise, &sg, &sa);
    e = sensor_log.open(cfg.sensor_log_path, geometry.num_rotors, world->plant().config().rotor_speed.c_rpm, sg, sa,
                        lumped_parameters(f.plant_geometry));
    if (!e.ok()) return e;
  }
  double n_read[kMaxRotors] = {};  // the newest rotor speed readings (eq 19)
  Replanner replanner(f, cfg.seed, f.plan_floor);  // the `replan` scenario's goal changes (issue 25)

  const int nr = geometry.num_rotors;
  double n_cmd[kMaxRotors];
  for (int i = 0; i < nr; ++i) n_cmd[i] = world->initial_state().rotor_speeds[static_cast<std::size_t>(i)];
  const long ticks = static_cast<long>(std::llround(t_end / ss.dt));
  long degraded_ticks = 0, descent_ticks = 0;
  AutopilotMode last_mode = AutopilotMode::kWaiting;
  for (long k = 0; k < ticks; ++k) {
    const StepOutput out = world->step(n_cmd, nr);
    if (!usable(out.status)) return make_error(Status::kInternalError, "plant: %s", out.message.c_str());
    trace.write(out.truth);
    if (!(e = world_end.send(out)).ok()) return e;
    SensorDelivery d = onboard_end.receive(*ap, 0.0);
    if (!d.imu) {  // a tick without an IMU sample: tick on the truth's time, as on the wire
      d.utime = to_utime(out.truth.t);
      d.t = from_utime(d.utime);
    }
    const bool pose_used = d.pose_used;
    replanner.before_tick(d.t, *ap);
    AutopilotOutput<double> o;
    if (cfg.use_truth_state) {
      o = ap->tick(d.t, truth_state(out.truth));
    } else if (cfg.use_truth_inertial) {
      VehicleState<double> s = ap->estimate();
      s.a_W = out.truth.a_W;
      s.w_B = out.truth.w_B;
      o = ap->tick(d.t, s);
    } else {
      o = ap->tick(d.t);
    }
    if (!(e = onboard_end.send(o, d)).ok()) return e;
    RotorCommand cmd;
    if (!world_end.receive(0.0, &cmd) || cmd.num_rotors != nr)
      return make_error(Status::kInternalError, "transport %s: the command of tick %ld did not arrive",
                        cfg.transport.c_str(), k);
    for (int i = 0; i < nr; ++i) n_cmd[i] = cmd.n[static_cast<std::size_t>(i)];
    const double t_measured = out.truth.t - settle;
    if (out.has_rotor_speeds)
      for (int i = 0; i < nr; ++i) n_read[i] = out.rotor_speeds.speeds[static_cast<std::size_t>(i)];
    if (sensor_log.is_open() && out.has_imu && t_measured >= 0.0) {
      const PoseEkfEstimate<double> est = ap->ekf().estimate();  // bias-corrected, as Sec. III-D assumes
      sensor_log.write(out.imu.t, out.imu.w_B - est.b_w, out.imu.f_B - est.b_a, n_read);
    }
    if (o.mode == AutopilotMode::kDegradedHold || o.mode == AutopilotMode::kDegradedDescent) ++degraded_ticks;
    if (o.mode == AutopilotMode::kDegradedDescent) ++descent_ticks;
    last_mode = o.mode;
    const bool crashed = scorer.add(out.truth, o.state, o.reference, n_cmd, nr);
    if (k % cfg.log_decimation == 0 || crashed) log.write(out.truth, scorer.measured(out.truth.t), pose_used, o);
    if (crashed) break;
  }
  *metrics = scorer.finish(t_end);
  const AutopilotCounters c = ap->counters();
  metrics->poses_fused = static_cast<long>(c.poses_fused);
  metrics->poses_gated = static_cast<long>(c.poses_gated);
  metrics->noise_adaptations = static_cast<long>(c.noise_adaptations);
  metrics->pose_reinits = static_cast<long>(c.pose_reinits);
  metrics->degraded_time = static_cast<double>(degraded_ticks) * ss.dt;
  metrics->descent_time = static_cast<double>(descent_ticks) * ss.dt;
  metrics->final_mode = autopilot_mode_name(last_mode);
  if (replanner.active()) {
    metrics->replans = replanner.replans();
    metrics->replans_refused = replanner.refused();
  }
  if (!(e = trace.close()).ok()) return e;
  if (!(e = sensor_log.close()).ok()) return e;
  return log.close();
}

std::string metrics_json(const FlightConfig& cfg, const FlightMetrics& m) {
  char buf[2048];
  auto num = [](double x) {
    char b[64];
    if (std::isfinite(x))
      std::snprintf(b, sizeof b, "%.6g", x);
    else
      std::snprintf(b, sizeof b, "null");
    return std::string(b);
  };
  std::string scenario = cfg.waypoints_file.empty() ? cfg.scenario : cfg.scenario + "+waypoints";
  std::snprintf(buf, sizeof buf,
                "{\"scenario\": \"%s\", \"controller\": \"%s\", \"seed\": %llu, \"noise\": \"%s\", "
                "\"rms_position_error\": %s, \"max_position_error\": %s, "
                "\"rms_position_error_xyz\": [%s, %s, %s], \"max_z_error\": %s, "
                "\"rms_attitude_error\": %s, \"max_rotor_saturation\": %s, \"duration\": %s, "
                "\"crashed\": %s, \"crash_reason\": \"%s\", \"rms_estimation_error\": %s, "
                "\"max_speed\": %s, \"max_tilt\": %s, \"rms_heading_error\": %s, \"mean_z_error_last_10s\": %s",
                scenario.c_str(), controller_name(cfg.controller), static_cast<unsigned long long>(cfg.seed),
                cfg.noise ? "paper" : "none", num(m.rms_position_error).c_str(), num(m.max_position_error).c_str(),
                num(m.rms_position_error_xyz[0]).c_str(), num(m.rms_position_error_xyz[1]).c_str(),
                num(m.rms_position_error_xyz[2]).c_str(), num(m.max_z_error).c_str(),
                num(m.rms_attitude_error).c_str(), num(m.max_rotor_saturation).c_str(), num(m.duration).c_str(),
                m.crashed ? "true" : "false", m.crash_reason.c_str(), num(m.rms_estimation_error).c_str(),
                num(m.max_speed).c_str(), num(m.max_tilt).c_str(), num(m.rms_heading_error).c_str(),
                num(m.mean_z_error_last_10s).c_str());
  std::string s(buf);
  ModelError me;
  if (parse_model_error(cfg.model_error, cfg.seed, &me).ok() && !me.none()) s += ", \"model_error\": " + model_error_json(me);
  std::snprintf(buf, sizeof buf,
                ", \"poses_fused\": %ld, \"poses_gated\": %ld, \"noise_adaptations\": %ld, \"pose_reinits\": %ld, "
                "\"degraded_time\": %s, \"descent_time\": %s",
                m.poses_fused, m.poses_gated, m.noise_adaptations, m.pose_reinits, num(m.degraded_time).c_str(),
                num(m.descent_time).c_str());
  s += buf;
  if (!m.final_mode.empty()) s += ", \"final_mode\": \"" + m.final_mode + "\"";
  if (cfg.fault_rotor >= 0) {
    std::snprintf(buf, sizeof buf, ", \"fault_rotor\": %d, \"fault_time\": %s", cfg.fault_rotor,
                  num(cfg.fault_time).c_str());
    s += buf;
  }
  if (cfg.vibration > 0.0) {
    std::snprintf(buf, sizeof buf, ", \"vibration\": %s", num(cfg.vibration).c_str());
    s += buf;
  }
  if (cfg.imu_filter_hz > 0.0 || cfg.imu_delay > 0.0 || cfg.rotor_speed_delay > 0.0) {
    std::snprintf(buf, sizeof buf, ", \"imu_filter_hz\": %s, \"imu_delay\": %s, \"rotor_speed_delay\": %s",
                  num(cfg.imu_filter_hz).c_str(), num(cfg.imu_delay).c_str(), num(cfg.rotor_speed_delay).c_str());
    s += buf;
  }
  if (m.replans >= 0) {
    std::snprintf(buf, sizeof buf, ", \"replans\": %d, \"replans_refused\": %d", m.replans, m.replans_refused);
    s += buf;
  }
  if (m.has_event) {
    std::snprintf(buf, sizeof buf,
                  ", \"event_time\": %s, \"altitude_loss\": %s, \"lateral_deviation\": %s, \"recovery_time\": %s",
                  num(m.event_time).c_str(), num(m.altitude_loss).c_str(), num(m.lateral_deviation).c_str(),
                  num(m.recovery_time).c_str());
    s += buf;
  }
  s += "}";
  return s;
}

}  // namespace plant
}  // namespace flatrate
