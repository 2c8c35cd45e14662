// Synthetic flight data for the parameter-estimation tests: a FireFly-like hexacopter with
// known lumped parameters k (eq 18) flown by a rate loop along sinusoidal rate and thrust
// references, exactly as the estimators model it (eq 15, 18, 20, zero-order hold), with
// seeded noise: gyro and accelerometer white noise, rotor speed readings quantized to
// integer steps of c_m (eq 19).
#pragma once

#include <Eigen/Dense>
#include <cmath>
#include <cstdlib>
#include <random>

#include "flatrate/estimation/thrust_estimator.hpp"

namespace flatrate {
namespace testing_synthetic {

/// Number of randomized cases: FLATRATE_TEST_CASES or a default.
inline int test_cases(int fallback) {
  const char* env = std::getenv("FLATRATE_TEST_CASES");
  if (env == nullptr) return fallback;
  const int n = std::atoi(env);
  return n > 0 ? n : fallback;
}

/// Eq (15): the FireFly allocation matrix without the eq (16) factors.
inline Eigen::Matrix<double, 4, 6> firefly_allocation() {
  const double s = 0.5, c = std::sqrt(3.0) / 2.0;
  Eigen::Matrix<double, 4, 6> A;
  A << s, 1, s, -s, -1, -s,  //
      -c, 0, c, c, 0, -c,    //
      -1, 1, -1, 1, -1, 1,   //
      1, 1, 1, 1, 1, 1;
  return A;
}

/// The paper's identified k (Sec. III-D): [k_wx, k_wy, k_wz, k_T].
inline Eigen::Vector4d paper_k() { return Eigen::Vector4d(5.5e-5, 4.5e-5, 2.5e-6, 6.7e-6); }

struct SyntheticOptions {
  double duration = 5.0;       // [s]
  double dt = 1e-3;            // [s]
  double sigma_gyro = 3.39e-4 * std::sqrt(1000.0);  // ADIS16448 at 1 kHz [rad/s]
  double sigma_accel = 4.0e-3 * std::sqrt(1000.0);  // ADIS16448 at 1 kHz [m/s^2]
  double c_rpm = 50.75;        // FireFly rotor speed reading step [rpm], eq (19)
  Eigen::Vector3d rate_amplitude = Eigen::Vector3d(2.0, 2.0, 1.0);  // [rad/s] (paper Fig. 5: ~ +-2 rad/s)
  double thrust_amplitude = 2.0;  // [m/s^2] around hover
  Eigen::Vector4d k = paper_k();
  double yaw_damping = 0.0;    // d_z [1/s]: w_z' = k_wz A_3 n^2 - d_z w_z (the plant's rotor drag; 0: eq 20 exactly)
  double accel_bias = 0.0;     // constant error added to the accelerometer's z reading [m/s^2]
};

struct SyntheticLog {
  Eigen::VectorXd t;
  Eigen::MatrixX3d w_true, w_meas;
  Eigen::VectorXd a_z;             // measured
  Eigen::MatrixXd n_true, n_meas;  // N x 6
  Eigen::Matrix<double, 4, 6> A;
  double sigma_m = 0;              // eq (19) [rad/s]
};

/// Fly the synthetic vehicle. Deterministic for a given seed.
inline SyntheticLog make_log(unsigned seed, const SyntheticOptions& o = SyntheticOptions{}) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> phase(0.0, 2 * M_PI);
  const double two_pi = 2 * M_PI;
  const double c_m = o.c_rpm / 60.0 * two_pi;  // eq (19)
  SyntheticLog L;
  L.A = firefly_allocation();
  L.sigma_m = rotor_speed_sigma(o.c_rpm);
  const Eigen::Index N = static_cast<Eigen::Index>(std::lround(o.duration / o.dt));
  L.t.resize(N);
  L.w_true.resize(N, 3);
  L.w_meas.resize(N, 3);
  L.a_z.resize(N);
  L.n_true.resize(N, 6);
  L.n_meas.resize(N, 6);
  const Eigen::Matrix<double, 6, 4> A_pinv = L.A.transpose() * (L.A * L.A.transpose()).inverse();
  const Eigen::Vector3d freq(0.7, 0.5, 0.3);  // [Hz]
  const Eigen::Vector3d ph(phase(rng), phase(rng), phase(rng));
  const double ph_T = phase(rng);
  Eigen::Vector3d w = Eigen::Vector3d::Zero();
  const double gain = 20.0;  // rate loop [1/s]
  for (Eigen::Index i = 0; i < N; ++i) {
    const double t = o.dt * static_cast<double>(i);
    Eigen::Vector3d w_ref, dw_ref;
    for (int a = 0; a < 3; ++a) {
      w_ref(a) = o.rate_amplitude(a) * std::sin(two_pi * freq(a) * t + ph(a));
      dw_ref(a) = o.rate_amplitude(a) * two_pi * freq(a) * std::cos(two_pi * freq(a) * t + ph(a));
    }
    Eigen::Vector4d u_des;
    u_des.head<3>() = dw_ref + gain * (w_ref - w);
    u_des(3) = 9.81 + o.thrust_amplitude * std::sin(two_pi * 0.4 * t + ph_T);
    Eigen::Matrix<double, 6, 1> n2 = A_pinv * u_des.cwiseQuotient(o.k);  // eq (17)
    for (int j = 0; j < 6; ++j) {
      n2(j) = std::min(std::max(n2(j), (2 * c_m) * (2 * c_m)), (199 * c_m) * (199 * c_m));
      L.n_true(i, j) = std::sqrt(n2(j));
      const double steps = std::min(200.0, std::max(1.0, std::round(L.n_true(i, j) / c_m)));
      L.n_meas(i, j) = steps * c_m;
    }
    const Eigen::Vector4d u = o.k.cwiseProduct(L.A * n2);  // eq (18): the true u_i
    L.t(i) = t;
    L.w_true.row(i) = w.transpose();
    for (int a = 0; a < 3; ++a) L.w_meas(i, a) = w(a) + o.sigma_gyro * gauss(rng);
    L.a_z(i) = u(3) + o.accel_bias + o.sigma_accel * gauss(rng);
    // eq (20), zero-order hold over the step; the yaw damping integrated exactly over it
    const double wz = w(2);
    w += o.dt * u.head<3>();
    if (o.yaw_damping > 0)
      w(2) = wz * std::exp(-o.yaw_damping * o.dt) + u(2) * (1 - std::exp(-o.yaw_damping * o.dt)) / o.yaw_damping;
  }
  return L;
}

}  // namespace testing_synthetic
}  // namespace flatrate
