// Tests of flatrate::plant::MultirotorPlant (issue 5): closed forms, the analytic
// Newton-Euler model from the same geometry, motor lag, sensors, determinism, bad input.
#include "flatrate/plant/multirotor_plant.hpp"

#include "flatrate/urdf.hpp"

#include <gtest/gtest.h>

#include "flatrate/plant/imu_vibration.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>
#include <random>
#include <vector>

namespace fp = flatrate::plant;
using flatrate::RotorGeometryD;
using flatrate::Status;
using Eigen::Vector3d;

namespace {

constexpr double kG = 9.81;

int test_cases(int fallback) {
  const char* env = std::getenv("FLATRATE_TEST_CASES");
  if (env == nullptr) return fallback;
  const int n = std::atoi(env);
  return n > 0 ? n : fallback;
}

// No noise, no wind, no drag, no ground: the plant as a pure rigid body.
fp::PlantConfig ideal_config() {
  fp::PlantConfig c;
  c.sensor_noise = false;
  return c;
}

std::unique_ptr<fp::MultirotorPlant> make_plant(const RotorGeometryD& g, const fp::PlantConfig& c) {
  std::unique_ptr<fp::MultirotorPlant> p;
  const flatrate::Error e = fp::MultirotorPlant::create(g, c, &p);
  EXPECT_TRUE(e.ok()) << e.message.c_str();
  return p;
}

// Hover speeds solved from the geometry: rows of the 4 x n map from n^2 to
// [F_z; M_x; M_y; M_z] (eq 15 generalised), minimum-norm solution for [m g; 0; 0; 0].
std::vector<double> hover_speeds(const RotorGeometryD& g) {
  Eigen::MatrixXd A(4, g.num_rotors);
  for (int i = 0; i < g.num_rotors; ++i) {
    const auto& r = g.rotor(i);
    const Vector3d f = r.k_n * r.axis_B;
    const Vector3d m = r.p_B.cross(f) - double(r.spin) * r.k_m * f;
    A.col(i) << f.z(), m;
  }
  Eigen::Vector4d w(g.mass * kG, 0, 0, 0);
  const Eigen::VectorXd n2 = A.completeOrthogonalDecomposition().solve(w);
  std::vector<double> n(static_cast<std::size_t>(g.num_rotors));
  for (int i = 0; i < g.num_rotors; ++i) n[static_cast<std::size_t>(i)] = std::sqrt(n2[i]);
  return n;
}

struct Accel {
  Vector3d a_W, dw_B;
};

// Analytic Newton-Euler from the geometry (eq 2, 15, 16 generalised, with omega x I omega;
// DESIGN.md 4.6), optionally with rotor drag c_d and steady wind.
Accel newton_euler(const RotorGeometryD& g, const fp::PlantState& s, const double* factor = nullptr,
                   double c_d = 0.0, const Vector3d& wind_W = Vector3d::Zero()) {
  const Eigen::Matrix3d R = s.q_WB.normalized().toRotationMatrix();
  const Vector3d v_air_B = R.transpose() * (s.v_W - wind_W);
  Vector3d F = Vector3d::Zero(), M = Vector3d::Zero();
  for (int i = 0; i < g.num_rotors; ++i) {
    const auto& r = g.rotor(i);
    const double n = s.rotor_speeds[static_cast<std::size_t>(i)];
    const double thrust = (factor ? factor[i] : 1.0) * r.k_n * n * n;
    Vector3d f = thrust * r.axis_B;
    const Vector3d v_hub = v_air_B + s.w_B.cross(r.p_B);
    f -= c_d * n * (v_hub - v_hub.dot(r.axis_B) * r.axis_B);
    F += f;
    M += r.p_B.cross(f) - double(r.spin) * r.k_m * thrust * r.axis_B;
  }
  Accel a;
  a.a_W = R * F / g.mass - Vector3d(0, 0, kG);
  a.dw_B = g.inertia.ldlt().solve(M - s.w_B.cross(g.inertia * s.w_B));
  return a;
}

// A random, asymmetric vehicle: tilted axes, off-diagonal inertia, mixed spins.
RotorGeometryD random_geometry(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  RotorGeometryD g;
  g.mass = 1.0 + 0.5 * (u(rng) + 1.0);
  Eigen::Matrix3d B = Eigen::Matrix3d::Random() * 0.01;
  g.inertia = B * B.transpose() + Eigen::Vector3d(0.04, 0.05, 0.08).asDiagonal().toDenseMatrix();
  const int n = 4 + static_cast<int>((u(rng) + 1.0) * 2.0);
  for (int i = 0; i < n; ++i) {
    flatrate::RotorD r;
    r.p_B = Vector3d(0.25 * u(rng), 0.25 * u(rng), 0.05 * u(rng));
    r.axis_B = Vector3d(0.2 * u(rng), 0.2 * u(rng), 1.0).normalized();
    r.spin = (i % 2 == 0) ? 1 : -1;
    r.k_n = 8e-6 * (1.0 + 0.2 * u(rng));
    r.k_m = 0.016 * (1.0 + 0.2 * u(rng));
    r.n_min = 50.0;
    r.n_max = 900.0;
    r.tau_up = 0.0125;
    r.tau_down = 0.025;
    g.add_rotor(r);
  }
  return g;
}

fp::PlantState hover_state(const RotorGeometryD& g, const Vector3d& p_W = Vector3d(0, 0, 1)) {
  fp::PlantState s;
  s.p_W = p_W;
  const std::vector<double> n = hover_speeds(g);
  for (int i = 0; i < g.num_rotors; ++i) s.rotor_speeds[static_cast<std::size_t>(i)] = n[static_cast<std::size_t>(i)];
  return s;
}

double sample_std(const std::vector<double>& x, double* mean_out) {
  double m = 0;
  for (double v : x) m += v;
  m /= double(x.size());
  double s2 = 0;
  for (double v : x) s2 += (v - m) * (v - m);
  if (mean_out) *mean_out = m;
  return std::sqrt(s2 / double(x.size() - 1));
}

}  // namespace

