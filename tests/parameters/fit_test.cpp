// Tests of include/flatrate/fit.hpp (src/fit.cpp): the Ceres batch fit of k (eq 18).
#include "flatrate/fit.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "flatrate/estimation/thrust_estimator.hpp"
#include "synthetic.hpp"

namespace flatrate {
namespace {

using testing_synthetic::make_log;
using testing_synthetic::test_cases;

bool contains(const FitResult& r, const char* text) {
  return std::string(r.message.c_str()).find(text) != std::string::npos;
}

FlightLog to_flight_log(const testing_synthetic::SyntheticLog& L) {
  FlightLog log;
  log.t = L.t;
  log.w_B = L.w_meas;
  log.a_z = L.a_z;
  log.rotor_speeds = L.n_meas;
  log.allocation = L.A;
  return log;
}

FitOptions options_for(const testing_synthetic::SyntheticOptions& o, const testing_synthetic::SyntheticLog& L) {
  FitOptions f;
  f.sigma_gyro = o.sigma_gyro;
  f.sigma_accel = o.sigma_accel;
  f.sigma_m = L.sigma_m;
  return f;
}

TEST(Fit, RecoversAllFourParametersWithHonestCovariance) {
  const int cases = test_cases(4);
  Eigen::Vector4d sum_z2 = Eigen::Vector4d::Zero();
  for (int c = 0; c < cases; ++c) {
    testing_synthetic::SyntheticOptions o;
    o.duration = 4.0;
    const auto L = make_log(300u + static_cast<unsigned>(c), o);
    const FitResult r = fit_lumped_parameters(to_flight_log(L), options_for(o, L));
    ASSERT_EQ(r.status, Status::kOk) << r.message.c_str();
    EXPECT_EQ(r.windows, 80);  // 4 s in 0.05 s windows
    EXPECT_LT(r.final_cost, r.initial_cost + 1e-9);
    for (int a = 0; a < 4; ++a) {
      // Tolerance from the noise: 4 sigma of the returned covariance.
      EXPECT_NEAR(r.k(a), o.k(a), 4 * r.sigma(a)) << "case " << c << " parameter " << a;
      EXPECT_LT(r.sigma(a), (a < 3 ? 0.01 : 0.001) * o.k(a)) << "parameter " << a;
      sum_z2(a) += std::pow((r.k(a) - o.k(a)) / r.sigma(a), 2);
    }
    // Covariance symmetric positive definite.
    EXPECT_LT((r.covariance - r.covariance.transpose()).cwiseAbs().maxCoeff(), 1e-6 * r.covariance.cwiseAbs().maxCoeff());
    EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d>(r.covariance).eigenvalues().minCoeff(), 0.0);
    if (c == 0)
      std::printf("[ fit ] k = [%.4e %.4e %.4e %.4e], error %% = [%+.3f %+.3f %+.3f %+.4f], sigma %% = [%.3f %.3f %.3f "
                  "%.4f], %d iterations\n",
                  r.k(0), r.k(1), r.k(2), r.k(3), 100 * (r.k(0) / o.k(0) - 1), 100 * (r.k(1) / o.k(1) - 1),
                  100 * (r.k(2) / o.k(2) - 1), 100 * (r.k(3) / o.k(3) - 1), 100 * r.sigma(0) / o.k(0),
                  100 * r.sigma(1) / o.k(1), 100 * r.sigma(2) / o.k(2), 100 * r.sigma(3) / o.k(3), r.iterations);
  }
  // The reported sigmas are honest: RMS normalized error near 1 per parameter (loose:
  // few cases, chi-square with `cases` degrees of freedom).
  for (int a = 0; a < 4; ++a) EXPECT_LT(std::sqrt(sum_z2(a) / cases), 2.0) << "parameter " << a;
}

TEST(Fit, ThrustPartAgreesWithTheOnlineMlEstimator) {
  testing_synthetic::SyntheticOptions o;
  o.duration = 2.0;
  const auto L = make_log(42u, o);
  const FitResult r = fit_lumped_parameters(to_flight_log(L), options_for(o, L));
  ASSERT_EQ(r.status, Status::kOk) << r.message.c_str();
  ThrustScaleEstimatorD est(o.sigma_accel, L.sigma_m);
  const Eigen::Matrix<double, 6, 1> row = L.A.row(3).transpose();
  for (Eigen::Index i = 0; i < L.t.size(); ++i) {
    const Eigen::Matrix<double, 6, 1> n = L.n_meas.row(i).transpose();
    est.add(L.a_z(i), n.data(), row.data(), 6);
  }
  const ThrustScaleResult<double> e = est.estimate();
  ASSERT_EQ(e.status, Status::kOk);
  // Same likelihood up to using the per-sample instead of the mean variance of f.
  EXPECT_NEAR(r.k(3), e.k_T, 0.2 * e.sigma);
  EXPECT_NEAR(r.sigma(3), e.sigma, 0.05 * e.sigma);
}

TEST(Fit, ExplicitInitialGuessGivesTheSameAnswer) {
  testing_synthetic::SyntheticOptions o;
  o.duration = 2.0;
  const auto L = make_log(43u, o);
  FitOptions f = options_for(o, L);
  const FitResult a = fit_lumped_parameters(to_flight_log(L), f);
  f.k_initial = 2.0 * o.k;  // start 100 % off
  const FitResult b = fit_lumped_parameters(to_flight_log(L), f);
  ASSERT_EQ(a.status, Status::kOk) << a.message.c_str();
  ASSERT_EQ(b.status, Status::kOk) << b.message.c_str();
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(a.k(i), b.k(i), 0.05 * a.sigma(i));
}

// --- bad input: a status and a message ----------------------------------------------------
class FitBadInput : public ::testing::Test {
 protected:
  void SetUp() override {
    testing_synthetic::SyntheticOptions o;
    o.duration = 0.5;
    const auto L = make_log(5u, o);
    log_ = to_flight_log(L);
  }
  FlightLog log_;
};

TEST_F(FitBadInput, EmptyLog) {
  const FitResult r = fit_lumped_parameters(FlightLog{});
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_TRUE(contains(r, "no samples")) << r.message.c_str();
}

TEST_F(FitBadInput, NaN) {
  log_.w_B(17, 1) = std::numeric_limits<double>::quiet_NaN();
  FitResult r = fit_lumped_parameters(log_);
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_TRUE(contains(r, "w_B(17, 1) is not finite")) << r.message.c_str();
  SetUp();
  log_.rotor_speeds(3, 2) = std::numeric_limits<double>::infinity();
  r = fit_lumped_parameters(log_);
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_TRUE(contains(r, "rotor_speeds(3, 2)")) << r.message.c_str();
  SetUp();
  log_.a_z(0) = std::numeric_limits<double>::quiet_NaN();
  r = fit_lumped_parameters(log_);
  EXPECT_TRUE(contains(r, "a_z(0, 0)")) << r.message.c_str();
}

TEST_F(FitBadInput, LengthMismatch) {
  log_.a_z.conservativeResize(log_.a_z.size() - 1);
  FitResult r = fit_lumped_parameters(log_);
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_TRUE(contains(r, "length mismatch") && contains(r, "a_z")) << r.message.c_str();
  SetUp();
  log_.w_B.conservativeResize(10, 3);
  r = fit_lumped_parameters(log_);
  EXPECT_TRUE(contains(r, "length mismatch") && contains(r, "w_B")) << r.message.c_str();
  SetUp();
  log_.allocation.conservativeResize(4, 5);
  r = fit_lumped_parameters(log_);
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_TRUE(contains(r, "allocation must be 4 x 6")) << r.message.c_str();
}

TEST_F(FitBadInput, TimeNotIncreasing) {
  log_.t(100) = log_.t(99);
  const FitResult r = fit_lumped_parameters(log_);
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_TRUE(contains(r, "strictly increasing")) << r.message.c_str();
}

TEST_F(FitBadInput, NegativeRotorSpeed) {
  log_.rotor_speeds(5, 0) = -1.0;
  const FitResult r = fit_lumped_parameters(log_);
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_TRUE(contains(r, "negative")) << r.message.c_str();
}

TEST_F(FitBadInput, UnexcitedAxis) {
  // Hover-like log: equal rotor speeds give A_1 n^2 = A_2 n^2 = A_3 n^2 = 0.
  log_.rotor_speeds.setConstant(500.0);
  const FitResult r = fit_lumped_parameters(log_);
  EXPECT_EQ(r.status, Status::kNumericalError);
  EXPECT_TRUE(contains(r, "not excited")) << r.message.c_str();
}

TEST_F(FitBadInput, BadOptions) {
  FitOptions f;
  f.sigma_gyro = 0;
  FitResult r = fit_lumped_parameters(log_, f);
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_TRUE(contains(r, "sigma_gyro")) << r.message.c_str();
  f = FitOptions{};
  f.k_initial << 1e-5, -1, 1e-6, 1e-6;
  r = fit_lumped_parameters(log_, f);
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_TRUE(contains(r, "k_initial")) << r.message.c_str();
}

}  // namespace
}  // namespace flatrate
