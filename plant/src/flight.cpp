// flatrate — the closed-loop flight runner (plant/include/flatrate/plant/flight.hpp).
// Scenarios, timing and gains are documented in docs/flight.md.
#include "flatrate/plant/flight.hpp"

#include <Eigen/Geometry>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>

#include "flatrate/allocation/allocator.hpp"
#include "flatrate/control/gain_design.hpp"
#include "flatrate/control/position_controller.hpp"
#include "flatrate/control/rate_controller.hpp"
#include "flatrate/estimation/pose_ekf.hpp"
#include "flatrate/plant/multirotor_plant.hpp"
#include "flatrate/trajectory/planner.hpp"
#include "flatrate/urdf.hpp"
#include "flight_baselines.hpp"

namespace flatrate {
namespace plant {

namespace {

using Eigen::Matrix3d;
using Eigen::Quaterniond;
using Eigen::Vector3d;
using PositionGainsD = PositionGains<double>;
using PositionLimitsD = PositionLimits<double>;
using RateGainsD = RateGains<double>;
using VehicleStateD = VehicleState<double>;
using FlatReferenceD = FlatReference<double>;
using RateThrustCommandD = RateThrustCommand<double>;
using VirtualCommandD = VirtualCommand<double>;

constexpr int kOrder = 11;  // polynomial order of the paper's trajectories (Sec. IV)

/// A scenario of the paper's Sec. V (or beyond it), before the command-line overrides.
struct ScenarioSpec {
  std::vector<Vector3d> waypoints;      // empty: hover at hover_point
  Vector3d hover_point = Vector3d(0, 0, 1);
  trajectory::Cost cost = trajectory::Cost::kSnap;
  double vmax = 2.0, amax = 2.5;        // planner limits (norms) [m/s], [m/s^2]
  double duration = 0.0;                // measured time; for trajectories: extra hover after the end
  double wind_speed = 0.0;              // steady wind along +x and Dryden gusts [m/s]
  bool rotor_failure = false;           // rotor 1 (index 0) stops at event_time
  bool gust = false;                    // a 3 m/s wind step along +x at event_time
  double event_time = 2.0;              // from the start of the measured part [s]
  bool dropout = false;                 // no pose for dropout_length from event_time
  double dropout_length = 2.0;          // [s]
};

Error scenario_spec(const std::string& name, ScenarioSpec* s) {
  *s = ScenarioSpec();
  if (name == "hover") {
    s->duration = 60.0;
  } else if (name == "diagonal" || name == "dropout") {
    s->waypoints = {Vector3d(0, 0, 1), Vector3d(3, 0.6, 1)};  // examples/data/diagonal.csv
    s->duration = 2.0;
    if (name == "dropout") {
      s->dropout = true;
      s->event_time = 0.5;
    }
  } else if (name.rfind("square-", 0) == 0) {
    const std::string cost = name.substr(7);
    if (cost == "acceleration")
      s->cost = trajectory::Cost::kAcceleration;
    else if (cost == "jerk")
      s->cost = trajectory::Cost::kJerk;
    else if (cost == "snap")
      s->cost = trajectory::Cost::kSnap;
    else
      return make_error(Status::kInvalidArgument, "unknown scenario '%s'", name.c_str());
    // examples/data/square.csv: the 1.5 m square of Fig. 7 at 1 m height
    s->waypoints = {Vector3d(0, 0, 1), Vector3d(1.5, 0, 1), Vector3d(1.5, 1.5, 1), Vector3d(0, 1.5, 1),
                    Vector3d(0, 0, 1)};
    s->duration = 2.0;
  } else if (name == "fast") {
    // Fig. 9 left: a planar loop like Fig. 7, larger, track speed up to 3.5 m/s
    s->waypoints = {Vector3d(0, 0, 1), Vector3d(3, 0, 1), Vector3d(3, 3, 1), Vector3d(0, 3, 1),
                    Vector3d(0, 0, 1)};
    s->vmax = 3.5;
    s->amax = 5.0;
    s->duration = 2.0;
  } else if (name == "fast3d") {
    // Fig. 9 right: the same loop with the height changing by 1 m between corners
    s->waypoints = {Vector3d(0, 0, 1), Vector3d(3, 0, 2), Vector3d(3, 3, 1), Vector3d(0, 3, 2),
                    Vector3d(0, 0, 1)};
    s->vmax = 3.5;
    s->amax = 5.0;
    s->duration = 2.0;
  } else if (name == "outdoor") {
    s->waypoints = {Vector3d(0, 0, 4), Vector3d(15, 0, 4), Vector3d(15, 15, 4), Vector3d(0, 15, 4),
                    Vector3d(0, 0, 4)};
    s->hover_point = Vector3d(0, 0, 4);
    s->vmax = 4.0;
    s->amax = 2.5;
    s->duration = 2.0;
    s->wind_speed = 3.0;
  } else if (name == "rotor-failure") {
    s->hover_point = Vector3d(0, 0, 2);
    s->rotor_failure = true;
    s->duration = 10.0;
  } else if (name == "gust") {
    s->gust = true;
    s->duration = 10.0;
  } else {
    return make_error(Status::kInvalidArgument, "unknown scenario '%s'", name.c_str());
  }
  return ok_error();
}

Error read_waypoints(const std::string& path, std::vector<Vector3d>* out) {
  std::ifstream in(path);
  if (!in) return make_error(Status::kIoError, "cannot read waypoints file '%s'", path.c_str());
  std::vector<Vector3d> w;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    const std::size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    for (char& c : line)
      if (c == ',' || c == ';' || c == '\t') c = ' ';
    std::istringstream ls(line);
    std::vector<double> v;
    double x;
    while (ls >> x) v.push_back(x);
    if (!ls.eof())
      return make_error(Status::kParseError, "%s:%d: not a number", path.c_str(), lineno);
    if (v.empty()) continue;
    if (v.size() != 3 || !std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2]))
      return make_error(Status::kParseError, "%s:%d: need three finite numbers x, y, z", path.c_str(), lineno);
    w.emplace_back(v[0], v[1], v[2]);
  }
  if (w.size() < 2) return make_error(Status::kParseError, "%s: need at least two waypoints", path.c_str());
  *out = w;
  return ok_error();
}

