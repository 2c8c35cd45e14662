// flatrate — a second-order low-pass filter with its derivative, discretized by the bilinear
// transform: INDI's filter on both sides of its increments (baselines/indi_controller.hpp) and
// the inversion loop's optional accelerometer filter against rotor vibration (outer_loop.hpp,
// OuterLoopSettings::accel_filter_hz). Header-only, no heap, no transcendental call.
#pragma once

#include <Eigen/Core>

namespace flatrate {

/// The second-order low-pass H(s) = w^2 / (s^2 + 2 zeta w s + w^2) on N channels, discretized by
/// the bilinear transform with the step h of each call (A-stable: any h > 0), holding the output
/// y and its derivative y' (the filtered derivative INDI needs, without a finite difference).
template <class Scalar, int N>
struct SecondOrderLowPass {
  using Vector = Eigen::Matrix<Scalar, N, 1>;
  Vector y = Vector::Zero(), y_dot = Vector::Zero(), u_last = Vector::Zero();

  /// Start at rest on u (y = u, y' = 0).
  void reset(const Vector& u) {
    y = u;
    y_dot.setZero();
    u_last = u;
  }
  /// Advance by h [s] > 0 with the new input u (trapezoidal on the input: (u_last + u) / 2).
  /// With M = I - A h/2, N = I + A h/2, A = [[0, 1], [-w^2, -2 zeta w]], B = [0; w^2]:
  /// x+ = M^-1 (N x + B h u_mid), M^-1 = [[1 + zeta w h, h/2], [-w^2 h/2, 1]] / det M.
  void step(const Vector& u, Scalar w, Scalar zeta, Scalar h) {
    const Scalar hh = Scalar(0.5) * h, w2 = w * w, zwh = zeta * w * h;
    const Scalar inv_det = Scalar(1) / (Scalar(1) + zwh + w2 * hh * hh);
    const Vector u_mid = Scalar(0.5) * (u_last + u);
    const Vector r1 = y + hh * y_dot;
    const Vector r2 = -w2 * hh * y + (Scalar(1) - zwh) * y_dot + w2 * h * u_mid;
    y = inv_det * ((Scalar(1) + zwh) * r1 + hh * r2);
    y_dot = inv_det * (-w2 * hh * r1 + r2);
    u_last = u;
  }
};

}  // namespace flatrate
