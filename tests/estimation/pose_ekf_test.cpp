// Tests of include/flatrate/estimation/pose_ekf.hpp against the self-contained truth
// simulation in pose_ekf_sim.hpp (smooth 3D flight, ADIS16448 IMU, 20 Hz pose with σ = 1 cm
// and 50 ms latency). Bounds are measured values with margin; see each test.
#include "flatrate/estimation/pose_ekf.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <vector>

#include "pose_ekf_sim.hpp"

namespace flatrate {
namespace {

using test::Mat3;
using test::Quat;
using test::SimConfig;
using test::SimResult;
using test::StepRecord;
using test::Vec3;

// ---------------------------------------------------------------------------------------
// Sanity of the truth simulation itself: the analytic body rate and acceleration match
// finite differences of the analytic attitude and velocity.
TEST(PoseEkfTruthSim, AnalyticDerivativesMatchFiniteDifferences) {
  const test::TruthTrajectory traj(3);
  const double h = 1e-5;
  for (double t : {0.0, 1.3, 4.7, 9.1}) {
    const test::Truth a = traj.at(t - h), b = traj.at(t + h), c = traj.at(t);
    const Vec3 w_fd = test::log_q(a.q_WB.conjugate() * b.q_WB) / (2 * h);
    EXPECT_LT((w_fd - c.w_B).norm(), 1e-6) << "t = " << t;
    EXPECT_LT(((b.v_W - a.v_W) / (2 * h) - c.a_W).norm(), 1e-6);
    EXPECT_LT(((b.p_W - a.p_W) / (2 * h) - c.v_W).norm(), 1e-6);
    EXPECT_LT((c.q_WB * c.f_B - c.a_W - 9.81 * Vec3::UnitZ()).norm(), 1e-12);
  }
}

// ---------------------------------------------------------------------------------------
// The error-state transition matrix is the derivative of the discrete nominal step:
// perturb the nominal state along each error coordinate, propagate, and difference.
TEST(PoseEkfTransition, MatchesFiniteDifferencesOfNominalStep) {
  using Ekf = PoseEkf<double, 4>;
  Ekf::Nominal x;
  x.p_W = Vec3(0.3, -1.2, 2.0);
  x.v_W = Vec3(1.1, 0.4, -0.3);
  x.q_WB = Quat(Eigen::AngleAxisd(0.7, Vec3(0.3, -0.5, 0.8).normalized()));
  x.b_w = Vec3(0.01, -0.02, 0.005);
  x.b_a = Vec3(0.1, 0.05, -0.2);
  const Vec3 w_m(0.8, -1.5, 2.0), f_m(0.5, -0.7, 9.9);
  const double g = 9.81;
  for (double dt : {1e-3, 1e-2}) {
    const Ekf::Covariance F = Ekf::transition(x, w_m, f_m, dt);
    auto perturb = [](const Ekf::Nominal& n, const Eigen::Matrix<double, 15, 1>& d) {
      Ekf::Nominal y = n;
      y.p_W += d.segment<3>(0);
      y.v_W += d.segment<3>(3);
      y.q_WB = (n.q_WB * test::exp_q(d.segment<3>(6))).normalized();
      y.b_w += d.segment<3>(9);
      y.b_a += d.segment<3>(12);
      return y;
    };
    auto diff = [](const Ekf::Nominal& a, const Ekf::Nominal& b) {
      Eigen::Matrix<double, 15, 1> d;
      d.segment<3>(0) = a.p_W - b.p_W;
      d.segment<3>(3) = a.v_W - b.v_W;
      d.segment<3>(6) = test::log_q(b.q_WB.conjugate() * a.q_WB);
      d.segment<3>(9) = a.b_w - b.b_w;
      d.segment<3>(12) = a.b_a - b.b_a;
      return d;
    };
    const Ekf::Nominal y0 = Ekf::propagate_nominal(x, w_m, f_m, dt, g);
    const double eps = 1e-6;
    Ekf::Covariance F_fd;
    for (int j = 0; j < 15; ++j) {
      Eigen::Matrix<double, 15, 1> d = Eigen::Matrix<double, 15, 1>::Zero();
      d(j) = eps;
      const Ekf::Nominal yp = Ekf::propagate_nominal(perturb(x, d), w_m, f_m, dt, g);
      const Ekf::Nominal ym = Ekf::propagate_nominal(perturb(x, -d), w_m, f_m, dt, g);
      F_fd.col(j) = (diff(yp, y0) - diff(ym, y0)) / (2 * eps);
    }
    // The only approximation left is the first-order right Jacobian of the gyro-bias
    // columns, O(|ω dt|²·dt); everything else is exact up to finite-difference error.
    const double tol = 1e-8 + 2.0 * dt * dt * dt * 10.0;
    EXPECT_LT((F - F_fd).cwiseAbs().maxCoeff(), tol) << "dt = " << dt << "\n"
                                                     << (F - F_fd);
  }
}

// ---------------------------------------------------------------------------------------
template <class Scalar>
class PoseEkfTyped : public ::testing::Test {
 protected:
  using Ekf = PoseEkf<Scalar>;
  std::unique_ptr<Ekf> make() { return std::make_unique<Ekf>(); }
  // float needs looser bounds only where round-off shows
  static constexpr bool kFloat = sizeof(Scalar) == 4;
};
using Scalars = ::testing::Types<double, float>;
TYPED_TEST_SUITE(PoseEkfTyped, Scalars);

// After 5 s of convergence the estimate tracks the truth of a 20 s flight.
TYPED_TEST(PoseEkfTyped, ConvergesAndTracksTruth) {
  const int runs = test::test_cases(3);
  double worst[7] = {0, 0, 0, 0, 0, 0, 0};
  for (int i = 0; i < runs; ++i) {
    auto ekf = this->make();
    SimConfig cfg;
    cfg.seed = 100 + i;
    const SimResult r = test::simulate(cfg, *ekf);
    // a 99.9 % gate drops about 1 in 1000 good measurements: allow 1 % + 1 of them
    EXPECT_LE(r.outliers, r.applied / 100 + 1) << "seed " << cfg.seed;
    EXPECT_EQ(r.other_rejections, 0) << "seed " << cfg.seed;
    const double e[7] = {
        test::rms(r, 5.0, [](const StepRecord& s) { return s.e_p; }),
        test::rms(r, 5.0, [](const StepRecord& s) { return s.e_v; }),
        test::rms(r, 5.0, [](const StepRecord& s) { return s.e_th; }),
        test::rms(r, 10.0, [](const StepRecord& s) { return s.e_bw; }),
        test::rms(r, 10.0, [](const StepRecord& s) { return s.e_ba; }),
        test::rms(r, 5.0, [](const StepRecord& s) { return s.e_w; }),
        test::rms(r, 5.0, [](const StepRecord& s) { return s.e_a; }),
    };
    for (int j = 0; j < 7; ++j) worst[j] = std::max(worst[j], e[j]);
  }
  std::printf("[pose_ekf] worst RMS over %d runs: p %.4f m, v %.4f m/s, att %.5f rad, "
              "b_w %.2e rad/s, b_a %.4f m/s^2, w_B %.4f rad/s, a_W %.4f m/s^2\n",
              runs, worst[0], worst[1], worst[2], worst[3], worst[4], worst[5], worst[6]);
  EXPECT_LT(worst[0], 0.012);   // position [m]; worst of 20 seeds measured 0.0096
  EXPECT_LT(worst[1], 0.030);   // velocity [m/s]
  EXPECT_LT(worst[2], 0.010);   // attitude [rad]
  EXPECT_LT(worst[3], 2.0e-3);  // gyro bias [rad/s]
  EXPECT_LT(worst[4], 0.05);    // accel bias [m/s^2]
  // The bias-corrected IMU outputs cannot beat the white noise of one sample,
  // √3·density·√rate (0.0186 rad/s and 0.219 m/s² for the ADIS16448 at 1 kHz); they
  // must stay within 10 % of that floor (the bias error adds little).
  const SimConfig c;
  const double floor_w = std::sqrt(3.0) * c.gyro_density / std::sqrt(c.imu_dt);
  const double floor_a = std::sqrt(3.0) * c.accel_density / std::sqrt(c.imu_dt);
  EXPECT_LT(worst[5], 1.10 * floor_w);  // w_B vs the true body rate [rad/s]
  EXPECT_LT(worst[6], 1.10 * floor_a);  // a_W vs the true acceleration [m/s^2]
}

// NEES of position and attitude, averaged over M seeded runs at instants every 0.5 s,
// must lie inside the two-sided 95 % χ²(3M)/M bounds (Bar-Shalom's consistency test).
TYPED_TEST(PoseEkfTyped, NeesConsistentOverRuns) {
  const int runs = test::test_cases(8);
  const double duration = 15.0;
  const int instants = 25;  // t = 3.0, 3.5, ..., 15.0
  std::vector<double> nees_p(instants, 0.0), nees_th(instants, 0.0);
  for (int i = 0; i < runs; ++i) {
    auto ekf = this->make();
    SimConfig cfg;
    cfg.seed = 200 + i;
    cfg.duration = duration;
    const SimResult r = test::simulate(cfg, *ekf);
    for (int j = 0; j < instants; ++j) {
      const int k = static_cast<int>(std::lround((3.0 + 0.5 * j) / cfg.imu_dt)) - 1;
      nees_p[j] += r.steps[k].nees_p / runs;
      nees_th[j] += r.steps[k].nees_th / runs;
    }
  }
  const double lo = test::chi2_quantile(3.0 * runs, -1.959964) / runs;
  const double hi = test::chi2_quantile(3.0 * runs, 1.959964) / runs;
  int inside_p = 0, inside_th = 0;
  double mean_p = 0, mean_th = 0;
  for (int j = 0; j < instants; ++j) {
    inside_p += (nees_p[j] >= lo && nees_p[j] <= hi);
    inside_th += (nees_th[j] >= lo && nees_th[j] <= hi);
    mean_p += nees_p[j] / instants;
    mean_th += nees_th[j] / instants;
  }
  std::printf("[pose_ekf] NEES over %d runs: position mean %.2f, attitude mean %.2f "
              "(expected 3, 95%% band [%.2f, %.2f]); instants inside: %d/%d, %d/%d\n",
              runs, mean_p, mean_th, lo, hi, inside_p, instants, inside_th, instants);
  // 95 % of instants should fall inside; the instants are correlated, so allow 80 %.
  EXPECT_GE(inside_p, static_cast<int>(0.8 * instants));
  EXPECT_GE(inside_th, static_cast<int>(0.8 * instants));
  EXPECT_GT(mean_p, lo);
  EXPECT_LT(mean_p, hi);
  EXPECT_GT(mean_th, lo);
  EXPECT_LT(mean_th, hi);
}

// A 2 s pose dropout: prediction alone, covariance grows at every covariance step (each
// covariance_stride IMU samples; never shrinks in between), the error
// stays within a few σ (NEES consistent), and the filter re-converges afterwards.
TYPED_TEST(PoseEkfTyped, SurvivesTwoSecondDropout) {
  const int runs = test::test_cases(4);
  const double t0 = 8.0, t1 = 10.0;  // captures in [t0, t1) are lost
  double worst_ratio = 0, growth_sum = 0, nees_sum = 0, after_rms_worst = 0;
  int nees_n = 0;
  for (int i = 0; i < runs; ++i) {
    auto ekf = this->make();
    SimConfig cfg;
    cfg.seed = 300 + i;
    cfg.duration = 14.0;
    cfg.dropout_start = t0;
    cfg.dropout_end = t1;
    const SimResult r = test::simulate(cfg, *ekf);
    // the last update before the gap is delivered at t0 (captured at t0 - 50 ms); the
    // first after it at t1 + 50 ms: in between only predictions run
    const double gap_from = t0 + 0.0005, gap_to = t1 + 0.05 - 0.0005;
    const int stride = ekf->options().covariance_stride;
    std::vector<const StepRecord*> gap;
    double trace_before = 0, trace_end = 0;
    for (const StepRecord& s : r.steps) {
      if (s.t < gap_from || s.t > gap_to) continue;
      gap.push_back(&s);
      const StepRecord* prev = gap.size() >= 2 ? gap[gap.size() - 2] : nullptr;
      const StepRecord* run_ago = gap.size() > static_cast<std::size_t>(stride) ? gap[gap.size() - 1 - stride] : nullptr;
      if (prev != nullptr) {
        ASSERT_GE(s.trace_pp, prev->trace_pp) << "seed " << cfg.seed << " t " << s.t;
        ASSERT_GE(s.trace_all, prev->trace_all) << "seed " << cfg.seed << " t " << s.t;
      } else {
        trace_before = s.trace_pp;
      }
      if (run_ago != nullptr) {
        ASSERT_GT(s.trace_pp, run_ago->trace_pp) << "seed " << cfg.seed << " t " << s.t;
        ASSERT_GT(s.trace_all, run_ago->trace_all) << "seed " << cfg.seed << " t " << s.t;
      }
      trace_end = s.trace_pp;
      for (int a = 0; a < 3; ++a) {
        worst_ratio = std::max(worst_ratio, std::abs(s.eh_p[a]) / s.sigma_p[a]);
      }
      nees_sum += s.nees_p;
      ++nees_n;
    }
    growth_sum += std::sqrt(trace_end / trace_before) / runs;
    after_rms_worst =
        std::max(after_rms_worst, test::rms(r, t1 + 1.5, [](const StepRecord& s) { return s.e_p; }));
    // covariance back to its pre-dropout size
    const StepRecord& last = r.steps.back();
    EXPECT_LT(last.trace_pp, 1.5 * trace_before) << "seed " << cfg.seed;
  }
  std::printf("[pose_ekf] 2 s dropout over %d runs: position σ grows %.1fx on average, "
              "worst |e|/σ %.2f, mean NEES_p during gap %.2f, RMS after re-convergence "
              "%.4f m\n",
              runs, growth_sum, worst_ratio, nees_sum / nees_n, after_rms_worst);
  EXPECT_GT(growth_sum, 3.0);     // the position σ really grows (measured ≈ see log)
  EXPECT_LT(worst_ratio, 4.0);    // error within 4σ per axis at every step
  EXPECT_LT(nees_sum / nees_n, 6.0);  // time-averaged NEES near its mean of 3
  EXPECT_LT(after_rms_worst, 0.012);  // back to the no-dropout level (worst 0.0096 m)
}

// With 50 ms latency, fusing at the capture time (buffer + re-propagation) beats fusing
// the same measurements as if they were current.
TYPED_TEST(PoseEkfTyped, LatencyCompensationBeatsNaive) {
  const int runs = test::test_cases(3);
  double comp_p = 0, naive_p = 0, comp_th = 0, naive_th = 0;
  for (int i = 0; i < runs; ++i) {
    SimConfig cfg;
    cfg.seed = 400 + i;
    cfg.duration = 12.0;
    cfg.latency_samples = 50;
    cfg.gate_pose = std::numeric_limits<double>::infinity();  // compare fusion, not gating
    auto a = this->make();
    const SimResult ra = test::simulate(cfg, *a);
    cfg.stamp_as_current = true;
    auto b = this->make();
    const SimResult rb = test::simulate(cfg, *b);
    EXPECT_EQ(ra.applied, rb.applied);
    comp_p += test::rms(ra, 4.0, [](const StepRecord& s) { return s.e_p; }) / runs;
    naive_p += test::rms(rb, 4.0, [](const StepRecord& s) { return s.e_p; }) / runs;
    comp_th += test::rms(ra, 4.0, [](const StepRecord& s) { return s.e_th; }) / runs;
    naive_th += test::rms(rb, 4.0, [](const StepRecord& s) { return s.e_th; }) / runs;
  }
  std::printf("[pose_ekf] 50 ms latency: RMS position %.4f m compensated vs %.4f m naive "
              "(%.1fx), attitude %.5f vs %.5f rad\n",
              comp_p, naive_p, naive_p / comp_p, comp_th, naive_th);
  EXPECT_LT(comp_p, 0.5 * naive_p);
  EXPECT_LT(comp_th, naive_th);
}

// Position-only updates (no attitude measurement): attitude and biases become observable
// through the accelerations of the flight.
TYPED_TEST(PoseEkfTyped, PositionOnlyUpdatesConverge) {
  const int runs = test::test_cases(3);
  double worst_p = 0, worst_v = 0, worst_th = 0;
  for (int i = 0; i < runs; ++i) {
    auto ekf = this->make();
    SimConfig cfg;
    cfg.seed = 500 + i;
    cfg.duration = 20.0;
    cfg.position_only = true;
    const SimResult r = test::simulate(cfg, *ekf);
    // a 99.9 % gate drops about 1 in 1000 good measurements: allow 1 % + 1 of them
    EXPECT_LE(r.outliers, r.applied / 100 + 1) << "seed " << cfg.seed;
    EXPECT_EQ(r.other_rejections, 0) << "seed " << cfg.seed;
    worst_p = std::max(worst_p, test::rms(r, 5.0, [](const StepRecord& s) { return s.e_p; }));
    worst_v = std::max(worst_v, test::rms(r, 5.0, [](const StepRecord& s) { return s.e_v; }));
    worst_th = std::max(worst_th, test::rms(r, 10.0, [](const StepRecord& s) { return s.e_th; }));
  }
  std::printf("[pose_ekf] position-only, worst RMS over %d runs: p %.4f m, v %.4f m/s, "
              "att %.5f rad\n",
              runs, worst_p, worst_v, worst_th);
  EXPECT_LT(worst_p, 0.012);
  EXPECT_LT(worst_v, 0.040);
  EXPECT_LT(worst_th, 0.030);
}

// ---------------------------------------------------------------------------------------
// Helpers for the state-unchanged checks.
template <class Ekf>
struct Snapshot {
  typename Ekf::Nominal x;
  typename Ekf::Nominal xh;
  typename Ekf::Covariance P;
  Time t, th;
  int size, pending;
  explicit Snapshot(const Ekf& e)
      : x(e.nominal()), xh(e.horizon_nominal()), P(e.covariance()), t(e.time()), th(e.horizon_time()),
        size(e.buffered()), pending(e.pending()) {}
  static bool equal(const typename Ekf::Nominal& a, const typename Ekf::Nominal& b) {
    return (a.p_W.array() == b.p_W.array()).all() && (a.v_W.array() == b.v_W.array()).all() &&
           (a.q_WB.coeffs().array() == b.q_WB.coeffs().array()).all() &&
           (a.b_w.array() == b.b_w.array()).all() && (a.b_a.array() == b.b_a.array()).all();
  }
  bool same(const Ekf& e) const {
    return equal(x, e.nominal()) && equal(xh, e.horizon_nominal()) && (P.array() == e.covariance().array()).all() &&
           t == e.time() && th == e.horizon_time() && size == e.buffered() && pending == e.pending();
  }
};

// Converge on a short flight, then present a 1 m jump: the gate rejects it, reports the
// distance, and leaves the state untouched; a plausible measurement is still accepted.
TYPED_TEST(PoseEkfTyped, OutlierGateRejectsOneMetreJump) {
  using Ekf = typename TestFixture::Ekf;
  using S = TypeParam;
  using V3 = typename Ekf::Vector3;
  auto ekf = this->make();
  SimConfig cfg;
  cfg.seed = 600;
  cfg.duration = 6.0;
  test::simulate(cfg, *ekf);
  const Snapshot<Ekf> snap(*ekf);
  const V3 p = ekf->nominal().p_W;
  const auto q = ekf->nominal().q_WB;
  // at the filter's horizon (50 ms back: the sim's latency), where a measurement is fused at once
  const Time t = ekf->horizon_time();
  auto r = ekf->update_pose(ekf->horizon_nominal().p_W + V3(S(1), S(0), S(0)), q, t);
  EXPECT_EQ(r.verdict, PoseEkfVerdict::kRejectedOutlier);
  EXPECT_EQ(r.status, Status::kLimited);
  EXPECT_FALSE(r.applied());
  EXPECT_GT(r.mahalanobis_sq, r.gate);
  EXPECT_GT(r.mahalanobis_sq, S(1000));  // (1 m / ~1 cm)² ≈ 10⁴
  EXPECT_STRNE(r.message, "");
  EXPECT_TRUE(snap.same(*ekf));
  auto rp = ekf->update_position(ekf->horizon_nominal().p_W + V3(S(0), S(0), S(-1)), t);
  EXPECT_EQ(rp.verdict, PoseEkfVerdict::kRejectedOutlier);
  EXPECT_TRUE(snap.same(*ekf));
  // a measurement 5 mm off is inside the gate and fused
  auto ok = ekf->update_pose(ekf->horizon_nominal().p_W + V3(S(0.005), S(0), S(0)), ekf->horizon_nominal().q_WB, t);
  EXPECT_TRUE(ok.applied()) << ok.message;
  EXPECT_EQ(ok.status, Status::kOk);
  EXPECT_LT(ok.mahalanobis_sq, ok.gate);
  // with the gate disabled the jump would be fused: the gate is what rejected it
  typename Ekf::Options o = ekf->options();
  o.gate_chi2_pose = std::numeric_limits<S>::infinity();
  ASSERT_TRUE(ekf->set_options(o).ok());
  auto forced = ekf->update_pose(ekf->horizon_nominal().p_W + V3(S(1), S(0), S(0)), ekf->horizon_nominal().q_WB, t);
  EXPECT_TRUE(forced.applied());
  (void)p;
}

// Bad input of every kind returns a Status with a message and changes nothing.
TYPED_TEST(PoseEkfTyped, BadInputLeavesStateUnchanged) {
  using Ekf = typename TestFixture::Ekf;
  using S = TypeParam;
  using V3 = typename Ekf::Vector3;
  using Q = typename Ekf::Quaternion;
  auto ekf = this->make();
  SimConfig cfg;
  cfg.seed = 700;
  cfg.duration = 1.0;
  test::simulate(cfg, *ekf);
  const Snapshot<Ekf> snap(*ekf);
  const S nan = std::numeric_limits<S>::quiet_NaN();
  const S inf = std::numeric_limits<S>::infinity();
  const V3 w(S(0.1), S(0), S(0)), f(S(0), S(0), S(9.81));
  auto expect_invalid = [&](const Error& e, const char* what) {
    EXPECT_EQ(e.status, Status::kInvalidArgument) << what;
    EXPECT_FALSE(e.message.empty()) << what;
    EXPECT_TRUE(snap.same(*ekf)) << what;
  };
  expect_invalid(ekf->predict(V3(nan, S(0), S(0)), f, S(1e-3)), "NaN rate");
  expect_invalid(ekf->predict(w, V3(S(0), inf, S(0)), S(1e-3)), "inf force");
  expect_invalid(ekf->predict(w, f, S(0)), "dt = 0");
  expect_invalid(ekf->predict(w, f, S(-1e-3)), "dt < 0");
  expect_invalid(ekf->predict(w, f, nan), "dt NaN");
  expect_invalid(ekf->predict(w, f, S(1)), "dt > max_imu_dt");
  // finite but beyond any sensor: refused before it can overflow the covariance
  const S huge = sizeof(S) == 4 ? S(1e30) : S(1e200);
  expect_invalid(ekf->predict(w, V3(huge, S(0), S(0)), S(1e-3)), "absurd force");
  expect_invalid(ekf->predict(V3(S(0), huge, S(0)), f, S(1e-3)), "absurd rate");
  expect_invalid(ekf->predict(w, f, Time(0)), "dt = 0 us");
  expect_invalid(ekf->predict(w, f, Time(-5)), "dt < 0 us");
  expect_invalid(ekf->predict(w, f, Time(200000)), "dt = 0.2 s > max_imu_dt");

  const V3 p = ekf->nominal().p_W;
  const Q q = ekf->nominal().q_WB;
  const Time t = ekf->time();
  auto expect_rejected = [&](const PoseEkfUpdateResult<S>& r, const char* what) {
    EXPECT_EQ(r.status, Status::kInvalidArgument) << what;
    EXPECT_EQ(r.verdict, PoseEkfVerdict::kRejectedInvalid) << what;
    EXPECT_STRNE(r.message, "") << what;
    EXPECT_TRUE(snap.same(*ekf)) << what;
  };
  expect_rejected(ekf->update_pose(V3(nan, S(0), S(0)), q, t), "NaN position");
  expect_rejected(ekf->update_pose(p, Q(nan, S(0), S(0), S(0)), t), "NaN quaternion");
  expect_rejected(ekf->update_pose(p, Q(S(0), S(0), S(0), S(0)), t), "zero quaternion");
  expect_rejected(ekf->update_pose(p, Q(S(2), S(0), S(0), S(0)), t), "non-unit quaternion");
  expect_rejected(ekf->update_pose(p, q, std::numeric_limits<double>::quiet_NaN()), "NaN t");
  expect_rejected(ekf->update_pose(p, q, t + Time(10000)), "future stamp");
  expect_rejected(ekf->update_pose(p, q, std::numeric_limits<double>::infinity()), "inf t");
  expect_rejected(ekf->update_position(V3(S(0), S(0), inf), t), "inf position");

  // bad options and initial states are refused and change nothing
  typename Ekf::Options o;
  o.accel_noise_density = S(-1);
  expect_invalid(ekf->set_options(o), "negative density");
  expect_invalid(ekf->initialize(o, typename Ekf::InitialState{}), "initialize, bad options");
  o = typename Ekf::Options{};
  o.gate_chi2_pose = S(0);
  expect_invalid(ekf->set_options(o), "zero gate");
  o = typename Ekf::Options{};
  o.position_sigma = nan;
  expect_invalid(ekf->set_options(o), "NaN sigma");
  typename Ekf::InitialState init;
  init.q_WB = Q(S(0), S(0), S(0), S(0));
  expect_invalid(ekf->initialize(typename Ekf::Options{}, init), "zero initial quaternion");
  init = typename Ekf::InitialState{};
  init.sigma_attitude = S(0);
  expect_invalid(ekf->initialize(typename Ekf::Options{}, init), "zero initial sigma");
  const auto est = ekf->estimate();
  EXPECT_TRUE(est.p_W.allFinite() && est.a_W.allFinite() && est.w_B.allFinite());
}

// The covariance step by blocks (propagate_covariance) against the dense Φ P Φᵀ + Q_d, with
// Φ from transition() and Q_d the step of a zero covariance, on random states and samples.
TYPED_TEST(PoseEkfTyped, CovarianceByBlocksEqualsDenseProduct) {
  using S = TypeParam;
  using Ekf = typename TestFixture::Ekf;
  using V3 = typename Ekf::Vector3;
  using Cov = typename Ekf::Covariance;
  std::mt19937 rng(41);
  std::normal_distribution<double> N(0.0, 1.0);
  auto r3 = [&](double s) { return V3(S(s * N(rng)), S(s * N(rng)), S(s * N(rng))); };
  const int cases = test::test_cases(50);
  double worst = 0;
  for (int c = 0; c < cases; ++c) {
    typename Ekf::Nominal x;
    x.p_W = r3(1);
    x.v_W = r3(2);
    x.q_WB = typename Ekf::Quaternion(S(N(rng)), S(N(rng)), S(N(rng)), S(N(rng))).normalized();
    x.b_w = r3(0.01);
    x.b_a = r3(0.1);
    const V3 w = r3(2), f = r3(5) + V3(S(0), S(0), S(9.81));
    const S dt = S(c % 2 == 0 ? 1e-3 : 2.5e-3);
    Eigen::Matrix<double, 15, 15> A = Eigen::Matrix<double, 15, 15>::Random();
    Cov P0 = (A * A.transpose() * 1e-2 + Eigen::Matrix<double, 15, 15>::Identity() * 1e-4).template cast<S>();
    P0 = (S(0.5) * (P0 + P0.transpose())).eval();  // exactly symmetric
    Cov blocks = P0;
    Ekf::propagate_covariance(x, w, f, dt, typename Ekf::Options{}, blocks);
    Cov Q = Cov::Zero();
    Ekf::propagate_covariance(x, w, f, dt, typename Ekf::Options{}, Q);
    const Eigen::Matrix<double, 15, 15> F = Ekf::transition(x, w, f, dt).template cast<double>();
    const Eigen::Matrix<double, 15, 15> dense = F * P0.template cast<double>() * F.transpose() + Q.template cast<double>();
    const double err = (blocks.template cast<double>() - dense).cwiseAbs().maxCoeff() / dense.cwiseAbs().maxCoeff();
    worst = std::max(worst, err);
    EXPECT_EQ(blocks, blocks.transpose()) << "case " << c;  // exactly symmetric
  }
  EXPECT_LT(worst, this->kFloat ? 1e-5 : 1e-13);
}

// The covariance steps once per run of covariance_stride samples, the nominal state with
// every sample: after 4 samples of a stride-4 filter P is one block step (Φ, Q_d) over the 4
// periods with the samples' mean rate and specific force (propagate_covariance, checked
// against the dense Φ P Φᵀ above), and before that P has not moved. A fusion mid-run steps
// the covariance to the fusion's sample first.
TYPED_TEST(PoseEkfTyped, CovarianceStepsOncePerRunOfSamples) {
  using S = TypeParam;
  using Ekf = typename TestFixture::Ekf;
  using V3 = typename Ekf::Vector3;
  using Cov = typename Ekf::Covariance;
  typename Ekf::Options o;
  EXPECT_EQ(o.covariance_stride, 4);
  o.covariance_stride = 0;
  EXPECT_EQ(o.validate().status, Status::kInvalidArgument);
  EXPECT_NE(std::string(o.validate().message.c_str()).find("covariance_stride"), std::string::npos);
  o.covariance_stride = 17;
  EXPECT_EQ(o.validate().status, Status::kInvalidArgument);
  o.covariance_stride = 4;
  typename Ekf::InitialState init;
  init.v_W = V3(S(1), S(-0.5), S(0.2));
  init.q_WB = typename Ekf::Quaternion(S(0.9), S(0.1), S(-0.2), S(0.3)).normalized();
  init.b_w = V3(S(0.01), S(-0.02), S(0.005));
  init.b_a = V3(S(0.1), S(0.05), S(-0.1));
  Ekf ekf;
  ASSERT_TRUE(ekf.initialize(o, init).ok());
  const Cov P0 = ekf.covariance();
  const typename Ekf::Nominal x0 = ekf.horizon_nominal();
  typename Ekf::Nominal x = x0;
  V3 w_sum = V3::Zero(), f_sum = V3::Zero();
  const S dt = S(1e-3);
  for (int k = 0; k < 4; ++k) {
    const V3 w(S(0.1 * k), S(-0.2), S(0.3 + 0.05 * k));
    const V3 f(S(0.5), S(0.1 * k), S(9.81 + 0.2 * k));
    ASSERT_TRUE(ekf.predict(w, f, Time(1000)).ok());
    x = Ekf::propagate_nominal(x, w, f, dt, o.gravity);
    w_sum += w * dt;
    f_sum += f * dt;
    EXPECT_EQ(ekf.horizon_nominal().p_W, x.p_W) << k;  // the nominal: every sample, exactly
    EXPECT_EQ(ekf.horizon_nominal().q_WB.coeffs(), x.q_WB.coeffs()) << k;
    if (k < 3) {
      EXPECT_EQ(ekf.covariance(), P0) << k;
      EXPECT_EQ(ekf.covariance_time().us, 0) << k;
    }
  }
  Cov expected = P0;
  const S T = S(4e-3);
  Ekf::propagate_covariance(x0, w_sum * (S(1) / T), f_sum * (S(1) / T), T, o, expected);
  const double err = (ekf.covariance() - expected).template cast<double>().cwiseAbs().maxCoeff() /
                     expected.template cast<double>().cwiseAbs().maxCoeff();
  EXPECT_LT(err, this->kFloat ? 1e-6 : 1e-14);
  EXPECT_EQ(ekf.covariance_time().us, 4000);
  // two more samples, then a pose at the newest sample: the covariance first steps over the two
  for (int k = 0; k < 2; ++k) ASSERT_TRUE(ekf.predict(V3(S(0), S(0), S(0.1)), V3(S(0), S(0), S(9.81)), Time(1000)).ok());
  EXPECT_EQ(ekf.covariance_time().us, 4000);
  const S var_before = ekf.covariance()(0, 0);
  const auto r = ekf.update_pose(ekf.nominal().p_W, ekf.nominal().q_WB, Time(6000));
  EXPECT_TRUE(r.applied());
  EXPECT_EQ(ekf.covariance_time().us, ekf.horizon_time().us);
  EXPECT_EQ(ekf.horizon_time().us, 6000);
  EXPECT_LT(ekf.covariance()(0, 0), var_before);
}

// One pose update against the textbook EKF update written out densely in double: H selects
// δp and δθ, K = P Hᵀ (H P Hᵀ + R)⁻¹, δx = K r, the Joseph product form
// (I - K H) P (I - K H)ᵀ + K R Kᵀ, then the reset G P Gᵀ with G_θθ = I - ½[δθ]× (Solà 2017,
// Sec. 6.2-6.3) and the injection q ⊗ Exp(δθ) (Eigen's AngleAxis). The prior P is full:
// correlations from 300 predictions along a turning, accelerating path.
TYPED_TEST(PoseEkfTyped, PoseUpdateEqualsTheTextbookUpdate) {
  using S = TypeParam;
  using Ekf = typename TestFixture::Ekf;
  using V3 = typename Ekf::Vector3;
  using Md = Eigen::Matrix<double, 15, 15>;
  typename Ekf::Options o;
  o.covariance_stride = 1;
  typename Ekf::InitialState init;
  init.sigma_position = S(0.05);
  init.sigma_attitude = S(0.03);
  Ekf ekf;
  ASSERT_TRUE(ekf.initialize(o, init).ok());
  for (int k = 0; k < 300; ++k) {
    const double t = 1e-3 * k;
    const V3 w(S(0.3 * std::sin(3 * t)), S(-0.2), S(0.5));
    const V3 f(S(1.0 + std::cos(2 * t)), S(0.4), S(9.81 + 0.5 * std::sin(t)));
    ASSERT_TRUE(ekf.predict(w, f, Time(1000)).ok());
  }
  const Md P = ekf.covariance().template cast<double>();
  const auto x0 = ekf.horizon_nominal();
  const Eigen::Vector3d dp(0.01, 0.02, -0.03), dth(0.01, -0.02, 0.015);
  const Eigen::Quaterniond q0 = x0.q_WB.template cast<double>();
  const Eigen::Quaterniond qm = q0 * Eigen::Quaterniond(Eigen::AngleAxisd(dth.norm(), dth.normalized()));
  const auto res = ekf.update_pose((x0.p_W.template cast<double>() + dp).template cast<S>(), qm.template cast<S>(),
                                   ekf.time());
  ASSERT_TRUE(res.applied());
  Eigen::Matrix<double, 6, 15> H = Eigen::Matrix<double, 6, 15>::Zero();
  for (int i = 0; i < 3; ++i) {
    H(i, Ekf::kP + i) = 1;
    H(3 + i, Ekf::kTheta + i) = 1;
  }
  Eigen::Matrix<double, 6, 1> r;
  r << dp, dth;
  Eigen::Matrix<double, 6, 6> R = Eigen::Matrix<double, 6, 6>::Zero();
  R.diagonal() << Eigen::Vector3d::Constant(0.01 * 0.01), Eigen::Vector3d::Constant(0.01 * 0.01);
  const Eigen::Matrix<double, 6, 6> Sm = H * P * H.transpose() + R;
  const Eigen::Matrix<double, 15, 6> K = P * H.transpose() * Sm.inverse();
  const Eigen::Matrix<double, 15, 1> dx = K * r;
  const Md A = Md::Identity() - K * H;
  const Md Pj = A * P * A.transpose() + K * R * K.transpose();
  Md G = Md::Identity();
  const Eigen::Vector3d e = dx.segment<3>(Ekf::kTheta);
  Eigen::Matrix3d sk;
  sk << 0, -e.z(), e.y(), e.z(), 0, -e.x(), -e.y(), e.x(), 0;
  G.block<3, 3>(Ekf::kTheta, Ekf::kTheta) -= 0.5 * sk;
  const Md expected = G * Pj * G.transpose();
  const Md got = ekf.covariance().template cast<double>();
  const double tol = this->kFloat ? 2e-4 : 1e-10;  // relative to the largest entry
  EXPECT_LT((got - expected).cwiseAbs().maxCoeff() / expected.cwiseAbs().maxCoeff(), tol);
  EXPECT_EQ(got, got.transpose());
  const auto x1 = ekf.horizon_nominal();
  EXPECT_LT((x1.p_W.template cast<double>() - (x0.p_W.template cast<double>() + dx.segment<3>(Ekf::kP))).norm(),
            this->kFloat ? 1e-6 : 1e-14);
  EXPECT_LT((x1.v_W.template cast<double>() - (x0.v_W.template cast<double>() + dx.segment<3>(Ekf::kV))).norm(),
            this->kFloat ? 1e-5 : 1e-13);
  const Eigen::Quaterniond q1 = q0 * Eigen::Quaterniond(Eigen::AngleAxisd(e.norm(), e.normalized()));
  EXPECT_LT(q1.angularDistance(x1.q_WB.template cast<double>()), this->kFloat ? 1e-6 : 1e-13);
  EXPECT_LT((x1.b_w.template cast<double>() - (x0.b_w.template cast<double>() + dx.segment<3>(Ekf::kBw))).norm(),
            this->kFloat ? 1e-6 : 1e-14);
}

// Stride 4 against the covariance stepped with every sample, on the same simulated flights:
// the state estimates agree far inside their own errors, and so do the filter's sigmas.
TYPED_TEST(PoseEkfTyped, CovarianceStrideKeepsTheEstimate) {
  double worst_rel_rms = 0, worst_sigma = 0;
  for (int i = 0; i < test::test_cases(3); ++i) {
    test::SimConfig a;
    a.seed = 700 + i;
    a.duration = 10.0;
    test::SimConfig b = a;
    a.covariance_stride = 1;
    auto ea = this->make();
    auto eb = this->make();
    const test::SimResult ra = test::simulate(a, *ea);
    const test::SimResult rb = test::simulate(b, *eb);
    ASSERT_EQ(ra.steps.size(), rb.steps.size());
    EXPECT_EQ(ra.applied, rb.applied);
    const double rms_a = test::rms(ra, 3.0, [](const test::StepRecord& s) { return s.e_p; });
    double d2 = 0;
    int n = 0;
    for (std::size_t k = 0; k < ra.steps.size(); ++k) {
      if (ra.steps[k].t < 3.0) continue;
      d2 += (ra.steps[k].e_p - rb.steps[k].e_p).squaredNorm();
      ++n;
      for (int c = 0; c < 3; ++c)
        worst_sigma = std::max(worst_sigma, std::abs(rb.steps[k].sigma_p[c] / ra.steps[k].sigma_p[c] - 1.0));
    }
    worst_rel_rms = std::max(worst_rel_rms, std::sqrt(d2 / n) / rms_a);
  }
  std::printf("[pose_ekf] stride 4 vs 1: estimate difference %.2e of the RMS error, sigma_p within %.2e\n",
              worst_rel_rms, worst_sigma);
  EXPECT_LT(worst_rel_rms, 0.02);
  EXPECT_LT(worst_sigma, 0.01);
}

// The horizon: with no latency it is the front; a measurement later than any before is
// refused as too old, and teaches the horizon to wait that long; then late measurements are
// fused at once at their capture time, earlier-stamped ones refused as out of order, one
// between horizon and front queued and fused as the horizon reaches it, and a full queue
// refuses the next. The state never changes on a refusal.
TYPED_TEST(PoseEkfTyped, HorizonLearnsLatencyQueuesAndRefuses) {
  using S = TypeParam;
  using Ekf = PoseEkf<S, 32, 2>;
  using V3 = typename Ekf::Vector3;
  Ekf ekf;
  const V3 w = V3::Zero(), f(S(0), S(0), S(9.81));
  for (int i = 0; i < 100; ++i) ASSERT_TRUE(ekf.predict(w, f, S(1e-3)).ok());
  EXPECT_EQ(ekf.time(), Time(100000));
  EXPECT_EQ(ekf.horizon_time(), ekf.time());  // no latency: the horizon is the front
  EXPECT_EQ(ekf.buffered(), 0);
  const V3 p = ekf.nominal().p_W;
  const Snapshot<Ekf> snap(ekf);
  auto first = ekf.update_position(p, ekf.time() - Time(10000));
  EXPECT_EQ(first.verdict, PoseEkfVerdict::kRejectedTooOld);
  EXPECT_EQ(first.status, Status::kNotAvailable);
  EXPECT_TRUE(snap.same(ekf));
  EXPECT_EQ(ekf.lag(), 10000);
  for (int i = 0; i < 20; ++i) ASSERT_TRUE(ekf.predict(w, f, S(1e-3)).ok());
  EXPECT_EQ(ekf.buffered(), 10);  // the horizon waits 10 ms behind
  EXPECT_EQ(ekf.horizon_time(), ekf.time() - Time(10000));
  auto late = ekf.update_position(p, ekf.time() - Time(10000));
  EXPECT_TRUE(late.applied()) << late.message;
  EXPECT_EQ(late.samples_back, 10);
  EXPECT_EQ(ekf.last_fused_time(), ekf.time() - Time(10000));
  const Snapshot<Ekf> snap2(ekf);
  auto back = ekf.update_position(p, ekf.time() - Time(12000));
  EXPECT_EQ(back.verdict, PoseEkfVerdict::kRejectedOutOfOrder);
  EXPECT_TRUE(snap2.same(ekf));
  // 2 ms late while the horizon waits 10 ms behind: queued, fused a few samples later
  auto ahead = ekf.update_position(p, ekf.time() - Time(2000));
  EXPECT_EQ(ahead.verdict, PoseEkfVerdict::kQueued);
  EXPECT_EQ(ekf.pending(), 1);
  const std::uint64_t fused = ekf.counters().fused;
  for (int i = 0; i < 4; ++i) ASSERT_TRUE(ekf.predict(w, f, S(1e-3)).ok());
  EXPECT_EQ(ekf.pending(), 0);
  EXPECT_EQ(ekf.counters().fused, fused + 1);
  EXPECT_EQ(ekf.last_fused_time(), ekf.time() - Time(6000));
  // the queue holds 2: two more ahead of the horizon fill it, a third is refused
  EXPECT_EQ(ekf.update_position(p, ekf.time()).verdict, PoseEkfVerdict::kQueued);
  EXPECT_EQ(ekf.update_position(p, ekf.time()).verdict, PoseEkfVerdict::kQueued);
  const Snapshot<Ekf> snap3(ekf);
  auto full = ekf.update_position(p, ekf.time());
  EXPECT_EQ(full.verdict, PoseEkfVerdict::kRejectedQueueFull);
  EXPECT_EQ(full.status, Status::kNotAvailable);
  EXPECT_TRUE(snap3.same(ekf));
  // older than every kept sample
  for (int i = 0; i < 40; ++i) ASSERT_TRUE(ekf.predict(w, f, S(1e-3)).ok());
  EXPECT_EQ(ekf.pending(), 0);
  EXPECT_EQ(ekf.update_position(p, ekf.time() - Time(40000)).verdict, PoseEkfVerdict::kRejectedTooOld);
  // at rest, with exact measurements, the filter stays at rest
  EXPECT_LT(ekf.estimate().a_W.norm(), 1e-4);
  EXPECT_LT(ekf.nominal().v_W.norm(), 1e-4);
}

// A filter that receives the poses `latency` late (and is told so) ends in exactly the state
// of one that saw them on time (same IMU samples): its front equals the other's, its
// covariance (at its horizon) the other's at the same instant. The front is re-propagated
// kShadowSteps samples per call after each fusion (30 ms: 5 calls; 250 ms: 36).
TYPED_TEST(PoseEkfTyped, DelayedFusionEqualsOnTimeFusion) {
  using S = TypeParam;
  using Ekf = typename TestFixture::Ekf;
  using V3 = typename Ekf::Vector3;
  using Q = typename Ekf::Quaternion;
  const test::TruthTrajectory traj(11);
  std::mt19937 rng(5);
  std::normal_distribution<double> N(0.0, 1.0);
  for (const int latency : {30, 250}) {
    typename Ekf::InitialState init;
    const test::Truth t0 = traj.at(0.0);
    init.p_W = t0.p_W.template cast<S>();
    init.v_W = t0.v_W.template cast<S>();
    init.q_WB = Q(t0.q_WB.template cast<S>());
    typename Ekf::Options late_options;
    late_options.pose_latency = S(latency * 1e-3);
    auto on_time = std::make_unique<Ekf>(), delayed = std::make_unique<Ekf>();
    ASSERT_TRUE(on_time->initialize(typename Ekf::Options{}, init).ok());
    ASSERT_TRUE(delayed->initialize(late_options, init).ok());
    struct Pose {
      int k;
      V3 p;
      Q q;
    };
    std::vector<Pose> poses;
    std::vector<typename Ekf::Covariance> history;
    const int n = 1000 + latency + 40;
    std::size_t next = 0;
    for (int k = 1; k <= n; ++k) {
      const test::Truth m = traj.at((k - 0.5) * 1e-3);
      const V3 w = m.w_B.template cast<S>(), f = m.f_B.template cast<S>();
      ASSERT_TRUE(on_time->predict(w, f, Time(1000)).ok());
      ASSERT_TRUE(delayed->predict(w, f, Time(1000)).ok());
      if (k % 50 == 0 && k <= 1000) {
        const test::Truth z = traj.at(k * 1e-3);
        poses.push_back({k, (z.p_W + 0.01 * Vec3(N(rng), N(rng), N(rng))).template cast<S>(),
                         Q(z.q_WB.template cast<S>())});
        ASSERT_TRUE(on_time->update_pose(poses.back().p, poses.back().q, Time(k * 1000)).applied());
      }
      while (next < poses.size() && poses[next].k + latency <= k) {
        const auto r = delayed->update_pose(poses[next].p, poses[next].q, Time(poses[next].k * 1000));
        ASSERT_TRUE(r.applied()) << "latency " << latency << " k " << k << ": " << r.message;
        EXPECT_EQ(r.samples_back, latency);
        ++next;
      }
      history.push_back(on_time->covariance());
    }
    EXPECT_EQ(delayed->horizon_time(), delayed->time() - Time(latency * 1000));
    const S tol = sizeof(S) == 4 ? S(2e-5) : S(1e-11);
    EXPECT_LT((on_time->nominal().p_W - delayed->nominal().p_W).norm(), tol) << latency;
    EXPECT_LT((on_time->nominal().v_W - delayed->nominal().v_W).norm(), tol) << latency;
    EXPECT_LT((on_time->nominal().q_WB.coeffs() - delayed->nominal().q_WB.coeffs()).norm(), tol) << latency;
    const auto& P_then = history[history.size() - 1 - static_cast<std::size_t>(latency)];
    EXPECT_LT((P_then - delayed->covariance()).cwiseAbs().maxCoeff(), tol * P_then.cwiseAbs().maxCoeff())
        << latency;
  }
}

// ---------------------------------------------------------------------------------------
// Rotor vibration (issue 27 part 4, finding N15): 6 m/s² RMS per axis on the accelerometer
// (0.06 rad/s on the gyroscope), far above the ADIS16448 noise model the filter is given.
// Without adaptation the gate rejects most poses; with it (the default) at most 5 %, and the
// position stays within a few centimetres.
struct VibrationRun {
  double gated_fraction = 0, rms_p = 0, max_p = 0;
  std::uint64_t adaptations = 0, reinits = 0;
  bool adapted_at_end = false;
  double accel_scale = 1;
};
template <class Ekf>
VibrationRun run_vibration(SimConfig cfg) {
  auto ekf = std::make_unique<Ekf>();
  const SimResult r = test::simulate(cfg, *ekf);
  VibrationRun v;
  v.gated_fraction = double(r.outliers) / double(r.outliers + r.applied);
  v.rms_p = test::rms(r, 2.0, [](const StepRecord& s) { return s.e_p; });
  for (const StepRecord& s : r.steps) v.max_p = std::max(v.max_p, s.e_p.norm());
  v.adaptations = ekf->counters().adaptations;
  v.reinits = ekf->counters().reinitialized;
  v.adapted_at_end = ekf->noise_adapted();
  v.accel_scale = double(ekf->accel_noise_scale());
  return v;
}

TYPED_TEST(PoseEkfTyped, VibrationAdaptsTheNoiseModelInsteadOfRejectingPoses) {
  using Ekf = typename TestFixture::Ekf;
  for (int every : {10, 50}) {  // poses at 100 Hz (the motion capture) and 20 Hz (the paper's)
    for (std::uint64_t seed : {1u, 2u}) {
      SimConfig cfg;
      cfg.seed = seed;
      cfg.duration = 12.0;
      cfg.meas_every = every;
      cfg.latency_samples = 20;
      cfg.vibration_rms = 6.0;
      const VibrationRun a = run_vibration<Ekf>(cfg);
      SimConfig off = cfg;  // the filter before: nominal noise model, no restart
      off.noise_adaptation_limit = 1.0;
      off.reinit_after_gated = 0;
      const VibrationRun b = run_vibration<Ekf>(off);
      std::printf("[pose_ekf] vibration 6 m/s^2, poses every %d ms, seed %d: adapted: gated %.1f %%, RMS p %.4f m, "
                  "max %.4f m, accel scale %.0f, reinits %d; nominal model: gated %.1f %%, RMS p %.3f m\n",
                  every, int(seed), 100 * a.gated_fraction, a.rms_p, a.max_p, a.accel_scale, int(a.reinits),
                  100 * b.gated_fraction, b.rms_p);
      EXPECT_GT(b.gated_fraction, 0.2) << "the vibration must break the nominal model for this test to mean anything";
      EXPECT_LE(a.gated_fraction, 0.05) << every << " " << seed;
      EXPECT_LT(a.rms_p, 0.03) << every << " " << seed;
      EXPECT_LT(a.max_p, 0.15) << every << " " << seed;
      EXPECT_GE(a.adaptations, 1u);
      EXPECT_TRUE(a.adapted_at_end);
      EXPECT_GT(a.accel_scale, 10.0);
    }
  }
}

// When the vibration stops, the noise model returns to the nominal one (scale exactly 1).
TYPED_TEST(PoseEkfTyped, AdaptedNoiseModelReturnsToNominalWhenVibrationStops) {
  using Ekf = typename TestFixture::Ekf;
  SimConfig cfg;
  cfg.seed = 3;
  cfg.duration = 20.0;
  cfg.meas_every = 10;
  cfg.latency_samples = 20;
  cfg.vibration_rms = 6.0;
  cfg.vibration_until = 8.0;
  const VibrationRun a = run_vibration<Ekf>(cfg);
  EXPECT_GE(a.adaptations, 1u);
  EXPECT_FALSE(a.adapted_at_end);
  EXPECT_EQ(a.accel_scale, 1.0);
  EXPECT_LE(a.gated_fraction, 0.05);
}

// Without vibration the adaptation never engages: the filter is bit for bit the one without it.
TYPED_TEST(PoseEkfTyped, WithoutVibrationTheAdaptationNeverEngages) {
  using Ekf = typename TestFixture::Ekf;
  const int runs = test::test_cases(3);
  for (int i = 0; i < runs; ++i) {
    SimConfig cfg;
    cfg.seed = 700 + i;
    cfg.duration = 15.0;
    auto with = std::make_unique<Ekf>(), without = std::make_unique<Ekf>();
    test::simulate(cfg, *with);
    SimConfig off = cfg;
    off.noise_adaptation_limit = 1.0;
    off.reinit_after_gated = 0;
    test::simulate(off, *without);
    EXPECT_EQ(with->counters().adaptations, 0u) << cfg.seed;
    EXPECT_EQ(with->counters().reinitialized, 0u) << cfg.seed;
    EXPECT_FALSE(with->noise_adapted());
    EXPECT_TRUE((with->covariance().array() == without->covariance().array()).all()) << cfg.seed;
    EXPECT_TRUE((with->nominal().p_W.array() == without->nominal().p_W.array()).all()) << cfg.seed;
    EXPECT_TRUE((with->nominal().q_WB.coeffs().array() == without->nominal().q_WB.coeffs().array()).all());
    EXPECT_LT(with->position_nis(), 3.5);
  }
}

// With the adaptation off, a run of gated poses restarts position and velocity from the next
// one: the filter keeps its position (within decimetres) instead of drifting on the IMU.
TYPED_TEST(PoseEkfTyped, RunOfGatedPosesRestartsFromThePose) {
  using Ekf = typename TestFixture::Ekf;
  SimConfig cfg;
  cfg.seed = 1;
  cfg.duration = 12.0;
  cfg.meas_every = 50;
  cfg.latency_samples = 20;
  cfg.vibration_rms = 6.0;
  cfg.noise_adaptation_limit = 1.0;
  const VibrationRun a = run_vibration<Ekf>(cfg);
  SimConfig off = cfg;
  off.reinit_after_gated = 0;
  const VibrationRun b = run_vibration<Ekf>(off);
  std::printf("[pose_ekf] vibration, no adaptation: restarts %d, max p %.3f m; neither: max p %.3f m\n",
              int(a.reinits), a.max_p, b.max_p);
  EXPECT_GE(a.reinits, 1u);
  EXPECT_LT(a.max_p, 0.3);
  EXPECT_GT(b.max_p, 2.0 * a.max_p);
}

// Bad adaptation options are refused by name.
TYPED_TEST(PoseEkfTyped, AdaptationOptionsAreValidated) {
  using S = TypeParam;
  PoseEkfOptions<S> o;
  EXPECT_TRUE(o.validate().ok());
  o.noise_adaptation_limit = S(0.5);
  EXPECT_NE(std::string(o.validate().message.c_str()).find("noise_adaptation_limit"), std::string::npos);
  o.noise_adaptation_limit = std::numeric_limits<S>::quiet_NaN();
  EXPECT_FALSE(o.validate().ok());
  o = PoseEkfOptions<S>();
  o.reinit_after_gated = -1;
  EXPECT_NE(std::string(o.validate().message.c_str()).find("reinit_after_gated"), std::string::npos);
}

}  // namespace
}  // namespace flatrate
