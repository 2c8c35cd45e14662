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
      // k_T: 0.3 %, not the white-noise 0.03 %: with the accelerometer bias free, the mean of
      // A_4 n^2 no longer informs k_T (closed form: ThrustSigmaWithTheBiasFreeIsTheClosedForm)
      EXPECT_LT(r.sigma(a), (a < 3 ? 0.01 : 0.003) * o.k(a)) << "parameter " << a;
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
  FitOptions f = options_for(o, L);
  f.accel_bias = false;  // the ML estimator has no bias term: the same model
  const FitResult r = fit_lumped_parameters(to_flight_log(L), f);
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

// sigma(k_T) with the accelerometer bias free: the linear model a = k f + b + e, Var e = s^2,
// has Var k = s^2 / sum (f_i - mean f)^2 (the bias takes the mean), against the white-noise
// s^2 / sum f_i^2 without it. s^2 = sigma_a^2 + k^2 Var f (eq 19 propagated, per sample).
TEST(Fit, ThrustSigmaWithTheBiasFreeIsTheClosedForm) {
  testing_synthetic::SyntheticOptions o;
  o.duration = 2.0;
  const auto L = make_log(44u, o);
  FitOptions f = options_for(o, L);
  const FitResult with = fit_lumped_parameters(to_flight_log(L), f);
  f.accel_bias = false;
  const FitResult without = fit_lumped_parameters(to_flight_log(L), f);
  ASSERT_EQ(with.status, Status::kOk) << with.message.c_str();
  ASSERT_EQ(without.status, Status::kOk) << without.message.c_str();
  const Eigen::Matrix<double, 6, 1> row = L.A.row(3).transpose();
  const Eigen::Index N = L.t.size();
  Eigen::VectorXd fi(N), wi(N);  // de-biased A_4 n^2 and 1 / s_i^2
  for (Eigen::Index i = 0; i < N; ++i) {
    double f_sum = 0, var_sum = 0;
    for (int j = 0; j < 6; ++j) {
      const SquaredSpeedMoments<double> q = squared_speed_moments(L.n_meas(i, j), L.sigma_m);
      f_sum += row(j) * (L.n_meas(i, j) * L.n_meas(i, j) - q.bias);
      var_sum += row(j) * row(j) * q.variance;
    }
    fi(i) = f_sum;
    wi(i) = 1.0 / (o.sigma_accel * o.sigma_accel + o.k(3) * o.k(3) * var_sum);
  }
  const double f_mean = (wi.array() * fi.array()).sum() / wi.sum();
  const double sigma_free = 1.0 / std::sqrt((wi.array() * (fi.array() - f_mean).square()).sum());
  const double sigma_fixed = 1.0 / std::sqrt((wi.array() * fi.array().square()).sum());
  EXPECT_NEAR(with.sigma(3), sigma_free, 0.05 * sigma_free);
  EXPECT_NEAR(without.sigma(3), sigma_fixed, 0.05 * sigma_fixed);
  EXPECT_GT(with.sigma(3), 3.0 * without.sigma(3));  // the mean of f no longer informs k_T
  EXPECT_NEAR(with.accel_bias, 0.0, 4 * with.accel_bias_sigma);
}

// A constant accelerometer error (the bias the EKF left): with b_z estimated the truth is
// within the returned sigma; with the white-noise model it is outside 3 sigma.
TEST(Fit, AccelerometerBiasIsEstimatedAndCovered) {
  testing_synthetic::SyntheticOptions o;
  o.duration = 4.0;
  o.accel_bias = 0.01;  // [m/s^2]: 0.1 % of g, ~10 white-noise sigma of k_T over 4 s
  const auto L = make_log(45u, o);
  FitOptions f = options_for(o, L);
  const FitResult with = fit_lumped_parameters(to_flight_log(L), f);
  f.accel_bias = false;
  const FitResult without = fit_lumped_parameters(to_flight_log(L), f);
  ASSERT_EQ(with.status, Status::kOk) << with.message.c_str();
  ASSERT_EQ(without.status, Status::kOk) << without.message.c_str();
  EXPECT_NEAR(with.k(3), o.k(3), 3 * with.sigma(3));
  EXPECT_NEAR(with.accel_bias, o.accel_bias, 3 * with.accel_bias_sigma);
  EXPECT_GT(std::abs(without.k(3) - o.k(3)), 3 * without.sigma(3));  // outside its 3 sigma
}

