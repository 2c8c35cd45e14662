// flatrate — the Simbody multicopter plant (issue 5). Compiled with -UNDEBUG
// (DESIGN.md 4.6): Debian's Simbody 3.7 was built without NDEBUG.
#include "flatrate/plant/multirotor_plant.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <deque>
#include <exception>
#include <limits>
#include <random>

#include "Simbody.h"
#include "flatrate/control/low_pass.hpp"
#include "flatrate/urdf.hpp"

namespace flatrate {
namespace plant {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTimeEps = 1e-9;  // tolerance when comparing tick times [s]

// The plant's inputs live in two Simbody discrete state variables (SimTK::Vector), never
// in plain members (DESIGN.md 4.6: a plain member gives the integrators stale derivatives).
// For N rotors:
//  motor variable:  [0, N) n0, rotor speeds at the start of the tick [rad/s];
//                   [N, 2N) held commands [rad/s]; 2N: t0, start time of the tick [s].
//  environment variable: [0, N) thrust factor (1 = healthy, fault fraction otherwise);
//                   N .. N+2: air velocity in W, held over the tick [m/s].
// Writing the motor variable at a tick boundary does not change the forces at that
// instant: the exact lag n(t) = c + (n0 - c) exp(-(t - t0)/tau) is continuous and n0 is
// the speed at t0 (docs/plant.md). So it is allocated to invalidate only Stage::Report,
// and the derivatives the integrator holds for t0 stay valid (saves one full Simbody
// realization per tick); every later stage evaluation has a new time, which invalidates
// Stage::Time and above, so calcForce reads the new commands. The environment variable
// does change the forces at t0; it invalidates Stage::Dynamics, is written only when a
// value changes, and is followed by Integrator::reinitialize(Stage::Dynamics).
struct Layout {
  int n;
  int n0(int i) const { return i; }
  int cmd(int i) const { return n + i; }
  int t0() const { return 2 * n; }
  int motor_size() const { return 2 * n + 1; }
  int factor(int i) const { return i; }
  int wind(int k) const { return n + k; }
  int env_size() const { return n + 3; }
};

// First-order motor lag solved exactly for a command held since t0 (docs/plant.md):
// n(t) = c + (n0 - c) exp(-(t - t0)/tau), tau = tau_up if c >= n0 else tau_down.
inline double lagged_speed(double n0, double c, double dt, double tau_up, double tau_down) {
  const double tau = c >= n0 ? tau_up : tau_down;
  return c + (n0 - c) * std::exp(-dt / tau);
}

SimTK::Vec3 to_simtk(const Eigen::Vector3d& v) { return SimTK::Vec3(v.x(), v.y(), v.z()); }
Eigen::Vector3d to_eigen(const SimTK::Vec3& v) { return Eigen::Vector3d(v[0], v[1], v[2]); }

// Gravity and all rotor, drag, wind and ground forces in one Force::Custom (one virtual
// call per evaluation; DESIGN.md performance note). Gravity is here rather than in a
// Force::Gravity element: that element cost ~3 % of a tick (its own cache and per-body
// loop) for the single term -m g e_z at the centre of mass, which adds no moment.
class VehicleForces : public SimTK::Force::Custom::Implementation {
 public:
  struct RotorData {
    SimTK::Vec3 p_B, axis_B;
    double k_n, k_m_signed;  // k_m_signed = -spin * k_m: moment = k_m_signed * F * axis
    double tau_up, tau_down;
  };

  VehicleForces(const SimTK::GeneralForceSubsystem& forces, const SimTK::MobilizedBody& body,
                const RotorGeometryD& g, const PlantConfig& c)
      : forces_(forces), body_(body), layout_{g.num_rotors} {
    for (int i = 0; i < g.num_rotors; ++i) {
      const RotorD& r = g.rotor(i);
      RotorData d;
      d.p_B = to_simtk(r.p_B);
      d.axis_B = to_simtk(r.axis_B);
      d.k_n = r.k_n;
      d.k_m_signed = -double(r.spin) * r.k_m;  // DESIGN.md section 3, eq (15) row 3
      d.tau_up = r.tau_up;
      d.tau_down = r.tau_down;
      rotors_.push_back(d);
    }
    gravity_W_ = SimTK::Vec3(0.0, 0.0, g.mass * -c.gravity);  // what Force::Gravity applied
    rotor_drag_ = c.drag.rotor_drag;
    body_linear_ = to_simtk(c.drag.body_linear_B);
    body_quadratic_ = c.drag.body_quadratic;
    ground_ = c.ground.enabled;
    ground_z_ = c.ground.ground_z;
    k_ = c.ground.stiffness;
    d_ = c.ground.damping;
    dt_ = c.ground.friction_damping;
    mu_ = c.ground.friction_mu;
    for (const Eigen::Vector3d& p : c.ground.contact_points_B) contacts_.push_back(to_simtk(p));
    const Eigen::Matrix3d I_sim = simbody_inertia(g.inertia);
    inertia_corrected_ = !(I_sim == g.inertia);
    const Eigen::Matrix3d I_inv = g.inertia.inverse();
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) {
        I_(r, k) = g.inertia(r, k);
        I_inv_(r, k) = I_inv(r, k);
        I_sim_(r, k) = I_sim(r, k);
      }
  }

  /// The inertia Simbody is given. Simbody (built without NDEBUG) rejects inertias that
  /// violate the triangle inequality, like the RotorS FireFly's (Izz > Ixx + Iyy). Such an
  /// inertia is replaced by I + alpha 1, and calcForce applies the torque that makes the
  /// body follow the true Euler equation (docs/plant.md, "Non-physical inertia").
  static Eigen::Matrix3d simbody_inertia(const Eigen::Matrix3d& I) {
    const double xx = I(0, 0), yy = I(1, 1), zz = I(2, 2);
    double alpha = std::max({0.0, zz - xx - yy, xx - yy - zz, yy - xx - zz, 2 * std::abs(I(1, 2)) - xx,
                             2 * std::abs(I(0, 2)) - yy, 2 * std::abs(I(0, 1)) - zz});
    if (alpha <= 0.0) return I;
    alpha += 1e-3 * I.trace();
    return I + alpha * Eigen::Matrix3d::Identity();
  }

  void realizeTopology(SimTK::State& state) const override {
    index_motor_ = forces_.allocateDiscreteVariable(
        state, SimTK::Stage::Report, new SimTK::Value<SimTK::Vector>(SimTK::Vector(layout_.motor_size(), 0.0)));
    SimTK::Vector env(layout_.env_size(), 0.0);
    for (int i = 0; i < layout_.n; ++i) env[layout_.factor(i)] = 1.0;
    index_env_ = forces_.allocateDiscreteVariable(state, SimTK::Stage::Dynamics,
                                                  new SimTK::Value<SimTK::Vector>(env));
  }

