// Tests of include/flatrate/estimation/rate_gain_ekf.hpp: the 2-state EKF of eq (20)-(21).
#include "flatrate/estimation/rate_gain_ekf.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>

#include "synthetic.hpp"

namespace flatrate {
namespace {

using testing_synthetic::make_log;
using testing_synthetic::test_cases;

struct EkfRun {
  double k, sigma_k, nis;  // final estimate, its sigma, mean normalized innovation squared
};

EkfRun run_axis(const testing_synthetic::SyntheticLog& L, const testing_synthetic::SyntheticOptions& o, int axis,
                double k0) {
  RateGainEkfOptions<double> eo;
  eo.sigma_gyro = o.sigma_gyro;
  eo.sigma_m = L.sigma_m;
  eo.k0 = k0;
  eo.sigma_k0 = o.k(axis);  // a wide prior: 100 % of the true value
  eo.omega0 = L.w_meas(0, axis);
  eo.sigma_omega0 = 3 * o.sigma_gyro;
  RateGainEkfD ekf;
  EXPECT_TRUE(ekf.init(eo).ok());
  const Eigen::Matrix<double, 6, 1> row = L.A.row(axis).transpose();
  double nis = 0;
  long count = 0;
  for (Eigen::Index i = 1; i < L.t.size(); ++i) {
    const Eigen::Matrix<double, 6, 1> n = L.n_meas.row(i - 1).transpose();
    EXPECT_EQ(ekf.predict(L.t(i) - L.t(i - 1), n.data(), row.data(), 6), Status::kOk);
    EXPECT_EQ(ekf.update(L.w_meas(i, axis)), Status::kOk);
    if (i > 500) {  // after the transient
      nis += ekf.last_innovation() * ekf.last_innovation() / ekf.last_innovation_variance();
      ++count;
    }
  }
  return {ekf.k(), ekf.sigma_k(), nis / static_cast<double>(count)};
}

TEST(RateGainEkf, RecoversEachAxisGainWithinItsSigma) {
  // The paper (Fig. 5): a few seconds at about +-2 rad/s suffice. Synthetic FireFly flight,
  // 5 s, k = the paper's values, ADIS16448 gyro noise, FireFly rotor speed quantization.
  const int cases = test_cases(4);
  for (int c = 0; c < cases; ++c) {
    testing_synthetic::SyntheticOptions o;
    const auto L = make_log(200u + static_cast<unsigned>(c), o);
    for (int axis = 0; axis < 3; ++axis) {
      const double k = o.k(axis);
      for (double start : {0.5, 2.0}) {  // from below and from above
        const EkfRun r = run_axis(L, o, axis, start * k);
        EXPECT_NEAR(r.k, k, 4 * r.sigma_k) << "case " << c << " axis " << axis << " start " << start;
        EXPECT_LT(r.sigma_k, 0.02 * k) << "axis " << axis;  // better than 2 % after 5 s
        // Filter consistency: mean normalized innovation squared near 1.
        EXPECT_GT(r.nis, 0.8) << "axis " << axis;
        EXPECT_LT(r.nis, 1.25) << "axis " << axis;
        if (c == 0 && start == 0.5)
          std::printf("[ axis %d ] k = %.4e (true %.4e), error %.2f %%, sigma %.2f %%, NIS %.3f\n", axis, r.k, k,
                      100 * (r.k - k) / k, 100 * r.sigma_k / k, r.nis);
      }
    }
  }
}

TEST(RateGainEkf, PredictionIsEq20) {
  // One step by hand: w+ = w + dt k A_i (n^2 - sigma_m^2), F = [1 dt u; 0 1].
  RateGainEkfOptions<double> o;
  o.omega0 = 0.3;
  o.k0 = 5e-5;
  o.sigma_m = 1.5;
  o.q_omega = 0;
  RateGainEkfD ekf(o);
  const double n[3] = {500, 510, 490}, row[3] = {1, -1, 0.5};
  ASSERT_EQ(ekf.predict(1e-3, n, row, 3), Status::kOk);
  const double u = (500 * 500 - 2.25) - (510 * 510 - 2.25) + 0.5 * (490 * 490 - 2.25);
  EXPECT_NEAR(ekf.omega(), 0.3 + 1e-3 * 5e-5 * u, 1e-15);
  EXPECT_EQ(ekf.k(), 5e-5);
  const double var_u = 4 * 2.25 * (500 * 500 + 510 * 510 + 0.25 * 490 * 490) + 0.8 * 2.25 * 2.25 * (1 + 1 + 0.25);
  const double p00 = o.sigma_omega0 * o.sigma_omega0 + std::pow(1e-3 * u, 2) * o.sigma_k0 * o.sigma_k0 +
                     std::pow(1e-3 * 5e-5, 2) * var_u;
  EXPECT_NEAR(ekf.covariance()(0, 0), p00, 1e-12 * p00);
  EXPECT_NEAR(ekf.covariance()(0, 1), 1e-3 * u * o.sigma_k0 * o.sigma_k0, 1e-20);
}

TEST(RateGainEkf, BadInputGivesAStatusAndLeavesTheFilterUnchanged) {
  RateGainEkfD ekf;
  const auto x = ekf.state();
  const auto P = ekf.covariance();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double n[2] = {500, nan}, good[2] = {500, 500}, row[2] = {1, -1};
  EXPECT_EQ(ekf.predict(1e-3, n, row, 2), Status::kInvalidArgument);
  EXPECT_EQ(ekf.predict(0.0, good, row, 2), Status::kInvalidArgument);
  EXPECT_EQ(ekf.predict(-1e-3, good, row, 2), Status::kInvalidArgument);
  EXPECT_EQ(ekf.predict(nan, good, row, 2), Status::kInvalidArgument);
  EXPECT_EQ(ekf.predict(1e-3, nullptr, row, 2), Status::kInvalidArgument);
  EXPECT_EQ(ekf.predict(1e-3, good, row, 0), Status::kInvalidArgument);
  EXPECT_EQ(ekf.update(nan), Status::kInvalidArgument);
  EXPECT_EQ(ekf.update(std::numeric_limits<double>::infinity()), Status::kInvalidArgument);
  EXPECT_EQ(ekf.state(), x);
  EXPECT_EQ(ekf.covariance(), P);
  // Invalid options: an error with a message, and the filter refuses to run.
  RateGainEkfOptions<double> bad;
  bad.sigma_gyro = -1;
  const Error e = ekf.init(bad);
  EXPECT_EQ(e.status, Status::kInvalidArgument);
  EXPECT_FALSE(e.message.empty());
  EXPECT_EQ(ekf.predict(1e-3, good, row, 2), Status::kInvalidArgument);
  EXPECT_EQ(ekf.update(0.0), Status::kInvalidArgument);
}

TEST(RateGainEkf, FloatCompilesAndRuns) {
  RateGainEkf<float> ekf;
  const float n[2] = {500.f, 400.f}, row[2] = {1.f, -1.f};
  EXPECT_EQ(ekf.predict(1e-3f, n, row, 2), Status::kOk);
  EXPECT_EQ(ekf.update(0.01f), Status::kOk);
  EXPECT_TRUE(std::isfinite(ekf.k()));
}

}  // namespace
}  // namespace flatrate