// Free fall with rotors at rest, the body spinning: p(t) = p0 + v0 t - g t^2/2 e_z.
TEST(MultirotorPlant, FreeFallMatchesClosedForm) {
  const RotorGeometryD g = flatrate::make_firefly<double>();
  auto plant = make_plant(g, ideal_config());
  fp::PlantState s;
  s.p_W = Vector3d(1, 2, 50);
  s.v_W = Vector3d(1.0, -2.0, 3.0);
  s.w_B = Vector3d(0.3, -0.2, 0.5);
  ASSERT_TRUE(plant->reset(s).ok());
  const std::vector<double> cmd(6, 0.0);
  fp::StepOutput out;
  for (int k = 0; k < 2000; ++k) out = plant->step(cmd.data(), 6);
  ASSERT_EQ(out.status, Status::kOk);
  const double t = out.truth.t;
  EXPECT_NEAR(t, 2.0, 1e-12);
  const Vector3d p = s.p_W + s.v_W * t - 0.5 * kG * t * t * Vector3d::UnitZ();
  const Vector3d v = s.v_W - kG * t * Vector3d::UnitZ();
  EXPECT_LT((out.truth.p_W - p).norm(), 1e-9);
  EXPECT_LT((out.truth.v_W - v).norm(), 1e-9);
  EXPECT_LT((out.truth.a_W + kG * Vector3d::UnitZ()).norm(), 1e-12);
  // The IMU in free fall measures zero specific force.
  ASSERT_TRUE(out.has_imu);
  EXPECT_LT(out.imu.f_B.norm(), 1e-12);
}

// Hover at the hover speeds solved from the geometry holds position to 1e-6 m over 10 s.
TEST(MultirotorPlant, HoverHoldsPosition) {
  const RotorGeometryD g = flatrate::make_firefly<double>();
  auto plant = make_plant(g, ideal_config());
  const fp::PlantState s = hover_state(g);
  ASSERT_TRUE(plant->reset(s).ok());
  double worst = 0.0;
  for (int k = 0; k < 10000; ++k) {
    const fp::StepOutput out = plant->step(s.rotor_speeds.data(), g.num_rotors);
    ASSERT_EQ(out.status, Status::kOk);
    worst = std::max(worst, (out.truth.p_W - s.p_W).norm());
  }
  EXPECT_NEAR(plant->time(), 10.0, 1e-9);
  EXPECT_LT(worst, 1e-6);
  EXPECT_LT(plant->truth().w_B.norm(), 1e-9);
}

// The plant's accelerations equal the analytic Newton-Euler model (incl. omega x I omega)
// from the same geometry, for random states and rotor speeds, to 1e-9.
TEST(MultirotorPlant, AccelerationsMatchNewtonEuler) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int cases = test_cases(40);
  double worst_a = 0, worst_dw = 0;
  for (int c = 0; c < cases; ++c) {
    const RotorGeometryD g = (c % 2 == 0) ? flatrate::make_firefly<double>() : random_geometry(rng);
    const bool drag = (c % 4) >= 2;
    fp::PlantConfig cfg = ideal_config();
    const Vector3d wind = drag ? Vector3d(3 * u(rng), 3 * u(rng), u(rng)) : Vector3d::Zero();
    if (drag) {
      cfg.drag.rotor_drag = 8.06428e-5;
      cfg.wind.steady_W = wind;
    }
    auto plant = make_plant(g, cfg);
    fp::PlantState s;
    s.p_W = Vector3d(u(rng), u(rng), 5 + u(rng));
    s.v_W = 3.0 * Vector3d(u(rng), u(rng), u(rng));
    s.q_WB = Eigen::Quaterniond(Eigen::Vector4d::Random()).normalized();
    s.w_B = 4.0 * Vector3d(u(rng), u(rng), u(rng));
    for (int i = 0; i < g.num_rotors; ++i) {
      const auto& r = g.rotor(i);
      s.rotor_speeds[static_cast<std::size_t>(i)] = r.n_min + 0.5 * (u(rng) + 1.0) * (r.n_max - r.n_min);
    }
    ASSERT_TRUE(plant->reset(s).ok());
    const fp::GroundTruth t = plant->truth();
    const Accel a = newton_euler(g, s, nullptr, cfg.drag.rotor_drag, wind);
    worst_a = std::max(worst_a, (t.a_W - a.a_W).norm());
    worst_dw = std::max(worst_dw, (t.dw_B - a.dw_B).norm());
    EXPECT_LT((t.a_W - a.a_W).norm(), 1e-9) << "case " << c;
    EXPECT_LT((t.dw_B - a.dw_B).norm(), 1e-9) << "case " << c;
  }
  char buf[96];
  std::snprintf(buf, sizeof(buf), "%.3e %.3e", worst_a, worst_dw);
  RecordProperty("worst_errors_a_W_dw_B", buf);
}

// First-order lag with separate up/down constants: n(t) = c + (n0 - c) exp(-t/tau).
TEST(MultirotorPlant, MotorLagStepResponse) {
  RotorGeometryD g = flatrate::make_firefly<double>();
  for (int i = 0; i < g.num_rotors; ++i) {
    g.rotor(i).tau_up = 0.0125;
    g.rotor(i).tau_down = 0.025;
  }
  fp::PlantConfig cfg = ideal_config();
  auto plant = make_plant(g, cfg);
  const fp::PlantState s = hover_state(g, Vector3d(0, 0, 100));
  ASSERT_TRUE(plant->reset(s).ok());
  const double n0 = s.rotor_speeds[0];
  std::vector<double> cmd(6);
  // Rotors 0, 2, 4 step up by 100 rad/s, 1, 3, 5 down by 100 rad/s.
  for (int i = 0; i < 6; ++i) cmd[static_cast<std::size_t>(i)] = n0 + (i % 2 == 0 ? 100.0 : -100.0);
  for (int k = 1; k <= 50; ++k) {
    const fp::StepOutput out = plant->step(cmd.data(), 6);
    const double t = 1e-3 * k;
    for (int i = 0; i < 6; ++i) {
      const double tau = i % 2 == 0 ? 0.0125 : 0.025;
      const double c = cmd[static_cast<std::size_t>(i)];
      const double expect = c + (n0 - c) * std::exp(-t / tau);
      ASSERT_NEAR(out.truth.rotor_speeds[static_cast<std::size_t>(i)], expect, 1e-9) << "k " << k << " rotor " << i;
    }
    if (k == 25) {  // one tau_down, two tau_up: 63.2 % and 86.5 % of the step
      EXPECT_NEAR(out.truth.rotor_speeds[1] - n0, -100.0 * (1 - std::exp(-1.0)), 1e-9);
      EXPECT_NEAR(out.truth.rotor_speeds[0] - n0, 100.0 * (1 - std::exp(-2.0)), 1e-9);
    }
  }
  // Commands beyond the limits are clamped and flagged.
  std::vector<double> high(6, 5000.0);
  const fp::StepOutput out = plant->step(high.data(), 6);
  EXPECT_EQ(out.status, Status::kOk);
  EXPECT_EQ(out.saturated_mask, 0x3fu);
  for (int k = 0; k < 1000; ++k) plant->step(high.data(), 6);
  EXPECT_NEAR(plant->truth().rotor_speeds[0], g.rotor(0).n_max, 1e-6);
}