/// The attitude a flat reference implies: z_B along a + g e_z, x_B towards the yaw
/// (Mellinger & Kumar 2011, eq 4-6 there).
Matrix3d reference_attitude(const Vector3d& a_ref, double yaw, double g) {
  Vector3d z = a_ref + Vector3d(0, 0, g);
  const double nz = z.norm();
  z = nz > 1e-6 ? Vector3d(z / nz) : Vector3d::UnitZ();
  const Vector3d x_c(std::cos(yaw), std::sin(yaw), 0.0);
  Vector3d y = z.cross(x_c);
  const double ny = y.norm();
  y = ny > 1e-6 ? Vector3d(y / ny) : Vector3d::UnitY();
  Matrix3d R;
  R.col(0) = y.cross(z);
  R.col(1) = y;
  R.col(2) = z;
  return R;
}

double rotation_angle(const Matrix3d& R) {
  const double c = std::max(-1.0, std::min(1.0, 0.5 * (R.trace() - 1.0)));
  return std::acos(c);
}

bool finite3(const Vector3d& v) { return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z()); }

/// Workaround for the allocator (allocation/allocator.hpp): after a failure it drops axes by
/// rank and condition only. On the FireFly (PNPNPN) without rotor 1 all four axes keep full
/// rank, but the min-norm hover solution puts the opposite rotor 4 at exactly n = 0, so any
/// roll/pitch command that needs it slower is scaled to zero by the saturation step and the
/// vehicle loses attitude control. A PNPNPN hexacopter cannot hover with zero yaw moment
/// after losing a rotor (Michieletto, Ryll, Franchi, ICRA 2017), so yaw must be given up:
/// when the hover thrust column leaves a live rotor at (almost) zero, solve roll, pitch and
/// thrust alone (pseudo-inverse of those three rows of the effectiveness) and hand the
/// allocator the yaw acceleration that solution produces; its min-norm answer for that u_i
/// is then the three-axis solution itself -- but its saturation step would scale that yaw
/// away first, so yaw_free_allocate() below also saturates by itself (thrust kept, roll and
/// pitch scaled together, the allocator's own priorities). Returns true when needed.
bool yaw_free_allocation(const AllocatorD& allocator, Eigen::MatrixXd* P3) {
  if (allocator.dropped_axes() & kAxisYaw) return false;
  const auto& P = allocator.pseudo_inverse();
  const int n = allocator.num_rotors();
  double max_t = 0.0, min_t = 1e300;
  for (int i = 0; i < n; ++i) {
    if ((allocator.failure_mask() >> i) & 1u) continue;
    max_t = std::max(max_t, P(i, 3));
    min_t = std::min(min_t, P(i, 3));
  }
  if (min_t > 0.2 * max_t) return false;
  Eigen::MatrixXd B3(3, n);
  const auto& B = allocator.effectiveness();
  B3.row(0) = B.row(0);
  B3.row(1) = B.row(1);
  B3.row(2) = B.row(3);
  *P3 = B3.completeOrthogonalDecomposition().pseudoInverse();
  return true;
}

