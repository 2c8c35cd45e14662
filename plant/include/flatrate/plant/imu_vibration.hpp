// flatrate — rotor-induced vibration on the simulated IMU (issue 27 part 4, finding N15; shared
// with the INDI issue's part 3). Host code (double); no Simbody header.
//
// Real frames shake the IMU at the rotors' rotation frequencies and their harmonics on top of
// a broadband floor (REFERENCES.md, "Vibration in flight logs"). The model, per axis of the
// accelerometer and of the gyroscope:
//   v(t) = Σ_i (n_i / n_ref)² [ A1 sin(θ_i(t) + ψ1_i) + A2 sin(2 θ_i(t) + ψ2_i) ] + σ_b w_k,
// with θ_i the phase of rotor i (θ̇_i = n_i, its speed in rad/s: the tone is at n_i / 2π Hz, a
// chirp when the speed changes), ψ random per axis, rotor and harmonic (seeded), w_k white
// N(0, 1) per sample. A rotor's tones grow with the square of its speed, as an imbalance's
// force m e n² does, from the reference speed n_ref (the speed at which all rotors spinning
// alike hover): a stopped rotor shakes nothing. (Without that factor a failed rotor's tones froze
// at their last phase, a constant error of up to 1.3 m/s² on the accelerometer that no stopped
// rotor makes: the rotor-failure flights with vibration were 9-13x worse than without,
// bench/README.md.) The requested RMS σ per axis splits its variance into the fundamental,
// the 2nd harmonic and the broadband floor (VibrationConfig shares). The phases of one axis lie
// within ±60° of a common one, and A1, A2 are set so that with all rotors at n_ref (hover)
// the axis' RMS is σ exactly; rotors at different speeds beat, and the tones' RMS then averages
// lower (between 1/2 and 1 of it for 4 to 12 rotors). The gyroscope's σ is gyro_ratio times the
// accelerometer's (docs/flight.md, "Rotor vibration", for the values and where they come from).
#pragma once

#include <Eigen/Core>

#include <array>
#include <cmath>
#include <cstdint>
#include <random>

#include "flatrate/allocation/rotor_geometry.hpp"  // kMaxRotors

namespace flatrate {
namespace plant {

/// Rotor vibration on the IMU; off (rms 0) by default.
struct VibrationConfig {
  /// Accelerometer vibration per axis [m/s^2 RMS]; 0: none. ArduPilot's guidance on its
  /// VIBE log (RMS above a few Hz): below 30 m/s^2 is normal, above 60 a problem.
  double rms = 0.0;
  /// Gyroscope vibration per axis per accelerometer vibration [(rad/s)/(m/s^2)]: 0.01, the
  /// frame rocking about the CoM with the arm's acceleration, a / (l n) for an arm of
  /// l = 0.215 m (the FireFly) at the hover speed n ≈ 540 rad/s.
  double gyro_ratio = 0.01;
  /// Share of the variance at the rotors' 2nd harmonic, in [0, 1].
  double second_harmonic_share = 0.25;
  /// Share of the variance in broadband white noise (per sample), in [0, 1]; the
  /// fundamental gets 1 - second_harmonic_share - broadband_share (>= 0).
  double broadband_share = 0.25;