// IMU and pose noise statistics, rates and latency; rotor speed quantization (eq 19).
TEST(MultirotorPlant, SensorStatistics) {
  const RotorGeometryD g = flatrate::make_firefly<double>();
  fp::PlantConfig cfg;
  cfg.pose.latency = 0.05;
  cfg.imu.gyro_bias_correlation_time = std::numeric_limits<double>::infinity();
  cfg.seed = 42;
  auto plant = make_plant(g, cfg);
  const fp::PlantState s = hover_state(g);
  ASSERT_TRUE(plant->reset(s).ok());
  std::vector<fp::GroundTruth> history;
  std::vector<double> gyro_err, accel_err, pos_err, att_err, bias_step;
  int imu_count = 0, pose_count = 0, rotor_count = 0;
  Vector3d last_bias = Vector3d::Zero();
  bool have_bias = false;
  const double step_rad = 50.75 * 2 * M_PI / 60.0;
  const int ticks = 10000;
  for (int k = 0; k < ticks; ++k) {
    const fp::StepOutput out = plant->step(s.rotor_speeds.data(), 6);
    ASSERT_EQ(out.status, Status::kOk);
    history.push_back(out.truth);
    if (out.has_imu) {
      ++imu_count;
      const Eigen::Matrix3d R = out.truth.q_WB.toRotationMatrix();
      const Vector3d f_true = R.transpose() * (out.truth.a_W + Vector3d(0, 0, kG));
      const Vector3d eg = out.imu.w_B - out.truth.w_B - out.truth.gyro_bias;
      const Vector3d ea = out.imu.f_B - f_true - out.truth.accel_bias;
      for (int j = 0; j < 3; ++j) {
        gyro_err.push_back(eg[j]);
        accel_err.push_back(ea[j]);
        if (have_bias) bias_step.push_back(out.truth.gyro_bias[j] - last_bias[j]);
      }
      last_bias = out.truth.gyro_bias;
      have_bias = true;
    }
    if (out.has_pose) {
      ++pose_count;
      EXPECT_NEAR(out.pose.t_delivered - out.pose.t_sample, 0.05, 1e-9);
      EXPECT_NEAR(out.pose.t_delivered, out.truth.t, 1e-12);
      // The sample is the truth at t_sample plus noise.
      const int idx = static_cast<int>(std::lround(out.pose.t_sample / 1e-3)) - 1;
      ASSERT_GE(idx, 0);
      const fp::GroundTruth& then = history[static_cast<std::size_t>(idx)];
      const Vector3d dp = out.pose.p_W - then.p_W;
      const Eigen::AngleAxisd dq(then.q_WB.conjugate() * out.pose.q_WB);
      const Vector3d dth = dq.angle() * dq.axis();
      for (int j = 0; j < 3; ++j) {
        pos_err.push_back(dp[j]);
        att_err.push_back(dth[j]);
      }
    }
    if (out.has_rotor_speeds) {
      ++rotor_count;
      for (int i = 0; i < 6; ++i) {
        const double truth = out.truth.rotor_speeds[static_cast<std::size_t>(i)];
        EXPECT_LE(std::abs(out.rotor_speeds.speeds[static_cast<std::size_t>(i)] - truth), 0.5 * step_rad + 1e-9);
        EXPECT_EQ(out.rotor_speeds.steps[static_cast<std::size_t>(i)], std::lround(truth / step_rad));
      }
    }
  }
  // Rates: IMU and rotor readings at every 1 kHz tick; 20 Hz pose, the first 0.05 s late.
  EXPECT_EQ(imu_count, ticks);
  EXPECT_EQ(rotor_count, ticks);
  EXPECT_EQ(pose_count, 200 - 1);
  double mean = 0;
  const double sg = 3.39e-4 * std::sqrt(1000.0), sa = 4.0e-3 * std::sqrt(1000.0);
  // Standard error of a std estimate from N samples: sigma / sqrt(2N); 5 such errors allowed.
  double sd = sample_std(gyro_err, &mean);
  EXPECT_NEAR(sd, sg, 5 * sg / std::sqrt(2.0 * double(gyro_err.size())));
  EXPECT_NEAR(mean, 0.0, 5 * sg / std::sqrt(double(gyro_err.size())));
  sd = sample_std(accel_err, &mean);
  EXPECT_NEAR(sd, sa, 5 * sa / std::sqrt(2.0 * double(accel_err.size())));
  EXPECT_NEAR(mean, 0.0, 5 * sa / std::sqrt(double(accel_err.size())));
  const double sb = 3.88e-5 * std::sqrt(1e-3);  // random walk increment per sample
  sd = sample_std(bias_step, &mean);
  EXPECT_NEAR(sd, sb, 5 * sb / std::sqrt(2.0 * double(bias_step.size())));
  sd = sample_std(pos_err, &mean);
  EXPECT_NEAR(sd, 0.01, 5 * 0.01 / std::sqrt(2.0 * double(pos_err.size())));
  EXPECT_NEAR(mean, 0.0, 5 * 0.01 / std::sqrt(double(pos_err.size())));
  sd = sample_std(att_err, &mean);
  EXPECT_NEAR(sd, 0.01, 5 * 0.01 / std::sqrt(2.0 * double(att_err.size())));
}

// Same seed: identical run; different seed: a different one (gusts and all sensors on).
TEST(MultirotorPlant, SeedReproducibility) {
  const RotorGeometryD g = flatrate::make_firefly<double>();
  fp::PlantConfig cfg;
  cfg.drag.rotor_drag = 8.06428e-5;
  cfg.wind.steady_W = Vector3d(2, 0, 0);
  cfg.wind.set_dryden_low_altitude(2.0, 3.0);
  cfg.seed = 5;
  auto run = [&](std::uint64_t seed) {
    fp::PlantConfig c = cfg;
    c.seed = seed;
    auto plant = make_plant(g, c);
    const fp::PlantState s = hover_state(g);
    EXPECT_TRUE(plant->reset(s).ok());
    std::vector<double> trace;
    for (int k = 0; k < 500; ++k) {
      const fp::StepOutput out = plant->step(s.rotor_speeds.data(), 6);
      for (int j = 0; j < 3; ++j) {
        trace.push_back(out.truth.p_W[j]);
        trace.push_back(out.imu.f_B[j]);
        trace.push_back(out.imu.w_B[j]);
        if (out.has_pose) trace.push_back(out.pose.p_W[j]);
      }
    }
    return trace;
  };
  const std::vector<double> a = run(5), b = run(5), c = run(6);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_TRUE(a == b);  // bitwise identical
  ASSERT_EQ(a.size(), c.size());
  EXPECT_FALSE(a == c);
  // A reset replays the run from the start.
  auto plant = make_plant(g, cfg);
  const fp::PlantState s = hover_state(g);
  plant->reset(s);
  const Vector3d first = plant->step(s.rotor_speeds.data(), 6).imu.f_B;
  plant->reset(s);
  EXPECT_EQ(plant->step(s.rotor_speeds.data(), 6).imu.f_B, first);
}

