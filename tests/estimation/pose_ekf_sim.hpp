// Truth simulation for the PoseEkf tests: a smooth 3D trajectory with rotation given in
// closed form (sums of sinusoids for position and for ZYX Euler angles), differentiated
// analytically into the true body rate and specific force; an IMU with the ADIS16448
// densities (REFERENCES.md) and random-walk biases; pose measurements at 20 Hz with
// σ = 1 cm and a latency. Everything is seeded; the truth is always double.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <deque>
#include <random>
#include <vector>

#include "flatrate/estimation/pose_ekf.hpp"

namespace flatrate {
namespace test {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Quat = Eigen::Quaterniond;

/// Case count for randomized tests: env FLATRATE_TEST_CASES, else `fallback`.
inline int test_cases(int fallback) {
  const char* s = std::getenv("FLATRATE_TEST_CASES");
  if (s == nullptr) return fallback;
  const int n = std::atoi(s);
  return n > 0 ? n : fallback;
}

/// Quantile of χ²(k) by the Wilson-Hilferty approximation (good to < 1 % for k >= 10).
inline double chi2_quantile(double k, double z) {
  const double a = 2.0 / (9.0 * k);
  const double c = 1.0 - a + z * std::sqrt(a);
  return k * c * c * c;
}

/// Rotation vector of a unit quaternion (|θ| <= π).
inline Vec3 log_q(Quat q) {
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  const double n = q.vec().norm();
  if (n < 1e-12) return 2.0 * q.vec();
  return 2.0 * std::atan2(n, q.w()) / n * q.vec();
}

inline Quat exp_q(const Vec3& th) {
  const double a = th.norm();
  if (a < 1e-12) return Quat(1, 0.5 * th.x(), 0.5 * th.y(), 0.5 * th.z()).normalized();
  const Vec3 u = th / a;
  return Quat(Eigen::AngleAxisd(a, u));
}

/// True kinematic state at one instant.
struct Truth {
  Vec3 p_W, v_W, a_W;  // [m], [m/s], [m/s²]
  Quat q_WB;
  Vec3 w_B;  // body rate [rad/s]
  Vec3 f_B;  // specific force R_WBᵀ (a_W + g e_z) [m/s²]
};

/// Sum of sinusoids A sin(ω t + φ) with analytic derivatives.
struct Sines {
  std::array<double, 3> A{}, w{}, phi{};
  double offset = 0.0;
  double f(double t) const {
    double s = offset;
    for (int i = 0; i < 3; ++i) s += A[i] * std::sin(w[i] * t + phi[i]);
    return s;
  }
  double d1(double t) const {
    double s = 0;
    for (int i = 0; i < 3; ++i) s += A[i] * w[i] * std::cos(w[i] * t + phi[i]);
    return s;
  }
  double d2(double t) const {
    double s = 0;
    for (int i = 0; i < 3; ++i) s -= A[i] * w[i] * w[i] * std::sin(w[i] * t + phi[i]);
    return s;
  }
};

/// Smooth random 3D trajectory with attitude: position amplitudes 0.2-0.8 m per term at
/// 0.3-1.5 rad/s (accelerations up to a few m/s²), roll/pitch up to about 0.4 rad, yaw
/// up to about 1.5 rad, Euler rates up to about 1 rad/s.
class TruthTrajectory {
 public:
  explicit TruthTrajectory(std::uint64_t seed, double g = 9.81) : g_(g) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> U(0.0, 1.0);
    for (int a = 0; a < 3; ++a) {
      for (int i = 0; i < 3; ++i) {
        pos_[a].A[i] = 0.2 + 0.6 * U(rng);
        pos_[a].w[i] = 0.3 + 1.2 * U(rng);
        pos_[a].phi[i] = 6.283185307179586 * U(rng);
        const double amp = (a == 2) ? 0.5 : 0.13;  // yaw larger than roll/pitch
        eul_[a].A[i] = amp * (0.3 + 0.7 * U(rng));
        eul_[a].w[i] = 0.3 + 1.2 * U(rng);
        eul_[a].phi[i] = 6.283185307179586 * U(rng);
      }
    }
    pos_[2].offset = 2.0;
  }

