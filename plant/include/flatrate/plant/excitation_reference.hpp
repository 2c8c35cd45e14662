// flatrate — the identification manoeuvre of a scenario (Scenario::excitation, issue 11) as
// a reference source for Autopilot::follow: fly() flies it in the `identify` scenario, and the
// LCM programs build it from the same FlightSetup.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "flatrate/control/types.hpp"
#include "flatrate/plant/scenario.hpp"
#include "flatrate/trajectory/trajectory.hpp"

namespace flatrate {
namespace plant {

/// The identification manoeuvre (Scenario::excitation) as a reference source for
/// Autopilot::follow: sines about the hover point times a C4-smooth fade-in envelope
/// e(u) = u^5 (126 - 420 u + 540 u^2 - 315 u^3 + 70 u^4), u = t / ramp_i; derivatives by the
/// product rule, so p, v, a, j and snap are exact and continuous (eq 4 needs j and snap).
struct ExcitationReference {
  Eigen::Vector3d p0 = Eigen::Vector3d::Zero();
  Eigen::Vector4d amp = Eigen::Vector4d::Zero();    ///< position amplitude y, x, yaw, z [m, rad]
  Eigen::Vector4d omega = Eigen::Vector4d::Ones();  ///< [rad/s]
  /// Fade-in time per axis [s]: at least 1.5 periods, so that the envelope's own derivatives
  /// (e^(k) ~ ramp^-k) stay small against the sine's on the slow axes.
  Eigen::Vector4d ramp = Eigen::Vector4d::Ones();

  /// Envelope and its derivatives 0..4 at t.
  static void envelope(double t, double ramp, double e[5]) {
    static const double c[10] = {0, 0, 0, 0, 0, 126, -420, 540, -315, 70};
    const double u = t / ramp;
    if (u >= 1.0) {
      e[0] = 1.0, e[1] = e[2] = e[3] = e[4] = 0.0;
      return;
    }
    for (int d = 0; d < 5; ++d) {  // d-th derivative of sum c_k u^k, times ramp^-d
      double v = 0.0;
      for (int k = 9; k >= d; --k) {
        double f = 1.0;
        for (int m = 0; m < d; ++m) f *= k - m;
        v = v * u + c[k] * f;  // Horner on the derivative's coefficients
      }
      double scale = 1.0;
      for (int m = 0; m < d; ++m) scale /= ramp;
      e[d] = v * scale;
    }
  }

  /// Derivatives 0..4 of amp sin(omega t) e(t) for axis a.
  void axis(int a, double t, const double e[5], double out[5]) const {
    const double w = omega(a), A = amp(a);
    double s[5];
    const double sn = std::sin(w * t), cs = std::cos(w * t);
    s[0] = A * sn, s[1] = A * w * cs, s[2] = -A * w * w * sn, s[3] = -A * w * w * w * cs, s[4] = A * w * w * w * w * sn;
    static const double binom[5][5] = {{1}, {1, 1}, {1, 2, 1}, {1, 3, 3, 1}, {1, 4, 6, 4, 1}};
    for (int n = 0; n < 5; ++n) {
      out[n] = 0.0;
      for (int k = 0; k <= n; ++k) out[n] += binom[n][k] * e[k] * s[n - k];
    }
  }

  static trajectory::Sample<double> sample(const void* self, double t) {
    const ExcitationReference& r = *static_cast<const ExcitationReference*>(self);
    double e[4][5], x[5], y[5], psi[5], z[5];
    for (int a = 0; a < 4; ++a) r.envelope(t, r.ramp(a), e[a]);
    r.axis(0, t, e[0], y);
    r.axis(1, t, e[1], x);
    r.axis(2, t, e[2], psi);
    r.axis(3, t, e[3], z);
    trajectory::Sample<double> s;
    s.p = r.p0 + Eigen::Vector3d(x[0], y[0], z[0]);
    s.v = Eigen::Vector3d(x[1], y[1], z[1]);
    s.a = Eigen::Vector3d(x[2], y[2], z[2]);
    s.j = Eigen::Vector3d(x[3], y[3], z[3]);
    s.snap = Eigen::Vector3d(x[4], y[4], z[4]);
    s.yaw = psi[0];
    s.yaw_rate = psi[1];
    return s;
  }
};

/// The reference of an Excitation about p0 (the amplitudes of Scenario::excitation mapped onto
/// positions: roll rate a_x needs |j_y| = a_x g, so |y| = a_x g / W^3, and so on).
inline ExcitationReference excitation_reference(const Excitation& x, const Eigen::Vector3d& p0) {
  constexpr double kTwoPi = 6.283185307179586;
  ExcitationReference r;
  r.p0 = p0;
  r.omega = kTwoPi * x.frequency;
  for (int a = 0; a < 4; ++a) r.ramp(a) = std::max(x.ramp, 1.5 / x.frequency(a));
  const Eigen::Vector4d& w = r.omega;
  r.amp = Eigen::Vector4d(-x.amplitude(0) * kGravity / (w(0) * w(0) * w(0)), x.amplitude(1) * kGravity / (w(1) * w(1) * w(1)),
                          x.amplitude(2) / w(2), x.amplitude(3) / (w(3) * w(3)));
  return r;
}

}  // namespace plant
}  // namespace flatrate