  /// True when the fields are in range (finite, shares in [0, 1] summing to at most 1).
  bool valid() const {
    return std::isfinite(rms) && rms >= 0.0 && rms <= 1000.0 && std::isfinite(gyro_ratio) && gyro_ratio >= 0.0 &&
           second_harmonic_share >= 0.0 && broadband_share >= 0.0 &&
           second_harmonic_share + broadband_share <= 1.0 + 1e-12;
  }
};

/// The vibration generator: reset() once, then sample() once per IMU sample.
class ImuVibration {
 public:
  /// Draw the phases for num_rotors rotors (1..kMaxRotors) from its own random stream of
  /// seed (the other sensors' streams are not touched), and start the rotor phases at 0.
  /// reference_speed: n_ref [rad/s], the speed at which the tones have their configured
  /// amplitude (see the file comment); <= 0 or not finite: every rotor's tones at full
  /// amplitude whatever its speed.
  void reset(const VibrationConfig& config, int num_rotors, std::uint64_t seed, double reference_speed) {
    config_ = config;
    inv_ref2_ = std::isfinite(reference_speed) && reference_speed > 0.0 ? 1.0 / (reference_speed * reference_speed) : 0.0;
    n_ = num_rotors < 1 ? 1 : (num_rotors > kMaxRotors ? kMaxRotors : num_rotors);
    std::seed_seq seq{seed, std::uint64_t(4)};
    rng_.seed(seq);
    normal_.reset();
    std::uniform_real_distribution<double> U(0.0, 1.0);
    const double s1 = 1.0 - config.second_harmonic_share - config.broadband_share;
    const double shares[2] = {s1 > 0.0 ? s1 : 0.0, config.second_harmonic_share};
    for (int a = 0; a < 6; ++a) {
      const double sigma = a < 3 ? config.rms : config.rms * config.gyro_ratio;
      for (int h = 0; h < 2; ++h) {
        const double base = 2.0 * kPi * U(rng_);
        double c = 0.0, s = 0.0;  // Σ_i exp(j ψ_i): the coherent sum at equal speeds
        for (int i = 0; i < n_; ++i) {
          const double psi = base + (2.0 * U(rng_) - 1.0) * kPi / 3.0;
          phase_[a][h][i] = psi;
          c += std::cos(psi);
          s += std::sin(psi);
        }
        // equal speeds: Σ_i A sin(θ + ψ_i) = A R sin(θ + Ψ), RMS A R / √2 = σ √share
        const double R = std::sqrt(c * c + s * s);  // >= n/2 (phases within ±60°)
        amp_[a][h] = sigma * std::sqrt(2.0 * shares[h]) / R;
      }
      broadband_[a] = sigma * std::sqrt(config.broadband_share);
    }
    for (double& t : theta_) t = 0.0;
  }

  /// One IMU sample: advance the rotor phases by speeds [rad/s] over dt [s], then give the
  /// vibration on the specific force [m/s^2] and on the angular rate [rad/s], body axes.
  void sample(const std::array<double, kMaxRotors>& speeds, double dt, Eigen::Vector3d* f_B,
              Eigen::Vector3d* w_B) {
    for (int i = 0; i < n_; ++i) {
      theta_[i] = std::fmod(theta_[i] + speeds[static_cast<std::size_t>(i)] * dt, 2.0 * kPi);
    }
    double scale[kMaxRotors];  // (n_i / n_ref)^2
    for (int i = 0; i < n_; ++i) {
      const double n = speeds[static_cast<std::size_t>(i)];
      scale[i] = inv_ref2_ > 0.0 ? n * n * inv_ref2_ : 1.0;
    }
    double v[6];
    for (int a = 0; a < 6; ++a) {
      double x = 0.0;
      for (int i = 0; i < n_; ++i)
        x += scale[i] * (amp_[a][0] * std::sin(theta_[i] + phase_[a][0][i]) +
                         amp_[a][1] * std::sin(2.0 * theta_[i] + phase_[a][1][i]));
      v[a] = x + broadband_[a] * normal_(rng_);
    }
    *f_B = Eigen::Vector3d(v[0], v[1], v[2]);
    *w_B = Eigen::Vector3d(v[3], v[4], v[5]);
  }

  const VibrationConfig& config() const { return config_; }

 private:
  static constexpr double kPi = 3.14159265358979323846;
  VibrationConfig config_;
  int n_ = 1;
  double inv_ref2_ = 0.0;  // 1 / n_ref^2; 0: no speed scaling
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  double phase_[6][2][kMaxRotors] = {};
  double amp_[6][2] = {};
  double broadband_[6] = {};
  std::array<double, kMaxRotors> theta_{};
};

}  // namespace plant
}  // namespace flatrate
