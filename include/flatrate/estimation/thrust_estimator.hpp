// flatrate — maximum-likelihood estimate of the thrust scale k_T (paper Sec. III-D).
//
// k_T maps the thrust measure F_T = A_4 n^2 (eq 15, row 4, from measured rotor speeds) to
// the mass-normalized thrust T = a_z measured by the accelerometer (eq 18): a_z = k_T F_T.
// Both sides are noisy: a_z by the accelerometer noise, F_T by the quantization of the rotor
// speed readings (eq 19). Least squares on either side is biased when the other side is
// noisy; the paper (following Engel, Sturm, Cremers, IROS 2012, its ref. [13]) uses the
// maximum-likelihood estimate of a scale between two noisy measurements. The derivation,
// the noise propagation to A_4 n^2 and the consistency argument are in docs/estimation.md.
//
// Header-only, Eigen-free, heap-free: the estimator keeps five running sums.
#pragma once

#include <cmath>

#include "flatrate/status.hpp"

namespace flatrate {

/// Standard deviation of a quantized rotor speed reading [rad/s], paper eq (19):
/// sigma_m = c_m / sqrt(12), c_m = c_rpm / 60 * 2 pi. c_rpm is the rpm per reading step
/// (50.75 for the AscTec FireFly, 40 for the Hummingbird and Pelican).
template <class Scalar = double>
Scalar rotor_speed_sigma(Scalar c_rpm) {
  const Scalar two_pi = Scalar(6.283185307179586476925);
  const Scalar c_m = c_rpm / Scalar(60) * two_pi;  // eq (19): rad/s per step
  return c_m / std::sqrt(Scalar(12));
}

/// Mean and variance of the square of a rotor speed reading n_meas = n + e, with e the
/// zero-mean quantization error of standard deviation sigma_m, uniform over one step (the
/// reading rounds to the nearest step): E[n_meas^2] = n^2 + sigma_m^2 and
/// Var[n_meas^2] = 4 n^2 sigma_m^2 + (4/5) sigma_m^4 (E e^3 = 0, E e^4 = 9/5 sigma_m^4).
/// Evaluated at the reading itself (n ~ n_meas), as the estimators use it. Units: rad^2/s^2
/// and rad^4/s^4. See docs/estimation.md, section 2.
template <class Scalar = double>
struct SquaredSpeedMoments {
  Scalar bias;      ///< E[n_meas^2] - n^2 = sigma_m^2: subtract to de-bias n_meas^2
  Scalar variance;  ///< Var[n_meas^2]
};

template <class Scalar = double>
SquaredSpeedMoments<Scalar> squared_speed_moments(Scalar n_meas, Scalar sigma_m) {
  const Scalar s2 = sigma_m * sigma_m;
  return {s2, Scalar(4) * n_meas * n_meas * s2 + Scalar(0.8) * s2 * s2};
}

/// A row A_i of the allocation matrix applied to measured rotor speeds: the de-biased value
/// sum_j A_ij (n_j^2 - sigma_m^2) and its variance sum_j A_ij^2 Var[n_j^2] (the readings'
/// errors are independent). `n` and `row` hold `num_rotors` entries.
template <class Scalar = double>
struct RowMeasure {
  Scalar value;     ///< A_i n^2, de-biased [rad^2/s^2 times the row's unit]
  Scalar variance;  ///< its variance
};

template <class Scalar = double>
RowMeasure<Scalar> row_measure(const Scalar* n, const Scalar* row, int num_rotors, Scalar sigma_m) {
  RowMeasure<Scalar> m{Scalar(0), Scalar(0)};
  for (int j = 0; j < num_rotors; ++j) {
    const SquaredSpeedMoments<Scalar> q = squared_speed_moments(n[j], sigma_m);
    m.value += row[j] * (n[j] * n[j] - q.bias);
    m.variance += row[j] * row[j] * q.variance;
  }
  return m;
}

/// Result of ThrustScaleEstimator::estimate().
template <class Scalar = double>
struct ThrustScaleResult {
  Status status = Status::kNotAvailable;  ///< kOk, or why there is no estimate
  Message message;                        ///< empty when kOk
  Scalar k_T = Scalar(0);                 ///< ML estimate of the scale [m/s^2 per (rad/s)^2]
  Scalar sigma = Scalar(0);               ///< its asymptotic standard deviation (Fisher information)
  long samples = 0;                       ///< pairs used
};

/// Maximum-likelihood estimator of the scale k in a = k mu + e_a, f = mu + e_f between two
/// noisy measurements of an unknown mu (Engel et al. 2012; docs/estimation.md): here
/// a = a_z [m/s^2] and f = A_4 n^2. With known noise variances sigma_a^2 and sigma_f^2 the
/// ML estimate is the root, of the sign of S_af, of
///     sigma_f^2 S_af k^2 + (sigma_a^2 S_ff - sigma_f^2 S_aa) k - sigma_a^2 S_af = 0,
/// with S_aa = sum a^2, S_ff = sum f^2, S_af = sum a f. When sigma_f^2 varies per sample
/// (it grows with the rotor speeds), its mean over the samples keeps the estimating
/// equation unbiased (docs/estimation.md, section 3), so the estimator stays consistent.
///
/// Online and heap-free: add() updates running sums, estimate() solves in O(1) at any time.
template <class Scalar = double>
class ThrustScaleEstimator {
 public:
  /// sigma_a: accelerometer z noise per sample [m/s^2] (data sheet density * sqrt(rate));
  /// sigma_m: rotor speed reading noise [rad/s] (rotor_speed_sigma(c_rpm), eq 19).
  ThrustScaleEstimator(Scalar sigma_a, Scalar sigma_m) : sigma_a_(sigma_a), sigma_m_(sigma_m) {}

