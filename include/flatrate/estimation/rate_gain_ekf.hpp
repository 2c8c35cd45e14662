// flatrate — online estimation of a rate gain k_w (paper Sec. III-D, eq 20-21).
//
// One two-state EKF per body axis, x = [w, k]: the angular rate about the axis and the
// lumped gain of eq (18) that maps the allocation row A_i applied to the squared rotor
// speeds into angular acceleration:
//     dw/dt = k * A_i n^2,   n = [(n_1 + n_n)^2 ... ]   (eq 20)
//     dk/dt = 0                                         (eq 21)
// with n_n the rotor speed reading noise of eq (19); measurement z = w (gyro). The input is
// held constant over a step (zero-order hold), so the discrete model is exact for it:
//     w+ = w + dt k u,  k+ = k,   u = A_i n_meas^2 (de-biased),  Var[u] from eq (19).
// docs/estimation.md, section 4, has the matrices.
//
// Header-only, fixed-size Eigen, no heap, no transcendental calls (sqrt only in sigma()).
#pragma once

#include <Eigen/Core>
#include <cmath>

#include "flatrate/estimation/thrust_estimator.hpp"
#include "flatrate/status.hpp"

namespace flatrate {

/// Noise and initial values of a RateGainEkf. Units per field.
template <class Scalar = double>
struct RateGainEkfOptions {
  Scalar sigma_gyro = Scalar(0.0107);     ///< gyro noise per sample [rad/s] (ADIS16448 at 1 kHz)
  Scalar sigma_m = Scalar(1.53417);       ///< rotor speed reading noise [rad/s], eq (19), c_rpm = 50.75
  Scalar q_omega = Scalar(0.01);          ///< unmodelled angular acceleration, white [rad/s^2 / sqrt(Hz)]
  Scalar q_k = Scalar(0);                 ///< random walk of k [k unit / sqrt(s)]; 0: k constant (eq 21)
  Scalar omega0 = Scalar(0);              ///< initial rate [rad/s]
  Scalar sigma_omega0 = Scalar(0.1);      ///< its standard deviation [rad/s]
  Scalar k0 = Scalar(1e-5);               ///< initial gain [rad/s^2 per unit of A_i n^2]
  Scalar sigma_k0 = Scalar(1e-4);         ///< its standard deviation

  /// All positive and finite (q_omega, q_k may be zero).
  Error validate() const {
    const Scalar pos[] = {sigma_gyro, sigma_omega0, sigma_k0};
    for (Scalar v : pos)
      if (!(std::isfinite(v) && v > Scalar(0)))
        return make_error(Status::kInvalidArgument, "rate gain EKF: sigma_gyro, sigma_omega0, sigma_k0 must be positive");
    const Scalar nonneg[] = {sigma_m, q_omega, q_k};
    for (Scalar v : nonneg)
      if (!(std::isfinite(v) && v >= Scalar(0)))
        return make_error(Status::kInvalidArgument, "rate gain EKF: sigma_m, q_omega, q_k must be non-negative");
    if (!(std::isfinite(omega0) && std::isfinite(k0)))
      return make_error(Status::kInvalidArgument, "rate gain EKF: initial values must be finite");
    return ok_error();
  }
};

/// The two-state EKF of eq (20)-(21) for one axis. Construct, check init(), then per
/// sample predict(dt, n, row) with the rotor speeds held over dt and update(w_measured).
/// Invalid input leaves the filter unchanged and returns kInvalidArgument.
template <class Scalar = double>
class RateGainEkf {
 public:
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  using Matrix2 = Eigen::Matrix<Scalar, 2, 2>;

  RateGainEkf() { init(RateGainEkfOptions<Scalar>{}); }
  explicit RateGainEkf(const RateGainEkfOptions<Scalar>& options) { init(options); }

  /// Reset to the options' initial state. Fails on invalid options (state then zero).
  Error init(const RateGainEkfOptions<Scalar>& options) {
    Error e = options.validate();
    if (!e.ok()) {
      x_.setZero();
      P_.setIdentity();
      valid_ = false;
      return e;
    }
    o_ = options;
    x_ << o_.omega0, o_.k0;
    P_.setZero();
    P_(0, 0) = o_.sigma_omega0 * o_.sigma_omega0;
    P_(1, 1) = o_.sigma_k0 * o_.sigma_k0;
    valid_ = true;
    return ok_error();
  }