  const Layout& layout() const { return layout_; }
  const RotorData& rotor(int i) const { return rotors_[static_cast<std::size_t>(i)]; }

  const SimTK::Vector& motor(const SimTK::State& s) const {
    return SimTK::Value<SimTK::Vector>::downcast(forces_.getDiscreteVariable(s, index_motor_)).get();
  }
  SimTK::Vector& upd_motor(SimTK::State& s) const {
    return SimTK::Value<SimTK::Vector>::updDowncast(forces_.updDiscreteVariable(s, index_motor_)).upd();
  }
  const SimTK::Vector& env(const SimTK::State& s) const {
    return SimTK::Value<SimTK::Vector>::downcast(forces_.getDiscreteVariable(s, index_env_)).get();
  }
  SimTK::Vector& upd_env(SimTK::State& s) const {
    return SimTK::Value<SimTK::Vector>::updDowncast(forces_.updDiscreteVariable(s, index_env_)).upd();
  }

  /// Rotor speed i at time t from the held discrete variables (v: the motor variable's
  /// elements; raw pointers because Vector::operator[] is an out-of-line call).
  double speed(const double* v, int i, double t) const {
    const RotorData& r = rotors_[static_cast<std::size_t>(i)];
    return lagged_speed(v[layout_.n0(i)], v[layout_.cmd(i)], t - v[layout_.t0()], r.tau_up, r.tau_down);
  }

  void calcForce(const SimTK::State& state, SimTK::Vector_<SimTK::SpatialVec>& body_forces,
                 SimTK::Vector_<SimTK::Vec3>&, SimTK::Vector&) const override {
    const double* v = motor(state).getContiguousScalarData();
    const double* e = env(state).getContiguousScalarData();
    const double t = state.getTime();
    const SimTK::Rotation& R_WB = body_.getBodyRotation(state);
    const SimTK::Vec3& v_W = body_.getBodyOriginVelocity(state);
    const SimTK::Vec3& w_W = body_.getBodyAngularVelocity(state);
    const SimTK::Vec3 wind_W(e[layout_.wind(0)], e[layout_.wind(1)], e[layout_.wind(2)]);
    const SimTK::Vec3 w_B = ~R_WB * w_W;
    const SimTK::Vec3 v_air_B = ~R_WB * (v_W - wind_W);  // airspeed of the CoM, body frame

    SimTK::Vec3 F_B(0), M_B(0);  // about the CoM, body frame
    for (int i = 0; i < layout_.n; ++i) {
      const RotorData& r = rotors_[static_cast<std::size_t>(i)];
      const double n = speed(v, i, t);
      const double thrust = e[layout_.factor(i)] * r.k_n * n * n;  // F = k_n n^2 (eq 15)
      SimTK::Vec3 f = thrust * r.axis_B;
      M_B += r.k_m_signed * thrust * r.axis_B;  // reaction moment -spin k_m F
      if (rotor_drag_ != 0.0) {
        // Rotor drag F = -c_d n v_perp (REFERENCES.md), v_perp: hub airspeed normal to the axis.
        const SimTK::Vec3 v_hub = v_air_B + SimTK::cross(w_B, r.p_B);
        const SimTK::Vec3 v_perp = v_hub - SimTK::dot(v_hub, r.axis_B) * r.axis_B;
        f -= rotor_drag_ * n * v_perp;
      }
      F_B += f;
      M_B += SimTK::cross(r.p_B, f);
    }
    // Body drag, linear (body axes) and quadratic.
    F_B -= SimTK::Vec3(body_linear_[0] * v_air_B[0], body_linear_[1] * v_air_B[1],
                       body_linear_[2] * v_air_B[2]);
    if (body_quadratic_ != 0.0) F_B -= body_quadratic_ * v_air_B.norm() * v_air_B;

    SimTK::Vec3 F_W = R_WB * F_B;
    SimTK::Vec3 M_W = R_WB * M_B;
    if (ground_) {
      const SimTK::Vec3& p_W = body_.getBodyOriginLocation(state);
      for (const SimTK::Vec3& c_B : contacts_) {
        const SimTK::Vec3 r_W = R_WB * c_B;
        const double pen = ground_z_ - (p_W[2] + r_W[2]);
        if (pen <= 0.0) continue;
        const SimTK::Vec3 vc = v_W + SimTK::cross(w_W, r_W);
        const double fn = std::max(0.0, k_ * pen - d_ * vc[2]);  // unilateral: never pulls
        SimTK::Vec3 ft(-dt_ * vc[0], -dt_ * vc[1], 0.0);
        const double ft_norm = ft.norm();
        if (ft_norm > mu_ * fn) ft *= (mu_ * fn) / ft_norm;  // Coulomb limit
        const SimTK::Vec3 fc(ft[0], ft[1], fn);
        F_W += fc;
        M_W += SimTK::cross(r_W, fc);
      }
    }
    if (inertia_corrected_) {
      // Simbody integrates I_sim dw + w x I_sim w = M; we want I dw + w x I w = M (eq 2's
      // rotational part with the gyroscopic term): apply M' = I_sim dw_true + w x I_sim w.
      const SimTK::Vec3 M_true_B = ~R_WB * M_W;
      const SimTK::Vec3 dw_B = I_inv_ * (M_true_B - SimTK::cross(w_B, I_ * w_B));
      M_W = R_WB * (I_sim_ * dw_B + SimTK::cross(w_B, I_sim_ * w_B));
    }
    body_forces[body_.getMobilizedBodyIndex()] += SimTK::SpatialVec(M_W, F_W + gravity_W_);
  }

  SimTK::Real calcPotentialEnergy(const SimTK::State&) const override { return 0.0; }