  /// Check the noise parameters (positive and finite).
  Error validate() const {
    if (!(std::isfinite(sigma_a_) && sigma_a_ > Scalar(0)))
      return make_error(Status::kInvalidArgument, "thrust estimator: sigma_a must be positive, got %g",
                        static_cast<double>(sigma_a_));
    if (!(std::isfinite(sigma_m_) && sigma_m_ >= Scalar(0)))
      return make_error(Status::kInvalidArgument, "thrust estimator: sigma_m must be non-negative, got %g",
                        static_cast<double>(sigma_m_));
    return ok_error();
  }

  /// Add one sample: a_z [m/s^2, bias-corrected], the measured rotor speeds n [rad/s] and
  /// the allocation row A_4 (eq 15: all ones for a planar vehicle), `num_rotors` each.
  /// Non-finite or negative inputs are rejected (kInvalidArgument) and not accumulated.
  Status add(Scalar a_z, const Scalar* n, const Scalar* row_A4, int num_rotors) {
    if (n == nullptr || row_A4 == nullptr || num_rotors <= 0) return Status::kInvalidArgument;
    for (int j = 0; j < num_rotors; ++j)
      if (!(std::isfinite(n[j]) && n[j] >= Scalar(0) && std::isfinite(row_A4[j]))) return Status::kInvalidArgument;
    const RowMeasure<Scalar> f = row_measure(n, row_A4, num_rotors, sigma_m_);
    return add_pair(a_z, f.value, f.variance);
  }

  /// Add one pair (a, f) with the variance of f [(f unit)^2]; for callers that form
  /// F_T themselves.
  Status add_pair(Scalar a, Scalar f, Scalar var_f) {
    if (!(std::isfinite(a) && std::isfinite(f) && std::isfinite(var_f) && var_f >= Scalar(0)))
      return Status::kInvalidArgument;
    s_aa_ += a * a;
    s_ff_ += f * f;
    s_af_ += a * f;
    s_var_f_ += var_f;
    ++count_;
    return Status::kOk;
  }

  /// Forget all samples.
  void reset() { s_aa_ = s_ff_ = s_af_ = s_var_f_ = Scalar(0), count_ = 0; }

  /// The ML estimate from the samples so far (closed form; docs/estimation.md eq E5).
  ThrustScaleResult<Scalar> estimate() const {
    ThrustScaleResult<Scalar> r;
    r.samples = count_;
    const Error v = validate();
    if (!v.ok()) {
      r.status = v.status;
      r.message = v.message;
      return r;
    }
    if (count_ < 2) {
      r.status = Status::kNotAvailable;
      r.message.set("thrust estimator: need at least 2 samples, have %ld", count_);
      return r;
    }
    if (!(std::fabs(s_af_) > Scalar(0))) {
      r.status = Status::kNumericalError;
      r.message.set("thrust estimator: sum of a*f is zero, the scale is not observable");
      return r;
    }
    const Scalar sa2 = sigma_a_ * sigma_a_;
    const Scalar sf2 = s_var_f_ / Scalar(count_);  // mean variance of f
    r.k_T = solve(s_aa_, s_ff_, s_af_, sa2, sf2);
    // Fisher information of the profile likelihood at the estimate (docs/estimation.md E6):
    // Var(k) ~ (sa2 + k^2 sf2) / sum(mu^2), with sum(mu^2) estimated by S_ff - N sf2.
    const Scalar s_mumu = s_ff_ - Scalar(count_) * sf2;
    if (!(s_mumu > Scalar(0)) || !std::isfinite(r.k_T)) {
      r.status = Status::kNumericalError;
      r.message.set("thrust estimator: the data carry no signal above the noise");
      return r;
    }
    r.sigma = std::sqrt((sa2 + r.k_T * r.k_T * sf2) / s_mumu);
    r.status = Status::kOk;
    return r;
  }

  /// The closed-form root (docs/estimation.md E5): the minimizer of
  /// sum (a - k f)^2 / (sa2 + k^2 sf2) over k, of the sign of S_af. Written in the
  /// cancellation-free form 2 c / (-b -+ sqrt(b^2 - 4 a c)) where one root would cancel.
  static Scalar solve(Scalar s_aa, Scalar s_ff, Scalar s_af, Scalar sa2, Scalar sf2) {
    if (!(sf2 > Scalar(0))) return s_af / s_ff;          // f exact: least squares of a on f
    const Scalar qa = sf2 * s_af;                        // k^2 coefficient
    const Scalar qb = sa2 * s_ff - sf2 * s_aa;           // k coefficient
    const Scalar qc = -sa2 * s_af;                       // constant
    const Scalar disc = std::sqrt(qb * qb - Scalar(4) * qa * qc);  // >= |qb|: qa qc <= 0
    // Roots (-qb +- disc) / (2 qa); the one of the sign of s_af is (-qb + disc)/(2 qa)
    // (qa has the sign of s_af and disc >= |qb|). When qb > 0 that difference cancels:
    // use the equivalent 2 qc / (-qb - disc).
    if (qb > Scalar(0)) return Scalar(2) * qc / (-qb - disc);
    return (-qb + disc) / (Scalar(2) * qa);
  }

  long samples() const { return count_; }
  Scalar sigma_a() const { return sigma_a_; }
  Scalar sigma_m() const { return sigma_m_; }

 private:
  Scalar sigma_a_, sigma_m_;
  Scalar s_aa_ = Scalar(0), s_ff_ = Scalar(0), s_af_ = Scalar(0), s_var_f_ = Scalar(0);
  long count_ = 0;
};

using ThrustScaleEstimatorD = ThrustScaleEstimator<double>;

}  // namespace flatrate
