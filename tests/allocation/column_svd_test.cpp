// The allocator's thin SVD (detail/column_svd.hpp, one-sided Jacobi) against Eigen's JacobiSVD
// (the reference): singular values, the pseudo-inverse, orthogonality of U and V, on random
// tall matrices of the allocator's shapes (num = 3..12 rows, 1..4 columns), rank-deficient and
// ill-conditioned ones, zero rows (failed rotors) and non-finite data.
#include "flatrate/allocation/detail/column_svd.hpp"

#include <gtest/gtest.h>

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

namespace flatrate {
namespace {

using MatW = Eigen::Matrix<double, 12, 4>;

// W (rows x cols) = A with singular values spread over `decades`, by Q1 diag Q2ᵀ.
Eigen::MatrixXd random_matrix(std::mt19937& rng, int rows, int cols, double decades) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::MatrixXd G1(rows, cols), G2(cols, cols);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) G1(i, j) = n(rng);
  for (int i = 0; i < cols; ++i)
    for (int j = 0; j < cols; ++j) G2(i, j) = n(rng);
  const Eigen::MatrixXd Q1 = Eigen::HouseholderQR<Eigen::MatrixXd>(G1).householderQ() * Eigen::MatrixXd::Identity(rows, cols);
  const Eigen::MatrixXd Q2 = Eigen::HouseholderQR<Eigen::MatrixXd>(G2).householderQ();
  Eigen::VectorXd s(cols);
  std::uniform_real_distribution<double> u(-decades, 0.0);
  for (int j = 0; j < cols; ++j) s(j) = std::pow(10.0, u(rng));
  return Q1 * s.asDiagonal() * Q2.transpose();
}

struct Thin {
  bool ok;
  Eigen::MatrixXd W, V;
  Eigen::VectorXd sigma;
};

template <class Scalar>
Thin thin(const Eigen::MatrixXd& A) {
  Eigen::Matrix<Scalar, 12, 4> W;
  W.setConstant(Scalar(7));  // storage beyond the used block must not matter
  W.topLeftCorner(A.rows(), A.cols()) = A.cast<Scalar>();
  Eigen::Matrix<Scalar, 4, 4> V;
  Eigen::Matrix<Scalar, 4, 1> s;
  const int r = static_cast<int>(A.rows()), c = static_cast<int>(A.cols());
  Thin t;
  t.ok = detail::column_svd<Scalar>(W, r, c, V, s);
  t.W = W.topLeftCorner(r, c).template cast<double>();
  t.V = V.topLeftCorner(c, c).template cast<double>();
  t.sigma = s.head(c).template cast<double>();
  return t;
}

TEST(ColumnSvd, AgreesWithEigensJacobiSvdOnTheAllocatorsShapes) {
  std::mt19937 rng(23);
  double worst_sigma = 0, worst_pinv = 0, worst_orth = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const int cols = 1 + trial % 4;
    const int rows = std::max(cols, 3 + (trial / 4) % 10);
    const Eigen::MatrixXd A = random_matrix(rng, rows, cols, 3.0);  // condition up to 1e3
    const Thin t = thin<double>(A);
    ASSERT_TRUE(t.ok);
    Eigen::JacobiSVD<Eigen::MatrixXd> ref(A, Eigen::ComputeThinU | Eigen::ComputeThinV);
    Eigen::VectorXd s = t.sigma;
    std::sort(s.data(), s.data() + s.size(), std::greater<double>());
    const Eigen::VectorXd& sr = ref.singularValues();
    worst_sigma = std::max(worst_sigma, ((s - sr).array().abs() / sr.array()).maxCoeff());
    // A V = W, V orthogonal, W's columns orthogonal
    EXPECT_LT((A * t.V - t.W).norm(), 1e-14 * A.norm());
    worst_orth = std::max(worst_orth, (t.V.transpose() * t.V - Eigen::MatrixXd::Identity(cols, cols)).norm());
    const Eigen::MatrixXd U = t.W * t.sigma.cwiseInverse().asDiagonal();
    worst_orth = std::max(worst_orth, (U.transpose() * U - Eigen::MatrixXd::Identity(cols, cols)).norm());
    // pseudo-inverse of Aᵀ (what the allocator forms): W S^-2 Vᵀ against the reference's U S^-1 Vᵀ
    const Eigen::MatrixXd P = t.W * t.sigma.array().square().inverse().matrix().asDiagonal() * t.V.transpose();
    const Eigen::MatrixXd Pr = ref.matrixU() * sr.cwiseInverse().asDiagonal() * ref.matrixV().transpose();
    worst_pinv = std::max(worst_pinv, (P - Pr).norm() / Pr.norm());
  }
  // relative to the condition number (<= 1e3) times double's epsilon
  EXPECT_LT(worst_sigma, 1e-12);
  EXPECT_LT(worst_pinv, 1e-12);
  EXPECT_LT(worst_orth, 1e-13);
}

TEST(ColumnSvd, FloatKeepsTheRelativeAccuracyOfItsSingularValues) {
  std::mt19937 rng(5);
  double worst = 0;
  for (int trial = 0; trial < 500; ++trial) {
    const int cols = 1 + trial % 4;
    const Eigen::MatrixXd A = random_matrix(rng, std::max(cols, 4 + trial % 3), cols, 1.7);  // condition <= 50
    const Thin t = thin<float>(A.cast<float>().cast<double>());
    ASSERT_TRUE(t.ok);
    Eigen::JacobiSVD<Eigen::MatrixXd> ref(A.cast<float>().cast<double>());
    Eigen::VectorXd s = t.sigma;
    std::sort(s.data(), s.data() + s.size(), std::greater<double>());
    worst = std::max(worst, ((s - ref.singularValues()).array().abs() / ref.singularValues().array()).maxCoeff());
  }
  // one-sided Jacobi: relative error of each singular value O(n eps), whatever its size
  // (a solve through AᵀA would lose condition^2 eps = 1.5e-4 here)
  EXPECT_LT(worst, 2e-6);
}

TEST(ColumnSvd, RankDeficiencyShowsAsAZeroSingularValueAndZeroRowsStayZero) {
  // a hexacopter-like 6 x 4 with column 3 = column 0 + column 1 (rank 3), and rotor 2 failed
  // (its row zero): the zero row stays exactly zero through the rotations
  std::mt19937 rng(11);
  Eigen::MatrixXd A = random_matrix(rng, 6, 4, 1.0);
  A.col(3) = A.col(0) + A.col(1);
  A.row(2).setZero();
  const Thin t = thin<double>(A);
  ASSERT_TRUE(t.ok);
  EXPECT_LT(t.sigma.minCoeff(), 1e-14 * t.sigma.maxCoeff());
  EXPECT_EQ(t.W.row(2).norm(), 0.0);
  Eigen::MatrixXd Z = Eigen::MatrixXd::Zero(5, 3);  // all zero: sigma 0, converged
  const Thin z = thin<double>(Z);
  EXPECT_TRUE(z.ok);
  EXPECT_EQ(z.sigma.maxCoeff(), 0.0);
}

TEST(ColumnSvd, NonFiniteDataAreRefused) {
  Eigen::MatrixXd A = Eigen::MatrixXd::Identity(6, 4);
  A(1, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(thin<double>(A).ok);
  A(1, 1) = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(thin<double>(A).ok);
}

}  // namespace
}  // namespace flatrate
