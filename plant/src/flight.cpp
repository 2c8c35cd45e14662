// flatrate — the closed-loop flight runner (plant/include/flatrate/plant/flight.hpp): a
// composition of the scenario, the world, the Autopilot, the scorer and the log.
// Scenarios, timing and gains are documented in docs/flight.md.
#include "flatrate/plant/flight.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>

#include "flatrate/autopilot/autopilot.hpp"
#include "flatrate/plant/world.hpp"
#include "flatrate/trajectory/planner.hpp"
#include "flatrate/urdf.hpp"
#include "flatrate/allocation/allocation_matrix.hpp"
#include "flight_log.hpp"
#include "sensor_log.hpp"

namespace flatrate {
namespace plant {

namespace {

constexpr int kOrder = 11;  // polynomial order of the paper's trajectories (Sec. IV)
using TrajectoryD = trajectory::Trajectory<kOrder, double>;

/// The scenario with the configuration's overrides applied, and the options checked.
Error scenario_for(const FlightConfig& cfg, Scenario* sc) {
  Error e = make_scenario(cfg.scenario, sc);
  if (!e.ok()) return e;
  if (!cfg.waypoints_file.empty()) {
    e = read_waypoints(cfg.waypoints_file, &sc->waypoints);
    if (!e.ok()) return e;
    sc->hover_point = sc->waypoints.front();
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
  if (!(std::isfinite(cfg.pose_latency) && cfg.pose_latency >= 0.0 && cfg.pose_latency <= 0.2))
    return make_error(Status::kInvalidArgument, "pose latency must be in [0, 0.2] s");
  return ok_error();
}

/// The scenario's trajectory (Sec. IV), planned with time allocation (eq 26-27).
Error plan_scenario(const Scenario& sc, TrajectoryD* traj) {
  Eigen::MatrixXd W(3, static_cast<Eigen::Index>(sc.waypoints.size()));
  for (std::size_t i = 0; i < sc.waypoints.size(); ++i) W.col(static_cast<Eigen::Index>(i)) = sc.waypoints[i];
  const trajectory::Problem<double> pb = trajectory::make_waypoint_problem<double>(W, sc.cost);
  trajectory::Limits<double> lim;
  lim.velocity = sc.vmax;
  lim.acceleration = sc.amax;
  const trajectory::PlanResult<kOrder, double> pr = trajectory::plan<kOrder, double>(pb, lim);
  if (!usable(pr.status)) return make_error(Status::kInfeasible, "trajectory: %s", pr.message.c_str());
  *traj = pr.trajectory;
  return ok_error();
}

/// The world of the scenario; its event times shifted by the settle phase.
WorldConfig world_config(const Scenario& sc, const FlightConfig& cfg, double settle) {
  WorldConfig w;
  w.noise = cfg.noise;
  w.seed = cfg.seed;
  w.pose_latency = cfg.pose_latency;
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

/// Hand one tick's sensor readings to the autopilot; true when a pose was fused.
bool feed(AutopilotD& ap, const StepOutput& out) {
  if (out.has_imu) ap.on_imu(out.imu.t, out.imu.w_B, out.imu.f_B);
  bool pose_used = false;
  if (out.has_pose) pose_used = ap.on_pose(out.pose.t_sample, out.pose.p_W, out.pose.q_WB) == Status::kOk;
  if (out.has_rotor_speeds) ap.on_rotor_speeds(out.rotor_speeds.t, out.rotor_speeds.speeds.data(), out.rotor_speeds.num_rotors);
  return pose_used;
}

/// The identification manoeuvre (Scenario::excitation) as a reference source for
/// Autopilot::follow: sines about the hover point times a C4-smooth fade-in envelope
/// e(u) = u^5 (126 - 420 u + 540 u^2 - 315 u^3 + 70 u^4), u = t / ramp_i; derivatives by the
/// product rule, so p, v, a, j and snap are exact and continuous (eq 4 needs j and snap).
struct ExcitationReference {
  Eigen::Vector3d p0 = Eigen::Vector3d::Zero();
  Eigen::Vector4d amp = Eigen::Vector4d::Zero();    ///< position amplitude y, x, yaw, z [m, rad]
  Eigen::Vector4d omega = Eigen::Vector4d::Ones();  ///< [rad/s]
  /// Fade-in time per axis [s]: at least 1.5 periods, so that the envelope's own derivatives
  /// (e^(k) ~ ramp^-k) stay small against the sine's on the slow axes.
  Eigen::Vector4d ramp = Eigen::Vector4d::Ones();

  /// Envelope and its derivatives 0..4 at t.
  static void envelope(double t, double ramp, double e[5]) {
    static const double c[10] = {0, 0, 0, 0, 0, 126, -420, 540, -315, 70};
    const double u = t / ramp;
    if (u >= 1.0) {
      e[0] = 1.0, e[1] = e[2] = e[3] = e[4] = 0.0;
      return;
    }
    for (int d = 0; d < 5; ++d) {  // d-th derivative of sum c_k u^k, times ramp^-d
      double v = 0.0;
      for (int k = 9; k >= d; --k) {
        double f = 1.0;
        for (int m = 0; m < d; ++m) f *= k - m;
        v = v * u + c[k] * f;  // Horner on the derivative's coefficients
      }
      double scale = 1.0;
      for (int m = 0; m < d; ++m) scale /= ramp;
      e[d] = v * scale;
    }
  }

  /// Derivatives 0..4 of amp sin(omega t) e(t) for axis a.
  void axis(int a, double t, const double e[5], double out[5]) const {
    const double w = omega(a), A = amp(a);
    double s[5];
    const double sn = std::sin(w * t), cs = std::cos(w * t);
    s[0] = A * sn, s[1] = A * w * cs, s[2] = -A * w * w * sn, s[3] = -A * w * w * w * cs, s[4] = A * w * w * w * w * sn;
    static const double binom[5][5] = {{1}, {1, 1}, {1, 2, 1}, {1, 3, 3, 1}, {1, 4, 6, 4, 1}};
    for (int n = 0; n < 5; ++n) {
      out[n] = 0.0;
      for (int k = 0; k <= n; ++k) out[n] += binom[n][k] * e[k] * s[n - k];
    }
  }

  static trajectory::Sample<double> sample(const void* self, double t) {
    const ExcitationReference& r = *static_cast<const ExcitationReference*>(self);
    double e[4][5], x[5], y[5], psi[5], z[5];
    for (int a = 0; a < 4; ++a) r.envelope(t, r.ramp(a), e[a]);
    r.axis(0, t, e[0], y);
    r.axis(1, t, e[1], x);
    r.axis(2, t, e[2], psi);
    r.axis(3, t, e[3], z);
    trajectory::Sample<double> s;
    s.t = t;
    s.p = r.p0 + Eigen::Vector3d(x[0], y[0], z[0]);
    s.v = Eigen::Vector3d(x[1], y[1], z[1]);
    s.a = Eigen::Vector3d(x[2], y[2], z[2]);
    s.j = Eigen::Vector3d(x[3], y[3], z[3]);
    s.s = Eigen::Vector3d(x[4], y[4], z[4]);
    s.yaw = psi[0];
    s.yaw_rate = psi[1];
    return s;
  }
};

/// The reference of an Excitation about p0 (the amplitudes of Scenario::excitation mapped onto
/// positions: roll rate a_x needs |j_y| = a_x g, so |y| = a_x g / W^3, and so on).
ExcitationReference excitation_reference(const Excitation& x, const Eigen::Vector3d& p0) {
  constexpr double kTwoPi = 6.283185307179586;
  ExcitationReference r;
  r.p0 = p0;
  r.omega = kTwoPi * x.frequency;
  for (int a = 0; a < 4; ++a) r.ramp(a) = std::max(x.ramp, 1.5 / x.frequency(a));
  const Eigen::Vector4d& w = r.omega;
  r.amp = Eigen::Vector4d(-x.amplitude(0) * kGravity / (w(0) * w(0) * w(0)), x.amplitude(1) * kGravity / (w(1) * w(1) * w(1)),
                          x.amplitude(2) / w(2), x.amplitude(3) / (w(3) * w(3)));
  return r;
}

/// The sensors' noise per sample as the plant makes it (ImuConfig densities times sqrt(rate));
/// small positive values without noise (the estimators need a positive sigma).
void sensor_sigmas(const PlantConfig& pc, bool noise, double* sigma_gyro, double* sigma_accel) {
  *sigma_gyro = noise ? pc.imu.gyro_noise_density * std::sqrt(pc.imu.rate) : 1e-4;
  *sigma_accel = noise ? pc.imu.accel_noise_density * std::sqrt(pc.imu.rate) : 1e-3;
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

Error parse_controller(const std::string& name, ControllerType* type) {
  if (!parse_outer_loop(name.c_str(), type))
    return make_error(Status::kInvalidArgument, "unknown controller '%s' (inversion, se3, cascade)", name.c_str());
  return ok_error();
}

Error fly(const FlightConfig& config, FlightMetrics* metrics) { return fly(config, FlightGains(), metrics); }

Error fly(const FlightConfig& cfg, const FlightGains& gains, FlightMetrics* metrics) {
  *metrics = FlightMetrics();
  Scenario sc;
  Error e = scenario_for(cfg, &sc);
  if (!e.ok()) return e;
  RotorGeometryD geometry;  // one URDF for the autopilot's model and the plant
  e = load_urdf_geometry(cfg.urdf_path, &geometry);
  if (!e.ok()) return e;
  RotorGeometryD plant_geometry;  // the URDF with the model error applied (issue 11)
  ModelError model_error;
  if (!(e = parse_model_error(cfg.model_error, cfg.seed, &model_error)).ok()) return e;
  if (!(e = apply_model_error(geometry, model_error, &plant_geometry)).ok()) return e;
  TrajectoryD traj;
  const bool has_traj = !sc.waypoints.empty();
  if (has_traj && !(e = plan_scenario(sc, &traj)).ok()) return e;
  const double settle = cfg.settle_time >= 0.0 ? cfg.settle_time : (cfg.noise ? 5.0 : 1.0);
  const double measured = cfg.duration > 0.0 ? cfg.duration : (has_traj ? traj.total_time() + sc.duration : sc.duration);
  const double t_end = settle + measured;

  std::unique_ptr<World> world;
  e = World::create(plant_geometry, world_config(sc, cfg, settle), &world);
  if (!e.ok()) return e;
  if (!(e = world->reset_hover(sc.hover_point)).ok()) return e;

  auto ap = std::make_unique<AutopilotD>();
  if (!(e = ap->configure(geometry, autopilot_options(cfg, gains))).ok()) return e;
  if (!(e = ap->initialize(0.0, world->initial_state().p_W, world->initial_state().q_WB)).ok()) return e;
  const ExcitationReference excitation = excitation_reference(sc.excitation, sc.hover_point);
  if (sc.excitation.enabled)  // the identification manoeuvre (issue 11), from the end of the settle phase
    e = ap->follow(&ExcitationReference::sample, &excitation, measured, true, settle);
  else
    e = has_traj ? ap->follow(traj, settle) : ap->hold(sc.hover_point, 0.0);
  if (!e.ok()) return e;

  FlightScorer::Settings ss;
  ss.measured_from = settle;
  ss.dt = world->plant().config().step_size;
  ss.ground_z = world->plant().config().ground.ground_z;
  if (const ScenarioEvent* d = sc.disturbance()) {
    ss.has_event = true;
    ss.event_time = settle + d->time;
    if (d->type == ScenarioEvent::Type::kRotorStop) ss.stopped_rotor = d->rotor;
  }
  FlightScorer scorer(geometry, ss);
  FlightLog log;
  if (!cfg.log_path.empty() && !(e = log.open(cfg.log_path, geometry.num_rotors)).ok()) return e;
  SensorLogWriter sensor_log;  // identification readings (issue 11); truth k of the plant's vehicle
  if (!cfg.sensor_log_path.empty()) {
    double sg = 0.0, sa = 0.0;
    sensor_sigmas(world->plant().config(), cfg.noise, &sg, &sa);
    e = sensor_log.open(cfg.sensor_log_path, geometry.num_rotors, world->plant().config().rotor_speed.c_rpm, sg, sa,
                        lumped_parameters(plant_geometry));
    if (!e.ok()) return e;
  }
  double n_read[kMaxRotors] = {};  // the newest rotor speed readings (eq 19)

  const int nr = geometry.num_rotors;
  double n_cmd[kMaxRotors];
  for (int i = 0; i < nr; ++i) n_cmd[i] = world->initial_state().rotor_speeds[static_cast<std::size_t>(i)];
  const long ticks = static_cast<long>(std::llround(t_end / ss.dt));
  for (long k = 0; k < ticks; ++k) {
    const StepOutput out = world->step(n_cmd, nr);
    if (!usable(out.status)) return make_error(Status::kInternalError, "plant: %s", out.message.c_str());
    const bool pose_used = feed(*ap, out);
    AutopilotOutput<double> o;
    if (cfg.use_truth_state) {
      o = ap->tick(out.truth.t, truth_state(out.truth));
    } else if (cfg.use_truth_inertial) {
      VehicleState<double> s = ap->estimate();
      s.a_W = out.truth.a_W;
      s.w_B = out.truth.w_B;
      o = ap->tick(out.truth.t, s);
    } else {
      o = ap->tick(out.truth.t);
    }
    for (int i = 0; i < nr; ++i) n_cmd[i] = o.n(i);
    const double t_measured = out.truth.t - settle;
    if (out.has_rotor_speeds)
      for (int i = 0; i < nr; ++i) n_read[i] = out.rotor_speeds.speeds[static_cast<std::size_t>(i)];
    if (sensor_log.is_open() && out.has_imu && t_measured >= 0.0) {
      const PoseEkfEstimate<double> est = ap->ekf().estimate();  // bias-corrected, as Sec. III-D assumes
      sensor_log.write(out.imu.t, out.imu.w_B - est.b_w, out.imu.f_B - est.b_a, n_read);
    }
    const bool crashed = scorer.add(out.truth, o.state, o.reference, n_cmd, nr);
    if (k % cfg.log_decimation == 0 || crashed) log.write(out.truth, scorer.measured(out.truth.t), pose_used, o);
    if (crashed) break;
  }
  *metrics = scorer.finish(t_end);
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
                "\"max_speed\": %s, \"max_tilt\": %s",
                scenario.c_str(), controller_name(cfg.controller), static_cast<unsigned long long>(cfg.seed),
                cfg.noise ? "paper" : "none", num(m.rms_position_error).c_str(), num(m.max_position_error).c_str(),
                num(m.rms_position_error_xyz[0]).c_str(), num(m.rms_position_error_xyz[1]).c_str(),
                num(m.rms_position_error_xyz[2]).c_str(), num(m.max_z_error).c_str(),
                num(m.rms_attitude_error).c_str(), num(m.max_rotor_saturation).c_str(), num(m.duration).c_str(),
                m.crashed ? "true" : "false", m.crash_reason.c_str(), num(m.rms_estimation_error).c_str(),
                num(m.max_speed).c_str(), num(m.max_tilt).c_str());
  std::string s(buf);
  ModelError me;
  if (parse_model_error(cfg.model_error, cfg.seed, &me).ok() && !me.none()) s += ", \"model_error\": " + model_error_json(me);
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
