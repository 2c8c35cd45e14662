// flatrate — batch fit of the lumped parameters k = [k_wx, k_wy, k_wz, k_T] (eq 18) over
// a recorded flight, with Ceres. The model and the residuals are derived in
// docs/estimation.md, section 5.
#include "flatrate/fit.hpp"

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "flatrate/estimation/thrust_estimator.hpp"

namespace flatrate {

Error FitOptions::validate() const {
  const double pos[] = {sigma_gyro, sigma_accel, window};
  const char* names[] = {"sigma_gyro", "sigma_accel", "window"};
  for (int i = 0; i < 3; ++i)
    if (!(std::isfinite(pos[i]) && pos[i] > 0))
      return make_error(Status::kInvalidArgument, "fit options: %s must be positive and finite, got %g", names[i], pos[i]);
  if (!(std::isfinite(sigma_m) && sigma_m >= 0))
    return make_error(Status::kInvalidArgument, "fit options: sigma_m must be non-negative and finite, got %g", sigma_m);
  if (max_iterations <= 0)
    return make_error(Status::kInvalidArgument, "fit options: max_iterations must be positive, got %d", max_iterations);
  const bool all_zero = (k_initial.array() == 0.0).all();
  const bool all_pos = k_initial.allFinite() && (k_initial.array() > 0.0).all();
  if (!all_zero && !all_pos)
    return make_error(Status::kInvalidArgument, "fit options: k_initial must be all zero (automatic) or all positive");
  return ok_error();
}

namespace {

const char* const kAxisName[4] = {"k_wx", "k_wy", "k_wz", "k_T"};

// Output-error residual of the three rate axes at one sample (docs/estimation.md E9):
//   r = (w_meas - (w0_window + k_w .* B + [0, 0, -d_z C_G + beta C_F])) / sigma_gyro,
//   B = integral of A_{1..3} n^2 dt from the window start. The yaw row is eq 20 plus the rotor
//   drag's yaw moment (docs/identification.md, "Yaw bias"): C_G = integral of G / G_mean, G the
//   drag moment of the hubs' rotational velocity (its mean over the log G_mean makes d_z the
//   hover-equivalent yaw damping [1/s]), C_F = integral of (c x f_perp)_z, the moment of the
//   measured drag force at the speed-weighted hub centroid c, beta = m / J_zz. Without the
//   drag inputs: G = w_z measured, C_F = 0 (the plain yaw damping -d_z w_z). k_w = theta(0..2) .*
//   k_ref (theta ~ 1: well-scaled unknowns). The rotor speed noise integrated into B (variance
//   V, white-noise approximation) enters through k, as for the thrust: the weight is
//   1 / sqrt(sigma_gyro^2 + k^2 V).
struct RateResidual {
  RateResidual(const Eigen::Vector3d& w, const Eigen::Vector3d& B, const Eigen::Vector3d& V, double C_G, double C_F,
               const Eigen::Vector4d& k_ref, double sg2)
      : w_(w), B_(B), V_(V), C_G_(C_G), C_F_(C_F), k_ref_(k_ref), sg2_(sg2) {}
  template <class T>
  bool operator()(const T* theta, const T* w0, const T* d_z, const T* beta, T* r) const {
    for (int a = 0; a < 3; ++a) {
      const T k = theta[a] * T(k_ref_(a));
      T model = w0[a] + k * T(B_(a));
      if (a == 2) model += beta[0] * T(C_F_) - d_z[0] * T(C_G_);
      r[a] = (T(w_(a)) - model) / sqrt(T(sg2_) + k * k * T(V_(a)));
    }
    return true;
  }
  Eigen::Vector3d w_, B_, V_;
  double C_G_, C_F_;
  Eigen::Vector4d k_ref_;
  double sg2_;
};

// Profile-likelihood residual of the thrust (docs/estimation.md E4, heteroscedastic):
//   r = (a_z - b_z - k_T f) / sqrt(sigma_a^2 + k_T^2 var_f),  f = A_4 n^2 de-biased,
// b_z the accelerometer bias left in the log (a nuisance parameter; docs/identification.md,
// "The sigma of k_T").
struct ThrustResidual {
  ThrustResidual(double a, double f, double var_f, double k_ref, double sa2)
      : a_(a), f_(f), var_f_(var_f), k_ref_(k_ref), sa2_(sa2) {}
  template <class T>
  bool operator()(const T* theta, const T* b_z, T* r) const {
    const T k = theta[3] * T(k_ref_);
    r[0] = (T(a_) - b_z[0] - k * T(f_)) / sqrt(T(sa2_) + k * k * T(var_f_));
    return true;
  }
  double a_, f_, var_f_, k_ref_, sa2_;
};

FitResult fail(Status s, const Error& e) {
  FitResult r;
  r.status = s;
  r.message = e.message;
  return r;
}

Error check_finite(const Eigen::MatrixXd& m, const char* name) {
  for (Eigen::Index j = 0; j < m.cols(); ++j)
    for (Eigen::Index i = 0; i < m.rows(); ++i)
      if (!std::isfinite(m(i, j)))
        return make_error(Status::kInvalidArgument, "log: %s(%ld, %ld) is not finite", name, static_cast<long>(i),
                          static_cast<long>(j));
  return ok_error();
}

Error validate_log(const FlightLog& log) {
  const Eigen::Index N = log.t.size();
  if (N == 0) return make_error(Status::kInvalidArgument, "log: no samples (t is empty)");
  if (N < 3) return make_error(Status::kInvalidArgument, "log: need at least 3 samples, have %ld", static_cast<long>(N));
  if (log.w_B.rows() != N)
    return make_error(Status::kInvalidArgument, "log: length mismatch: t has %ld samples, w_B has %ld rows",
                      static_cast<long>(N), static_cast<long>(log.w_B.rows()));
  if (log.a_z.size() != N)
    return make_error(Status::kInvalidArgument, "log: length mismatch: t has %ld samples, a_z has %ld",
                      static_cast<long>(N), static_cast<long>(log.a_z.size()));
  if (log.rotor_speeds.rows() != N)
    return make_error(Status::kInvalidArgument, "log: length mismatch: t has %ld samples, rotor_speeds has %ld rows",
                      static_cast<long>(N), static_cast<long>(log.rotor_speeds.rows()));
  const Eigen::Index r = log.rotor_speeds.cols();
  if (r == 0) return make_error(Status::kInvalidArgument, "log: rotor_speeds has no columns (no rotors)");
  if (log.allocation.rows() != 4 || log.allocation.cols() != r)
    return make_error(Status::kInvalidArgument, "log: allocation must be 4 x %ld (rotors), got %ld x %ld",
                      static_cast<long>(r), static_cast<long>(log.allocation.rows()),
                      static_cast<long>(log.allocation.cols()));
  const bool any_drag = log.f_xy.size() > 0 || log.gyro_B.size() > 0 || log.rotor_p_B.size() > 0 || log.rotor_axis_B.size() > 0;
  if (any_drag) {
    if (log.f_xy.size() > 0 && log.f_xy.rows() != N)
      return make_error(Status::kInvalidArgument, "log: length mismatch: t has %ld samples, f_xy has %ld rows",
                        static_cast<long>(N), static_cast<long>(log.f_xy.rows()));
    if (log.gyro_B.size() > 0 && log.gyro_B.rows() != N)
      return make_error(Status::kInvalidArgument, "log: length mismatch: t has %ld samples, gyro_B has %ld rows",
                        static_cast<long>(N), static_cast<long>(log.gyro_B.rows()));
    if (log.rotor_p_B.size() > 0 && log.rotor_p_B.cols() != r)
      return make_error(Status::kInvalidArgument, "log: rotor_p_B must be 3 x %ld (rotors), got 3 x %ld",
                        static_cast<long>(r), static_cast<long>(log.rotor_p_B.cols()));
    if (log.rotor_axis_B.size() > 0 && log.rotor_axis_B.cols() != r)
      return make_error(Status::kInvalidArgument, "log: rotor_axis_B must be 3 x %ld (rotors), got 3 x %ld",
                        static_cast<long>(r), static_cast<long>(log.rotor_axis_B.cols()));
    Error d = check_finite(log.f_xy, "f_xy");
    if (d.ok()) d = check_finite(log.gyro_B, "gyro_B");
    if (d.ok()) d = check_finite(log.rotor_p_B, "rotor_p_B");
    if (d.ok()) d = check_finite(log.rotor_axis_B, "rotor_axis_B");
    if (!d.ok()) return d;
    for (Eigen::Index j = 0; j < log.rotor_axis_B.cols(); ++j)
      if (std::abs(log.rotor_axis_B.col(j).norm() - 1.0) > 1e-4)
        return make_error(Status::kInvalidArgument, "log: rotor_axis_B column %ld is not a unit vector (norm %g)",
                          static_cast<long>(j), log.rotor_axis_B.col(j).norm());
  }
  Error e = check_finite(log.t, "t");
  if (e.ok()) e = check_finite(log.w_B, "w_B");
  if (e.ok()) e = check_finite(log.a_z, "a_z");
  if (e.ok()) e = check_finite(log.rotor_speeds, "rotor_speeds");
  if (e.ok()) e = check_finite(log.allocation, "allocation");
  if (!e.ok()) return e;
  for (Eigen::Index i = 1; i < N; ++i)
    if (!(log.t(i) > log.t(i - 1)))
      return make_error(Status::kInvalidArgument, "log: t must be strictly increasing, t(%ld) = %g after %g",
                        static_cast<long>(i), log.t(i), log.t(i - 1));
  for (Eigen::Index i = 0; i < N; ++i)
    for (Eigen::Index j = 0; j < r; ++j)
      if (log.rotor_speeds(i, j) < 0)
        return make_error(Status::kInvalidArgument, "log: rotor_speeds(%ld, %ld) = %g is negative", static_cast<long>(i),
                          static_cast<long>(j), log.rotor_speeds(i, j));
  return ok_error();
}

// The rotor drag's yaw terms at one sample (docs/identification.md, "Yaw bias"). The plant's
// (and RotorS') rotor drag F_j = -c_d n_j P_j (v + w x p_j), P_j = 1 - a_j a_j^T the plane of
// rotor j, has the yaw moment M_z = sum_j (p_j x F_j)_z. With the speed-weighted hub centroid
// c = sum n_j p_j / sum n_j and the accelerometer's drag part m f_perp = sum_j F_j (parallel
// axes, P_j = P), the unknown velocity v drops out:
//   M_z = m (c x P f)_z - c_d G,  G = sum_j n_j (p_j x P_j (w x p_j))_z - sum n (c x P (w x c))_z.
// G's w_z part, sum_j n_j |P_j p_j|^2 w_z, is the yaw damping; the rest couples roll and pitch
// rates through the hub height. Tilted axes: P is that of the mean axis.
struct YawDragTerms {
  double G = 0.0;        // [m^2 rad/s^2]
  double F = 0.0;        // (c x P f)_z [m^2/s^2]
  double damping = 0.0;  // sum_j n_j |P_j p_j|^2 [m^2 rad/s]
};

YawDragTerms yaw_drag_terms(const FlightLog& log, Eigen::Index i, const Eigen::Vector3d& w, const Eigen::Vector3d& f) {
  YawDragTerms y;
  const Eigen::Index R = log.rotor_speeds.cols();
  Eigen::Vector3d c = Eigen::Vector3d::Zero(), a_mean = Eigen::Vector3d::Zero();
  double sum_n = 0.0;
  for (Eigen::Index j = 0; j < R; ++j) {
    const double n = log.rotor_speeds(i, j);
    const Eigen::Vector3d p = log.rotor_p_B.col(j), a = log.rotor_axis_B.col(j);
    const Eigen::Vector3d u = w.cross(p);
    y.G += n * p.cross(u - u.dot(a) * a).z();
    const Eigen::Vector3d p_perp = p - p.dot(a) * a;
    y.damping += n * p_perp.squaredNorm();
    c += n * p;
    a_mean += a;
    sum_n += n;
  }
  if (!(sum_n > 0.0)) return y;
  c /= sum_n;
  a_mean.normalize();
  const Eigen::Vector3d u = w.cross(c);
  y.G -= sum_n * c.cross(u - u.dot(a_mean) * a_mean).z();
  y.F = c.cross(f - f.dot(a_mean) * a_mean).z();
  return y;
}

}  // namespace

FitResult fit_lumped_parameters(const FlightLog& log, const FitOptions& options) {
  {
    Error e = options.validate();
    if (!e.ok()) return fail(e.status, e);
    e = validate_log(log);
    if (!e.ok()) return fail(e.status, e);
  }
  const Eigen::Index N = log.t.size();
  const int R = static_cast<int>(log.rotor_speeds.cols());
  const double sm = options.sigma_m;

  // De-biased inputs u_i = A (n^2 - sigma_m^2) per sample, and the variance of the thrust
  // row (eq 19 propagated; thrust_estimator.hpp).
  Eigen::MatrixXd u(N, 4);
  Eigen::MatrixXd var_u(N, 4);
  for (Eigen::Index i = 0; i < N; ++i) {
    Eigen::VectorXd n2(R), var_n2(R);
    for (int j = 0; j < R; ++j) {
      const SquaredSpeedMoments<double> q = squared_speed_moments(log.rotor_speeds(i, j), sm);
      n2(j) = log.rotor_speeds(i, j) * log.rotor_speeds(i, j) - q.bias;
      var_n2(j) = q.variance;
    }
    u.row(i) = (log.allocation * n2).transpose();
    var_u.row(i) = (log.allocation.array().square().matrix() * var_n2).transpose();
  }

  // Windows: consecutive samples with floor((t - t0) / window) equal; a window of one
  // sample carries no rate information and is merged into the previous one.
  std::vector<Eigen::Index> start;  // first sample of each window
  for (Eigen::Index i = 0; i < N; ++i) {
    const long w = static_cast<long>(std::floor((log.t(i) - log.t(0)) / options.window));
    if (start.empty() || w != static_cast<long>(std::floor((log.t(start.back()) - log.t(0)) / options.window)))
      start.push_back(i);
  }
  if (start.size() > 1 && N - start.back() < 2) start.pop_back();
  for (std::size_t w = 1; w < start.size();) {
    if (start[w] - start[w - 1] < 2)
      start.erase(start.begin() + static_cast<long>(w));
    else
      ++w;
  }
  const int W = static_cast<int>(start.size());

  // The yaw row's drag inputs per sample: G / G_mean and F with the rotor drag moment, else the
  // measured yaw rate (the plain damping -d_z w_z) and nothing.
  const bool drag_moment = options.rotor_drag_moment && log.f_xy.rows() == N && log.rotor_p_B.cols() == R &&
                           log.rotor_axis_B.cols() == R;
  const Eigen::MatrixX3d& gyro = log.gyro_B.rows() == N ? log.gyro_B : log.w_B;
  Eigen::VectorXd G(N), F(N);
  if (drag_moment) {
    double damping = 0.0;
    for (Eigen::Index i = 0; i < N; ++i) {
      const Eigen::Vector3d f(log.f_xy(i, 0), log.f_xy(i, 1), log.a_z(i));
      const YawDragTerms y = yaw_drag_terms(log, i, gyro.row(i).transpose(), f);
      G(i) = y.G;
      F(i) = y.F;
      damping += y.damping;
    }
    damping /= static_cast<double>(N);
    if (damping > 0.0) G /= damping;  // d_z: the hover-equivalent damping [1/s]
  } else {
    G = gyro.col(2);
    F.setZero();
  }

  // Integrated inputs B from each window start (zero-order hold: u_i acts on [t_i, t_i+1]).
  Eigen::MatrixX3d B(N, 3), V(N, 3);
  Eigen::VectorXd C_G(N), C_F(N);  // integrals of G and F (trapezoid) from the window start
  std::vector<int> window_of(static_cast<std::size_t>(N));
  Eigen::Vector3d excitation = Eigen::Vector3d::Zero();
  {
    int w = 0;
    for (Eigen::Index i = 0; i < N; ++i) {
      if (w + 1 < W && i == start[static_cast<std::size_t>(w + 1)]) ++w;
      window_of[static_cast<std::size_t>(i)] = w;
      if (i == start[static_cast<std::size_t>(w)]) {
        B.row(i).setZero();
        V.row(i).setZero();
        C_G(i) = C_F(i) = 0.0;
      } else {
        const double dt = log.t(i) - log.t(i - 1);
        B.row(i) = B.row(i - 1) + dt * u.row(i - 1).head<3>();
        V.row(i) = V.row(i - 1) + dt * dt * var_u.row(i - 1).head<3>();
        C_G(i) = C_G(i - 1) + 0.5 * dt * (G(i - 1) + G(i));
        C_F(i) = C_F(i - 1) + 0.5 * dt * (F(i - 1) + F(i));
      }
      excitation += B.row(i).transpose().cwiseAbs2();
    }
  }
  for (int a = 0; a < 3; ++a)
    if (!(excitation(a) > 0))
      return fail(Status::kNumericalError,
                  make_error(Status::kNumericalError, "fit: axis %d is not excited (row A_%d n^2 is zero over the log), "
                             "%s is not observable", a + 1, a + 1, kAxisName[a]));

  // Initial guess: least squares on finite differences (rates) and the ratio of sums (thrust).
  Eigen::Vector4d k_ref = options.k_initial;
  if ((k_ref.array() == 0.0).all()) {
    Eigen::Vector3d num = Eigen::Vector3d::Zero(), den = Eigen::Vector3d::Zero();
    double sa = 0, sf = 0;
    for (Eigen::Index i = 0; i + 1 < N; ++i) {
      const double dt = log.t(i + 1) - log.t(i);
      const Eigen::Vector3d dw = (log.w_B.row(i + 1) - log.w_B.row(i)).transpose();
      const Eigen::Vector3d g = dt * u.row(i).head<3>().transpose();
      num += dw.cwiseProduct(g);
      den += g.cwiseAbs2();
    }
    for (Eigen::Index i = 0; i < N; ++i) {
      sa += log.a_z(i);
      sf += u(i, 3);
    }
    for (int a = 0; a < 3; ++a) k_ref(a) = num(a) / den(a);
    k_ref(3) = sa / sf;
    for (int a = 0; a < 4; ++a)
      if (!(std::isfinite(k_ref(a)) && k_ref(a) > 0))
        return fail(Status::kNumericalError,
                    make_error(Status::kNumericalError,
                               "fit: the initial guess of %s is %g (not positive); the log does not show the expected "
                               "sign of response; pass FitOptions::k_initial to override",
                               kAxisName[a], k_ref(a)));
  }

  // Unknowns: theta (k = theta .* k_ref) and one initial rate per window.
  double theta[4] = {1, 1, 1, 1};
  std::vector<double> w0(static_cast<std::size_t>(3 * W));
  for (int w = 0; w < W; ++w)
    for (int a = 0; a < 3; ++a)
      w0[static_cast<std::size_t>(3 * w + a)] = log.w_B(start[static_cast<std::size_t>(w)], a);

  double d_z = 0.0;   // yaw damping [1/s], nuisance
  double beta = 0.0;  // m / J_zz of the drag force's yaw moment [1/m^2], nuisance
  double b_z = 0.0;   // accelerometer bias along z_B [m/s^2], nuisance
  ceres::Problem problem;
  problem.AddParameterBlock(theta, 4);
  problem.AddParameterBlock(&d_z, 1);
  problem.AddParameterBlock(&beta, 1);
  if (!drag_moment) problem.SetParameterBlockConstant(&beta);
  problem.AddParameterBlock(&b_z, 1);
  if (options.yaw_damping)
    problem.SetParameterLowerBound(&d_z, 0, 0.0);  // drag damps, it never drives
  else
    problem.SetParameterBlockConstant(&d_z);
  if (!options.accel_bias) problem.SetParameterBlockConstant(&b_z);
  for (int w = 0; w < W; ++w) problem.AddParameterBlock(&w0[static_cast<std::size_t>(3 * w)], 3);
  const double sg2 = options.sigma_gyro * options.sigma_gyro;
  const double sa2 = options.sigma_accel * options.sigma_accel;
  for (Eigen::Index i = 0; i < N; ++i) {
    const int w = window_of[static_cast<std::size_t>(i)];
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<RateResidual, 3, 4, 3, 1, 1>(new RateResidual(
            log.w_B.row(i).transpose(), B.row(i).transpose(), V.row(i).transpose(), C_G(i), C_F(i), k_ref, sg2)),
        nullptr, theta, &w0[static_cast<std::size_t>(3 * w)], &d_z, &beta);
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<ThrustResidual, 1, 4, 1>(
                                 new ThrustResidual(log.a_z(i), u(i, 3), var_u(i, 3), k_ref(3), sa2)),
                             nullptr, theta, &b_z);
  }

  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_SCHUR;  // eliminates the per-window rates
  so.max_num_iterations = options.max_iterations;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  so.num_threads = 1;
  so.function_tolerance = 1e-10;
  so.parameter_tolerance = 1e-10;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);

  FitResult result;
  result.iterations = static_cast<int>(summary.iterations.size());
  result.windows = W;
  result.initial_cost = summary.initial_cost;
  result.final_cost = summary.final_cost;
  if (!summary.IsSolutionUsable()) {
    result.status = Status::kNumericalError;
    result.message.set("fit: solver failed: %s", summary.message.c_str());
    return result;
  }
  for (int a = 0; a < 4; ++a) result.k(a) = theta[a] * k_ref(a);

  ceres::Covariance::Options co;
  co.algorithm_type = ceres::SPARSE_QR;
  co.num_threads = 1;
  ceres::Covariance covariance(co);
  std::vector<std::pair<const double*, const double*>> blocks{{theta, theta}};
  if (options.yaw_damping) blocks.emplace_back(&d_z, &d_z);
  if (options.accel_bias) blocks.emplace_back(&b_z, &b_z);
  if (drag_moment) blocks.emplace_back(&beta, &beta);
  if (!covariance.Compute(blocks, &problem)) {
    result.status = Status::kNumericalError;
    result.message.set("fit: covariance is rank deficient: some parameter is not observable from this log");
    return result;
  }
  double cov_theta[16];
  covariance.GetCovarianceBlock(theta, theta, cov_theta);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) result.covariance(r, c) = cov_theta[4 * r + c] * k_ref(r) * k_ref(c);
  result.sigma = result.covariance.diagonal().cwiseMax(0.0).cwiseSqrt();
  result.yaw_damping = d_z;
  result.accel_bias = b_z;
  if (options.yaw_damping) {
    double v = 0;
    covariance.GetCovarianceBlock(&d_z, &d_z, &v);
    result.yaw_damping_sigma = std::sqrt(std::max(v, 0.0));
  }
  result.drag_moment_used = drag_moment;
  if (drag_moment) {
    double v = 0;
    covariance.GetCovarianceBlock(&beta, &beta, &v);
    result.drag_mass_over_inertia = beta;
    result.drag_mass_over_inertia_sigma = std::sqrt(std::max(v, 0.0));
  }
  if (options.accel_bias) {
    double v = 0;
    covariance.GetCovarianceBlock(&b_z, &b_z, &v);
    result.accel_bias_sigma = std::sqrt(std::max(v, 0.0));
  }
  if (!result.k.allFinite() || !result.covariance.allFinite()) {
    result.status = Status::kNumericalError;
    result.message.set("fit: non-finite estimate or covariance");
    return result;
  }
  if (summary.termination_type == ceres::CONVERGENCE) {
    result.status = Status::kOk;
  } else {
    result.status = Status::kNotConverged;
    result.message.set("fit: stopped after %d iterations without meeting the tolerances (%s)", result.iterations,
                       summary.message.c_str());
  }
  return result;
}

}  // namespace flatrate
