// flatrate — identification of k from a sensor log (include/flatrate/identify.hpp).
#include "flatrate/identify.hpp"

#include <Eigen/Geometry>  // cross() in allocation_matrix.hpp, which includes only Core
#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string_view>

#include "flatrate/allocation/allocation_matrix.hpp"
#include "flatrate/estimation/rate_gain_ekf.hpp"
#include "flatrate/estimation/thrust_estimator.hpp"
#include "parse_number.hpp"

namespace flatrate {

namespace {

const char* const kName[4] = {"k_wx", "k_wy", "k_wz", "k_T"};

/// Specific force beyond which an accelerometer reading is not a multicopter's flight
/// (100 g) [m/s^2]: k_T is then not identified.
constexpr double kMaxSpecificForce = 1e3;

#if defined(__GNUC__)
__attribute__((format(printf, 1, 2)))
#endif
std::string format(const char* f, ...) {
  char buf[512];
  va_list args;
  va_start(args, f);
  std::vsnprintf(buf, sizeof buf, f, args);
  va_end(args);
  return buf;
}


/// "# key v1 v2 ..." header lines.
Error parse_header(const std::string& line, long lineno, const std::string& path, SensorLog* log) {
  std::istringstream in(line.substr(1));
  std::string key;
  in >> key;
  auto numbers = [&](int n, double* out) -> bool {
    for (int i = 0; i < n; ++i) {
      std::string s;
      if (!(in >> s)) return false;
      if (detail::parse_finite_double(s, &out[i]) != detail::NumberParse::kOk) return false;
    }
    return true;
  };
  double v[4];
  if (key == "truth_k") {
    if (!numbers(4, v)) return make_error(Status::kParseError, "%s:%ld: '# truth_k' needs 4 numbers", path.c_str(), lineno);
    log->truth_k = Eigen::Vector4d(v[0], v[1], v[2], v[3]);
    log->has_truth = true;
  } else if (key == "c_rpm" || key == "sigma_gyro" || key == "sigma_accel") {
    if (!numbers(1, v) || !(v[0] > 0.0))
      return make_error(Status::kParseError, "%s:%ld: '# %s' needs one positive number", path.c_str(), lineno, key.c_str());
    (key == "c_rpm" ? log->c_rpm : key == "sigma_gyro" ? log->sigma_gyro : log->sigma_accel) = v[0];
  }
  return ok_error();  // other comments are free text
}

}  // namespace

Error read_sensor_log(const std::string& path, SensorLog* out) {
  *out = SensorLog();
  std::ifstream in(path);
  if (!in) return make_error(Status::kIoError, "cannot read sensor log '%s'", path.c_str());
  SensorLog log;
  std::string line;
  long lineno = 0;
  int columns = 0;
  std::vector<double> rows;  // row-major, `columns` per row
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (detail::trim_blanks(line).empty()) continue;
    if (line[0] == '#') {
      Error e = parse_header(line, lineno, path, &log);
      if (!e.ok()) return e;
      continue;
    }
    const std::vector<std::string_view> f = detail::split_commas(line);
    if (columns == 0) {  // the column header: t,wx,wy,wz,fx,fy,fz,n1..nr
      const char* expect[] = {"t", "wx", "wy", "wz", "fx", "fy", "fz"};
      bool ok = f.size() >= 8;
      for (int i = 0; ok && i < 7; ++i) ok = f[static_cast<std::size_t>(i)] == expect[i];
      for (std::size_t i = 7; ok && i < f.size(); ++i) ok = f[i] == "n" + std::to_string(i - 6);
      if (!ok)
        return make_error(Status::kParseError,
                          "%s:%ld: expected the column header t,wx,wy,wz,fx,fy,fz,n1,...,nr (a sensor log of "
                          "flatrate-fly --sensor-log)", path.c_str(), lineno);
      columns = static_cast<int>(f.size());
      if (columns - 7 > kMaxRotors)
        return make_error(Status::kParseError, "%s:%ld: %d rotor columns, at most %d", path.c_str(), lineno, columns - 7,
                          kMaxRotors);
      continue;
    }
    if (static_cast<int>(f.size()) != columns)
      return make_error(Status::kParseError, "%s:%ld: %zu fields, the header has %d", path.c_str(), lineno, f.size(),
                        columns);
    bool finite = true;
    const std::size_t base = rows.size();
    for (const std::string_view& s : f) {
      double v = 0.0;
      const detail::NumberParse p = detail::parse_finite_double(s, &v);
      if (p == detail::NumberParse::kNotFinite) {
        finite = false;
        v = 0.0;
      } else if (p != detail::NumberParse::kOk) {
        return make_error(Status::kParseError, "%s:%ld: '%.*s' is not a number", path.c_str(), lineno,
                          static_cast<int>(s.size()), s.data());
      }
      rows.push_back(v);
    }
    if (!finite) {
      rows.resize(base);
      if (log.skipped_rows++ == 0) log.first_skipped_line = lineno;
      continue;
    }
    for (int j = 7; j < columns; ++j)
      if (rows[base + static_cast<std::size_t>(j)] < 0.0)
        return make_error(Status::kParseError, "%s:%ld: rotor speed n%d = %g is negative", path.c_str(), lineno, j - 6,
                          rows[base + static_cast<std::size_t>(j)]);
    const std::size_t n = base / static_cast<std::size_t>(columns);
    if (n > 0 && !(rows[base] > rows[base - static_cast<std::size_t>(columns)]))
      return make_error(Status::kParseError, "%s:%ld: time %g does not increase (previous row %g)", path.c_str(), lineno,
                        rows[base], rows[base - static_cast<std::size_t>(columns)]);
  }
  if (columns == 0 || rows.empty())
    return make_error(Status::kInvalidArgument, "sensor log '%s' has no data rows%s", path.c_str(),
                      log.skipped_rows > 0 ? " (every row holds NaN or inf)" : "");
  const Eigen::Index N = static_cast<Eigen::Index>(rows.size() / static_cast<std::size_t>(columns));
  const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> M(rows.data(), N,
                                                                                                 columns);
  log.num_rotors = columns - 7;
  log.t = M.col(0);
  log.w_B = M.middleCols(1, 3);
  log.f_B = M.middleCols(4, 3);
  log.rotor_speeds = M.rightCols(log.num_rotors);
  *out = log;
  return ok_error();
}

