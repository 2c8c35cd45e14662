// Plant real-time factor (issue 5): the FireFly at 1 kHz, per integrator,
//  - plant alone (hover commands, sensors off),
//  - closed loop: plant + sensors + a controller on ground truth flying an aggressive
//    figure-eight path (|a| up to ~9 m/s^2, ~45 deg of tilt),
// with each integrator's position error after 10 s against a tight-tolerance reference
// (RungeKuttaMerson, error control 1e-12, landing on every tick; same held commands).
//
// Counters: RTF = simulated seconds per wall-clock second; err_mm = |p - p_ref| at
// t = 10 s [mm]; max_err_mm = largest |p - p_ref| over the 10 s.
//
// The controller is a simple geometric tracking controller written here (the library's
// PositionController was not committed when this was written): a_des = a_ref + K_p e_p +
// K_d e_v, thrust direction from a_des + g e_z, SO(3) attitude error with PD to angular
// acceleration, omega x I omega compensation, rotor speeds from the pseudo-inverse of the
// 4 x 6 map of eq (15) built from the geometry.
#include <benchmark/benchmark.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <memory>
#include <vector>

#include "flatrate/plant/multirotor_plant.hpp"

namespace fp = flatrate::plant;
using Eigen::Vector3d;

namespace {

constexpr double kG = 9.81;
constexpr double kDt = 1e-3;
constexpr int kFlightTicks = 10000;  // 10 s

struct Reference {
  Vector3d p, v, a;
};

// Aggressive path: a Lissajous figure in x-y (1.5 m at 1.5 rad/s, 1 m at 3 rad/s: up to
// 9 m/s^2 lateral, ~45 deg tilt, 3.5 m/s) with vertical motion (0.4 m at 1.5 rad/s); starts from rest through a smooth 1 s ramp of the phase rate.
Reference reference(double t) {
  // phase s(t) with s' ramping 0 -> 1 over [0, 1] s (smoothstep), then s' = 1.
  double s, ds, dds;
  if (t < 1.0) {
    s = t * t * t - 0.5 * t * t * t * t;  // integral of 3t^2 - 2t^3
    ds = 3 * t * t - 2 * t * t * t;
    dds = 6 * t - 6 * t * t;
  } else {
    s = 0.5 + (t - 1.0);
    ds = 1.0;
    dds = 0.0;
  }
  const double w1 = 1.5, w2 = 3.0, w3 = 1.5;
  Reference r;
  r.p = Vector3d(1.5 * std::sin(w1 * s), 1.0 * std::sin(w2 * s), 1.5 + 0.4 * std::sin(w3 * s));
  const Vector3d dp(1.5 * w1 * std::cos(w1 * s), 1.0 * w2 * std::cos(w2 * s), 0.4 * w3 * std::cos(w3 * s));
  const Vector3d ddp(-1.5 * w1 * w1 * std::sin(w1 * s), -1.0 * w2 * w2 * std::sin(w2 * s),
                     -0.4 * w3 * w3 * std::sin(w3 * s));
  r.v = dp * ds;
  r.a = ddp * ds * ds + dp * dds;
  return r;
}

class Controller {
 public:
  explicit Controller(const flatrate::RotorGeometryD& g) : g_(g) {
    Eigen::MatrixXd A(4, g.num_rotors);
    for (int i = 0; i < g.num_rotors; ++i) {
      const auto& r = g.rotor(i);
      const Vector3d f = r.k_n * r.axis_B;
      const Vector3d m = r.p_B.cross(f) - double(r.spin) * r.k_m * f;
      A.col(i) << f.z(), m;
    }
    A_pinv_ = A.completeOrthogonalDecomposition().pseudoInverse();
    cmd_.resize(g.num_rotors);
  }