 private:
  const SimTK::GeneralForceSubsystem& forces_;
  SimTK::MobilizedBody body_;
  Layout layout_;
  std::vector<RotorData> rotors_;
  SimTK::Vec3 gravity_W_{0.0};  // -m g e_z [N], applied at the centre of mass
  double rotor_drag_ = 0.0;
  SimTK::Vec3 body_linear_{0.0};
  double body_quadratic_ = 0.0;
  bool ground_ = false;
  double ground_z_ = 0.0, k_ = 0.0, d_ = 0.0, dt_ = 0.0, mu_ = 0.0;
  std::vector<SimTK::Vec3> contacts_;
  bool inertia_corrected_ = false;
  SimTK::Mat33 I_, I_inv_, I_sim_;  // true inertia, its inverse, Simbody's inertia [kg m^2]
  mutable SimTK::DiscreteVariableIndex index_motor_, index_env_;
};

// First-order Gauss-Markov bias: b <- phi b + sigma_b w (ImuConfig doc).
struct BiasModel {
  double phi = 1.0, sigma = 0.0;
  void init(double q, double tau, double dt) {
    if (std::isinf(tau)) {
      phi = 1.0;
      sigma = q * std::sqrt(dt);
    } else {
      phi = std::exp(-dt / tau);
      sigma = q * std::sqrt(0.5 * tau * (1.0 - phi * phi));
    }
  }
};

bool positive_finite(double x) { return std::isfinite(x) && x > 0.0; }

}  // namespace

const char* integrator_name(IntegratorType type) {
  switch (type) {
    case IntegratorType::kRungeKuttaMerson: return "RungeKuttaMerson";
    case IntegratorType::kRungeKutta3: return "RungeKutta3";
    case IntegratorType::kRungeKutta2: return "RungeKutta2";
    case IntegratorType::kRungeKuttaFeldberg: return "RungeKuttaFeldberg";
    case IntegratorType::kExplicitEuler: return "ExplicitEuler";
    case IntegratorType::kSemiExplicitEuler: return "SemiExplicitEuler";
    case IntegratorType::kSemiExplicitEuler2: return "SemiExplicitEuler2";
    case IntegratorType::kVerlet: return "Verlet";
    case IntegratorType::kCPodes: return "CPodes";
    case IntegratorType::kHeun: return "Heun";
    case IntegratorType::kAdamsBashforth2: return "AdamsBashforth2";
  }
  return "unknown";
}

bool parse_integrator(const char* name, IntegratorType* type) {
  if (name == nullptr) return false;
  for (int i = 0; i <= static_cast<int>(kLastIntegrator); ++i) {
    const auto t = static_cast<IntegratorType>(i);
    const char* a = integrator_name(t);
    const char* b = name;
    while (*a != '\0' && std::tolower(static_cast<unsigned char>(*a)) == std::tolower(static_cast<unsigned char>(*b))) {
      ++a;
      ++b;
    }
    if (*a == '\0' && *b == '\0') {
      *type = t;
      return true;
    }
  }
  return false;
}

void WindConfig::set_dryden_low_altitude(double altitude_m, double w20_mps) {
  // MIL-F-8785C low-altitude model (MIL-HDBK-1797), formulas in feet.
  constexpr double kFt = 0.3048;
  const double h_ft = std::max(altitude_m, 1.0) / kFt;
  const double sigma_w = 0.1 * w20_mps;
  const double base = 0.177 + 0.000823 * h_ft;
  const double sigma_uv = sigma_w / std::pow(base, 0.4);
  const double l_uv = h_ft / std::pow(base, 1.2) * kFt;
  const double l_w = h_ft * kFt;
  gust_sigma_W = Eigen::Vector3d(sigma_uv, sigma_uv, sigma_w);
  gust_length_W = Eigen::Vector3d(l_uv, l_uv, l_w);
}

Error PlantConfig::validate(int num_rotors) const {
  const int type = static_cast<int>(integrator);
  if (type < 0 || type > static_cast<int>(kLastIntegrator))
    return make_error(Status::kInvalidArgument, "plant: unknown integrator %d", type);
  if (integrator == IntegratorType::kCPodes && fixed_step)
    return make_error(Status::kInvalidArgument, "plant: CPodes is error-controlled only; set fixed_step = false");
  if ((integrator == IntegratorType::kHeun || integrator == IntegratorType::kAdamsBashforth2) && !fixed_step)
    return make_error(Status::kInvalidArgument, "plant: %s is fixed-step only; set fixed_step = true",
                      integrator_name(integrator));
  if (!positive_finite(step_size))
    return make_error(Status::kInvalidArgument, "plant: step_size must be positive and finite, got %g", step_size);
  if (!positive_finite(accuracy))
    return make_error(Status::kInvalidArgument, "plant: accuracy must be positive, got %g", accuracy);
  if (!std::isfinite(gravity)) return make_error(Status::kInvalidArgument, "plant: gravity is not finite");
  if (!(std::isfinite(drag.rotor_drag) && drag.rotor_drag >= 0.0 && drag.body_linear_B.allFinite() &&
        (drag.body_linear_B.array() >= 0.0).all() && std::isfinite(drag.body_quadratic) &&
        drag.body_quadratic >= 0.0))
    return make_error(Status::kInvalidArgument, "plant: drag coefficients must be finite and >= 0");
  if (!(wind.steady_W.allFinite() && wind.step_W.allFinite() && std::isfinite(wind.step_time) &&
        wind.gust_sigma_W.allFinite() && (wind.gust_sigma_W.array() >= 0.0).all()))
    return make_error(Status::kInvalidArgument, "plant: wind velocities must be finite, gust sigmas >= 0");
  if (!(wind.gust_length_W.allFinite() && (wind.gust_length_W.array() > 0.0).all() &&
        positive_finite(wind.gust_airspeed)))
    return make_error(Status::kInvalidArgument, "plant: gust scale lengths and airspeed must be positive");
  if (ground.enabled) {
    if (!(std::isfinite(ground.ground_z) && positive_finite(ground.stiffness) && std::isfinite(ground.damping) &&
          ground.damping >= 0.0 && std::isfinite(ground.friction_damping) && ground.friction_damping >= 0.0 &&
          std::isfinite(ground.friction_mu) && ground.friction_mu >= 0.0))
      return make_error(Status::kInvalidArgument,
                        "plant: ground stiffness must be positive, damping and friction >= 0");
    for (std::size_t i = 0; i < ground.contact_points_B.size(); ++i)
      if (!ground.contact_points_B[i].allFinite())
        return make_error(Status::kInvalidArgument, "plant: ground contact point %zu is not finite", i);
  }
  for (std::size_t i = 0; i < faults.size(); ++i) {
    const RotorFault& f = faults[i];
    if (f.rotor < 0 || f.rotor >= num_rotors)
      return make_error(Status::kInvalidArgument, "plant: fault %zu names rotor %d, vehicle has %d (0-based)", i,
                        f.rotor, num_rotors);
    if (!std::isfinite(f.time) || !(f.thrust_fraction >= 0.0 && f.thrust_fraction <= 1.0))
      return make_error(Status::kInvalidArgument, "plant: fault %zu needs a finite time and a fraction in [0, 1]",
                        i);
  }
  const double tick_rate = 1.0 / step_size;
  auto rate_ok = [&](double r) { return positive_finite(r) && r <= tick_rate * (1.0 + 1e-9); };
  if (imu.enabled) {
    if (!rate_ok(imu.rate))
      return make_error(Status::kInvalidArgument, "plant: IMU rate %g Hz must be in (0, %g] (the tick rate)",
                        imu.rate, tick_rate);
    const double vals[] = {imu.gyro_noise_density, imu.gyro_bias_random_walk, imu.gyro_turn_on_bias_sigma,
                           imu.accel_noise_density, imu.accel_bias_random_walk, imu.accel_turn_on_bias_sigma};
    for (double x : vals)
      if (!(std::isfinite(x) && x >= 0.0))
        return make_error(Status::kInvalidArgument, "plant: IMU noise parameters must be finite and >= 0");
    if (!imu.vibration.valid())
      return make_error(Status::kInvalidArgument,
                        "plant: IMU vibration needs rms in [0, 1000] m/s^2, gyro_ratio >= 0 and shares in [0, 1] "
                        "summing to at most 1");
    if (!(imu.gyro_bias_correlation_time > 0.0) || !(imu.accel_bias_correlation_time > 0.0))
      return make_error(Status::kInvalidArgument, "plant: IMU bias correlation times must be > 0 (inf allowed)");
    if (!(imu.filter_hz >= 0.0 && imu.filter_hz < 0.5 * imu.rate))  // also NaN
      return make_error(Status::kInvalidArgument, "plant: IMU filter_hz %g must be in [0, %g) Hz (half the rate; 0: off)",
                        imu.filter_hz, 0.5 * imu.rate);
    if (!(imu.delay >= 0.0 && imu.delay <= 0.05))
      return make_error(Status::kInvalidArgument, "plant: IMU delay %g must be in [0, 0.05] s", imu.delay);
  }
  if (pose.enabled) {
    if (!rate_ok(pose.rate))
      return make_error(Status::kInvalidArgument, "plant: pose rate %g Hz must be in (0, %g] (the tick rate)",
                        pose.rate, tick_rate);
    if (!(std::isfinite(pose.sigma_position) && pose.sigma_position >= 0.0 && std::isfinite(pose.sigma_attitude) &&
          pose.sigma_attitude >= 0.0 && std::isfinite(pose.latency) && pose.latency >= 0.0))
      return make_error(Status::kInvalidArgument, "plant: pose sigmas and latency must be finite and >= 0");
  }
  if (rotor_speed.enabled) {
    if (!rate_ok(rotor_speed.rate))
      return make_error(Status::kInvalidArgument, "plant: rotor speed rate %g Hz must be in (0, %g]",
                        rotor_speed.rate, tick_rate);
    if (!positive_finite(rotor_speed.c_rpm) || rotor_speed.min_step < 0 ||
        rotor_speed.max_step < rotor_speed.min_step)
      return make_error(Status::kInvalidArgument, "plant: rotor speed quantization needs c_rpm > 0, 0 <= min <= max");
    if (!(rotor_speed.delay >= 0.0 && rotor_speed.delay <= 0.1))
      return make_error(Status::kInvalidArgument, "plant: rotor speed delay %g must be in [0, 0.1] s",
                        rotor_speed.delay);
  }
  return ok_error();
}