// Rotor vibration on the IMU (issue 27 part 4): at hover (all rotors at one speed) the
// added accelerometer signal has the requested RMS per axis, the gyroscope's gyro_ratio of
// it; the fundamental sits at the rotors' rotation frequency n / 2π (its share of the
// variance, from the projection on sin/cos at that frequency); the vibration's own stream
// leaves the other sensors' noise untouched; it is seeded.
TEST(MultirotorPlant, ImuVibrationAtTheRotorFrequency) {
  const RotorGeometryD g = flatrate::make_firefly<double>();
  fp::PlantConfig cfg = ideal_config();
  cfg.imu.vibration.rms = 6.0;
  const fp::PlantState s = hover_state(g);
  const double n = s.rotor_speeds[0];
  auto run = [&](const fp::PlantConfig& c, std::vector<Vector3d>* acc, std::vector<Vector3d>* gyro,
                 std::vector<Vector3d>* pose) {
    auto plant = make_plant(g, c);
    ASSERT_TRUE(plant->reset(s).ok());
    for (int k = 0; k < 4000; ++k) {
      const fp::StepOutput out = plant->step(s.rotor_speeds.data(), 6);
      if (out.has_imu) {
        const Vector3d f_true = out.truth.q_WB.conjugate() * (out.truth.a_W + Vector3d(0, 0, kG));
        acc->push_back(out.imu.f_B - f_true - out.truth.accel_bias);
        gyro->push_back(out.imu.w_B - out.truth.w_B - out.truth.gyro_bias);
      }
      if (out.has_pose) pose->push_back(out.pose.p_W - out.truth.p_W);
    }
  };
  std::vector<Vector3d> acc, gyro, pose;
  run(cfg, &acc, &gyro, &pose);
  ASSERT_EQ(acc.size(), 4000u);
  for (int j = 0; j < 3; ++j) {
    double sa = 0, sg = 0, c1 = 0, s1 = 0;
    for (std::size_t k = 0; k < acc.size(); ++k) {
      sa += acc[k][j] * acc[k][j];
      sg += gyro[k][j] * gyro[k][j];
      const double t = 1e-3 * double(k + 1);
      c1 += acc[k][j] * std::cos(n * t);
      s1 += acc[k][j] * std::sin(n * t);
    }
    const double N = double(acc.size());
    EXPECT_NEAR(std::sqrt(sa / N), 6.0, 0.3) << j;
    EXPECT_NEAR(std::sqrt(sg / N), 0.06, 0.003) << j;
    // amplitude of the fundamental: 2 |Σ x e^{-j n t}| / N; its variance share a²/2 / σ² = 0.5
    const double a1 = 2.0 * std::hypot(c1, s1) / N;
    EXPECT_NEAR(a1 * a1 / 2.0 / 36.0, 0.5, 0.05) << j;
  }
  // with sensor noise on, the pose noise is the same with and without vibration
  fp::PlantConfig noisy;
  noisy.seed = 9;
  fp::PlantConfig noisy_vib = noisy;
  noisy_vib.imu.vibration.rms = 3.0;
  std::vector<Vector3d> a0, g0, p0, a1v, g1, p1;
  run(noisy, &a0, &g0, &p0);
  run(noisy_vib, &a1v, &g1, &p1);
  ASSERT_EQ(p0.size(), p1.size());
  ASSERT_FALSE(p0.empty());
  for (std::size_t k = 0; k < p0.size(); ++k) EXPECT_EQ(p0[k], p1[k]) << k;
  EXPECT_NE(a0[100], a1v[100]);
  // seeded: the same again
  std::vector<Vector3d> a2, g2, p2;
  run(noisy_vib, &a2, &g2, &p2);
  EXPECT_TRUE(a2 == a1v);
  // bad configurations are refused
  fp::PlantConfig bad = ideal_config();
  bad.imu.vibration.rms = -1.0;
  EXPECT_FALSE(bad.validate(6).ok());
  bad.imu.vibration.rms = 1.0;
  bad.imu.vibration.broadband_share = 0.9;
  EXPECT_FALSE(bad.validate(6).ok());
}

// A rotor's vibration tones scale with the square of its speed (an imbalance's force m e n^2):
// all rotors at the reference speed give the configured RMS, at half of it a quarter, stopped
// nothing (a failed rotor's tones once froze into a constant accelerometer error); one rotor
// stopped takes its share out. Tones only (no broadband floor), 6 rotors, 1 kHz.
TEST(MultirotorPlant, ImuVibrationScalesWithTheRotorSpeedSquared) {
  fp::VibrationConfig c;
  c.rms = 2.0;
  c.broadband_share = 0.0;
  const double n_ref = 540.0;
  auto rms = [&](double n_all, int stopped) {
    fp::ImuVibration v;
    v.reset(c, 6, 7, n_ref);
    std::array<double, flatrate::kMaxRotors> speeds{};
    for (int i = 0; i < 6; ++i) speeds[i] = i == stopped ? 0.0 : n_all;
    double s = 0.0;
    const int N = 20000;
    for (int k = 0; k < N; ++k) {
      Vector3d f, w;
      v.sample(speeds, 1e-3, &f, &w);
      s += f.x() * f.x();
    }
    return std::sqrt(s / N);
  };
  EXPECT_NEAR(rms(n_ref, -1), 2.0, 0.1);
  EXPECT_NEAR(rms(0.5 * n_ref, -1), 0.5, 0.025);
  EXPECT_EQ(rms(0.0, -1), 0.0);
  // five of six rotors: the coherent sum of the rest, between 4/6 and 5/6 of the RMS here
  // (phases within +-60 deg of each other)
  const double five = rms(n_ref, 2);
  EXPECT_GT(five, 0.55 * 2.0);
  EXPECT_LT(five, 0.95 * 2.0);
}

