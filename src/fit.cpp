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

// How a Ceres solve ended, onto a result's status and message: kOk when it converged, else
// kNotConverged with its iterations and Ceres' reason (`what` names the fit).
template <class Result>
void set_termination(const ceres::Solver::Summary& summary, const char* what, Result* result) {
  if (summary.termination_type == ceres::CONVERGENCE) {
    result->status = Status::kOk;
    return;
  }
  result->status = Status::kNotConverged;
  result->message.set("%s: stopped after %d iterations without meeting the tolerances (%s)", what,
                      result->iterations, summary.message.c_str());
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
  set_termination(summary, "fit", &result);
  return result;
}

Error DragFitOptions::validate() const {
  const double pos[] = {sigma_accel, gravity, window, min_velocity_std};
  const char* names[] = {"sigma_accel", "gravity", "window", "min_velocity_std"};
  for (int i = 0; i < 4; ++i)
    if (!(std::isfinite(pos[i]) && pos[i] > 0))
      return make_error(Status::kInvalidArgument, "drag fit options: %s must be positive and finite, got %g", names[i],
                        pos[i]);
  if (!(std::isfinite(sigma_m) && sigma_m >= 0))
    return make_error(Status::kInvalidArgument, "drag fit options: sigma_m must be non-negative and finite, got %g",
                      sigma_m);
  if (max_iterations <= 0)
    return make_error(Status::kInvalidArgument, "drag fit options: max_iterations must be positive, got %d",
                      max_iterations);
  return ok_error();
}

namespace {

// exp of the skew matrix of phi (Rodrigues).
Eigen::Matrix3d so3_exp(const Eigen::Vector3d& phi) {
  const double a = phi.norm();
  Eigen::Matrix3d K;
  K << 0, -phi.z(), phi.y(), phi.z(), 0, -phi.x(), -phi.y(), phi.x(), 0;
  if (a < 1e-9) return Eigen::Matrix3d::Identity() + K;
  return Eigen::Matrix3d::Identity() + std::sin(a) / a * K + (1 - std::cos(a)) / (a * a) * K * K;
}

// Accelerometer residual of one sample in a dead-reckoning window (docs/identification.md,
// "Rotor drag"). Per window the unknowns are the body velocity v0 and the roll and pitch of R_0
// at its start; the gyro's attitude change dR and the integral P = int dR f dt are data:
//   v_B = dR^T (v0 + P - g tau gamma),  gamma = R_0^T e_z = (-sin th, sin ph cos th, cos ph cos th),
//   v_h = v_B + w x c,   r = f - b - k_T A_4 n^2 e_z + D v_h   (f = k_T A_4 n^2 e_z - D v_h + b,
// the linear drag a = -R D R^T v of Faessler et al. 2018 in body axes, at the rotor plane), the
// thrust row weighted like ThrustResidual.
struct DragResidual {
  DragResidual(const Eigen::Matrix3d& dR, const Eigen::Vector3d& P, double g_tau, const Eigen::Vector3d& wc,
               const Eigen::Vector3d& f, double u4, double var_u4, double kT_ref, double sa2)
      : dR_(dR), P_(P), g_tau_(g_tau), wc_(wc), f_(f), u4_(u4), var_u4_(var_u4), kT_ref_(kT_ref), sa2_(sa2) {}
  template <class T>
  bool operator()(const T* d, const T* b, const T* theta_T, const T* v0, const T* att, T* r) const {
    using std::cos;
    using std::sin;
    const T gamma[3] = {-sin(att[1]), sin(att[0]) * cos(att[1]), cos(att[0]) * cos(att[1])};
    T m[3];
    for (int k = 0; k < 3; ++k) m[k] = v0[k] + T(P_(k)) - T(g_tau_) * gamma[k];
    T v_h[3];
    for (int k = 0; k < 3; ++k) v_h[k] = T(dR_(0, k)) * m[0] + T(dR_(1, k)) * m[1] + T(dR_(2, k)) * m[2] + T(wc_(k));
    const T s_a = T(std::sqrt(sa2_));
    r[0] = (T(f_(0)) - b[0] + d[0] * v_h[0]) / s_a;
    r[1] = (T(f_(1)) - b[1] + d[1] * v_h[1]) / s_a;
    const T k_T = theta_T[0] * T(kT_ref_);
    r[2] = (T(f_(2)) - b[2] - k_T * T(u4_) + d[2] * v_h[2]) / sqrt(T(sa2_) + k_T * k_T * T(var_u4_));
    return true;
  }
  Eigen::Matrix3d dR_;
  Eigen::Vector3d P_;
  double g_tau_;
  Eigen::Vector3d wc_, f_;
  double u4_, var_u4_, kT_ref_, sa2_;
};

// A weak prior on one window's initial velocity and attitude (v0 ~ 0 within sigma_v, roll and
// pitch within sigma_att of the attitude integrated from a level start). With drag it is far
// weaker than the data (the velocity is determined to mm/s); without drag nothing else fixes them.
struct WindowPrior {
  WindowPrior(double roll, double pitch, double sigma_v, double sigma_att)
      : roll_(roll), pitch_(pitch), sigma_v_(sigma_v), sigma_att_(sigma_att) {}
  template <class T>
  bool operator()(const T* v0, const T* att, T* r) const {
    for (int k = 0; k < 3; ++k) r[k] = v0[k] / T(sigma_v_);
    r[3] = (att[0] - T(roll_)) / T(sigma_att_);
    r[4] = (att[1] - T(pitch_)) / T(sigma_att_);
    return true;
  }
  double roll_, pitch_, sigma_v_, sigma_att_;
};

DragFitResult drag_fail(Status s, const Error& e) {
  DragFitResult r;
  r.status = s;
  r.message = e.message;
  return r;
}

}  // namespace