struct MultirotorPlant::Impl {
  RotorGeometryD geometry;
  PlantConfig config;
  int n = 0;

  SimTK::MultibodySystem system;
  SimTK::SimbodyMatterSubsystem matter{system};
  SimTK::GeneralForceSubsystem forces{system};
  SimTK::MobilizedBody::Free body;
  const VehicleForces* vehicle = nullptr;  // owned by the Force::Custom handle
  std::unique_ptr<SimTK::Integrator> integrator;  // null for kHeun and kAdamsBashforth2
  double fixed_step = 0.0;
  // kHeun, kAdamsBashforth2: the plant owns the state and steps it (direct_step).
  bool direct = false;
  bool multistep = false;    // kAdamsBashforth2
  bool have_previous = false;  // fp_ holds f(t-1, y-1) of the same smooth history (ab2_step)
  double previous_h = 0.0;   // the step that led from y-1 to y0 [s]
  SimTK::Vector fp_;         // f(t-1, y-1), kAdamsBashforth2
  SimTK::State direct_state;
  SimTK::Vector y0_, f0_, y1_;  // scratch, sized once: no allocation per tick
  int quat_q = -1;              // index of the free body's quaternion in q (-1: none)

  const SimTK::State& state() const { return direct ? direct_state : integrator->getState(); }
  SimTK::State& upd_state() { return direct ? direct_state : integrator->updAdvancedState(); }

  // Random streams (separate so that enabling one sensor does not change another).
  std::mt19937_64 rng_gust, rng_imu, rng_pose;
  ImuVibration vibration;  // its own stream (seed, 4)
  std::normal_distribution<double> normal{0.0, 1.0};
  Eigen::Vector3d gust_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyro_bias = Eigen::Vector3d::Zero(), accel_bias = Eigen::Vector3d::Zero();
  BiasModel gyro_bias_model, accel_bias_model;
  double next_imu = 0.0, next_pose = 0.0, next_rotor = 0.0;
  std::deque<PoseMeasurement> pose_queue;
  // The IMU's low-pass (filter_hz; its prewarped analog cutoff w [rad/s]) and the samples and
  // rotor-speed readings in their delays (ImuConfig::delay, RotorSpeedSensorConfig::delay).
  SecondOrderLowPass<double, 3> imu_lpf_f, imu_lpf_w;
  double imu_filter_w = 0.0;
  bool imu_filter_started = false;
  std::deque<ImuMeasurement> imu_queue;
  std::deque<RotorSpeedMeasurement> rotor_queue;
  std::array<double, kMaxRotors> last_cmd{};

  Eigen::Vector3d randn3(std::mt19937_64& rng) {
    const double a = normal(rng), b = normal(rng), c = normal(rng);
    return Eigen::Vector3d(a, b, c);
  }