// Realistic sensing (issue 26 part 3): the IMU's own low-pass passes the rotor tone at the
// magnitude of the digital Butterworth, 1 / sqrt(1 + (tan(pi f / fs) / tan(pi fc / fs))^4) (the
// bilinear transform, prewarped at fc), on the accelerometer and the gyroscope alike; its
// transport delay and the rotor-speed readings' delay deliver, stamped now, exactly the samples
// of `delay` earlier; bad values are refused.
TEST(MultirotorPlant, ImuFilterAndSensorDelays) {
  const RotorGeometryD g = flatrate::make_firefly<double>();
  const fp::PlantState s = hover_state(g);
  const double f_tone = s.rotor_speeds[0] / (2.0 * M_PI);  // about 86 Hz
  fp::PlantConfig tone = ideal_config();
  tone.imu.vibration.rms = 3.0;
  tone.imu.vibration.second_harmonic_share = 0.0;  // the fundamental alone: one tone
  tone.imu.vibration.broadband_share = 0.0;
  auto vibration_rms = [&](const fp::PlantConfig& c, Vector3d* acc_rms, Vector3d* gyro_rms) {
    auto plant = make_plant(g, c);
    ASSERT_TRUE(plant->reset(s).ok());
    Vector3d sa = Vector3d::Zero(), sg = Vector3d::Zero();
    int count = 0;
    for (int k = 0; k < 4000; ++k) {
      const fp::StepOutput out = plant->step(s.rotor_speeds.data(), 6);
      ASSERT_TRUE(out.has_imu);
      if (k < 200) continue;  // the filter's start
      const Vector3d f_true = out.truth.q_WB.conjugate() * (out.truth.a_W + Vector3d(0, 0, kG));
      sa += (out.imu.f_B - f_true).cwiseAbs2();
      sg += (out.imu.w_B - out.truth.w_B).cwiseAbs2();
      ++count;
    }
    *acc_rms = (sa / count).cwiseSqrt();
    *gyro_rms = (sg / count).cwiseSqrt();
  };
  Vector3d a0, g0;
  vibration_rms(tone, &a0, &g0);
  for (double fc : {98.0, 188.0, 42.0}) {
    fp::PlantConfig filtered = tone;
    filtered.imu.filter_hz = fc;
    Vector3d a1, g1;
    vibration_rms(filtered, &a1, &g1);
    const double r = std::tan(M_PI * f_tone / 1000.0) / std::tan(M_PI * fc / 1000.0);
    const double gain = 1.0 / std::sqrt(1.0 + r * r * r * r);
    for (int j = 0; j < 3; ++j) {
      EXPECT_NEAR(a1(j) / a0(j), gain, 0.01) << "fc " << fc << " axis " << j;
      EXPECT_NEAR(g1(j) / g0(j), gain, 0.01) << "fc " << fc << " axis " << j;
    }
  }

  // delays: with sensor noise, and the rotors stepped so the readings move
  fp::PlantConfig plain;
  plain.seed = 4;
  fp::PlantConfig delayed = plain;
  delayed.imu.delay = 0.003;
  delayed.rotor_speed.delay = 0.012;
  auto record = [&](const fp::PlantConfig& c, std::vector<fp::ImuMeasurement>* imu,
                    std::vector<fp::RotorSpeedMeasurement>* rotor) {
    auto plant = make_plant(g, c);
    ASSERT_TRUE(plant->reset(s).ok());
    std::array<double, 6> cmd;
    for (int k = 0; k < 300; ++k) {
      for (int i = 0; i < 6; ++i) cmd[static_cast<std::size_t>(i)] = s.rotor_speeds[0] + (k >= 100 ? 60.0 : 0.0);
      const fp::StepOutput out = plant->step(cmd.data(), 6);
      ASSERT_TRUE(out.has_imu && out.has_rotor_speeds);
      imu->push_back(out.imu);
      rotor->push_back(out.rotor_speeds);
    }
  };
  std::vector<fp::ImuMeasurement> i0, i1;
  std::vector<fp::RotorSpeedMeasurement> r0, r1;
  record(plain, &i0, &r0);
  record(delayed, &i1, &r1);
  for (std::size_t k = 20; k < i0.size(); ++k) {
    EXPECT_EQ(i1[k].t, i0[k].t) << k;  // stamped when delivered
    EXPECT_EQ(i1[k].f_B, i0[k - 3].f_B) << k;
    EXPECT_EQ(i1[k].w_B, i0[k - 3].w_B) << k;
    EXPECT_EQ(r1[k].t, r0[k].t) << k;
    EXPECT_EQ(r1[k].steps, r0[k - 12].steps) << k;
  }
  EXPECT_NE(r0[150].steps, r0[100].steps);  // the readings moved: the check can fail
  for (std::size_t k = 0; k < 3; ++k) EXPECT_EQ(i1[k].f_B, i0[0].f_B) << k;  // until the delay fills: the first

  fp::PlantConfig bad = ideal_config();
  bad.imu.filter_hz = 500.0;  // not below half the rate
  EXPECT_FALSE(bad.validate(6).ok());
  bad.imu.filter_hz = std::nan("");
  EXPECT_FALSE(bad.validate(6).ok());
  bad = ideal_config();
  bad.imu.delay = 0.06;
  EXPECT_FALSE(bad.validate(6).ok());
  bad = ideal_config();
  bad.rotor_speed.delay = -0.001;
  EXPECT_FALSE(bad.validate(6).ok());
}

// Gusts: stationary std and the wind step.
TEST(MultirotorPlant, WindGustsAndStep) {
  const RotorGeometryD g = flatrate::make_firefly<double>();
  fp::PlantConfig cfg = ideal_config();
  cfg.wind.steady_W = Vector3d(1, 0, 0);
  cfg.wind.gust_sigma_W = Vector3d(0.5, 0.5, 0.2);
  cfg.wind.gust_length_W = Vector3d(1, 1, 1);  // correlation time L / V = 0.1 s
  cfg.wind.gust_airspeed = 10.0;
  cfg.wind.step_time = 5.0;
  cfg.wind.step_W = Vector3d(0, 3, 0);
  auto plant = make_plant(g, cfg);
  fp::PlantState s = hover_state(g, Vector3d(0, 0, 1000));
  ASSERT_TRUE(plant->reset(s).ok());
  std::vector<double> wx, wy_before, wy_after;
  for (int k = 0; k < 10000; ++k) {
    const fp::StepOutput out = plant->step(s.rotor_speeds.data(), 6);
    wx.push_back(out.truth.wind_W.x());
    (out.truth.t <= 5.0 + 1e-9 ? wy_before : wy_after).push_back(out.truth.wind_W.y());
  }
  double mean = 0;
  const double sd = sample_std(wx, &mean);
  // About 100 correlation times: the std estimate is good to ~15 %.
  EXPECT_NEAR(sd, 0.5, 0.15);
  EXPECT_NEAR(mean, 1.0, 0.25);
  double m_before = 0, m_after = 0;
  sample_std(wy_before, &m_before);
  sample_std(wy_after, &m_after);
  EXPECT_NEAR(m_after - m_before, 3.0, 0.5);
}