DragFitResult fit_rotor_drag(const FlightLog& log, const DragFitOptions& options) {
  constexpr double kPriorVelocity = 1.0;   // [m/s], WindowPrior
  constexpr double kPriorAttitude = 0.1;   // [rad]
  {
    Error e = options.validate();
    if (!e.ok()) return drag_fail(e.status, e);
    e = validate_log(log);
    if (!e.ok()) return drag_fail(e.status, e);
  }
  const Eigen::Index N = log.t.size();
  const int R = static_cast<int>(log.rotor_speeds.cols());
  if (log.f_xy.rows() != N)
    return drag_fail(Status::kInvalidArgument,
                     make_error(Status::kInvalidArgument, "drag fit: the log has no f_xy (the accelerometer's x and y, "
                                "N x 2), which the drag fit needs"));
  const Eigen::MatrixX3d& gyro = log.gyro_B.rows() == N ? log.gyro_B : log.w_B;
  const bool hubs = log.rotor_p_B.cols() == R;
  const double duration = log.t(N - 1) - log.t(0);
  const int W = std::max(1, static_cast<int>(std::lround(duration / options.window)));

  // Per sample: f, the de-biased thrust measure and its variance, w x c.
  std::vector<Eigen::Vector3d> f(static_cast<std::size_t>(N)), wc(static_cast<std::size_t>(N));
  Eigen::VectorXd u4(N), var_u4(N);
  double sum_a = 0, sum_u = 0;
  for (Eigen::Index i = 0; i < N; ++i) {
    f[static_cast<std::size_t>(i)] = Eigen::Vector3d(log.f_xy(i, 0), log.f_xy(i, 1), log.a_z(i));
    double u = 0, v = 0, sum_n = 0;
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int j = 0; j < R; ++j) {
      const double n = log.rotor_speeds(i, j);
      const SquaredSpeedMoments<double> q = squared_speed_moments(n, options.sigma_m);
      u += log.allocation(3, j) * (n * n - q.bias);
      v += log.allocation(3, j) * log.allocation(3, j) * q.variance;
      if (hubs) c += n * log.rotor_p_B.col(j);
      sum_n += n;
    }
    if (sum_n > 0) c /= sum_n;
    u4(i) = u;
    var_u4(i) = v;
    wc[static_cast<std::size_t>(i)] = gyro.row(i).transpose().cross(c);
    sum_a += log.a_z(i);
    sum_u += u;
  }
  const double kT_ref = sum_a / sum_u;
  if (!(std::isfinite(kT_ref) && kT_ref > 0))
    return drag_fail(Status::kNumericalError,
                     make_error(Status::kNumericalError, "drag fit: no thrust in the log (the ratio of a_z to A_4 n^2 "
                                "is %g), nothing to dead-reckon the velocity against", kT_ref));

  // Dead reckoning per window: dR and P from the window's start; the initial roll and pitch from
  // the attitude integrated over the whole log from level (the flight starts in hover).
  std::vector<int> window_of(static_cast<std::size_t>(N));
  std::vector<Eigen::Matrix3d> dR(static_cast<std::size_t>(N));
  std::vector<Eigen::Vector3d> P(static_cast<std::size_t>(N));
  std::vector<double> tau(static_cast<std::size_t>(N));
  std::vector<double> att(static_cast<std::size_t>(2 * W), 0.0), v0(static_cast<std::size_t>(3 * W), 0.0);
  {
    Eigen::Matrix3d R_abs = Eigen::Matrix3d::Identity();
    int w = -1;
    Eigen::Index first = 0;
    for (Eigen::Index i = 0; i < N; ++i) {
      const std::size_t k = static_cast<std::size_t>(i);
      if (i > 0) R_abs = R_abs * so3_exp(0.5 * (gyro.row(i - 1) + gyro.row(i)).transpose() * (log.t(i) - log.t(i - 1)));
      const int wi = std::min(W - 1, static_cast<int>(std::floor((log.t(i) - log.t(0)) / duration * W)));
      if (wi != w) {
        w = wi;
        first = i;
        const Eigen::Vector3d gamma = R_abs.transpose() * Eigen::Vector3d::UnitZ();
        att[static_cast<std::size_t>(2 * w)] = std::atan2(gamma.y(), gamma.z());
        att[static_cast<std::size_t>(2 * w + 1)] = -std::asin(std::max(-1.0, std::min(1.0, gamma.x())));
        dR[k].setIdentity();
        P[k].setZero();
      } else {
        const double dt = log.t(i) - log.t(i - 1);
        dR[k] = dR[k - 1] * so3_exp(0.5 * (gyro.row(i - 1) + gyro.row(i)).transpose() * dt);
        P[k] = P[k - 1] + 0.5 * dt * (dR[k - 1] * f[k - 1] + dR[k] * f[k]);
      }
      tau[k] = log.t(i) - log.t(first);
      window_of[k] = w;
    }
  }

  double d[3] = {0.1, 0.1, 0.1};   // [1/s]
  double b[3] = {0.0, 0.0, 0.0};   // [m/s^2]
  double theta_T = 1.0;            // k_T = theta_T k_ref
  ceres::Problem problem;
  problem.AddParameterBlock(d, 3);
  problem.AddParameterBlock(b, 3);
  problem.AddParameterBlock(&theta_T, 1);
  for (int w = 0; w < W; ++w) {
    double* v0_w = &v0[static_cast<std::size_t>(3 * w)];
    double* att_w = &att[static_cast<std::size_t>(2 * w)];
    problem.AddParameterBlock(v0_w, 3);
    problem.AddParameterBlock(att_w, 2);
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<WindowPrior, 5, 3, 2>(
                                 new WindowPrior(att_w[0], att_w[1], kPriorVelocity, kPriorAttitude)),
                             nullptr, v0_w, att_w);
  }
  const double sa2 = options.sigma_accel * options.sigma_accel;
  for (Eigen::Index i = 0; i < N; ++i) {
    const std::size_t k = static_cast<std::size_t>(i);
    const int w = window_of[k];
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<DragResidual, 3, 3, 3, 1, 3, 2>(new DragResidual(
                                 dR[k], P[k], options.gravity * tau[k], wc[k], f[k], u4(i), var_u4(i), kT_ref, sa2)),
                             nullptr, d, b, &theta_T, &v0[static_cast<std::size_t>(3 * w)],
                             &att[static_cast<std::size_t>(2 * w)]);
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_SCHUR;  // eliminates the per-window velocity and attitude
  so.max_num_iterations = options.max_iterations;
  so.logging_type = ceres::SILENT;
  so.num_threads = 1;
  so.function_tolerance = 1e-10;
  so.parameter_tolerance = 1e-10;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);

  DragFitResult result;
  result.windows = W;
  result.iterations = static_cast<int>(summary.iterations.size());
  if (!summary.IsSolutionUsable()) {
    result.status = Status::kNumericalError;
    result.message.set("drag fit: solver failed: %s", summary.message.c_str());
    return result;
  }
  result.d = Eigen::Vector3d(d[0], d[1], d[2]);
  result.accel_bias = Eigen::Vector3d(b[0], b[1], b[2]);
  result.k_T = theta_T * kT_ref;

  // The reconstructed rotor-plane velocity: its spread says which axes were excited.
  {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero(), sum2 = Eigen::Vector3d::Zero();
    for (Eigen::Index i = 0; i < N; ++i) {
      const std::size_t k = static_cast<std::size_t>(i);
      const std::size_t w = static_cast<std::size_t>(window_of[k]);
      const double ph = att[2 * w], th = att[2 * w + 1];
      const Eigen::Vector3d gamma(-std::sin(th), std::sin(ph) * std::cos(th), std::cos(ph) * std::cos(th));
      const Eigen::Vector3d v =
          dR[k].transpose() * (Eigen::Vector3d(v0[3 * w], v0[3 * w + 1], v0[3 * w + 2]) + P[k] -
                               options.gravity * tau[k] * gamma) + wc[k];
      sum += v;
      sum2 += v.cwiseAbs2();
    }
    const double n = static_cast<double>(N);
    result.velocity_std = ((sum2 - sum.cwiseAbs2() / n) / (n - 1)).cwiseMax(0.0).cwiseSqrt();
    for (int a = 0; a < 3; ++a) result.excited[a] = result.velocity_std(a) >= options.min_velocity_std;
  }

  // Covariance of d (the rank-revealing dense SVD, a pseudo-inverse, if sparse QR finds it
  // rank deficient).
  std::vector<std::pair<const double*, const double*>> blocks{{d, d}};
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::SPARSE_QR;
  co.num_threads = 1;
  bool have_cov = false;
  {
    ceres::Covariance covariance(co);
    if (covariance.Compute(blocks, &problem)) {
      double cov[9];
      covariance.GetCovarianceBlock(d, d, cov);
      for (int a = 0; a < 3; ++a) result.sigma(a) = std::sqrt(std::max(cov[4 * a], 0.0));
      have_cov = true;
    }
  }
  if (!have_cov) {
    co.algorithm_type = ceres::DENSE_SVD;
    co.null_space_rank = -1;
    ceres::Covariance covariance(co);
    if (covariance.Compute(blocks, &problem)) {
      double cov[9];
      covariance.GetCovarianceBlock(d, d, cov);
      for (int a = 0; a < 3; ++a) result.sigma(a) = std::sqrt(std::max(cov[4 * a], 0.0));
      have_cov = true;
    }
  }
  if (!have_cov || !result.d.allFinite() || !result.sigma.allFinite()) {
    result.status = Status::kNumericalError;
    result.message.set("drag fit: the covariance of d could not be computed (some drag term is not observable)");
    return result;
  }
  set_termination(summary, "drag fit", &result);
  return result;
}

}  // namespace flatrate