  Truth at(double t) const {
    Truth s;
    for (int a = 0; a < 3; ++a) {
      s.p_W[a] = pos_[a].f(t);
      s.v_W[a] = pos_[a].d1(t);
      s.a_W[a] = pos_[a].d2(t);
    }
    const double ph = eul_[0].f(t), th = eul_[1].f(t), ps = eul_[2].f(t);
    const double dph = eul_[0].d1(t), dth = eul_[1].d1(t), dps = eul_[2].d1(t);
    // R_WB = Rz(ψ) Ry(θ) Rx(φ)
    s.q_WB = Quat(Eigen::AngleAxisd(ps, Vec3::UnitZ())) *
             Quat(Eigen::AngleAxisd(th, Vec3::UnitY())) *
             Quat(Eigen::AngleAxisd(ph, Vec3::UnitX()));
    // ZYX Euler rates to body rate
    s.w_B << dph - dps * std::sin(th), dth * std::cos(ph) + dps * std::sin(ph) * std::cos(th),
        -dth * std::sin(ph) + dps * std::cos(ph) * std::cos(th);
    s.f_B = s.q_WB.conjugate() * (s.a_W + g_ * Vec3::UnitZ());
    return s;
  }

 private:
  double g_;
  std::array<Sines, 3> pos_, eul_;
};

/// Settings of one simulated run.
struct SimConfig {
  std::uint64_t seed = 1;
  double duration = 20.0;        // [s]
  double imu_dt = 1e-3;          // 1 kHz
  int meas_every = 50;           // IMU samples per measurement (20 Hz)
  int latency_samples = 50;      // delivery delay (50 ms)
  bool position_only = false;    // use update_position instead of update_pose
  bool stamp_as_current = false;  // naive: pass the delivery time as the capture time
  // tell the filter the latency (PoseEkfOptions::pose_latency); false: it learns it, and
  // refuses the first late measurement as too old
  bool tell_latency = true;
  double dropout_start = -1.0;   // captures in [start, end) are dropped
  double dropout_end = -1.0;
  double position_sigma = 0.01;  // [m]
  double attitude_sigma = 0.01;  // [rad]
  // initial errors are drawn with these σ and the filter is told them
  double init_sigma_position = 0.02;
  double init_sigma_velocity = 0.05;
  double init_sigma_attitude = 0.02;
  double gate_pose = 22.458;
  double gate_position = 16.266;
  int covariance_stride = 4;     // PoseEkfOptions::covariance_stride (its default)
  // IMU (ADIS16448, REFERENCES.md)
  double gyro_density = 3.39e-4, gyro_rw = 3.88e-5, gyro_turn_on = 8.7e-3;
  double accel_density = 4.0e-3, accel_rw = 6.0e-3, accel_turn_on = 0.196;
  // Rotor vibration on the IMU (0: none; its own random stream): per axis, four rotors' tones
  // at 80-89 Hz (half the variance) and their 2nd harmonics (a quarter) with random phases,
  // plus white noise (a quarter), at vibration_rms [m/s² RMS] on the accelerometer and
  // vibration_gyro_ratio times that [rad/s] on the gyroscope (as the plant's model,
  // plant/include/flatrate/plant/imu_vibration.hpp, but written separately).
  double vibration_rms = 0.0;
  double vibration_gyro_ratio = 0.01;
  double vibration_until = 1e9;  // [s]: none after
  // the filter's noise adaptation and restart (PoseEkfOptions); their defaults
  double noise_adaptation_limit = 1e4;
  int reinit_after_gated = 5;
};

/// The vibration of SimConfig: sample(t) gives [accelerometer; gyroscope] at time t.
class SimVibration {
 public:
  SimVibration(const SimConfig& cfg) : rms_(cfg.vibration_rms), ratio_(cfg.vibration_gyro_ratio) {
    std::mt19937_64 rng(cfg.seed * 104729u + 3u);
    std::uniform_real_distribution<double> U(0.0, 6.283185307179586);
    for (auto& axis : phase_)
      for (double& p : axis) p = U(rng);
    rng_.seed(cfg.seed * 15485863u + 7u);
  }
  Eigen::Matrix<double, 6, 1> sample(double t) {
    Eigen::Matrix<double, 6, 1> v;
    const double a1 = std::sqrt(2.0 * 0.5 / 4.0), a2 = std::sqrt(2.0 * 0.25 / 4.0), ab = std::sqrt(0.25);
    for (int a = 0; a < 6; ++a) {
      double x = 0.0;
      for (int i = 0; i < 4; ++i) {
        const double w = 6.283185307179586 * (80.0 + 3.0 * i);  // [rad/s]
        x += a1 * std::sin(w * t + phase_[a][i]) + a2 * std::sin(2.0 * w * t + phase_[a][4 + i]);
      }
      x += ab * N_(rng_);
      v[a] = x * (a < 3 ? rms_ : rms_ * ratio_);
    }
    return v;
  }