// Faults: a thrust loss scales that rotor's thrust from the fault time on; a stop
// spins the rotor down with tau_down.
TEST(MultirotorPlant, RotorFaults) {
  const RotorGeometryD g = flatrate::make_firefly<double>();
  fp::PlantConfig cfg = ideal_config();
  fp::RotorFault loss;
  loss.rotor = 1;
  loss.time = 0.1;
  loss.thrust_fraction = 0.5;
  fp::RotorFault stop;
  stop.rotor = 3;
  stop.time = 0.2;
  stop.stop = true;
  cfg.faults = {loss, stop};
  auto plant = make_plant(g, cfg);
  const fp::PlantState s = hover_state(g);
  ASSERT_TRUE(plant->reset(s).ok());
  double factor[6] = {1, 1, 1, 1, 1, 1};
  for (int k = 1; k <= 300; ++k) {
    const fp::StepOutput out = plant->step(s.rotor_speeds.data(), 6);
    const double t_start = (k - 1) * 1e-3;
    factor[1] = t_start >= 0.1 - 1e-9 ? 0.5 : 1.0;
    fp::PlantState now;
    now.p_W = out.truth.p_W;
    now.v_W = out.truth.v_W;
    now.q_WB = out.truth.q_WB;
    now.w_B = out.truth.w_B;
    now.rotor_speeds = out.truth.rotor_speeds;
    const Accel a = newton_euler(g, now, factor);
    ASSERT_LT((out.truth.a_W - a.a_W).norm(), 1e-9) << "k " << k;
    ASSERT_LT((out.truth.dw_B - a.dw_B).norm(), 1e-9) << "k " << k;
    if (t_start >= 0.2 - 1e-9) {
      const double t = out.truth.t - 0.2;
      EXPECT_NEAR(out.truth.rotor_speeds[3], s.rotor_speeds[3] * std::exp(-t / g.rotor(3).tau_down), 1e-9);
    }
  }
  EXPECT_GT(plant->truth().w_B.norm(), 0.1);  // the vehicle rolls away
}

// Ground contact: resting stays put, a drop comes to rest, hover+ speeds lift off.
TEST(MultirotorPlant, GroundContact) {
  const RotorGeometryD g = flatrate::make_firefly<double>();
  fp::PlantConfig cfg = ideal_config();
  cfg.ground.enabled = true;
  auto plant = make_plant(g, cfg);
  fp::PlantState s = plant->state_on_ground();
  ASSERT_TRUE(plant->reset(s).ok());
  const std::vector<double> idle(6, 0.0);
  for (int k = 0; k < 2000; ++k) plant->step(idle.data(), 6);
  EXPECT_LT((plant->truth().p_W - s.p_W).norm(), 1e-6);
  // Drop from 0.3 m with some tilt and sideways speed: settles on the ground.
  fp::PlantState drop = s;
  drop.p_W.z() += 0.3;
  drop.v_W = Vector3d(0.5, 0, 0);
  drop.q_WB = Eigen::Quaterniond(Eigen::AngleAxisd(0.1, Vector3d::UnitX()));
  ASSERT_TRUE(plant->reset(drop).ok());
  double lowest = 1e9;
  for (int k = 0; k < 3000; ++k) lowest = std::min(lowest, plant->step(idle.data(), 6).truth.p_W.z());
  const fp::GroundTruth rest = plant->truth();
  EXPECT_NEAR(rest.p_W.z(), s.p_W.z(), 1e-4);
  EXPECT_LT(rest.v_W.norm(), 1e-3);
  EXPECT_GT(lowest, s.p_W.z() - 0.03);  // the springs do not let it sink through
  // Take off with 5 % above hover speed.
  ASSERT_TRUE(plant->reset(s).ok());
  std::vector<double> up = hover_speeds(g);
  for (double& n : up) n *= 1.05;
  for (int k = 0; k < 2000; ++k) plant->step(up.data(), 6);
  EXPECT_GT(plant->truth().p_W.z(), s.p_W.z() + 0.3);
}

// Non-finite commands are replaced and reported; the state stays finite.
TEST(MultirotorPlant, NonFiniteCommandsAreClampedAndReported) {
  const RotorGeometryD g = flatrate::make_firefly<double>();
  auto plant = make_plant(g, ideal_config());
  const fp::PlantState s = hover_state(g);
  ASSERT_TRUE(plant->reset(s).ok());
  std::array<double, 6> cmd;
  for (int i = 0; i < 6; ++i) cmd[static_cast<std::size_t>(i)] = s.rotor_speeds[static_cast<std::size_t>(i)];
  cmd[2] = std::nan("");
  cmd[4] = std::numeric_limits<double>::infinity();
  cmd[5] = -std::numeric_limits<double>::infinity();
  const fp::StepOutput out = plant->step(cmd.data(), 6);
  EXPECT_EQ(out.status, Status::kLimited);
  EXPECT_EQ(out.nonfinite_mask, (1u << 2) | (1u << 4) | (1u << 5));
  EXPECT_NE(std::string(out.message.c_str()).find("rotor 3"), std::string::npos) << out.message.c_str();
  EXPECT_TRUE(out.truth.p_W.allFinite());
  // NaN holds the previous command: rotor 3 keeps its hover speed exactly.
  EXPECT_NEAR(out.truth.rotor_speeds[2], s.rotor_speeds[2], 1e-12);
  EXPECT_GT(out.truth.rotor_speeds[4], s.rotor_speeds[4]);  // +inf -> n_max
  EXPECT_LT(out.truth.rotor_speeds[5], s.rotor_speeds[5]);  // -inf -> n_min
  const fp::StepOutput ok = plant->step(s.rotor_speeds.data(), 6);
  EXPECT_EQ(ok.status, Status::kOk);
  EXPECT_EQ(ok.nonfinite_mask, 0u);
}