/// Rotor speeds in the yaw-free mode: n^2 = P3 [w_dot_x, w_dot_y, T], roll/pitch scaled
/// together until every live rotor fits [n_min^2, n_max^2] (thrust first).
AllocationResult<double> yaw_free_allocate(const AllocatorD& allocator, const Eigen::MatrixXd& P3,
                                           const RotorGeometryD& g, const Eigen::Vector4d& u) {
  AllocationResult<double> r;
  const int n = allocator.num_rotors();
  r.n.setZero(n);
  const Eigen::VectorXd t = P3.col(2) * u(3);
  const Eigen::VectorXd rp = P3.col(0) * u(0) + P3.col(1) * u(1);
  double alpha = 1.0;
  for (int i = 0; i < n; ++i) {
    if ((allocator.failure_mask() >> i) & 1u) continue;
    const double lo = g.rotor(i).n_min * g.rotor(i).n_min, hi = g.rotor(i).n_max * g.rotor(i).n_max;
    const double ti = std::max(lo, std::min(hi, t(i)));
    if (ti + alpha * rp(i) > hi && rp(i) > 0) alpha = (hi - ti) / rp(i);
    if (ti + alpha * rp(i) < lo && rp(i) < 0) alpha = (lo - ti) / rp(i);
    alpha = std::max(0.0, alpha);
  }
  r.saturated = alpha < 1.0 ? (kAxisRoll | kAxisPitch) : 0u;
  r.dropped = kAxisYaw;
  Eigen::VectorXd n2(n);
  for (int i = 0; i < n; ++i) {
    const bool failed = (allocator.failure_mask() >> i) & 1u;
    const double lo = g.rotor(i).n_min * g.rotor(i).n_min, hi = g.rotor(i).n_max * g.rotor(i).n_max;
    n2(i) = failed ? 0.0 : std::max(lo, std::min(hi, t(i) + alpha * rp(i)));
    r.n(i) = std::sqrt(n2(i));
  }
  r.achieved = allocator.effectiveness() * n2;
  r.status = Status::kLimited;
  return r;
}

}  // namespace

const char* controller_name(ControllerType type) {
  switch (type) {
    case ControllerType::kInversion: return "inversion";
    case ControllerType::kSe3: return "se3";
    case ControllerType::kCascade: return "cascade";
  }
  return "unknown";
}