  const Eigen::VectorXd& update(const fp::GroundTruth& x, const Reference& ref) {
    const Eigen::Matrix3d R = x.q_WB.toRotationMatrix();
    const Vector3d a_des = ref.a + 16.0 * (ref.p - x.p_W) + 8.0 * (ref.v - x.v_W);
    const Vector3d f_W = g_.mass * (a_des + Vector3d(0, 0, kG));
    const Vector3d z_des = f_W.normalized();
    const Vector3d x_c(1, 0, 0);  // yaw 0
    const Vector3d y_des = z_des.cross(x_c).normalized();
    Eigen::Matrix3d R_des;
    R_des.col(0) = y_des.cross(z_des);
    R_des.col(1) = y_des;
    R_des.col(2) = z_des;
    const Eigen::Matrix3d E = 0.5 * (R_des.transpose() * R - R.transpose() * R_des);
    const Vector3d e_R(E(2, 1), E(0, 2), E(1, 0));
    // Roll/pitch: omega_n = 12 rad/s; yaw much softer (the FireFly's yaw authority is small).
    const Vector3d dw = -Vector3d(144.0, 144.0, 16.0).cwiseProduct(e_R) - Vector3d(24.0, 24.0, 8.0).cwiseProduct(x.w_B);
    const Vector3d M = g_.inertia * dw + x.w_B.cross(g_.inertia * x.w_B);
    Eigen::Vector4d wrench;
    wrench << f_W.dot(R.col(2)), M;
    const Eigen::VectorXd n2 = A_pinv_ * wrench;
    for (int i = 0; i < g_.num_rotors; ++i) cmd_[i] = std::sqrt(std::max(n2[i], 0.0));
    return cmd_;
  }