Error IdentifyOptions::validate() const {
  if (!k_initial.allFinite() || !((k_initial.array() == 0.0).all() || (k_initial.array() > 0.0).all()))
    return make_error(Status::kInvalidArgument, "identify: k_initial must be all zero (the URDF's) or all positive");
  const double pos[] = {sigma_k0_fraction, min_rate_std, max_relative_sigma};
  for (double v : pos)
    if (!(std::isfinite(v) && v > 0.0))
      return make_error(Status::kInvalidArgument, "identify: sigma_k0_fraction, min_rate_std, max_relative_sigma must be > 0");
  if (!(std::isfinite(max_factor) && max_factor > 1.0))
    return make_error(Status::kInvalidArgument, "identify: max_factor must be > 1 and finite, got %g", max_factor);
  if (!(std::isfinite(q_omega) && q_omega >= 0.0 && std::isfinite(trace_interval) && trace_interval >= 0.0))
    return make_error(Status::kInvalidArgument, "identify: q_omega and trace_interval must be >= 0");
  if (drag) return drag_fit.validate();
  return ok_error();
}

IdentifyResult identify(const SensorLog& log, const RotorGeometryD& geometry, const IdentifyOptions& o) {
  IdentifyResult r;
  Error e = o.validate();
  if (e.ok()) e = validate(geometry);
  if (!e.ok()) {
    r.status = e.status;
    r.message = e.message.c_str();
    return r;
  }
  const Eigen::Index N = log.t.size();
  const int nr = log.num_rotors;
  if (nr != geometry.num_rotors) {
    r.status = Status::kInvalidArgument;
    r.message = format("the log has %d rotor columns, the URDF's vehicle %d rotors", nr, geometry.num_rotors);
    return r;
  }
  r.samples = static_cast<long>(N);
  r.duration = N > 0 ? log.t(N - 1) - log.t(0) : 0.0;
  if (N < 100 || r.duration < 0.5) {
    r.status = Status::kInvalidArgument;
    r.message = format("the log is too short: %ld samples over %.3g s (need at least 100 samples and 0.5 s)",
                       r.samples, r.duration);
    return r;
  }
  const AllocationMatrix<double> A = allocation_matrix(geometry);
  // The rates the estimators see: the gyroscopic part integrated and removed, so that
  // d/dt w = k A_i n^2 holds as eq (20) assumes (trapezoid rule over the samples).
  Eigen::MatrixX3d w = log.w_B;
  if (o.gyroscopic) {
    const Eigen::Matrix3d J = geometry.inertia, J_inv = J.inverse();
    auto gyro = [&](Eigen::Index i) {
      const Eigen::Vector3d wi = log.w_B.row(i).transpose();
      return Eigen::Vector3d(-J_inv * wi.cross(J * wi));
    };
    Eigen::Vector3d c = Eigen::Vector3d::Zero(), g_prev = gyro(0);
    for (Eigen::Index i = 1; i < N; ++i) {
      const Eigen::Vector3d g = gyro(i);
      c += 0.5 * (g_prev + g) * (log.t(i) - log.t(i - 1));
      g_prev = g;
      w.row(i) -= c.transpose();
    }
  }
  const Eigen::Vector4d k_urdf = lumped_parameters(geometry);
  const Eigen::Vector4d k0 = (o.k_initial.array() > 0.0).all() ? o.k_initial : k_urdf;
  for (int a = 0; a < 4; ++a) {
    const double ratio = k0(a) / k_urdf(a);
    if (!(ratio >= 1.0 / o.max_factor && ratio <= o.max_factor)) {
      r.status = Status::kInvalidArgument;
      r.message = format("the start %s = %g is %.3g x the URDF's %g; the EKFs' prior does not reach farther than "
                         "a factor %g (every estimate is checked against the URDF's k with it), so start within "
                         "[1/%g, %g] x the URDF's k (--initial-scale)",
                         kName[a], k0(a), ratio, k_urdf(a), o.max_factor, o.max_factor, o.max_factor);
      return r;
    }
  }
  const double sigma_m = rotor_speed_sigma(log.c_rpm);

  // Online estimators, sample by sample (eq 20-21 and the ML of ref. [13]).
  RateGainEkfD ekf[3];
  for (int a = 0; a < 3; ++a) {
    RateGainEkfOptions<double> eo;
    eo.sigma_gyro = log.sigma_gyro;
    eo.sigma_m = sigma_m;
    eo.q_omega = o.q_omega;
    eo.omega0 = w(0, a);
    eo.sigma_omega0 = 0.1;
    eo.k0 = k0(a);
    eo.sigma_k0 = o.sigma_k0_fraction * k0(a);
    ekf[a].init(eo);
  }
  ThrustScaleEstimatorD ml(log.sigma_accel, sigma_m);
  double row[4][kMaxRotors];
  for (int a = 0; a < 4; ++a)
    for (int j = 0; j < nr; ++j) row[a][j] = A(a, j);
  double n[kMaxRotors];
  double next_trace = 0.0;
  auto record = [&](double t) {
    Eigen::Vector4d k, s;
    for (int a = 0; a < 3; ++a) k(a) = ekf[a].k(), s(a) = ekf[a].sigma_k();
    const ThrustScaleResult<double> m = ml.estimate();
    k(3) = m.status == Status::kOk ? m.k_T : std::nan("");
    s(3) = m.status == Status::kOk ? m.sigma : std::nan("");
    r.trace.t.push_back(t - log.t(0));
    r.trace.k.push_back(k);
    r.trace.sigma.push_back(s);
  };
  for (Eigen::Index i = 0; i < N; ++i) {
    for (int j = 0; j < nr; ++j) n[j] = log.rotor_speeds(i, j);
    if (i > 0) {
      // rotor speeds of the previous sample held over the step (zero-order hold)
      double np[kMaxRotors];
      for (int j = 0; j < nr; ++j) np[j] = log.rotor_speeds(i - 1, j);
      const double dt = log.t(i) - log.t(i - 1);
      for (int a = 0; a < 3; ++a) {
        ekf[a].predict(dt, np, row[a], nr);
        ekf[a].update(w(i, a));
      }
    }
    ml.add(log.f_B(i, 2), n, row[3], nr);
    if (o.trace_interval > 0.0 && log.t(i) - log.t(0) >= next_trace) {
      record(log.t(i));
      next_trace += o.trace_interval;
    }
  }
  // Acceptance of one estimate: positive, a positive finite sigma below max_relative_sigma of
  // it, and within max_factor of the URDF's k (farther, the URDF is not the vehicle that flew:
  // another rotor geometry, a hover thrust its mass and k_n do not give). Against the URDF, not
  // the start: a start at 1/2 of a right URDF that reaches the truth is 2x from its start.
  // Empty: accepted; otherwise why not.
  auto refusal = [&](int a, double k, double sigma) -> std::string {
    char buf[200];
    if (!(std::isfinite(k) && k > 0.0)) {
      std::snprintf(buf, sizeof buf, "the estimate %.3g is not positive", k);
    } else if (!(std::isfinite(sigma) && sigma > 0.0)) {
      std::snprintf(buf, sizeof buf, "its sigma %.3g is not positive", sigma);
    } else if (!(sigma / k <= o.max_relative_sigma)) {
      std::snprintf(buf, sizeof buf, "relative sigma %.2g above %.2g", sigma / k, o.max_relative_sigma);
    } else if (!(k / k_urdf(a) >= 1.0 / o.max_factor && k / k_urdf(a) <= o.max_factor)) {
      std::snprintf(buf, sizeof buf,
                    "the estimate %.3g is %.3g x the URDF's %.3g, beyond the factor %g: the URDF does not fit the "
                    "vehicle that flew", k, k / k_urdf(a), k_urdf(a), o.max_factor);
    } else {
      return std::string();
    }
    return buf;
  };
  std::string unexcited, refused;
  auto add = [](std::string* list, const char* name, const std::string& why) {
    *list += std::string(list->empty() ? "" : "; ") + name + " (" + why + ")";
  };
  for (int a = 0; a < 3; ++a) {
    const Eigen::VectorXd wa = log.w_B.col(a);
    r.rate_std[a] = std::sqrt((wa.array() - wa.mean()).square().sum() / static_cast<double>(N - 1));
    const double rel = ekf[a].sigma_k() / std::abs(ekf[a].k());
    if (r.rate_std[a] < o.min_rate_std || !(rel <= o.max_relative_sigma)) {
      char buf[160];
      std::snprintf(buf, sizeof buf, "rate std %.3g rad/s, EKF relative sigma %.2g", r.rate_std[a], rel);
      add(&unexcited, kName[a], buf);
      continue;
    }
    const std::string why = refusal(a, ekf[a].k(), ekf[a].sigma_k());
    if (!why.empty()) {
      add(&refused, kName[a], "EKF: " + why);
      continue;
    }
    r.excited[a] = r.identified[a] = true;
    r.ekf[a] = {true, ekf[a].k(), ekf[a].sigma_k()};
  }
  {
    const ThrustScaleResult<double> m = ml.estimate();
    // The thrust measure's mean over the log: zero (or below its de-biasing) when the rotors
    // do not turn, and then no scale relates it to the accelerometer.
    double f_mean = 0.0;
    for (Eigen::Index i = 0; i < N; ++i) f_mean += A.row(3).dot(log.rotor_speeds.row(i).cwiseAbs2());
    f_mean /= static_cast<double>(N);
    const double f_z_max = log.f_B.col(2).cwiseAbs().maxCoeff();
    if (!(f_z_max <= kMaxSpecificForce)) {
      char buf[160];
      std::snprintf(buf, sizeof buf, "ML: the accelerometer reads f_z up to %.3g m/s^2, beyond %g m/s^2: not a flight",
                    f_z_max, kMaxSpecificForce);
      add(&refused, kName[3], buf);
    } else if (!(f_mean > 0.0)) {
      char buf[160];
      std::snprintf(buf, sizeof buf, "ML: the rotors do not turn (mean A_4 n^2 = %.3g), no thrust to scale", f_mean);
      add(&refused, kName[3], buf);
    } else if (m.status != Status::kOk) {
      add(&refused, kName[3], std::string("ML: ") + m.message.c_str());
    } else if (const std::string why = refusal(3, m.k_T, m.sigma); !why.empty()) {
      add(&refused, kName[3], "ML: " + why);
    } else {
      r.identified[3] = true;
      r.ml = {true, m.k_T, m.sigma};
    }
  }

  std::string batch_problem;
  if (o.batch) {
    FlightLog fl;
    fl.t = log.t;
    fl.w_B = w;
    fl.a_z = log.f_B.col(2);
    fl.rotor_speeds = log.rotor_speeds;
    fl.allocation = A;
    fl.gyro_B = log.w_B;  // the drag terms need the rates themselves, not w with the gyroscopic part removed
    fl.f_xy = log.f_B.leftCols<2>();  // the rotor drag's yaw moment (FitOptions::rotor_drag_moment)
    fl.rotor_p_B.resize(3, nr);
    fl.rotor_axis_B.resize(3, nr);
    for (int j = 0; j < nr; ++j) {
      fl.rotor_p_B.col(j) = geometry.rotor(j).p_B;
      fl.rotor_axis_B.col(j) = geometry.rotor(j).axis_B;
    }
    FitOptions fo;
    fo.sigma_gyro = log.sigma_gyro;
    fo.sigma_accel = log.sigma_accel;
    fo.sigma_m = sigma_m;
    fo.yaw_damping = o.batch_yaw_damping;
    fo.accel_bias = o.batch_accel_bias;
    fo.rotor_drag_moment = o.batch_rotor_drag_moment;
    fo.k_initial = k0;  // an unexcited axis leaves the covariance rank deficient: kNumericalError
    const FitResult f = fit_lumped_parameters(fl, fo);
    r.batch_status = f.status;
    r.batch_message = f.message.c_str();
    if (f.status == Status::kOk) {
      for (int a = 0; a < 4; ++a) {
        const std::string why = refusal(a, f.k(a), f.sigma(a));
        r.batch[a] = {r.identified[a] && why.empty(), f.k(a), f.sigma(a)};
        if (r.identified[a] && !why.empty()) add(&batch_problem, kName[a], why);
      }
      r.batch_yaw_damping = {o.batch_yaw_damping && r.excited[2], f.yaw_damping, f.yaw_damping_sigma};
      r.batch_accel_bias = {o.batch_accel_bias, f.accel_bias, f.accel_bias_sigma};
      r.batch_drag_moment = {f.drag_moment_used && r.excited[2], f.drag_mass_over_inertia, f.drag_mass_over_inertia_sigma};
    } else if (unexcited.empty() && refused.empty()) {
      batch_problem = std::string(status_name(f.status)) + ": " + f.message.c_str();
    }
    if (o.drag) {
      DragFitOptions dfo = o.drag_fit;
      dfo.sigma_accel = log.sigma_accel;  // the log's noise, as for the batch fit
      dfo.sigma_m = sigma_m;
      const DragFitResult d = fit_rotor_drag(fl, dfo);
      r.drag_status = d.status;
      r.drag_velocity_std = d.velocity_std;
      static const char* const kDragName[3] = {"d_x", "d_y", "d_z"};
      if (d.status == Status::kOk) {
        std::string unexcited_drag;
        for (int a = 0; a < 3; ++a) {
          r.drag[a] = {d.excited[a], d.d(a), d.sigma(a)};
          if (!d.excited[a]) {
            char buf[160];
            std::snprintf(buf, sizeof buf, "%s (velocity std %.3g m/s, below %g)", kDragName[a], d.velocity_std(a),
                          o.drag_fit.min_velocity_std);
            unexcited_drag += std::string(unexcited_drag.empty() ? "" : "; ") + buf;
          }
        }
        if (!unexcited_drag.empty()) r.drag_message = "drag not excited, no number given: " + unexcited_drag;
      } else {
        r.drag_message = std::string("drag fit: ") + status_name(d.status) + ": " + d.message.c_str();
      }
    }
  }
  std::string msg;
  if (!unexcited.empty()) msg = "not excited, no number given: " + unexcited;
  if (!refused.empty()) msg += std::string(msg.empty() ? "" : "; ") + "not identified, no number given: " + refused;
  if (!batch_problem.empty()) msg += std::string(msg.empty() ? "" : "; ") + "batch fit: " + batch_problem;
  if (msg.empty()) {
    r.status = Status::kOk;
  } else {
    r.status = Status::kLimited;
    r.message = msg;
  }
  return r;
}