  Error build() {
    using namespace SimTK;
    const Eigen::Matrix3d J = VehicleForces::simbody_inertia(geometry.inertia);
    const Inertia inertia(J(0, 0), J(1, 1), J(2, 2), J(0, 1), J(0, 2), J(1, 2));
    Body::Rigid rigid(MassProperties(geometry.mass, Vec3(0), inertia));  // body origin = CoM
    body = MobilizedBody::Free(matter.Ground(), Transform(), rigid, Transform());
    if (config.ground.enabled && config.ground.contact_points_B.empty()) {
      for (double sx : {1.0, -1.0})
        for (double sy : {1.0, -1.0}) config.ground.contact_points_B.emplace_back(0.12 * sx, 0.12 * sy, -0.1);
    }
    auto* impl = new VehicleForces(forces, body, geometry, config);
    vehicle = impl;
    Force::Custom(forces, impl);
    system.realizeTopology();

    if (config.integrator == IntegratorType::kHeun || config.integrator == IntegratorType::kAdamsBashforth2) {
      direct = true;
      multistep = config.integrator == IntegratorType::kAdamsBashforth2;
      fixed_step = config.step_size;
      return ok_error();
    }
    switch (config.integrator) {
      case IntegratorType::kRungeKuttaMerson: integrator.reset(new RungeKuttaMersonIntegrator(system)); break;
      case IntegratorType::kRungeKutta3: integrator.reset(new RungeKutta3Integrator(system)); break;
      case IntegratorType::kRungeKutta2: integrator.reset(new RungeKutta2Integrator(system)); break;
      case IntegratorType::kRungeKuttaFeldberg: integrator.reset(new RungeKuttaFeldbergIntegrator(system)); break;
      case IntegratorType::kExplicitEuler: integrator.reset(new ExplicitEulerIntegrator(system)); break;
      case IntegratorType::kSemiExplicitEuler:
        integrator.reset(new SemiExplicitEulerIntegrator(system, config.step_size));
        break;
      case IntegratorType::kSemiExplicitEuler2: integrator.reset(new SemiExplicitEuler2Integrator(system)); break;
      case IntegratorType::kVerlet: integrator.reset(new VerletIntegrator(system)); break;
      case IntegratorType::kCPodes: integrator.reset(new CPodesIntegrator(system)); break;
      case IntegratorType::kHeun:
      case IntegratorType::kAdamsBashforth2: break;  // handled above
    }
    // Steps must end exactly on the ticks: we write the advanced state between ticks.
    integrator->setAllowInterpolation(false);
    integrator->setAccuracy(config.accuracy);
    if (config.fixed_step) {
      integrator->setFixedStepSize(config.step_size);  // DESIGN.md 4.6
      fixed_step = config.step_size;
    } else {
      integrator->setMaximumStepSize(config.step_size);
    }
    return ok_error();
  }

  Eigen::Vector3d wind_at(double t) const {
    Eigen::Vector3d w = config.wind.steady_W + gust_W;
    if (config.wind.step_time >= 0.0 && t >= config.wind.step_time - kTimeEps) w += config.wind.step_W;
    return w;
  }

  void advance_gust(double dt) {
    for (int k = 0; k < 3; ++k) {
      const double sigma = config.wind.gust_sigma_W[k];
      if (sigma == 0.0) continue;
      // Exact discretization of dx = -(V/L) x dt + noise (stationary std sigma).
      const double a = std::exp(-config.wind.gust_airspeed * dt / config.wind.gust_length_W[k]);
      gust_W[k] = a * gust_W[k] + sigma * std::sqrt(1.0 - a * a) * normal(rng_gust);
    }
  }

  Error reset(const PlantState& s0) {
    using namespace SimTK;
    if (!(s0.p_W.allFinite() && s0.v_W.allFinite() && s0.q_WB.coeffs().allFinite() && s0.w_B.allFinite()))
      return make_error(Status::kInvalidArgument, "plant reset: state is not finite");
    if (!(s0.q_WB.norm() > 1e-9))
      return make_error(Status::kInvalidArgument, "plant reset: attitude quaternion has zero norm");
    for (int i = 0; i < n; ++i)
      if (!std::isfinite(s0.rotor_speeds[static_cast<std::size_t>(i)]))
        return make_error(Status::kInvalidArgument, "plant reset: rotor %d speed is not finite", i + 1);

    std::seed_seq seq_gust{config.seed, std::uint64_t(1)}, seq_imu{config.seed, std::uint64_t(2)},
        seq_pose{config.seed, std::uint64_t(3)};
    rng_gust.seed(seq_gust);
    rng_imu.seed(seq_imu);
    rng_pose.seed(seq_pose);
    normal.reset();
    gust_W = config.wind.gust_sigma_W.cwiseProduct(randn3(rng_gust));  // stationary start
    const bool noise = config.sensor_noise;
    gyro_bias = noise ? Eigen::Vector3d(config.imu.gyro_turn_on_bias_sigma * randn3(rng_imu)) : Eigen::Vector3d::Zero();
    accel_bias =
        noise ? Eigen::Vector3d(config.imu.accel_turn_on_bias_sigma * randn3(rng_imu)) : Eigen::Vector3d::Zero();
    const double dt_imu = 1.0 / config.imu.rate;
    gyro_bias_model.init(config.imu.gyro_bias_random_walk, config.imu.gyro_bias_correlation_time, dt_imu);
    accel_bias_model.init(config.imu.accel_bias_random_walk, config.imu.accel_bias_correlation_time, dt_imu);
    // the tones' reference speed: all rotors alike at hover, sum_i k_n,i z_i n^2 = m g
    double lift = 0.0;
    for (int i = 0; i < n; ++i) lift += geometry.rotor(i).k_n * geometry.rotor(i).axis_B.z();
    const double weight = geometry.mass * std::abs(config.gravity);
    vibration.reset(config.imu.vibration, n, config.seed, lift > 0.0 && weight > 0.0 ? std::sqrt(weight / lift) : 0.0);
    next_imu = next_pose = next_rotor = config.step_size;  // first samples at the first tick
    pose_queue.clear();
    imu_queue.clear();
    rotor_queue.clear();
    imu_filter_started = false;
    // prewarped: the bilinear transform puts the analog cutoff w at the digital filter_hz
    imu_filter_w = config.imu.filter_hz > 0.0 ? 2.0 * config.imu.rate * std::tan(kPi * config.imu.filter_hz / config.imu.rate)
                                              : 0.0;

    State state = system.getDefaultState();
    const Eigen::Quaterniond q = s0.q_WB.normalized();
    const Rotation R_WB(Quaternion(q.w(), q.x(), q.y(), q.z()));
    body.setQToFitTransform(state, Transform(R_WB, to_simtk(s0.p_W)));
    body.setUToFitVelocity(state, SpatialVec(R_WB * to_simtk(s0.w_B), to_simtk(s0.v_W)));
    const Layout& L = vehicle->layout();
    Vector& v = vehicle->upd_motor(state);
    Vector& e = vehicle->upd_env(state);
    for (int i = 0; i < n; ++i) {
      const RotorD& r = geometry.rotor(i);
      const double speed = std::min(std::max(s0.rotor_speeds[static_cast<std::size_t>(i)], r.n_min), r.n_max);
      v[L.n0(i)] = speed;
      v[L.cmd(i)] = speed;
      e[L.factor(i)] = 1.0;
      last_cmd[static_cast<std::size_t>(i)] = speed;
    }
    v[L.t0()] = 0.0;
    const Eigen::Vector3d w = wind_at(0.0);
    for (int k = 0; k < 3; ++k) e[L.wind(k)] = w[k];
    if (direct) {
      direct_state = state;
      system.realize(direct_state, Stage::Acceleration);
      const int ny = direct_state.getNY();
      y0_.resize(ny);
      f0_.resize(ny);
      y1_.resize(ny);
      fp_.resize(ny);
      have_previous = false;
      // Free mobilizer, quaternion mode: q = (q0 q1 q2 q3, p_x p_y p_z) (4 + 3 coordinates).
      quat_q = body.getNumQ(direct_state) == 7 ? int(body.getFirstQIndex(direct_state)) : -1;
    } else {
      integrator->initialize(state);
    }
    return ok_error();
  }