 private:
  flatrate::RotorGeometryD g_;
  Eigen::MatrixXd A_pinv_;
  Eigen::VectorXd cmd_;
};

struct Variant {
  fp::IntegratorType type;
  bool fixed;
  double accuracy;
  const char* label;
};

const Variant kVariants[] = {
    {fp::IntegratorType::kRungeKuttaMerson, true, 1e-6, "RKMerson_fixed"},
    {fp::IntegratorType::kRungeKutta3, true, 1e-6, "RK3_fixed"},
    {fp::IntegratorType::kRungeKutta2, true, 1e-6, "RK2_fixed"},
    {fp::IntegratorType::kRungeKuttaFeldberg, true, 1e-6, "RKFeldberg_fixed"},
    {fp::IntegratorType::kExplicitEuler, true, 1e-6, "ExplicitEuler_fixed"},
    {fp::IntegratorType::kSemiExplicitEuler, true, 1e-6, "SemiExplicitEuler_fixed"},
    {fp::IntegratorType::kSemiExplicitEuler2, true, 1e-6, "SemiExplicitEuler2_fixed"},
    {fp::IntegratorType::kVerlet, true, 1e-6, "Verlet_fixed"},
    {fp::IntegratorType::kRungeKuttaMerson, false, 1e-6, "RKMerson_acc1e-6"},
    {fp::IntegratorType::kCPodes, false, 1e-6, "CPodes_acc1e-6"},
    {fp::IntegratorType::kHeun, true, 1e-6, "Heun_fixed"},
    {fp::IntegratorType::kAdamsBashforth2, true, 1e-6, "AdamsBashforth2_fixed"},
};

fp::PlantConfig config_for(const Variant& v, bool sensors) {
  fp::PlantConfig c;
  c.integrator = v.type;
  c.fixed_step = v.fixed;
  c.accuracy = v.accuracy;
  c.step_size = kDt;
  c.imu.enabled = c.pose.enabled = c.rotor_speed.enabled = sensors;
  return c;
}

std::unique_ptr<fp::MultirotorPlant> make(const fp::PlantConfig& c) {
  std::unique_ptr<fp::MultirotorPlant> p;
  const flatrate::Error e = fp::MultirotorPlant::create(flatrate::make_firefly<double>(), c, &p);
  if (!e.ok()) std::fprintf(stderr, "plant create failed: %s\n", e.message.c_str());
  return p;
}

fp::PlantState start_state(const flatrate::RotorGeometryD& g) {
  fp::PlantState s;
  s.p_W = reference(0.0).p;
  const double n = std::sqrt(g.mass * kG / (g.num_rotors * g.rotor(0).k_n));
  for (int i = 0; i < g.num_rotors; ++i) s.rotor_speeds[static_cast<std::size_t>(i)] = n;
  return s;
}

// Fly the 10 s closed loop; fills the position trace (one entry per tick).
void fly(fp::MultirotorPlant* plant, std::vector<Vector3d>* trace) {
  Controller ctrl(plant->geometry());
  plant->reset(start_state(plant->geometry()));
  fp::GroundTruth x = plant->truth();
  trace->clear();
  for (int k = 0; k < kFlightTicks; ++k) {
    const Eigen::VectorXd& cmd = ctrl.update(x, reference(x.t));
    x = plant->step(cmd).truth;
    trace->push_back(x.p_W);
  }
}

const std::vector<Vector3d>& reference_trace() {
  static std::vector<Vector3d> trace;
  if (trace.empty()) {
    const Variant ref{fp::IntegratorType::kRungeKuttaMerson, false, 1e-12, "reference"};
    auto plant = make(config_for(ref, false));
    fly(plant.get(), &trace);
  }
  return trace;
}

void BM_PlantAlone(benchmark::State& state, Variant v) {
  auto plant = make(config_for(v, false));
  const fp::PlantState s0 = start_state(plant->geometry());
  plant->reset(s0);
  Eigen::VectorXd cmd(6);
  for (int i = 0; i < 6; ++i) cmd[i] = s0.rotor_speeds[static_cast<std::size_t>(i)];
  cmd[0] += 5.0;  // a small, constant imbalance: the body turns, nothing is trivial
  int ticks = 0;
  for (auto _ : state) {
    const fp::StepOutput out = plant->step(cmd);
    benchmark::DoNotOptimize(out.truth.p_W);
    if (++ticks == kFlightTicks) {
      state.PauseTiming();
      plant->reset(s0);
      ticks = 0;
      state.ResumeTiming();
    }
  }
  state.counters["RTF"] = benchmark::Counter(double(state.iterations()) * kDt, benchmark::Counter::kIsRate);
}

void BM_ClosedLoop(benchmark::State& state, Variant v) {
  // Accuracy first (untimed): 10 s flight against the reference.
  std::vector<Vector3d> trace;
  {
    auto plant = make(config_for(v, true));
    fly(plant.get(), &trace);
  }
  const std::vector<Vector3d>& ref = reference_trace();
  double max_err = 0.0;
  for (std::size_t k = 0; k < trace.size(); ++k) max_err = std::max(max_err, (trace[k] - ref[k]).norm());
  const double final_err = (trace.back() - ref.back()).norm();

  auto plant = make(config_for(v, true));
  Controller ctrl(plant->geometry());
  const fp::PlantState s0 = start_state(plant->geometry());
  plant->reset(s0);
  fp::GroundTruth x = plant->truth();
  int ticks = 0;
  for (auto _ : state) {
    const fp::StepOutput out = plant->step(ctrl.update(x, reference(x.t)));
    x = out.truth;
    benchmark::DoNotOptimize(out.imu.f_B);
    if (++ticks == kFlightTicks) {
      state.PauseTiming();
      plant->reset(s0);
      x = plant->truth();
      ticks = 0;
      state.ResumeTiming();
    }
  }
  state.counters["RTF"] = benchmark::Counter(double(state.iterations()) * kDt, benchmark::Counter::kIsRate);
  state.counters["err_mm"] = final_err * 1e3;
  state.counters["max_err_mm"] = max_err * 1e3;
}

int register_all() {
  for (const Variant& v : kVariants) {
    benchmark::RegisterBenchmark((std::string("PlantAlone/") + v.label).c_str(), BM_PlantAlone, v)
        ->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark((std::string("ClosedLoop/") + v.label).c_str(), BM_ClosedLoop, v)
        ->Unit(benchmark::kMicrosecond);
  }
  return 0;
}
const int registered = register_all();

}  // namespace

BENCHMARK_MAIN();
