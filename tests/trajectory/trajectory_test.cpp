// Tests of include/flatrate/trajectory/trajectory.hpp: sampling against the coefficients
// in seconds, exact time scaling, split and append, batch sampling, CSV and JSON export.
#include "flatrate/trajectory/trajectory.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "flatrate/trajectory/solver.hpp"

namespace {

using namespace flatrate::trajectory;
using MatX = Eigen::MatrixXd;

SolveResult<9> example() {
  MatX w(4, 4);
  w << 0, 1, 2, 2.5,  //
      0, 1, 0, -1,    //
      0, 0.5, 1, 1,   //
      0, 1, 2, 1;
  return solve<9>(make_waypoint_problem<double>(w, Cost::kSnap, 4), {0.7, 1.3, 2.0});
}

TEST(Trajectory, SampleMatchesCoefficientsInSecondsAndFiniteDifferences) {
  const auto r = example();
  ASSERT_TRUE(r.ok());
  const auto& tr = r.trajectory;
  for (double t : {0.0, 0.3, 0.7, 1.1, 2.0, 3.5, 4.0}) {
    const auto s = tr.sample(t);
    double tl;
    const int m = tr.locate(t, &tl);
    for (int d = 0; d < 3; ++d) {
      const auto c = tr.coefficients_seconds(m, d);
      double p = 0, v = 0;
      for (int i = 0; i <= 9; ++i) {
        p += c(i) * std::pow(tl, i);
        if (i) v += i * c(i) * std::pow(tl, i - 1);
      }
      EXPECT_NEAR(s.p(d), p, 1e-12);
      EXPECT_NEAR(s.v(d), v, 1e-10);
    }
    if (t > 0.01 && t < 3.99) {
      const double h = 1e-6;
      const auto sp = tr.sample(t + h), sm = tr.sample(t - h);
      EXPECT_NEAR((sp.a - sm.a).norm() / (2 * h), s.j.norm(), 1e-4 * (1 + s.j.norm()));
      EXPECT_NEAR((sp.yaw - sm.yaw) / (2 * h), s.yaw_rate, 1e-6);
    }
  }
  EXPECT_DOUBLE_EQ(tr.total_time(), 4.0);
  EXPECT_EQ(tr.sample(-1.0).p, tr.sample(0.0).p);  // clamped
  EXPECT_EQ(tr.sample(9.0).p, tr.sample(4.0).p);
}

TEST(Trajectory, TimeScalingScalesDerivativeKByAlphaToTheMinusK) {
  const auto r = example();
  auto scaled = r.trajectory;
  const double alpha = 1.7;
  scaled.scale_time(alpha);
  EXPECT_NEAR(scaled.total_time(), alpha * 4.0, 1e-12);
  for (int k = 1; k <= 4; ++k)
    for (int m = 0; m < 3; ++m)
      EXPECT_NEAR(scaled.max_norm_segment(m, k).value,
                  r.trajectory.max_norm_segment(m, k).value * std::pow(alpha, -k),
                  1e-12 * r.trajectory.max_norm_segment(m, k).value);
  const auto a = r.trajectory.sample(1.2), b = scaled.sample(1.2 * alpha);
  EXPECT_NEAR((a.p - b.p).norm(), 0, 1e-12);
  EXPECT_NEAR((a.a / (alpha * alpha) - b.a).norm(), 0, 1e-10);
}

TEST(Trajectory, SplitAndAppendReproduceTheOriginal) {
  const auto& tr = example().trajectory;
  Trajectory<9> before, after;
  ASSERT_TRUE(tr.split(1.5, before, after));
  EXPECT_EQ(before.num_segments(), 2);
  EXPECT_EQ(after.num_segments(), 2);
  EXPECT_NEAR(before.total_time(), 1.5, 1e-12);
  EXPECT_NEAR(after.total_time(), 2.5, 1e-12);
  Trajectory<9> joined = before;
  ASSERT_TRUE(joined.append(after));
  EXPECT_EQ(joined.num_segments(), 4);
  for (double t = 0; t <= 4.0; t += 0.05) {
    const auto a = tr.sample(t), b = joined.sample(t);
    EXPECT_NEAR((a.p - b.p).norm(), 0, 1e-10) << t;
    EXPECT_NEAR((a.v - b.v).norm(), 0, 1e-9) << t;
    EXPECT_NEAR((a.snap - b.snap).norm(), 0, 1e-6 * (1 + a.snap.norm())) << t;
    EXPECT_NEAR(a.yaw, b.yaw, 1e-10);
  }
  EXPECT_FALSE(tr.split(0.0, before, after));
  EXPECT_FALSE(tr.split(4.0, before, after));
  Trajectory<9> other(3, {1.0});
  EXPECT_FALSE(joined.append(other));  // dims differ
}

TEST(Trajectory, BatchSamplingAndExports) {
  const auto& tr = example().trajectory;
  std::vector<Sample<double>> out;
  tr.sample(0.0, 0.5, 9, out);
  ASSERT_EQ(out.size(), 9u);
  EXPECT_EQ(out[8].p, tr.sample(4.0).p);  // the 9th sample is at t0 + 8 dt
  EXPECT_EQ(out[3].p, tr.sample(1.5).p);
  const std::string csv = to_csv(tr, 0.5);
  EXPECT_EQ(csv.rfind("t,px,py,pz,vx,vy,vz,ax,ay,az,jx,jy,jz,sx,sy,sz,yaw,yaw_rate\n", 0), 0u);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + 9);
  const std::string json = to_json(tr);
  EXPECT_EQ(json.rfind("{\"segment_times\": [0.69999999999999996, 1.3, 2]", 0), 0u) << json.substr(0, 80);
  EXPECT_EQ(std::count(json.begin(), json.end(), '['), 2 + 3 + 3 * 4);
  // full precision: the first position coefficient of segment 1 reads back exactly
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.17g", tr.coefficients_seconds(1, 0)(0));
  EXPECT_NE(json.find(buf), std::string::npos);
}