// Yaw damped as the plant's rotor drag damps it (w_z' = k_wz A_3 n^2 - d_z w_z): with d_z
// estimated, k_wz and d_z come out within their sigma of the synthetic truth; eq (20) alone
// biases k_wz outside its 3 sigma. Roll and pitch are undamped and unaffected.
TEST(Fit, YawDampingIsEstimatedAndRemovesTheBiasOfKwz) {
  testing_synthetic::SyntheticOptions o;
  o.duration = 4.0;
  o.yaw_damping = 0.5;  // [1/s]
  const auto L = make_log(46u, o);
  FitOptions f = options_for(o, L);
  const FitResult with = fit_lumped_parameters(to_flight_log(L), f);
  f.yaw_damping = false;
  const FitResult without = fit_lumped_parameters(to_flight_log(L), f);
  ASSERT_EQ(with.status, Status::kOk) << with.message.c_str();
  ASSERT_EQ(without.status, Status::kOk) << without.message.c_str();
  std::printf("[ fit ] damped yaw: k_wz error %+.3f %% (sigma %.3f %%), d_z %.4f +- %.4f 1/s; without d_z: %+.3f %% (sigma %.3f %%)\n",
              100 * (with.k(2) / o.k(2) - 1), 100 * with.sigma(2) / o.k(2), with.yaw_damping, with.yaw_damping_sigma,
              100 * (without.k(2) / o.k(2) - 1), 100 * without.sigma(2) / o.k(2));
  EXPECT_NEAR(with.k(2), o.k(2), 3 * with.sigma(2));
  EXPECT_NEAR(with.yaw_damping, o.yaw_damping, 3 * with.yaw_damping_sigma);
  EXPECT_GT(std::abs(without.k(2) - o.k(2)), 3 * without.sigma(2));  // outside its 3 sigma
  for (int a = 0; a < 2; ++a) EXPECT_NEAR(with.k(a), o.k(a), 4 * with.sigma(a)) << "parameter " << a;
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

// The rotor drag inputs (FlightLog::f_xy, gyro_B, rotor_p_B, rotor_axis_B) and fit_rotor_drag.
TEST_F(FitBadInput, DragInputs) {
  const Eigen::Index N = log_.t.size();
  const Eigen::Index R = log_.rotor_speeds.cols();
  log_.f_xy = Eigen::MatrixX2d::Zero(N - 1, 2);
  FitResult r = fit_lumped_parameters(log_);
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_TRUE(contains(r, "length mismatch") && contains(r, "f_xy")) << r.message.c_str();
  SetUp();
  log_.f_xy = Eigen::MatrixX2d::Zero(N, 2);
  log_.f_xy(7, 1) = std::numeric_limits<double>::quiet_NaN();
  r = fit_lumped_parameters(log_);
  EXPECT_TRUE(contains(r, "f_xy(7, 1) is not finite")) << r.message.c_str();
  SetUp();
  log_.rotor_p_B = Eigen::Matrix3Xd::Zero(3, R - 1);
  r = fit_lumped_parameters(log_);
  EXPECT_TRUE(contains(r, "rotor_p_B must be 3 x 6")) << r.message.c_str();
  SetUp();
  log_.rotor_axis_B = Eigen::Matrix3Xd::Constant(3, R, 1.0);
  r = fit_lumped_parameters(log_);
  EXPECT_EQ(r.status, Status::kInvalidArgument);
  EXPECT_TRUE(contains(r, "rotor_axis_B column 0 is not a unit vector")) << r.message.c_str();
  SetUp();
  log_.gyro_B = Eigen::MatrixX3d::Zero(3, 3);
  r = fit_lumped_parameters(log_);
  EXPECT_TRUE(contains(r, "gyro_B")) << r.message.c_str();

  // the drag fit needs f_xy; bad options and a log without thrust are named
  SetUp();
  DragFitResult d = fit_rotor_drag(log_);
  EXPECT_EQ(d.status, Status::kInvalidArgument);
  EXPECT_NE(std::string(d.message.c_str()).find("no f_xy"), std::string::npos) << d.message.c_str();
  log_.f_xy = Eigen::MatrixX2d::Zero(N, 2);
  DragFitOptions o;
  o.window = -1;
  d = fit_rotor_drag(log_, o);
  EXPECT_EQ(d.status, Status::kInvalidArgument);
  EXPECT_NE(std::string(d.message.c_str()).find("window must be positive"), std::string::npos) << d.message.c_str();
  log_.rotor_speeds.setZero();
  d = fit_rotor_drag(log_);
  EXPECT_EQ(d.status, Status::kNumericalError);
  EXPECT_NE(std::string(d.message.c_str()).find("no thrust"), std::string::npos) << d.message.c_str();
}

}  // namespace
}  // namespace flatrate
