// Tests of include/flatrate/estimation/thrust_estimator.hpp: the ML thrust scale (paper
// Sec. III-D, ref. [13]) and the rotor speed noise of eq (19).
#include "flatrate/estimation/thrust_estimator.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

#include "synthetic.hpp"

namespace flatrate {
namespace {

using testing_synthetic::make_log;
using testing_synthetic::test_cases;

TEST(RotorSpeedNoise, Eq19) {
  // c_m = c_rpm / 60 * 2 pi, sigma_m = c_m / sqrt(12).
  EXPECT_NEAR(rotor_speed_sigma(50.75), 50.75 / 60.0 * 2 * M_PI / std::sqrt(12.0), 1e-12);
  EXPECT_NEAR(rotor_speed_sigma(50.75), 1.53417, 1e-5);  // FireFly
  EXPECT_NEAR(rotor_speed_sigma(40.0), 1.20920, 1e-5);   // Hummingbird, Pelican
  EXPECT_NEAR(rotor_speed_sigma(50.75f), 1.53417f, 1e-5f);
}

TEST(RotorSpeedNoise, SquaredSpeedMomentsMatchMonteCarlo) {
  // n_meas = n + e, e uniform over one reading step: the mean and variance of n_meas^2.
  const double c_m = 50.75 / 60.0 * 2 * M_PI, sigma = rotor_speed_sigma(50.75);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> e(-c_m / 2, c_m / 2);
  for (double n : {30.0, 300.0, 800.0}) {
    const int M = 200000;
    double sum = 0, sum2 = 0;
    for (int i = 0; i < M; ++i) {
      const double m = n + e(rng);
      const double d = m * m - n * n;
      sum += d;
      sum2 += d * d;
    }
    const double mean = sum / M, var = sum2 / M - mean * mean;
    const SquaredSpeedMoments<double> q = squared_speed_moments(n, sigma);
    // Standard error of the mean: sqrt(var / M); of the variance: ~ var sqrt(2 / M) (kurtosis ~ 1.8).
    EXPECT_NEAR(mean, q.bias, 4 * std::sqrt(var / M)) << "n = " << n;
    EXPECT_NEAR(var, q.variance, 4 * var * std::sqrt(2.0 / M)) << "n = " << n;
  }
}

TEST(ThrustScale, ClosedFormIsTheMinimizerOfTheProfileLikelihood) {
  // E5 of docs/estimation.md must minimize L(k) = sum (a - k f)^2 / (sa2 + k^2 sf2).
  std::mt19937_64 rng(11);
  std::normal_distribution<double> g(0.0, 1.0);
  const int cases = test_cases(20);
  for (int c = 0; c < cases; ++c) {
    const double k = std::exp(2.0 * g(rng)), sa = 0.3 * std::exp(g(rng)), sf = 0.3 * std::exp(g(rng));
    double s_aa = 0, s_ff = 0, s_af = 0;
    std::vector<double> a(50), f(50);
    for (int i = 0; i < 50; ++i) {
      const double mu = 1.0 + 0.5 * g(rng);
      a[i] = k * mu + sa * g(rng);
      f[i] = mu + sf * g(rng);
      s_aa += a[i] * a[i];
      s_ff += f[i] * f[i];
      s_af += a[i] * f[i];
    }
    const double sa2 = sa * sa, sf2 = sf * sf;
    const double k_hat = ThrustScaleEstimatorD::solve(s_aa, s_ff, s_af, sa2, sf2);
    auto L = [&](double kk) { return (s_aa - 2 * kk * s_af + kk * kk * s_ff) / (sa2 + kk * kk * sf2); };
    // A local minimum: L is larger a relative step away on both sides, and the derivative vanishes.
    const double h = 1e-4 * std::fabs(k_hat);
    EXPECT_LT(L(k_hat), L(k_hat + h)) << "case " << c;
    EXPECT_LT(L(k_hat), L(k_hat - h)) << "case " << c;
    // The global minimum over the half-line of the sign of S_af (dense scan).
    double best = std::numeric_limits<double>::infinity(), k_best = 0;
    for (int j = 1; j <= 20000; ++j) {
      const double kk = std::copysign(1.0, s_af) * std::fabs(k_hat) * 3.0 * j / 20000.0;
      if (L(kk) < best) best = L(kk), k_best = kk;
    }
    EXPECT_NEAR(k_best, k_hat, 3.0 * std::fabs(k_hat) / 20000.0 + 1e-12) << "case " << c;
  }
}

TEST(ThrustScale, RecoversTheFireflyKTWithinItsSigma) {
  // Synthetic FireFly flight (eq 15 geometry, k_T = 6.7e-6), accelerometer noise of the
  // ADIS16448 at 1 kHz, rotor speed readings quantized as on the FireFly (eq 19).
  const int cases = test_cases(10);
  double sum_z2 = 0;
  for (int c = 0; c < cases; ++c) {
    testing_synthetic::SyntheticOptions o;
    const auto L = make_log(100u + static_cast<unsigned>(c), o);
    ThrustScaleEstimatorD est(o.sigma_accel, L.sigma_m);
    ASSERT_TRUE(est.validate().ok());
    const Eigen::Matrix<double, 6, 1> row = L.A.row(3).transpose();
    double s_af = 0, s_ff = 0, s_a = 0, s_f = 0;  // naive estimators, for the record
    for (Eigen::Index i = 0; i < L.t.size(); ++i) {
      const Eigen::Matrix<double, 6, 1> n = L.n_meas.row(i).transpose();
      ASSERT_EQ(est.add(L.a_z(i), n.data(), row.data(), 6), Status::kOk);
      const double f = n.squaredNorm();
      s_af += L.a_z(i) * f, s_ff += f * f, s_a += L.a_z(i), s_f += f;
    }
    const ThrustScaleResult<double> r = est.estimate();
    ASSERT_EQ(r.status, Status::kOk) << r.message.c_str();
    const double k = o.k(3);
    // Tolerance from the noise: 4 sigma, sigma from the Fisher information (E6).
    EXPECT_NEAR(r.k_T, k, 4 * r.sigma) << "case " << c;
    EXPECT_LT(r.sigma, 5e-4 * k);  // 5 s at 1 kHz pins k_T to better than 0.05 %
    sum_z2 += std::pow((r.k_T - k) / r.sigma, 2);
    if (c == 0)
      std::printf("[ FireFly k_T ] ML error %+.4f %% (sigma %.4f %%); OLS %+.4f %%; ratio of means %+.4f %%\n",
                  100 * (r.k_T - k) / k, 100 * r.sigma / k, 100 * (s_af / s_ff - k) / k, 100 * (s_a / s_f - k) / k);
  }
  // The reported sigma is honest: RMS of the normalized errors near 1.
  const double rms = std::sqrt(sum_z2 / cases);
  EXPECT_GT(rms, 0.3);
  EXPECT_LT(rms, 1.8);
}

// Engel et al. (2012): when both measurements are noisy, least squares on either side is
// biased (regression dilution), and averaging ratios is biased as well; the ML estimator
// is consistent. Monte Carlo over seeded runs, all estimators on the same data.
struct Estimates {
  double ml, ols, inverse_ols, mean_of_ratios, ratio_of_means;
};

Estimates run_pairs(std::mt19937_64& rng, int N, double k, double sa, double sf) {
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> mu_dist(0.5, 1.5);
  ThrustScaleEstimatorD est(sa, 0.0);
  double s_aa = 0, s_ff = 0, s_af = 0, s_a = 0, s_f = 0, s_r = 0;
  for (int i = 0; i < N; ++i) {
    const double mu = mu_dist(rng);
    const double a = k * mu + sa * g(rng), f = mu + sf * g(rng);
    est.add_pair(a, f, sf * sf);
    s_aa += a * a, s_ff += f * f, s_af += a * f, s_a += a, s_f += f, s_r += a / f;
  }
  return {est.estimate().k_T, s_af / s_ff, s_aa / s_af, s_r / N, s_a / s_f};
}

TEST(ThrustScale, MaximumLikelihoodBeatsNaiveEstimatorsWhenBothSidesAreNoisy) {
  const int runs = 40 * test_cases(10);
  const int N = 200;
  const double k = 2.0;
  struct Regime {
    const char* name;
    double sa, sf;
  };
  // f noisy (the rotor-speed side; coarse readings), and both noisy.
  for (const Regime& reg : {Regime{"f noisy", 0.02, 0.15}, Regime{"both noisy", 0.3, 0.15}}) {
    std::mt19937_64 rng(2012);
    double bias[5] = {0, 0, 0, 0, 0}, mse[5] = {0, 0, 0, 0, 0};
    for (int r = 0; r < runs; ++r) {
      const Estimates e = run_pairs(rng, N, k, reg.sa, reg.sf);
      const double v[5] = {e.ml, e.ols, e.inverse_ols, e.mean_of_ratios, e.ratio_of_means};
      for (int j = 0; j < 5; ++j) bias[j] += (v[j] - k) / runs, mse[j] += (v[j] - k) * (v[j] - k) / runs;
    }
    const double se_ml = std::sqrt(mse[0] / runs);  // standard error of the ML mean
    std::printf("[ regime %-10s ] bias (rel.) / rmse (rel.): ML %+.4f/%.4f  OLS %+.4f/%.4f  inverse OLS %+.4f/%.4f  "
                "mean of ratios %+.4f/%.4f  ratio of means %+.4f/%.4f\n",
                reg.name, bias[0] / k, std::sqrt(mse[0]) / k, bias[1] / k, std::sqrt(mse[1]) / k, bias[2] / k,
                std::sqrt(mse[2]) / k, bias[3] / k, std::sqrt(mse[3]) / k, bias[4] / k, std::sqrt(mse[4]) / k);
    // ML: unbiased within its Monte Carlo error.
    EXPECT_LT(std::fabs(bias[0]), 4 * se_ml) << reg.name;
    // Least squares of a on f (dilution by sigma_f) and the mean of ratios are biased by
    // many standard errors, and so is least squares of f on a once a is noisy too; ML has
    // a clearly smaller mean squared error than these. The ratio of means is consistent
    // (all mu > 0) but less efficient (its variance grows by 1 + CV(mu)^2); in the f-noisy
    // regime ML and the inverse regression coincide. ML is never worse than either.
    EXPECT_GT(std::fabs(bias[1]), 10 * se_ml) << reg.name << " OLS bias " << bias[1];
    EXPECT_GT(std::fabs(bias[3]), 10 * se_ml) << reg.name << " mean-of-ratios bias " << bias[3];
    EXPECT_LT(mse[0], 0.5 * mse[1]) << reg.name;
    EXPECT_LT(mse[0], 0.5 * mse[3]) << reg.name;
    if (reg.sa > 0.1) {
      EXPECT_GT(std::fabs(bias[2]), 10 * se_ml) << reg.name << " inverse OLS bias " << bias[2];
      EXPECT_LT(mse[0], 0.5 * mse[2]) << reg.name;
    }
    EXPECT_LT(mse[0], 1.02 * mse[2]) << reg.name;
    EXPECT_LT(mse[0], 1.02 * mse[4]) << reg.name;
  }
}

TEST(ThrustScale, BadInputGivesAStatus) {
  ThrustScaleEstimatorD est(0.126, 1.53);
  const double n[2] = {500, std::numeric_limits<double>::quiet_NaN()};
  const double row[2] = {1, 1};
  EXPECT_EQ(est.add(9.81, n, row, 2), Status::kInvalidArgument);
  EXPECT_EQ(est.add(std::numeric_limits<double>::infinity(), n, row, 1), Status::kInvalidArgument);
  EXPECT_EQ(est.add(9.81, nullptr, row, 1), Status::kInvalidArgument);
  EXPECT_EQ(est.add(9.81, n, row, 0), Status::kInvalidArgument);
  const double neg[1] = {-1};
  EXPECT_EQ(est.add(9.81, neg, row, 1), Status::kInvalidArgument);
  EXPECT_EQ(est.samples(), 0);  // nothing accumulated
  // Empty data: a status and a message, no estimate.
  ThrustScaleResult<double> r = est.estimate();
  EXPECT_EQ(r.status, Status::kNotAvailable);
  EXPECT_FALSE(r.message.empty());
  // Zero signal: no scale is observable.
  for (int i = 0; i < 10; ++i) est.add_pair(0.0, 0.0, 1.0);
  r = est.estimate();
  EXPECT_EQ(r.status, Status::kNumericalError);
  EXPECT_FALSE(r.message.empty());
  // Bad noise parameters.
  ThrustScaleEstimatorD bad(-1.0, 1.0);
  bad.add_pair(1, 1, 0);
  bad.add_pair(2, 2, 0);
  r = bad.estimate();
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_FALSE(r.message.empty());
}

TEST(ThrustScale, ExactFMeansLeastSquares) {
  // sigma_f = 0: the ML estimate is least squares of a on f.
  ThrustScaleEstimatorD est(0.1, 0.0);
  est.add_pair(2.1, 1.0, 0.0);
  est.add_pair(3.9, 2.0, 0.0);
  est.add_pair(6.0, 3.0, 0.0);
  const ThrustScaleResult<double> r = est.estimate();
  ASSERT_EQ(r.status, Status::kOk);
  EXPECT_NEAR(r.k_T, (2.1 + 7.8 + 18.0) / 14.0, 1e-14);
}

}  // namespace
}  // namespace flatrate