TEST(Trajectory, EmptyTrajectoryEvaluatesToZero) {
  const Trajectory<7> empty;
  EXPECT_TRUE(empty.empty());
  EXPECT_EQ(empty.sample(1.0).p, Eigen::Vector3d::Zero());
  EXPECT_EQ(empty.evaluate(1.0, 0, 0), 0.0);
  EXPECT_EQ(empty.total_time(), 0.0);
}

TEST(Trajectory, CostMatchesNumericalIntegration) {
  const auto& tr = example().trajectory;
  double integral = 0;
  const int n = 40000;
  for (int i = 0; i < n; ++i) {
    const double t = (i + 0.5) * tr.total_time() / n;
    integral += tr.sample(t).snap.squaredNorm() + std::pow(tr.evaluate(t, 3, 4), 2);
  }
  integral *= tr.total_time() / n;
  EXPECT_NEAR(tr.cost(4), integral, 1e-5 * integral);
}

}  // namespace

TEST(Trajectory, CertifiedMaximaOverSegmentsEqualTheWorstSegmentAndPropagateNaN) {
  // Three segments of x = t^3 (normalized), durations 1, 0.5, 2 s: the speed peaks at the
  // end of each segment at 3 / T, so the maximum over the trajectory is segment 1's 6 m/s
  // at t = 1.5 s; the shared search must find it although it drops segments early.
  Trajectory<7> tr(3, {1.0, 0.5, 2.0});
  for (int m = 0; m < 3; ++m) tr.normalized(m, 0).coefficients()(3) = 1.0;
  const auto e = tr.max_norm_all(1);
  EXPECT_NEAR(e.value, 6.0, 1e-12);
  EXPECT_GE(e.value, 6.0);
  EXPECT_NEAR(e.t, 1.5, 1e-9);
  const auto top = tr.extreme_all(0, true);
  EXPECT_GE(top.value, 1.0);
  EXPECT_NEAR(top.value, 1.0, 1e-12);
  // A NaN in any one segment: the maximum is NaN, not the other segments' value.
  tr.normalized(2, 1).coefficients()(2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(std::isnan(tr.max_norm_all(1).value));
  tr.normalized(2, 0).coefficients()(1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(std::isnan(tr.extreme_all(0, true).value));
}

// The Gauss-Legendre rules of cost(): an n-point rule on [0, 1] integrates t^k exactly for
// k <= 2n - 1 (to round-off), and its weights are positive and sum to 1.
TEST(Trajectory, GaussLegendreRulesAreExactToDegree2nMinus1) {
  const auto& rule = flatrate::detail::gauss_legendre<12, double>();
  for (int n = 1; n <= 12; ++n) {
    double wsum = 0;
    for (int j = 0; j < n; ++j) {
      EXPECT_GT(rule.w[n][j], 0.0) << "n=" << n;
      EXPECT_GT(rule.x[n][j], 0.0) << "n=" << n;
      EXPECT_LT(rule.x[n][j], 1.0) << "n=" << n;
      wsum += rule.w[n][j];
    }
    EXPECT_NEAR(wsum, 1.0, 1e-15) << "n=" << n;
    for (int k = 0; k <= 2 * n - 1; ++k) {
      double q = 0;
      for (int j = 0; j < n; ++j) q += rule.w[n][j] * std::pow(rule.x[n][j], k);
      EXPECT_NEAR(q, 1.0 / (k + 1), 4e-16) << "n=" << n << " k=" << k;
    }
    // and not beyond: t^(2n) comes out short by the rule's remainder (n!)^4 / ((2n + 1) ((2n)!)^2)
    // on [0, 1] (f^(2n) = (2n)!), a proof that these are the n Gauss points and not others
    double q = 0;
    for (int j = 0; j < n; ++j) q += rule.w[n][j] * std::pow(rule.x[n][j], 2 * n);
    double fact_n = 1, fact_2n = 1;
    for (int i = 1; i <= n; ++i) fact_n *= i;
    for (int i = 1; i <= 2 * n; ++i) fact_2n *= i;
    const double remainder = std::pow(fact_n, 4) / ((2 * n + 1) * fact_2n * fact_2n);
    EXPECT_NEAR(1.0 / (2 * n + 1) - q, remainder, 1e-6 * remainder + 2e-16) << "n=" << n;
  }
}

// cost() of a badly conditioned segment: the acceleration of (t - 1/2)^11 scaled by 4^11
// (coefficients up to 1e6 with alternating signs, values near t = 1/2 close to 0) has the
// closed-form integral of its squared acceleration, against which the quadrature must agree to
// round-off in the values (the quadratic form of the coefficients lost ~1e-7 on such input).
TEST(Trajectory, CostIsAccurateOnCancellingCoefficients) {
  Trajectory<11> tr(1, {1.0});
  // p(t) = (4 (t - 1/2))^11 = 4^11 sum_i C(11, i) t^i (-1/2)^(11 - i): exact in double
  for (int i = 0; i <= 11; ++i) {
    double binom = 1;
    for (int j = 0; j < i; ++j) binom = binom * (11 - j) / (j + 1);
    tr.normalized(0, 0).coefficients()(i) = std::pow(4.0, 11) * binom * std::pow(-0.5, 11 - i);
  }
  // p'' = 110 * 16 (4 (t - 1/2))^9; integral over [0, 1] of p''^2 = (110 * 16)^2 * 4^18 * 2 / (19 * 2^19)
  const double exact = std::pow(110.0 * 16.0, 2) * std::pow(4.0, 18) * 2.0 / (19.0 * std::pow(2.0, 19));
  EXPECT_NEAR(tr.cost(2, 0, 1), exact, 1e-12 * exact);
  // and scaled to T = 2 s: derivative 2 scales by T^-2, dt by T, the cost by T^-3
  tr.set_segment_time(0, 2.0);
  EXPECT_NEAR(tr.cost(2, 0, 1), exact / 8.0, 1e-12 * exact / 8.0);
}