// Bad calls and bad configurations come back as statuses, and nothing advances.
TEST(MultirotorPlant, BadInputIsRejected) {
  const RotorGeometryD g = flatrate::make_firefly<double>();
  auto plant = make_plant(g, ideal_config());
  const fp::PlantState s = hover_state(g);
  ASSERT_TRUE(plant->reset(s).ok());
  EXPECT_EQ(plant->step(s.rotor_speeds.data(), 6, 0.0).status, Status::kInvalidArgument);
  EXPECT_EQ(plant->step(s.rotor_speeds.data(), 6, -1e-3).status, Status::kInvalidArgument);
  EXPECT_EQ(plant->step(s.rotor_speeds.data(), 6, std::nan("")).status, Status::kInvalidArgument);
  EXPECT_EQ(plant->step(s.rotor_speeds.data(), 4).status, Status::kInvalidArgument);
  EXPECT_EQ(plant->step(nullptr, 6).status, Status::kInvalidArgument);
  EXPECT_EQ(plant->time(), 0.0);
  // A different positive dt is accepted.
  EXPECT_EQ(plant->step(s.rotor_speeds.data(), 6, 2e-3).status, Status::kOk);
  EXPECT_NEAR(plant->time(), 2e-3, 1e-15);

  fp::PlantState bad = s;
  bad.p_W.x() = std::nan("");
  EXPECT_EQ(plant->reset(bad).status, Status::kInvalidArgument);

  auto rejected = [&](const fp::PlantConfig& c, const RotorGeometryD& geo) {
    std::unique_ptr<fp::MultirotorPlant> p;
    const flatrate::Error e = fp::MultirotorPlant::create(geo, c, &p);
    EXPECT_EQ(p, nullptr);
    return e.status == Status::kInvalidArgument && !e.message.empty();
  };
  fp::PlantConfig c = ideal_config();
  c.step_size = 0.0;
  EXPECT_TRUE(rejected(c, g));
  c.step_size = -1e-3;
  EXPECT_TRUE(rejected(c, g));
  c = ideal_config();
  c.imu.rate = 2000.0;  // faster than the tick
  EXPECT_TRUE(rejected(c, g));
  c = ideal_config();
  c.faults.push_back(fp::RotorFault{6, 1.0, true, 0.0});
  EXPECT_TRUE(rejected(c, g));
  c = ideal_config();
  c.integrator = fp::IntegratorType::kCPodes;  // error-controlled only
  EXPECT_TRUE(rejected(c, g));
  RotorGeometryD no_mass = g;
  no_mass.mass = 0.0;
  EXPECT_TRUE(rejected(ideal_config(), no_mass));
}

// Every integrator runs the free fall; second order and better are exact for it.
TEST(MultirotorPlant, AllIntegratorsRun) {
  const RotorGeometryD g = flatrate::make_firefly<double>();
  for (int type = 0; type <= static_cast<int>(fp::kLastIntegrator); ++type) {
    fp::PlantConfig cfg = ideal_config();
    cfg.integrator = static_cast<fp::IntegratorType>(type);
    cfg.fixed_step = cfg.integrator != fp::IntegratorType::kCPodes;
    cfg.accuracy = 1e-8;
    auto plant = make_plant(g, cfg);
    ASSERT_NE(plant, nullptr) << fp::integrator_name(cfg.integrator);
    fp::PlantState s = hover_state(g, Vector3d(0, 0, 10));
    ASSERT_TRUE(plant->reset(s).ok());
    fp::StepOutput out;
    for (int k = 0; k < 200; ++k) out = plant->step(s.rotor_speeds.data(), 6);
    EXPECT_EQ(out.status, Status::kOk) << fp::integrator_name(cfg.integrator) << ": " << out.message.c_str();
    EXPECT_LT((out.truth.p_W - s.p_W).norm(), 1e-6) << fp::integrator_name(cfg.integrator);
  }
}

// kHeun (the plant's own explicit trapezoid on Simbody's derivatives) is the formula of
// Simbody's RungeKutta2Integrator at a fixed step: same trajectory to round-off, with drag,
// gusts, a wind step, a fault and commands changing every tick; it is fixed-step only.
TEST(MultirotorPlant, HeunMatchesRungeKutta2) {
  const RotorGeometryD g = flatrate::make_firefly<double>();
  fp::PlantConfig cfg;  // defaults: drag and sensors on
  cfg.wind.steady_W = Vector3d(1.0, -0.5, 0.0);
  cfg.wind.gust_sigma_W = Vector3d(0.5, 0.5, 0.2);
  cfg.wind.step_W = Vector3d(0.0, 2.0, 0.0);
  cfg.wind.step_time = 0.3;
  cfg.faults.push_back(fp::RotorFault{2, 0.6, false, 0.5});
  cfg.integrator = fp::IntegratorType::kRungeKutta2;
  auto rk2 = make_plant(g, cfg);
  cfg.integrator = fp::IntegratorType::kHeun;
  auto heun = make_plant(g, cfg);
  ASSERT_NE(rk2, nullptr);
  ASSERT_NE(heun, nullptr);
  EXPECT_STREQ(fp::integrator_name(fp::IntegratorType::kHeun), "Heun");
  fp::PlantState s = hover_state(g, Vector3d(0, 0, 2));
  s.w_B = Vector3d(0.3, -0.2, 0.5);
  ASSERT_TRUE(rk2->reset(s).ok());
  ASSERT_TRUE(heun->reset(s).ok());
  std::vector<double> cmd = hover_speeds(g);
  double max_dp = 0.0, max_dq = 0.0, max_da = 0.0;
  for (int k = 0; k < 1000; ++k) {
    for (int i = 0; i < g.num_rotors; ++i)
      cmd[static_cast<std::size_t>(i)] = hover_speeds(g)[static_cast<std::size_t>(i)] + 40.0 * std::sin(0.01 * k * (i + 1));
    const fp::StepOutput a = rk2->step(cmd.data(), g.num_rotors);
    const fp::StepOutput b = heun->step(cmd.data(), g.num_rotors);
    ASSERT_EQ(a.status, Status::kOk);
    ASSERT_EQ(b.status, Status::kOk) << b.message.c_str();
    EXPECT_EQ(a.truth.t, b.truth.t);
    max_dp = std::max(max_dp, (a.truth.p_W - b.truth.p_W).norm());
    max_dq = std::max(max_dq, a.truth.q_WB.angularDistance(b.truth.q_WB));
    max_da = std::max(max_da, (a.truth.a_W - b.truth.a_W).norm());
    ASSERT_EQ(a.has_imu, b.has_imu);
    ASSERT_EQ(a.has_pose, b.has_pose);
  }
  std::printf("Heun vs RK2 over 1 s: |dp| %.3g m, dq %.3g rad, |da| %.3g m/s^2\n", max_dp, max_dq, max_da);
  EXPECT_GT((heun->truth().p_W - s.p_W).norm(), 0.1);  // it did move
  EXPECT_LT(max_dp, 1e-12);  // measured 1.8e-15 m
  EXPECT_LT(max_dq, 1e-12);  // measured 2.4e-15 rad
  EXPECT_LT(max_da, 1e-10);  // measured 1.7e-14 m/s^2
  EXPECT_EQ(heun->time(), rk2->time());
  cfg.fixed_step = false;
  std::unique_ptr<fp::MultirotorPlant> p;
  EXPECT_FALSE(fp::MultirotorPlant::create(g, cfg, &p).ok());
}