  /// One step of h of the plant's own fixed-step schemes on Simbody's state derivatives
  /// (y = (q, u), f = State::getYDot() after realize(Stage::Acceleration)):
  ///  - Heun (explicit trapezoid): y1 = y0 + h/2 (f(t0, y0) + f(t0 + h, y0 + h f(t0, y0)));
  ///  - Adams-Bashforth 2 (kAdamsBashforth2 once started): y1 = y0 + h (3/2 f0 - 1/2 f-1),
  ///    with f-1 = f(t0 - h, y-1) kept from the previous step; a Heun step instead when there
  ///    is no such f-1 of the same smooth history (`restart`: wind or faults changed at t0, so
  ///    f jumped there; the first step after a reset; a changed h).
  /// Then the quaternion is normalized (what Simbody's integrators do by projection).
  /// f(t0, y0) is the previous step's end-of-tick realization (the command write invalidates
  /// only Stage::Report), so a step costs one realization here (Heun; none for AB2) plus the
  /// one truth() asks for at the end. Returns false if the state became non-finite.
  bool direct_step(double h, bool restart) {
    using namespace SimTK;
    State& s = direct_state;
    system.realize(s, Stage::Acceleration);  // no-op unless wind/faults changed
    const int ny = s.getNY();
    const double t0 = s.getTime();
    // Element access through raw pointers: Vector::operator[] is an out-of-line call here.
    double* y0 = y0_.updContiguousScalarData();
    double* f0 = f0_.updContiguousScalarData();
    double* y1 = y1_.updContiguousScalarData();
    double* fp = multistep ? fp_.updContiguousScalarData() : nullptr;
    {
      const double* y = s.getY().getContiguousScalarData();
      const double* f = s.getYDot().getContiguousScalarData();
      for (int i = 0; i < ny; ++i) {
        y0[i] = y[i];
        f0[i] = f[i];
      }
    }
    const bool adams_bashforth = multistep && have_previous && !restart && h == previous_h;
    s.setTime(t0 + h);
    if (adams_bashforth) {
      for (int i = 0; i < ny; ++i) y1[i] = y0[i] + h * (1.5 * f0[i] - 0.5 * fp[i]);
    } else {
      {
        double* y = s.updY().updContiguousScalarData();
        for (int i = 0; i < ny; ++i) y[i] = y0[i] + h * f0[i];
      }
      system.realize(s, Stage::Acceleration);
      const double* f1 = s.getYDot().getContiguousScalarData();
      for (int i = 0; i < ny; ++i) y1[i] = y0[i] + 0.5 * h * (f0[i] + f1[i]);
    }
    if (multistep) {
      for (int i = 0; i < ny; ++i) fp[i] = f0[i];
      have_previous = true;
      previous_h = h;
    }
    bool finite = true;
    for (int i = 0; i < ny; ++i) finite = finite && std::isfinite(y1[i]);
    if (quat_q >= 0 && finite) {
      double norm2 = 0.0;
      for (int k = 0; k < 4; ++k) norm2 += y1[quat_q + k] * y1[quat_q + k];
      const double inv = 1.0 / std::sqrt(norm2);
      for (int k = 0; k < 4; ++k) y1[quat_q + k] *= inv;
    }
    {
      double* y = s.updY().updContiguousScalarData();
      for (int i = 0; i < ny; ++i) y[i] = y1[i];
    }
    return finite;
  }

  GroundTruth truth() const {
    using namespace SimTK;
    const State& s = state();
    system.realize(s, Stage::Acceleration);  // no-op when already done
    GroundTruth g;
    g.t = s.getTime();
    const Rotation& R_WB = body.getBodyRotation(s);
    g.p_W = to_eigen(body.getBodyOriginLocation(s));
    g.v_W = to_eigen(body.getBodyOriginVelocity(s));
    const Quaternion q = R_WB.convertRotationToQuaternion();
    g.q_WB = Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
    g.w_B = to_eigen(~R_WB * body.getBodyAngularVelocity(s));
    g.a_W = to_eigen(body.getBodyOriginAcceleration(s));
    // d/dt(R w_B) = R dw_B + R (w_B x w_B) = R dw_B: the body-frame derivative is R^T b_W.
    g.dw_B = to_eigen(~R_WB * body.getBodyAngularAcceleration(s));
    const double* v = vehicle->motor(s).getContiguousScalarData();
    for (int i = 0; i < n; ++i) g.rotor_speeds[static_cast<std::size_t>(i)] = vehicle->speed(v, i, g.t);
    const Layout& L = vehicle->layout();
    const double* e = vehicle->env(s).getContiguousScalarData();
    g.wind_W = Eigen::Vector3d(e[L.wind(0)], e[L.wind(1)], e[L.wind(2)]);
    g.gyro_bias = gyro_bias;
    g.accel_bias = accel_bias;
    return g;
  }