Error parse_controller(const std::string& name, ControllerType* type) {
  if (name == "inversion")
    *type = ControllerType::kInversion;
  else if (name == "se3")
    *type = ControllerType::kSe3;
  else if (name == "cascade")
    *type = ControllerType::kCascade;
  else
    return make_error(Status::kInvalidArgument, "unknown controller '%s' (inversion, se3, cascade)", name.c_str());
  return ok_error();
}

const std::vector<std::string>& scenario_names() {
  static const std::vector<std::string> names = {
      "hover",   "diagonal", "square-acceleration", "square-jerk", "square-snap", "fast",
      "fast3d",  "outdoor",  "rotor-failure",       "gust",        "dropout"};
  return names;
}

Error fly(const FlightConfig& config, FlightMetrics* metrics) { return fly(config, FlightGains(), metrics); }

Error fly(const FlightConfig& cfg, const FlightGains& gains, FlightMetrics* metrics) {
  *metrics = FlightMetrics();
  // --- scenario and overrides -----------------------------------------------------------
  ScenarioSpec sc;
  Error e = scenario_spec(cfg.scenario, &sc);
  if (!e.ok()) return e;
  if (!cfg.waypoints_file.empty()) {
    std::vector<Vector3d> w;
    e = read_waypoints(cfg.waypoints_file, &w);
    if (!e.ok()) return e;
    sc.waypoints = w;
    sc.hover_point = w.front();
    if (sc.duration > 10.0 || sc.duration <= 0.0) sc.duration = 2.0;
  }
  if (cfg.wind_speed >= 0.0) sc.wind_speed = cfg.wind_speed;
  if (!std::isfinite(cfg.wind_speed) || cfg.wind_speed > 30.0)
    return make_error(Status::kInvalidArgument, "wind speed must be in [0, 30] m/s");
  if (!(cfg.duration < 0.0 || (std::isfinite(cfg.duration) && cfg.duration > 0.0 && cfg.duration <= 3600.0)))
    return make_error(Status::kInvalidArgument, "duration must be in (0, 3600] s");
  if (!(cfg.settle_time < 0.0 || (std::isfinite(cfg.settle_time) && cfg.settle_time <= 60.0)))
    return make_error(Status::kInvalidArgument, "settle time must be in [0, 60] s");
  if (cfg.log_decimation < 1) return make_error(Status::kInvalidArgument, "log decimation must be >= 1");
  if (!(std::isfinite(cfg.pose_latency) && cfg.pose_latency >= 0.0 && cfg.pose_latency <= 0.2))
    return make_error(Status::kInvalidArgument, "pose latency must be in [0, 0.2] s");

  // --- vehicle: one URDF for the controller's model and the plant -----------------------
  RotorGeometryD geometry;
  e = load_urdf_geometry(cfg.urdf_path, &geometry);
  if (!e.ok()) return e;
  const int nr = geometry.num_rotors;
  const double g = kGravity;

  // --- trajectory (Sec. IV): planned with time allocation (eq 26-27) ---------------------
  trajectory::Trajectory<kOrder, double> traj;
  bool has_traj = false;
  if (!sc.waypoints.empty()) {
    Eigen::MatrixXd W(3, static_cast<Eigen::Index>(sc.waypoints.size()));
    for (std::size_t i = 0; i < sc.waypoints.size(); ++i) W.col(static_cast<Eigen::Index>(i)) = sc.waypoints[i];
    const trajectory::Problem<double> pb = trajectory::make_waypoint_problem<double>(W, sc.cost);
    trajectory::Limits<double> lim;
    lim.velocity = sc.vmax;
    lim.acceleration = sc.amax;
    const trajectory::PlanResult<kOrder, double> pr = trajectory::plan<kOrder, double>(pb, lim);
    if (!usable(pr.status))
      return make_error(Status::kInfeasible, "trajectory: %s", pr.message.c_str());
    traj = pr.trajectory;
    has_traj = true;
    sc.hover_point = sc.waypoints.front();
  }
  const double settle = cfg.settle_time >= 0.0 ? cfg.settle_time : (cfg.noise ? 5.0 : 1.0);
  double measured = cfg.duration > 0.0 ? cfg.duration : (has_traj ? traj.total_time() + sc.duration : sc.duration);
  const double t_end = settle + measured;

  // --- plant and sensors ------------------------------------------------------------------
  PlantConfig pc;
  pc.seed = cfg.seed;
  pc.sensor_noise = cfg.noise;
  pc.pose.rate = 20.0;  // paper Sec. V: Vicon reduced to 20 Hz, sigma = 1 cm
  pc.pose.sigma_position = 0.01;
  pc.pose.sigma_attitude = 0.01;
  pc.pose.latency = cfg.pose_latency;
  pc.drag.rotor_drag = 8.06428e-5;  // RotorS quadrotor value (REFERENCES.md)
  pc.ground.enabled = true;
  const double altitude = sc.hover_point.z();
  if (sc.wind_speed > 0.0) {
    pc.wind.steady_W = Vector3d(sc.wind_speed, 0, 0);
    pc.wind.set_dryden_low_altitude(altitude, sc.wind_speed);
    pc.wind.gust_airspeed = std::max(sc.vmax, 1.0);
  }
  const double t_event = settle + sc.event_time;
  if (sc.gust) {
    pc.wind.step_time = t_event;
    pc.wind.step_W = Vector3d(3.0, 0, 0);
  }
  if (sc.rotor_failure) {
    RotorFault f;
    f.rotor = 0;
    f.time = t_event;
    f.stop = true;
    pc.faults.push_back(f);
  }
  std::unique_ptr<MultirotorPlant> plant;
  e = MultirotorPlant::create(geometry, pc, &plant);
  if (!e.ok()) return e;

  // hover state at the start point
  PlantState s0;
  s0.p_W = sc.hover_point;
  {
    AllocatorD a0;
    e = a0.set_geometry(geometry);
    if (!usable(e.status)) return e;
    const AllocationResult<double> r = a0.allocate(Eigen::Vector4d(0, 0, 0, g));
    for (int i = 0; i < nr; ++i) s0.rotor_speeds[static_cast<std::size_t>(i)] = r.n(i);
  }
  e = plant->reset(s0);
  if (!e.ok()) return e;

  // --- estimator (Sec. II-A): IMU prediction at 1 kHz, pose updates at 20 Hz ----------------
  auto ekf = std::make_unique<PoseEkf<double>>();
  {
    PoseEkfOptions<double> eo;
    eo.gravity = g;
    if (!cfg.noise) {  // the sensors report truth: tell the filter they are (almost) exact
      eo.position_sigma = 1e-3;
      eo.attitude_sigma = 1e-3;
      eo.gyro_noise_density = 1e-6;
      eo.accel_noise_density = 1e-5;
      eo.gyro_bias_random_walk = 1e-7;
      eo.accel_bias_random_walk = 1e-6;
    }
    PoseEkfInitialState<double> init;
    init.t = 0.0;
    init.p_W = s0.p_W;
    init.q_WB = s0.q_WB;
    init.sigma_position = 0.05;
    init.sigma_velocity = 0.05;
    init.sigma_attitude = 0.05;
    e = ekf->initialize(eo, init);
    if (!e.ok()) return e;
  }

  // --- controllers --------------------------------------------------------------------------
  AllocatorD allocator;
  e = allocator.set_geometry(geometry);
  if (!usable(e.status)) return e;
  double thrust_max = 0.0;  // all rotors at n_max [m/s^2]
  for (int i = 0; i < nr; ++i) thrust_max += geometry.rotor(i).k_n * geometry.rotor(i).n_max * geometry.rotor(i).n_max;
  thrust_max /= geometry.mass;

  PositionControllerD inversion;
  {
    PositionGainsD pg = PositionGainsD::from_channels(
        place_acceleration_channel<double>(gains.accel_omega, gains.accel_zeta).gains,
        place_jerk_channel<double>(gains.jerk_omega, gains.jerk_zeta, gains.jerk_alpha).gains, gains.yaw_p);
    pg.k_a_a.setConstant(gains.k_a_a);
    e = inversion.set_gains(pg);
    if (!e.ok()) return e;
    PositionLimitsD pl;
    pl.thrust_max = std::max(pl.thrust_min * 2.0, thrust_max);
    e = inversion.set_limits(pl);
    if (!e.ok()) return e;
  }
  RateControllerD rate;
  {
    RateGainsD rg;
    rg.k_w = Vector3d(gains.rate_kp_xy, gains.rate_kp_xy, gains.rate_kp_z);
    e = rate.set_gains(rg);
    if (!e.ok()) return e;
  }
  std::unique_ptr<BaselineController> baseline;
  if (cfg.controller != ControllerType::kInversion) {
    e = make_baseline(cfg.controller, geometry, gains, &baseline);
    if (!e.ok()) return e;
  }

  // --- log ------------------------------------------------------------------------------------
  std::FILE* log = nullptr;
  if (!cfg.log_path.empty()) {
    log = std::fopen(cfg.log_path.c_str(), "w");
    if (!log) return make_error(Status::kIoError, "cannot write log '%s'", cfg.log_path.c_str());
    std::fprintf(log,
                 "t,measured,pose_used,"
                 "px,py,pz,vx,vy,vz,qw,qx,qy,qz,wx,wy,wz,ax,ay,az,"
                 "px_est,py_est,pz_est,vx_est,vy_est,vz_est,qw_est,qx_est,qy_est,qz_est,"
                 "wx_est,wy_est,wz_est,ax_est,ay_est,az_est,"
                 "px_ref,py_ref,pz_ref,vx_ref,vy_ref,vz_ref,ax_ref,ay_ref,az_ref,jx_ref,jy_ref,jz_ref,yaw_ref,"
                 "wx_cmd,wy_cmd,wz_cmd,thrust_cmd,u_wdx,u_wdy,u_wdz,u_T,"
                 "wind_x,wind_y,wind_z,saturated");
    for (int i = 0; i < nr; ++i) std::fprintf(log, ",n_cmd%d", i + 1);
    for (int i = 0; i < nr; ++i) std::fprintf(log, ",n%d", i + 1);
    std::fprintf(log, "\n");
  }

  // --- the loop: one tick = plant step, EKF, reference, controller, allocation ---------------
  const double dt = pc.step_size;
  const long ticks = static_cast<long>(std::llround(t_end / dt));
  Eigen::VectorXd n_cmd(nr);
  for (int i = 0; i < nr; ++i) n_cmd(i) = s0.rotor_speeds[static_cast<std::size_t>(i)];
  const double failure_detection_delay = 0.05;  // [s] from the fault to the allocator knowing it
  bool failure_known = false;
  bool yaw_free = false;
  Eigen::MatrixXd yaw_free_P;
  double last_imu_t = 0.0;
  double sum_e2 = 0, sum_a2 = 0, sum_est2 = 0;
  Vector3d sum_e2_xyz = Vector3d::Zero();
  long count = 0;
  double last_outside = -1.0;  // last time after the event with |e_p| >= 0.1 m
  FlightMetrics& m = *metrics;
  m.has_event = sc.rotor_failure || sc.gust;
  m.event_time = sc.event_time;

  for (long k = 0; k < ticks; ++k) {
    const StepOutput out = plant->step(n_cmd.data(), nr);
    if (!usable(out.status)) {
      if (log) std::fclose(log);
      return make_error(Status::kInternalError, "plant: %s", out.message.c_str());
    }
    const GroundTruth& tr = out.truth;
    const double t = tr.t;

    // estimator
    if (out.has_imu) {
      const double dti = out.imu.t - last_imu_t;
      if (dti > 0.0) ekf->predict(out.imu.w_B, out.imu.f_B, dti);
      last_imu_t = out.imu.t;
    }
    const double t_traj = t - settle;
    const bool in_dropout = sc.dropout && t_traj >= sc.event_time && t_traj < sc.event_time + sc.dropout_length;
    bool pose_used = false;
    if (out.has_pose && !in_dropout) {
      const PoseEkfUpdateResult<double> r = ekf->update_pose(out.pose.p_W, out.pose.q_WB, out.pose.t_sample);
      pose_used = r.applied();
    }
    const PoseEkfEstimate<double> est = ekf->estimate();

    VehicleStateD state;
    if (cfg.use_truth_state) {
      state.p_W = tr.p_W;
      state.v_W = tr.v_W;
      state.q_WB = tr.q_WB;
      state.a_W = tr.a_W;
      state.w_B = tr.w_B;
    } else {
      state.p_W = est.p_W;
      state.v_W = est.v_W;
      state.q_WB = est.q_WB;
      state.a_W = est.a_W;
      state.w_B = est.w_B;
      if (cfg.use_truth_inertial) {
        state.a_W = tr.a_W;
        state.w_B = tr.w_B;
      }
    }

    // reference (held at the ends)
    FlatReferenceD ref;
    if (has_traj) {
      const trajectory::Sample<double> smp = traj.sample(std::max(0.0, std::min(t_traj, traj.total_time())));
      ref.p = smp.p;
      if (t_traj > 0.0 && t_traj < traj.total_time()) {
        ref.v = smp.v;
        ref.a = smp.a;
        ref.j = smp.j;
        ref.snap = smp.s;
      }
    } else {
      ref.p = sc.hover_point;
    }

    // failure known to the allocator after the detection delay
    if (sc.rotor_failure && !failure_known && t >= t_event + failure_detection_delay) {
      allocator.set_failure_mask(1u);
      if (baseline) baseline->set_failure_mask(1u);
      failure_known = true;
      yaw_free = yaw_free_allocation(allocator, &yaw_free_P);
    }

    // Yaw given up (yaw_free_allocation): every controller gets the current heading as its
    // yaw reference, so none fights a yaw error it cannot correct. The geometric SE(3) error
    // e_R and the cascade's attitude error otherwise mix the growing yaw error into roll and
    // pitch as the vehicle spins; the inversion controller's yaw command would only be dropped.
    if (yaw_free) {
      const Matrix3d R_est = state.q_WB.normalized().toRotationMatrix();
      ref.yaw = std::atan2(R_est(1, 0), R_est(0, 0));
      ref.yaw_rate = 0.0;
      ref.yaw_acceleration = 0.0;
    }

    // controller -> u_i -> rotor speeds
    RateThrustCommandD rc;
    VirtualCommandD vc;
    if (!baseline) {
      rc = inversion.update(ref, state, dt);
      vc = rate.update(rc, state.w_B);
    } else {
      vc = baseline->update(ref, state, dt, &rc);
    }
    AllocationResult<double> ar;
    if (yaw_free)
      ar = yaw_free_allocate(allocator, yaw_free_P, geometry, vc.u_i);
    else
      ar = allocator.allocate(vc.u_i);
    for (int i = 0; i < nr; ++i) n_cmd(i) = ar.n(i);

    // metrics over the measured part
    const Vector3d e_p = tr.p_W - ref.p;
    const double en = e_p.norm();
    const bool finite = finite3(tr.p_W) && finite3(tr.v_W) && finite3(est.p_W) && finite3(est.v_W) &&
                        n_cmd.allFinite();
    if (!finite) {
      m.crashed = true;
      m.crash_reason = "non-finite value";
    } else if (en > 1.0) {
      m.crashed = true;
      m.crash_reason = "position error above 1 m";
    } else if (tr.p_W.z() < 0.15 + pc.ground.ground_z) {
      m.crashed = true;
      m.crash_reason = "ground hit";
    }
    const bool in_measured = t > settle + 0.5 * dt;
    if (in_measured && finite) {
      ++count;
      sum_e2 += en * en;
      sum_e2_xyz += e_p.cwiseAbs2();
      m.max_position_error = std::max(m.max_position_error, en);
      m.max_z_error = std::max(m.max_z_error, std::abs(e_p.z()));
      const Matrix3d R = tr.q_WB.normalized().toRotationMatrix();
      const Matrix3d Rd = reference_attitude(ref.a, ref.yaw, g);
      const double ea = rotation_angle(Rd.transpose() * R);
      sum_a2 += ea * ea;
      sum_est2 += (est.p_W - tr.p_W).squaredNorm();
      for (int i = 0; i < nr; ++i)
        if (!(sc.rotor_failure && i == 0 && t >= t_event))
          m.max_rotor_saturation = std::max(m.max_rotor_saturation, n_cmd(i) / geometry.rotor(i).n_max);
      m.max_speed = std::max(m.max_speed, ref.v.norm());
      m.max_tilt = std::max(m.max_tilt, std::acos(std::max(-1.0, std::min(1.0, R(2, 2)))));
      if (m.has_event && t >= t_event) {
        m.altitude_loss = std::max(m.altitude_loss, ref.p.z() - tr.p_W.z());
        m.lateral_deviation = std::max(m.lateral_deviation, e_p.head<2>().norm());
        if (en >= 0.1) last_outside = t;
      }
    }

    if (log && (k % cfg.log_decimation == 0 || m.crashed)) {
      const Quaterniond q = tr.q_WB.normalized();
      std::fprintf(log, "%.4f,%d,%d", t, in_measured ? 1 : 0, pose_used ? 1 : 0);
      auto v3 = [&](const Vector3d& v) { std::fprintf(log, ",%.6g,%.6g,%.6g", v.x(), v.y(), v.z()); };
      auto q4 = [&](const Quaterniond& qq) { std::fprintf(log, ",%.6g,%.6g,%.6g,%.6g", qq.w(), qq.x(), qq.y(), qq.z()); };
      v3(tr.p_W), v3(tr.v_W), q4(q), v3(tr.w_B), v3(tr.a_W);
      v3(est.p_W), v3(est.v_W), q4(est.q_WB), v3(est.w_B), v3(est.a_W);
      v3(ref.p), v3(ref.v), v3(ref.a), v3(ref.j);
      std::fprintf(log, ",%.6g", ref.yaw);
      v3(rc.w_B);
      std::fprintf(log, ",%.6g,%.6g,%.6g,%.6g,%.6g", rc.thrust, vc.u_i(0), vc.u_i(1), vc.u_i(2), vc.u_i(3));
      v3(tr.wind_W);
      std::fprintf(log, ",%u", ar.saturated);
      for (int i = 0; i < nr; ++i) std::fprintf(log, ",%.5g", n_cmd(i));
      for (int i = 0; i < nr; ++i) std::fprintf(log, ",%.5g", tr.rotor_speeds[static_cast<std::size_t>(i)]);
      std::fprintf(log, "\n");
    }
    if (m.crashed) break;
  }
  if (log) std::fclose(log);

  const double nc = static_cast<double>(std::max(count, 1L));
  m.rms_position_error = std::sqrt(sum_e2 / nc);
  for (int a = 0; a < 3; ++a) m.rms_position_error_xyz[static_cast<std::size_t>(a)] = std::sqrt(sum_e2_xyz(a) / nc);
  m.rms_attitude_error = std::sqrt(sum_a2 / nc);
  m.rms_estimation_error = std::sqrt(sum_est2 / nc);
  m.duration = static_cast<double>(count) * dt;
  if (m.has_event) {
    if (m.crashed)
      m.recovery_time = -1.0;
    else
      m.recovery_time = last_outside < 0.0 ? 0.0 : (last_outside >= t_end - 2.0 * dt ? -1.0 : last_outside - t_event);
  }
  return ok_error();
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
