#include "flatrate/allocation/allocation_matrix.hpp"

#include <gtest/gtest.h>

#include "geometries.hpp"

namespace flatrate {
namespace {

// With the FireFly numbering (DESIGN.md section 3) the matrix from geometry is eq (15).
TEST(AllocationMatrix, FireflyEqualsEquation15) {
  const RotorGeometryD g = make_firefly<double>();
  const double s = 0.5, c = std::sqrt(3.0) / 2.0;
  Eigen::Matrix<double, 4, 6> eq15;
  eq15 << s, 1, s, -s, -1, -s,  //
      -c, 0, c, c, 0, -c,       //
      -1, 1, -1, 1, -1, 1,      //
      1, 1, 1, 1, 1, 1;
  const AllocationMatrix<double> A = allocation_matrix(g);
  ASSERT_EQ(A.cols(), 6);
  EXPECT_LT((A - eq15).cwiseAbs().maxCoeff(), 1e-12) << A;
  // eq (16) factors, and W = K A
  const Eigen::Vector4d K = allocation_factors(g);
  EXPECT_NEAR(K(0), 0.215 * 8.54858e-6, 1e-15);
  EXPECT_NEAR(K(2), 8.54858e-6 * 0.016, 1e-15);
  EXPECT_NEAR(K(3), 8.54858e-6, 1e-18);
  EXPECT_LT((wrench_matrix(g) - K.asDiagonal() * eq15).cwiseAbs().maxCoeff(), 1e-15);
  // float gives the same matrix
  EXPECT_LT((allocation_matrix(g.cast<float>()).cast<double>() - eq15).cwiseAbs().maxCoeff(), 1e-6);
}

// Lumped parameters (eq 18) against the cross-check of REFERENCES.md (computed there from
// the body inertia alone; ours include the rotors) and the order of the paper's values.
TEST(AllocationMatrix, FireflyLumpedParameters) {
  const Eigen::Vector4d k = lumped_parameters(make_firefly<double>());
  const Eigen::Vector4d cross_check(5.3e-5, 4.0e-5, 1.4e-6, 5.7e-6);
  const Eigen::Vector4d paper(5.5e-5, 4.5e-5, 2.5e-6, 6.7e-6);
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(k(i), cross_check(i), 0.05 * cross_check(i)) << i;
    EXPECT_GT(k(i), 0.4 * paper(i));
    EXPECT_LT(k(i), 1.5 * paper(i));
  }
  EXPECT_NEAR(k(3), 8.54858e-6 / 1.53, 1e-15);
}

// The effectiveness is exact for any inertia: B n^2 = [J^-1 tau; F_z / m] with tau and F
// summed rotor by rotor from first principles.
TEST(AllocationMatrix, EffectivenessMatchesRotorSumsForEveryGeometry) {
  for (const auto& named : test_geometries::built_in()) {
    const RotorGeometryD& g = named.second;
    const AllocationMatrix<double> B = control_effectiveness(g);
    Eigen::VectorXd n2(g.num_rotors);
    for (int i = 0; i < g.num_rotors; ++i) n2(i) = 1e5 * (1 + 0.3 * i);
    Eigen::Vector3d tau = Eigen::Vector3d::Zero();
    double fz = 0;
    for (int i = 0; i < g.num_rotors; ++i) {
      const RotorD& r = g.rotor(i);
      const Eigen::Vector3d F = r.k_n * n2(i) * r.axis_B;
      tau += r.p_B.cross(F) - r.spin * r.k_m * F;
      fz += F.z();
    }
    const Eigen::Vector4d u = B * n2;
    const Eigen::Vector3d w_dot = g.inertia.inverse() * tau;
    EXPECT_LT((u.head<3>() - w_dot).norm(), 1e-12 * (1 + w_dot.norm())) << named.first;
    EXPECT_NEAR(u(3), fz / g.mass, 1e-12) << named.first;
    // with a diagonal inertia, diag(k) A is the same matrix (eq 18)
    if (g.inertia.isDiagonal()) {
      EXPECT_LT((lumped_parameters(g).asDiagonal() * allocation_matrix(g) - B).cwiseAbs().maxCoeff(),
                1e-12 * B.cwiseAbs().maxCoeff())
          << named.first;
    }
  }
}

}  // namespace
}  // namespace flatrate