  void sample_sensors(StepOutput* out) {
    const GroundTruth& g = out->truth;
    const double t = g.t;
    const bool noise = config.sensor_noise;
    if (config.imu.enabled && t >= next_imu - kTimeEps) {
      next_imu += 1.0 / config.imu.rate;
      const double rate = config.imu.rate;
      if (noise) {
        gyro_bias = gyro_bias_model.phi * gyro_bias + gyro_bias_model.sigma * randn3(rng_imu);
        accel_bias = accel_bias_model.phi * accel_bias + accel_bias_model.sigma * randn3(rng_imu);
      }
      const Eigen::Matrix3d R_WB = g.q_WB.toRotationMatrix();
      // Specific force: what an accelerometer measures, a - g, in body axes.
      const Eigen::Vector3d f_B = R_WB.transpose() * (g.a_W + Eigen::Vector3d(0, 0, config.gravity));
      out->has_imu = true;
      out->imu.t = t;
      out->imu.w_B = g.w_B;
      out->imu.f_B = f_B;
      if (noise) {
        // sigma_d = density * sqrt(rate) (REFERENCES.md).
        out->imu.w_B += gyro_bias + config.imu.gyro_noise_density * std::sqrt(rate) * randn3(rng_imu);
        out->imu.f_B += accel_bias + config.imu.accel_noise_density * std::sqrt(rate) * randn3(rng_imu);
      }
      if (config.imu.vibration.rms > 0.0) {  // rotor vibration at the true rotor speeds
        Eigen::Vector3d df, dw;
        vibration.sample(g.rotor_speeds, 1.0 / rate, &df, &dw);
        out->imu.f_B += df;
        out->imu.w_B += dw;
      }
      if (imu_filter_w > 0.0) {  // the IMU's own low-pass, on everything it measures
        if (!imu_filter_started) {
          imu_lpf_f.reset(out->imu.f_B);
          imu_lpf_w.reset(out->imu.w_B);
          imu_filter_started = true;
        } else {
          const double zeta = 0.70710678118654752;  // Butterworth
          imu_lpf_f.step(out->imu.f_B, imu_filter_w, zeta, 1.0 / rate);
          imu_lpf_w.step(out->imu.w_B, imu_filter_w, zeta, 1.0 / rate);
        }
        out->imu.f_B = imu_lpf_f.y;
        out->imu.w_B = imu_lpf_w.y;
      }
      out->imu = delayed(&imu_queue, out->imu, config.imu.delay * rate, t);
      out->truth.gyro_bias = gyro_bias;
      out->truth.accel_bias = accel_bias;
    }
    if (config.pose.enabled) {
      if (t >= next_pose - kTimeEps) {
        next_pose += 1.0 / config.pose.rate;
        PoseMeasurement m;
        m.t_sample = t;
        m.p_W = g.p_W;
        m.q_WB = g.q_WB;
        if (noise) {
          m.p_W += config.pose.sigma_position * randn3(rng_pose);
          const Eigen::Vector3d dtheta = config.pose.sigma_attitude * randn3(rng_pose);
          const double angle = dtheta.norm();
          if (angle > 0.0) m.q_WB = g.q_WB * Eigen::Quaterniond(Eigen::AngleAxisd(angle, dtheta / angle));
        }
        m.t_delivered = t + config.pose.latency;  // overwritten with the actual tick below
        pose_queue.push_back(m);
      }
      if (!pose_queue.empty() && pose_queue.front().t_delivered <= t + kTimeEps) {
        out->has_pose = true;
        out->pose = pose_queue.front();
        out->pose.t_delivered = t;
        pose_queue.pop_front();
      }
    }
    if (config.rotor_speed.enabled && t >= next_rotor - kTimeEps) {
      next_rotor += 1.0 / config.rotor_speed.rate;
      const double step = config.rotor_speed.c_rpm * 2.0 * kPi / 60.0;  // eq (19)
      out->has_rotor_speeds = true;
      out->rotor_speeds.t = t;
      out->rotor_speeds.num_rotors = n;
      for (int i = 0; i < n; ++i) {
        const auto k = static_cast<std::size_t>(i);
        long s = std::lround(g.rotor_speeds[k] / step);
        s = std::min<long>(std::max<long>(s, config.rotor_speed.min_step), config.rotor_speed.max_step);
        out->rotor_speeds.steps[k] = static_cast<int>(s);
        out->rotor_speeds.speeds[k] = double(s) * step;
      }
      out->rotor_speeds = delayed(&rotor_queue, out->rotor_speeds, config.rotor_speed.delay * config.rotor_speed.rate, t);
    }
  }

  // A reading through a delay of `samples` (rounded to whole samples): the one measured that many
  // samples ago, stamped t (the receiver's time); until the delay has filled, the first one.
  template <class Reading>
  static Reading delayed(std::deque<Reading>* queue, const Reading& now, double samples, double t) {
    const auto d = static_cast<std::size_t>(std::lround(samples));
    if (d == 0) return now;
    queue->push_back(now);
    Reading r = queue->front();
    if (queue->size() > d) queue->pop_front();
    r.t = t;
    return r;
  }