namespace {

std::string num(double x) {
  if (!std::isfinite(x)) return "null";
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", x);
  return b;
}

std::string escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    if (static_cast<unsigned char>(c) < 0x20) continue;
    o += c;
  }
  return o;
}

}  // namespace

std::string identify_json(const SensorLog& log, const IdentifyResult& r) {
  auto est = [](const ParameterEstimate& p) { return p.valid ? num(p.value) : std::string("null"); };
  auto sig = [](const ParameterEstimate& p) { return p.valid ? num(p.sigma) : std::string("null"); };
  std::string s = "{\"samples\": " + std::to_string(r.samples) + ", \"duration\": " + num(r.duration) +
                  ", \"skipped_rows\": " + std::to_string(log.skipped_rows);
  s += ", \"ekf\": {";
  for (int a = 0; a < 3; ++a) s += std::string(a ? ", " : "") + "\"" + kName[a] + "\": " + est(r.ekf[a]);
  s += ", \"sigma\": [" + sig(r.ekf[0]) + ", " + sig(r.ekf[1]) + ", " + sig(r.ekf[2]) + "]}";
  s += ", \"ml\": {\"k_T\": " + est(r.ml) + ", \"sigma\": " + sig(r.ml) + "}";
  s += ", \"batch\": {\"k\": [";
  for (int a = 0; a < 4; ++a) s += std::string(a ? ", " : "") + est(r.batch[a]);
  s += "], \"sigma\": [";
  for (int a = 0; a < 4; ++a) s += std::string(a ? ", " : "") + sig(r.batch[a]);
  s += "]";
  if (r.batch_yaw_damping.valid)
    s += ", \"yaw_damping\": " + est(r.batch_yaw_damping) + ", \"yaw_damping_sigma\": " + sig(r.batch_yaw_damping);
  if (r.batch_accel_bias.valid)
    s += ", \"accel_bias\": " + est(r.batch_accel_bias) + ", \"accel_bias_sigma\": " + sig(r.batch_accel_bias);
  if (r.batch_drag_moment.valid)
    s += ", \"drag_m_over_jzz\": " + est(r.batch_drag_moment) + ", \"drag_m_over_jzz_sigma\": " + sig(r.batch_drag_moment);
  s += ", \"status\": \"" + std::string(status_name(r.batch_status)) + "\"";
  if (!r.batch_message.empty()) s += ", \"message\": \"" + escape(r.batch_message) + "\"";
  s += "}";
  if (r.drag_status != Status::kNotAvailable) {
    s += ", \"drag\": {\"d\": [" + est(r.drag[0]) + ", " + est(r.drag[1]) + ", " + est(r.drag[2]) + "], \"sigma\": [" +
         sig(r.drag[0]) + ", " + sig(r.drag[1]) + ", " + sig(r.drag[2]) + "], \"velocity_std\": [" +
         num(r.drag_velocity_std(0)) + ", " + num(r.drag_velocity_std(1)) + ", " + num(r.drag_velocity_std(2)) +
         "], \"status\": \"" + status_name(r.drag_status) + "\", \"unobservable\": [";
    static const char* const kDragName[3] = {"d_x", "d_y", "d_z"};
    bool first_d = true;
    for (int a = 0; a < 3; ++a)
      if (!r.drag[a].valid) {
        s += std::string(first_d ? "" : ", ") + "\"" + kDragName[a] + "\"";
        first_d = false;
      }
    s += "]";
    if (!r.drag_message.empty()) s += ", \"message\": \"" + escape(r.drag_message) + "\"";
    s += "}";
  }
  if (log.has_truth)
    s += ", \"truth\": [" + num(log.truth_k(0)) + ", " + num(log.truth_k(1)) + ", " + num(log.truth_k(2)) + ", " +
         num(log.truth_k(3)) + "]";
  s += ", \"unobservable\": [";
  bool first = true;
  for (int a = 0; a < 4; ++a)
    if (!r.identified[a]) {
      s += std::string(first ? "" : ", ") + "\"" + kName[a] + "\"";
      first = false;
    }
  s += "]}";
  return s;
}

}  // namespace flatrate