 private:
  double rms_, ratio_;
  std::array<std::array<double, 8>, 6> phase_{};
  std::mt19937_64 rng_;
  std::normal_distribution<double> N_{0.0, 1.0};
};

/// Per-IMU-step record of errors (truth - estimate) and covariance summaries.
struct StepRecord {
  double t = 0;
  Vec3 e_p, e_v, e_th, e_bw, e_ba;
  Vec3 eh_p;  // position error of the filter's state at its horizon (what sigma_p is of)
  double nees_p = 0, nees_th = 0;
  double trace_pp = 0, trace_all = 0;
  Vec3 sigma_p;
  Vec3 e_w, e_a;  // estimate().w_B / a_W against the true rate / acceleration
};

/// Outcome of one run.
struct SimResult {
  std::vector<StepRecord> steps;
  int applied = 0, outliers = 0, other_rejections = 0;
};

/// Run the filter `ekf` through one simulated flight.
template <class Scalar, int C>
SimResult simulate(const SimConfig& cfg, PoseEkf<Scalar, C>& ekf) {
  using Ekf = PoseEkf<Scalar, C>;
  using Q = typename Ekf::Quaternion;
  const TruthTrajectory traj(cfg.seed);
  std::mt19937_64 rng(cfg.seed * 7919u + 17u);
  std::normal_distribution<double> N(0.0, 1.0);
  auto randn3 = [&]() { return Vec3(N(rng), N(rng), N(rng)); };

  const Truth t0 = traj.at(0.0);
  Vec3 b_w = cfg.gyro_turn_on * randn3();
  Vec3 b_a = cfg.accel_turn_on * randn3();

  typename Ekf::Options opt;
  opt.position_sigma = Scalar(cfg.position_sigma);
  opt.attitude_sigma = Scalar(cfg.attitude_sigma);
  opt.gate_chi2_pose = Scalar(cfg.gate_pose);
  opt.gate_chi2_position = Scalar(cfg.gate_position);
  opt.covariance_stride = cfg.covariance_stride;
  opt.gyro_noise_density = Scalar(cfg.gyro_density);
  opt.gyro_bias_random_walk = Scalar(cfg.gyro_rw);
  opt.accel_noise_density = Scalar(cfg.accel_density);
  opt.accel_bias_random_walk = Scalar(cfg.accel_rw);
  opt.noise_adaptation_limit = Scalar(cfg.noise_adaptation_limit);
  opt.reinit_after_gated = cfg.reinit_after_gated;
  if (cfg.tell_latency && !cfg.stamp_as_current) opt.pose_latency = Scalar(cfg.latency_samples * cfg.imu_dt);
  typename Ekf::InitialState init;
  init.t = Time(0);
  init.p_W = (t0.p_W + cfg.init_sigma_position * randn3()).template cast<Scalar>();
  init.v_W = (t0.v_W + cfg.init_sigma_velocity * randn3()).template cast<Scalar>();
  init.q_WB = (t0.q_WB * exp_q(cfg.init_sigma_attitude * randn3())).template cast<Scalar>();
  init.sigma_position = Scalar(cfg.init_sigma_position);
  init.sigma_velocity = Scalar(cfg.init_sigma_velocity);
  init.sigma_attitude = Scalar(cfg.init_sigma_attitude);
  init.sigma_gyro_bias = Scalar(cfg.gyro_turn_on);
  init.sigma_accel_bias = Scalar(cfg.accel_turn_on);
  ekf.initialize(opt, init);

  struct Pending {
    int deliver_at;
    double t_capture;
    Vec3 p;
    Quat q;
  };
  std::deque<Pending> queue;
  std::vector<Truth> truth_at;  // truth_at[k]: the truth at (k + 1) dt, for the horizon's errors
  SimResult out;
  const int n = static_cast<int>(std::lround(cfg.duration / cfg.imu_dt));
  out.steps.reserve(n);
  const double sg = cfg.gyro_density / std::sqrt(cfg.imu_dt);  // density·√rate
  const double sa = cfg.accel_density / std::sqrt(cfg.imu_dt);
  const double sbg = cfg.gyro_rw * std::sqrt(cfg.imu_dt);
  const double sba = cfg.accel_rw * std::sqrt(cfg.imu_dt);
  SimVibration vibration(cfg);
  for (int k = 0; k < n; ++k) {
    // the IMU sample of period [k dt, (k+1) dt] is the truth at its midpoint (an
    // averaging IMU); the filter holds it constant over the period
    const Truth mid = traj.at((k + 0.5) * cfg.imu_dt);
    b_w += sbg * randn3();
    b_a += sba * randn3();
    Vec3 w_m = mid.w_B + b_w + sg * randn3();
    Vec3 f_m = mid.f_B + b_a + sa * randn3();
    if (cfg.vibration_rms > 0.0 && (k + 0.5) * cfg.imu_dt < cfg.vibration_until) {
      const Eigen::Matrix<double, 6, 1> v = vibration.sample((k + 0.5) * cfg.imu_dt);
      f_m += v.head<3>();
      w_m += v.tail<3>();
    }
    ekf.predict(w_m.template cast<Scalar>(), f_m.template cast<Scalar>(), Scalar(cfg.imu_dt));
    const double t1 = (k + 1) * cfg.imu_dt;
    const Truth tr = traj.at(t1);
    truth_at.push_back(tr);
    if ((k + 1) % cfg.meas_every == 0 && !(t1 >= cfg.dropout_start && t1 < cfg.dropout_end)) {
      Pending m;
      m.deliver_at = k + 1 + cfg.latency_samples;
      m.t_capture = t1;
      m.p = tr.p_W + cfg.position_sigma * randn3();
      m.q = tr.q_WB * exp_q(cfg.attitude_sigma * randn3());
      queue.push_back(m);
    }
    while (!queue.empty() && queue.front().deliver_at <= k + 1) {
      const Pending& m = queue.front();
      const Time stamp = cfg.stamp_as_current ? ekf.time() : Time(std::llround(m.t_capture * 1e6));
      if (cfg.position_only)
        ekf.update_position(m.p.template cast<Scalar>(), stamp);
      else
        ekf.update_pose(m.p.template cast<Scalar>(), Q(m.q.template cast<Scalar>()), stamp);
      queue.pop_front();
    }
    StepRecord s;
    s.t = t1;
    const auto& x = ekf.nominal();
    const Eigen::Matrix<double, 15, 15> P = ekf.covariance().template cast<double>();
    s.e_p = tr.p_W - x.p_W.template cast<double>();
    s.e_v = tr.v_W - x.v_W.template cast<double>();
    s.e_th = log_q(x.q_WB.template cast<double>().conjugate() * tr.q_WB);
    s.e_bw = b_w - x.b_w.template cast<double>();
    s.e_ba = b_a - x.b_a.template cast<double>();
    // NEES of the filter proper: its state at the horizon against the truth at that time
    // (the covariance is the horizon's; the front adds the prediction since)
    const auto& xh = ekf.horizon_nominal();
    const long kh = std::lround(ekf.horizon_time().seconds() / cfg.imu_dt) - 1;
    const Truth th = kh >= 0 ? truth_at[static_cast<std::size_t>(kh)] : t0;
    const Vec3 eh_p = th.p_W - xh.p_W.template cast<double>();
    const Vec3 eh_th = log_q(xh.q_WB.template cast<double>().conjugate() * th.q_WB);
    s.eh_p = eh_p;
    s.nees_p = eh_p.dot(P.block<3, 3>(0, 0).ldlt().solve(eh_p));
    s.nees_th = eh_th.dot(P.block<3, 3>(6, 6).ldlt().solve(eh_th));
    s.trace_pp = P.block<3, 3>(0, 0).trace();
    s.trace_all = P.trace();
    s.sigma_p = P.diagonal().head<3>().cwiseSqrt();
    const auto est = ekf.estimate();
    s.e_w = mid.w_B - est.w_B.template cast<double>();
    s.e_a = mid.a_W - est.a_W.template cast<double>();
    out.steps.push_back(s);
  }
  // what became of the measurements (queued ones are decided when the horizon reaches them)
  out.applied = static_cast<int>(ekf.counters().fused);
  out.outliers = static_cast<int>(ekf.counters().gated);
  out.other_rejections = static_cast<int>(ekf.counters().rejected);
  return out;
}

/// RMS of the norm of a per-step vector over steps with t >= t_from.
template <class Get>
double rms(const SimResult& r, double t_from, Get get) {
  double s = 0;
  int n = 0;
  for (const StepRecord& st : r.steps) {
    if (st.t < t_from) continue;
    s += get(st).squaredNorm();
    ++n;
  }
  return n > 0 ? std::sqrt(s / n) : 0.0;
}

}  // namespace test
}  // namespace flatrate