  StepOutput step(const double* commands, int num, double dt) {
    StepOutput out;
    if (commands == nullptr || num != n) {
      out.status = Status::kInvalidArgument;
      out.message.set("plant step: expected %d rotor commands, got %d%s", n, num,
                      commands == nullptr ? " (null pointer)" : "");
      out.truth = truth();
      return out;
    }
    if (!positive_finite(dt)) {
      out.status = Status::kInvalidArgument;
      out.message.set("plant step: time step must be positive and finite, got %g", dt);
      out.truth = truth();
      return out;
    }
    if (!direct && config.fixed_step && dt != fixed_step) {
      integrator->setFixedStepSize(dt);
      fixed_step = dt;
    }
    using namespace SimTK;
    const double t_now = state().getTime();
    // Held commands: non-finite values are replaced (NaN: previous command, +-inf: the
    // limit) and reported; finite values are clamped to [n_min, n_max].
    std::array<double, kMaxRotors> cmd{};
    int first_bad = -1;
    for (int i = 0; i < n; ++i) {
      const auto k = static_cast<std::size_t>(i);
      const RotorD& r = geometry.rotor(i);
      double c = commands[i];
      if (!std::isfinite(c)) {
        out.nonfinite_mask |= 1u << i;
        if (first_bad < 0) first_bad = i;
        c = std::isnan(c) ? last_cmd[k] : (c > 0 ? r.n_max : r.n_min);
      } else if (c < r.n_min || c > r.n_max) {
        out.saturated_mask |= 1u << i;
        c = std::min(std::max(c, r.n_min), r.n_max);
      }
      cmd[k] = c;
      last_cmd[k] = c;
    }
    if (first_bad >= 0) {
      out.status = Status::kLimited;
      out.message.set("plant step: rotor %d command is not finite (%g); replaced by %g rad/s (mask 0x%x)",
                      first_bad + 1, commands[first_bad], cmd[static_cast<std::size_t>(first_bad)],
                      static_cast<unsigned>(out.nonfinite_mask));
    }
    std::array<double, kMaxRotors> factor;
    factor.fill(1.0);
    for (const RotorFault& f : config.faults) {
      if (t_now < f.time - kTimeEps) continue;
      const auto k = static_cast<std::size_t>(f.rotor);
      if (f.stop) {
        cmd[k] = 0.0;
      } else {
        factor[k] = std::min(factor[k], f.thrust_fraction);
      }
    }
    advance_gust(dt);
    const Eigen::Vector3d wind = wind_at(t_now);

    State& s = upd_state();
    const Layout& L = vehicle->layout();
    {
      const double* old = vehicle->motor(s).getContiguousScalarData();
      std::array<double, kMaxRotors> n_now{};
      for (int i = 0; i < n; ++i) n_now[static_cast<std::size_t>(i)] = vehicle->speed(old, i, t_now);
      double* v = vehicle->upd_motor(s).updContiguousScalarData();  // invalidates Stage::Report only (see Layout)
      for (int i = 0; i < n; ++i) {
        const auto k = static_cast<std::size_t>(i);
        v[L.n0(i)] = n_now[k];
        v[L.cmd(i)] = cmd[k];
      }
      v[L.t0()] = t_now;
    }
    bool env_changed = false;
    {
      const double* e = vehicle->env(s).getContiguousScalarData();
      for (int i = 0; i < n; ++i) env_changed |= e[L.factor(i)] != factor[static_cast<std::size_t>(i)];
      for (int k = 0; k < 3; ++k) env_changed |= e[L.wind(k)] != wind[k];
    }
    if (env_changed) {
      double* e = vehicle->upd_env(s).updContiguousScalarData();
      for (int i = 0; i < n; ++i) e[L.factor(i)] = factor[static_cast<std::size_t>(i)];
      for (int k = 0; k < 3; ++k) e[L.wind(k)] = wind[k];
      if (!direct) integrator->reinitialize(Stage::Dynamics, false);
    }
    const double t_end = t_now + dt;
    if (direct) {
      if (!direct_step(dt, env_changed)) {
        out.status = Status::kInternalError;
        out.message.set("plant step: state became non-finite at t = %g (%s)", t_end, integrator_name(config.integrator));
      }
      out.truth = truth();
      if (out.status != Status::kInternalError) sample_sensors(&out);
      return out;
    }
    for (;;) {
      const Integrator::SuccessfulStepStatus st = integrator->stepTo(t_end);
      if (integrator->getTime() >= t_end - 1e-12) break;
      if (st == Integrator::EndOfSimulation || st == Integrator::InvalidSuccessfulStepStatus) {
        out.status = Status::kInternalError;
        out.message.set("plant step: Simbody integrator stopped at t = %g (%s)", integrator->getTime(),
                        integrator->getTerminationReasonString(integrator->getTerminationReason()).c_str());
        out.truth = truth();
        return out;
      }
    }
    out.truth = truth();
    sample_sensors(&out);
    return out;
  }
};

MultirotorPlant::MultirotorPlant(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
MultirotorPlant::~MultirotorPlant() = default;

Error MultirotorPlant::create(const RotorGeometryD& geometry, const PlantConfig& config,
                              std::unique_ptr<MultirotorPlant>* out) {
  if (out == nullptr) return make_error(Status::kInvalidArgument, "plant create: null output pointer");
  out->reset();
  Error e = validate(geometry);
  if (!e.ok()) return e;
  if (geometry.num_rotors > 32)
    return make_error(Status::kInvalidArgument, "plant create: at most 32 rotors (status masks)");
  e = config.validate(geometry.num_rotors);
  if (!e.ok()) return e;
  try {
    auto impl = std::make_unique<Impl>();
    impl->geometry = geometry;
    impl->config = config;
    impl->n = geometry.num_rotors;
    e = impl->build();
    if (!e.ok()) return e;
    PlantState s0;
    for (int i = 0; i < impl->n; ++i) s0.rotor_speeds[static_cast<std::size_t>(i)] = geometry.rotor(i).n_min;
    e = impl->reset(s0);
    if (!e.ok()) return e;
    out->reset(new MultirotorPlant(std::move(impl)));
    return ok_error();
  } catch (const std::exception& ex) {
    return make_error(Status::kInternalError, "plant create: Simbody threw: %s", ex.what());
  }
}

Error MultirotorPlant::reset(const PlantState& state) {
  try {
    return impl_->reset(state);
  } catch (const std::exception& ex) {
    return make_error(Status::kInternalError, "plant reset: Simbody threw: %s", ex.what());
  }
}

StepOutput MultirotorPlant::step(const double* commands, int num, double dt) {
  try {
    return impl_->step(commands, num, dt);
  } catch (const std::exception& ex) {
    StepOutput out;
    out.status = Status::kInternalError;
    out.message.set("plant step: Simbody threw: %s", ex.what());
    return out;
  }
}

StepOutput MultirotorPlant::step(const double* commands, int num) {
  return step(commands, num, impl_->config.step_size);
}

StepOutput MultirotorPlant::step(const Eigen::VectorXd& commands) {
  return step(commands.data(), static_cast<int>(commands.size()), impl_->config.step_size);
}

GroundTruth MultirotorPlant::truth() const { return impl_->truth(); }
double MultirotorPlant::time() const { return impl_->state().getTime(); }
int MultirotorPlant::num_rotors() const { return impl_->n; }
const RotorGeometryD& MultirotorPlant::geometry() const { return impl_->geometry; }
const PlantConfig& MultirotorPlant::config() const { return impl_->config; }

PlantState MultirotorPlant::state_on_ground(const Eigen::Vector2d& xy) const {
  const PlantConfig& c = impl_->config;
  PlantState s;
  double z_min = 0.0;
  int count = 0;
  for (const Eigen::Vector3d& p : c.ground.contact_points_B) {
    if (count == 0 || p.z() < z_min - 1e-12) {
      z_min = p.z();
      count = 1;
    } else if (std::abs(p.z() - z_min) <= 1e-12) {
      ++count;
    }
  }
  const double sag = count > 0 ? impl_->geometry.mass * c.gravity / (c.ground.stiffness * count) : 0.0;
  s.p_W = Eigen::Vector3d(xy.x(), xy.y(), c.ground.ground_z - z_min - sag);
  for (int i = 0; i < impl_->n; ++i) s.rotor_speeds[static_cast<std::size_t>(i)] = impl_->geometry.rotor(i).n_min;
  return s;
}

Error from_urdf(const std::string& path, const PlantConfig& config, std::unique_ptr<MultirotorPlant>* out) {
  RotorGeometryD geometry;
  Error e = load_urdf_geometry(path, &geometry);
  if (!e.ok()) return e;
  return MultirotorPlant::create(geometry, config, out);
}

}  // namespace plant
}  // namespace flatrate
