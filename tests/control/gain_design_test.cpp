#include "flatrate/control/gain_design.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace flatrate {
namespace {

template <class Scalar>
class GainDesignTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(GainDesignTest, Scalars);

template <class S>
double ptol() {
  return sizeof(S) == 4 ? 1e-3 : 1e-9;
}

// Poles expected, sorted as the library sorts them (imaginary part, then real part).
template <class S>
void expect_poles(const ChannelPoles<S>& got, std::vector<std::complex<double>> want, double tol) {
  ASSERT_EQ(got.count, static_cast<int>(want.size()));
  std::sort(want.begin(), want.end(), [](auto a, auto b) {
    return a.imag() < b.imag() || (a.imag() == b.imag() && a.real() < b.real());
  });
  for (int i = 0; i < got.count; ++i) {
    EXPECT_NEAR(got.poles[static_cast<std::size_t>(i)].real(), want[static_cast<std::size_t>(i)].real(), tol) << i;
    EXPECT_NEAR(got.poles[static_cast<std::size_t>(i)].imag(), want[static_cast<std::size_t>(i)].imag(), tol) << i;
  }
}

TYPED_TEST(GainDesignTest, JerkChannelPlacementGivesRequestedPoles) {
  using S = TypeParam;
  const double cases[4][3] = {{4, 0.8, 1}, {2, 0.5, 2}, {10, 0.3, 0.5}, {1, 0.99, 3}};
  for (const auto& c : cases) {
    const GainDesign<S> d = place_jerk_channel<S>(S(c[0]), S(c[1]), S(c[2]));
    ASSERT_EQ(d.status, Status::kOk);
    const double w = c[0], z = c[1], a = c[2], wd = w * std::sqrt(1 - z * z);
    // poles reported by the design and those of the closed-loop matrix built from the gains
    const std::vector<std::complex<double>> want = {{-z * w, wd}, {-z * w, -wd}, {-a * w, 0}};
    expect_poles(d.poles, want, ptol<S>() * w * 10);
    expect_poles(jerk_channel_poles(d.gains), want, ptol<S>() * w * 10);
  }
}

TYPED_TEST(GainDesignTest, AccelerationChannelPlacementGivesRequestedPoles) {
  using S = TypeParam;
  const GainDesign<S> d = place_acceleration_channel<S>(S(3), S(0.6));
  ASSERT_EQ(d.status, Status::kOk);
  expect_poles(d.poles, {{-1.8, 2.4}, {-1.8, -2.4}}, ptol<S>() * 10);
  EXPECT_NEAR(d.gains.k_p, 9.0, 1e-5);
  EXPECT_NEAR(d.gains.k_v, 3.6, 1e-5);
}

TYPED_TEST(GainDesignTest, BadParametersAreRejected) {
  using S = TypeParam;
  EXPECT_EQ(place_jerk_channel<S>(S(-1), S(0.5)).status, Status::kInvalidArgument);
  EXPECT_EQ(place_jerk_channel<S>(S(1), S(NAN)).status, Status::kInvalidArgument);
  EXPECT_EQ(place_acceleration_channel<S>(S(0), S(0.5)).status, Status::kInvalidArgument);
  EXPECT_EQ(lqr_jerk_channel<S>(S(1), S(0), S(0), S(0)).status, Status::kInvalidArgument);
  EXPECT_EQ(lqr_acceleration_channel<S>(S(-1), S(0), S(1)).status, Status::kInvalidArgument);
}

// LQR on the triple integrator with cost q e_p^2 + r u^2: the closed-loop poles are the
// left-half-plane roots of s^6 = q / r (symmetric root locus), i.e. a Butterworth pattern
// of radius (q/r)^(1/6) at 180 and +-120 degrees.
TYPED_TEST(GainDesignTest, LqrJerkChannelGivesButterworthPoles) {
  using S = TypeParam;
  for (double q : {1.0, 64.0, 4096.0, 0.01}) {
    const GainDesign<S> d = lqr_jerk_channel<S>(S(q), S(0), S(0), S(1));
    ASSERT_EQ(d.status, Status::kOk) << q;
    const double rho = std::pow(q, 1.0 / 6.0);
    expect_poles(d.poles, {{-rho, 0}, {-rho / 2, rho * std::sqrt(3) / 2}, {-rho / 2, -rho * std::sqrt(3) / 2}},
                 (sizeof(S) == 4 ? 1e-2 : 1e-7) * rho);
    // closed form: k = [rho^3, 2 rho^2, 2 rho]
    EXPECT_NEAR(d.gains.k_p, rho * rho * rho, (sizeof(S) == 4 ? 1e-2 : 1e-7) * rho * rho * rho);
    EXPECT_NEAR(d.gains.k_v, 2 * rho * rho, (sizeof(S) == 4 ? 1e-2 : 1e-7) * rho * rho);
    EXPECT_NEAR(d.gains.k_a, 2 * rho, (sizeof(S) == 4 ? 1e-2 : 1e-7) * rho);
  }
}

// Double integrator: k_p = sqrt(q/r), k_v = sqrt(2 k_p + q_v/r); poles of s^4 = -q/r.
TYPED_TEST(GainDesignTest, LqrAccelerationChannelMatchesClosedForm) {
  using S = TypeParam;
  for (double q : {1.0, 16.0, 100.0}) {
    for (double qv : {0.0, 2.0}) {
      const GainDesign<S> d = lqr_acceleration_channel<S>(S(q), S(qv), S(1));
      ASSERT_EQ(d.status, Status::kOk);
      const double kp = std::sqrt(q), kv = std::sqrt(2 * kp + qv);
      EXPECT_NEAR(d.gains.k_p, kp, (sizeof(S) == 4 ? 1e-3 : 1e-9) * kp);
      EXPECT_NEAR(d.gains.k_v, kv, (sizeof(S) == 4 ? 1e-3 : 1e-9) * kv);
      if (qv == 0.0) {
        const double rho = std::pow(q, 0.25) / std::sqrt(2.0);
        expect_poles(d.poles, {{-rho, rho}, {-rho, -rho}}, (sizeof(S) == 4 ? 1e-3 : 1e-8) * (1 + rho));
      }
    }
  }
}

// General weights: the Riccati residual vanishes and the loop is stable.
TEST(GainDesign, CareResidualIsSmallForGeneralWeights) {
  Eigen::Matrix3d A;
  A << 0, 1, 0, 0, 0, 1, 0, 0, 0;
  const Eigen::Vector3d B(0, 0, 1);
  for (double qv : {0.0, 1.0, 30.0})
    for (double qa : {0.0, 0.5, 10.0}) {
      const Eigen::Matrix3d Q = Eigen::Vector3d(50, qv, qa).asDiagonal();
      const Eigen::Matrix<double, 1, 3> K0(1, 3, 3);  // poles at -1 (triple): stabilizing
      const CareSolution<double, 3, 1> s = solve_care<double, 3, 1>(A, B, Q, Eigen::Matrix<double, 1, 1>(0.2), K0);
      ASSERT_EQ(s.status, Status::kOk);
      EXPECT_LT(s.residual, 1e-9 * (1 + s.P.norm()));
      EXPECT_LT((s.P - s.P.transpose()).norm(), 1e-12);
      const GainDesign<double> d = lqr_jerk_channel<double>(50, qv, qa, 0.2);
      for (int i = 0; i < 3; ++i) EXPECT_LT(d.poles.poles[static_cast<std::size_t>(i)].real(), 0.0);
      EXPECT_NEAR(d.gains.k_p, s.K(0, 0), 1e-8 * s.K(0, 0));
    }
}

}  // namespace
}  // namespace flatrate