  /// Prediction over dt [s] with the measured rotor speeds n [rad/s] and the allocation
  /// row A_i of this axis (eq 15), `num_rotors` entries each, held over the step.
  Status predict(Scalar dt, const Scalar* n, const Scalar* row, int num_rotors) {
    if (n == nullptr || row == nullptr || num_rotors <= 0) return Status::kInvalidArgument;
    for (int j = 0; j < num_rotors; ++j)
      if (!(std::isfinite(n[j]) && n[j] >= Scalar(0) && std::isfinite(row[j]))) return Status::kInvalidArgument;
    const RowMeasure<Scalar> u = row_measure(n, row, num_rotors, o_.sigma_m);
    return predict_input(dt, u.value, u.variance);
  }

  /// Prediction with a precomputed input u = A_i n^2 and its variance var_u.
  Status predict_input(Scalar dt, Scalar u, Scalar var_u) {
    if (!valid_) return Status::kInvalidArgument;
    if (!(std::isfinite(dt) && dt > Scalar(0) && std::isfinite(u) && std::isfinite(var_u) && var_u >= Scalar(0)))
      return Status::kInvalidArgument;
    const Scalar k = x_(1);
    // x+ = f(x, u) = [w + dt k u, k]; F = df/dx, G = df/du (eq 20 discretized, ZOH).
    x_(0) += dt * k * u;
    Matrix2 F;
    F << Scalar(1), dt * u, Scalar(0), Scalar(1);
    Matrix2 Q = Matrix2::Zero();
    const Scalar g = dt * k;  // input noise enters through k (eq 20: noise inside n)
    Q(0, 0) = g * g * var_u + o_.q_omega * o_.q_omega * dt;
    Q(1, 1) = o_.q_k * o_.q_k * dt;
    P_ = F * P_ * F.transpose() + Q;
    P_ = Scalar(0.5) * (P_ + P_.transpose());
    return Status::kOk;
  }

  /// Update with a gyro reading of this axis [rad/s] (z = w, H = [1 0]).
  Status update(Scalar omega_measured) {
    if (!valid_ || !std::isfinite(omega_measured)) return Status::kInvalidArgument;
    const Scalar R = o_.sigma_gyro * o_.sigma_gyro;
    const Scalar S = P_(0, 0) + R;
    if (!(S > Scalar(0)) || !std::isfinite(S)) return Status::kNumericalError;
    const Vector2 K = P_.col(0) / S;
    const Scalar innovation = omega_measured - x_(0);
    const Vector2 x_new = x_ + K * innovation;
    // Joseph form: P = (I - K H) P (I - K H)^T + K R K^T keeps P symmetric positive.
    Matrix2 IKH = Matrix2::Identity();
    IKH(0, 0) -= K(0);
    IKH(1, 0) -= K(1);
    const Matrix2 P_new = IKH * P_ * IKH.transpose() + (K * K.transpose()) * R;
    if (!x_new.allFinite() || !P_new.allFinite()) return Status::kNumericalError;
    x_ = x_new;
    P_ = Scalar(0.5) * (P_new + P_new.transpose());
    last_innovation_ = innovation;
    last_innovation_variance_ = S;
    return Status::kOk;
  }

  /// State [w, k] and covariance.
  const Vector2& state() const { return x_; }
  const Matrix2& covariance() const { return P_; }
  Scalar omega() const { return x_(0); }
  Scalar k() const { return x_(1); }
  /// Standard deviation of k.
  Scalar sigma_k() const { return std::sqrt(P_(1, 1)); }
  /// Last innovation and its variance (for consistency checks).
  Scalar last_innovation() const { return last_innovation_; }
  Scalar last_innovation_variance() const { return last_innovation_variance_; }
  const RateGainEkfOptions<Scalar>& options() const { return o_; }

 private:
  RateGainEkfOptions<Scalar> o_;
  Vector2 x_ = Vector2::Zero();
  Matrix2 P_ = Matrix2::Identity();
  Scalar last_innovation_ = Scalar(0), last_innovation_variance_ = Scalar(0);
  bool valid_ = false;
};

using RateGainEkfD = RateGainEkf<double>;

}  // namespace flatrate