// kAdamsBashforth2 (the flights' default, world.hpp) is second order: against a tight
// reference (RungeKuttaMerson, error control 1e-12, landing on every tick) with the same
// commands, halving the tick divides its position error after 1 s by about 4, with drag, a
// wind step and a rotor fault in the flight. Those change f at a tick; were the 2-step formula
// not restarted there (a Heun step), each would leave an O(h^2) error and the ratio would be
// about 2. Names and validation: fixed-step only, parse_integrator finds it.
TEST(MultirotorPlant, AdamsBashforth2IsSecondOrderAndRestartsAtJumps) {
  const RotorGeometryD g = flatrate::make_firefly<double>();
  auto flight_error = [&g](double h) {
    fp::PlantConfig cfg;  // drag and sensors on
    cfg.drag.rotor_drag = 8.06428e-5;
    cfg.step_size = h;
    cfg.wind.steady_W = Vector3d(1.0, -0.5, 0.0);
    cfg.wind.step_W = Vector3d(0.0, 3.0, 0.0);
    cfg.wind.step_time = 0.3;
    cfg.faults.push_back(fp::RotorFault{2, 0.6, false, 0.5});
    cfg.integrator = fp::IntegratorType::kAdamsBashforth2;
    auto ab2 = make_plant(g, cfg);
    cfg.integrator = fp::IntegratorType::kRungeKuttaMerson;
    cfg.fixed_step = false;
    cfg.accuracy = 1e-12;
    auto ref = make_plant(g, cfg);
    EXPECT_NE(ab2, nullptr);
    EXPECT_NE(ref, nullptr);
    if (ab2 == nullptr || ref == nullptr) return 0.0;
    fp::PlantState s = hover_state(g, Vector3d(0, 0, 2));
    s.w_B = Vector3d(0.3, -0.2, 0.5);
    EXPECT_TRUE(ab2->reset(s).ok());
    EXPECT_TRUE(ref->reset(s).ok());
    std::vector<double> cmd = hover_speeds(g);
    const long ticks = std::lround(1.0 / h);
    for (long k = 0; k < ticks; ++k) {
      const double t = static_cast<double>(k) * h;
      for (int i = 0; i < g.num_rotors; ++i)
        cmd[static_cast<std::size_t>(i)] = hover_speeds(g)[static_cast<std::size_t>(i)] + 40.0 * std::sin(10.0 * t * (i + 1));
      const fp::StepOutput a = ab2->step(cmd.data(), g.num_rotors);
      const fp::StepOutput b = ref->step(cmd.data(), g.num_rotors);
      EXPECT_EQ(a.status, Status::kOk) << a.message.c_str();
      EXPECT_EQ(b.status, Status::kOk) << b.message.c_str();
    }
    EXPECT_NEAR(ab2->time(), 1.0, 1e-9);
    EXPECT_GT((ref->truth().p_W - s.p_W).norm(), 0.1);  // it did move
    return (ab2->truth().p_W - ref->truth().p_W).norm();
  };
  const double e1 = flight_error(1e-3), e2 = flight_error(5e-4);
  std::printf("AdamsBashforth2 vs RungeKuttaMerson 1e-12 after 1 s: %.3g m (1 ms), %.3g m (0.5 ms), ratio %.2f\n", e1,
              e2, e1 / e2);
  EXPECT_LT(e1, 1e-5);
  EXPECT_GT(e2, 0.0);
  EXPECT_GT(e1 / e2, 3.0);
  EXPECT_LT(e1 / e2, 5.0);

  EXPECT_STREQ(fp::integrator_name(fp::IntegratorType::kAdamsBashforth2), "AdamsBashforth2");
  fp::IntegratorType type = fp::IntegratorType::kRungeKuttaMerson;
  EXPECT_TRUE(fp::parse_integrator("adamsbashforth2", &type));
  EXPECT_EQ(type, fp::IntegratorType::kAdamsBashforth2);
  EXPECT_TRUE(fp::parse_integrator("Heun", &type));
  EXPECT_EQ(type, fp::IntegratorType::kHeun);
  EXPECT_FALSE(fp::parse_integrator("Heun2", &type));
  EXPECT_FALSE(fp::parse_integrator("", &type));
  EXPECT_FALSE(fp::parse_integrator(nullptr, &type));
  EXPECT_EQ(type, fp::IntegratorType::kHeun);  // untouched by a failed parse
  fp::PlantConfig cfg;
  cfg.integrator = fp::IntegratorType::kAdamsBashforth2;
  cfg.fixed_step = false;
  std::unique_ptr<fp::MultirotorPlant> p;
  EXPECT_FALSE(fp::MultirotorPlant::create(g, cfg, &p).ok());
}

// Plants from URDF: the shipped FireFly is the same vehicle as make_firefly() and hovers.
TEST(MultirotorPlant, FromUrdfFireFly) {
  std::unique_ptr<fp::MultirotorPlant> plant;
  const flatrate::Error e = fp::from_urdf(FLATRATE_MODELS_DIR "/firefly.urdf", ideal_config(), &plant);
  ASSERT_TRUE(e.ok()) << e.message.c_str();
  const RotorGeometryD& g = plant->geometry();
  const RotorGeometryD ref = flatrate::make_firefly<double>();
  ASSERT_EQ(g.num_rotors, 6);
  EXPECT_NEAR(g.mass, ref.mass, 1e-9);
  const fp::PlantState s = hover_state(g);
  ASSERT_TRUE(plant->reset(s).ok());
  for (int k = 0; k < 2000; ++k) plant->step(s.rotor_speeds.data(), 6);
  EXPECT_LT((plant->truth().p_W - s.p_W).norm(), 1e-6);
}

// A URDF the loader rejects, and a missing file: the loader's error comes back, no plant.
TEST(MultirotorPlant, FromUrdfRejected) {
  const std::string path = ::testing::TempDir() + "/flatrate_plant_no_rotors.urdf";
  {
    std::FILE* f = std::fopen(path.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs(
        "<robot name=\"brick\"><link name=\"base_link\"><inertial><mass value=\"1\"/>"
        "<inertia ixx=\"0.01\" iyy=\"0.01\" izz=\"0.01\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/>"
        "</inertial></link></robot>\n",
        f);
    std::fclose(f);
  }
  for (const std::string& p : {path, std::string("/nonexistent/vehicle.urdf")}) {
    std::unique_ptr<fp::MultirotorPlant> plant;
    flatrate::RotorGeometryD g;
    const flatrate::Error loader = flatrate::load_urdf_geometry(p, &g);
    const flatrate::Error e = fp::from_urdf(p, ideal_config(), &plant);
    EXPECT_FALSE(e.ok()) << p;
    EXPECT_EQ(e.status, loader.status) << p;
    EXPECT_STREQ(e.message.c_str(), loader.message.c_str());
    EXPECT_EQ(plant, nullptr);
  }
  std::remove(path.c_str());
}
