// flatrate — the inner loop: a proportional body-rate controller per axis (paper Sec.
// III-C, DESIGN.md 4.3):  w_dot = K_w (w_cmd - w) + w_dot_ff.
// Its output u_i = [w_dot; T] is the virtual input of the allocation (eq 15).
#pragma once

#include <Eigen/Core>

#include "flatrate/control/math.hpp"
#include "flatrate/control/types.hpp"
#include "flatrate/status.hpp"

namespace flatrate {

/// Gains and limits of the rate loop.
template <class Scalar = double>
struct RateGains {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  /// Proportional gains per body axis [1/s]. Defaults: 20/s roll and pitch, 10/s yaw,
  /// several times the outer loop's bandwidth (docs/control.md).
  Vector3 k_w = Vector3(Scalar(20), Scalar(20), Scalar(10));
  /// |w_dot| bound per axis [rad/s^2]: what the allocator is asked for at most.
  Vector3 w_dot_max = Vector3(Scalar(200), Scalar(200), Scalar(50));
};

/// The proportional rate controller. update() never allocates and calls no
/// transcendental function.
template <class Scalar = double>
class RateController {
 public:
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Gains = RateGains<Scalar>;

  RateController() = default;

  /// Check and take gains (finite, k_w >= 0, w_dot_max > 0), else kInvalidArgument and
  /// the previous gains stay.
  Error set_gains(const Gains& g) {
    if (!detail::all_finite(g.k_w) || (g.k_w.array() < Scalar(0)).any())
      return make_error(Status::kInvalidArgument, "rate gains: k_w must be finite and >= 0");
    if (!detail::all_finite(g.w_dot_max) || (g.w_dot_max.array() <= Scalar(0)).any())
      return make_error(Status::kInvalidArgument, "rate gains: w_dot_max must be finite and > 0");
    gains_ = g;
    return ok_error();
  }
  const Gains& gains() const { return gains_; }

  /// Angular acceleration command [rad/s^2] for rate command w_cmd and measured rate w_B
  /// [rad/s], plus a feed-forward. Non-finite inputs give zero (flagged through *flags).
  Vector3 angular_acceleration(const Vector3& w_cmd, const Vector3& w_B, const Vector3& w_dot_ff,
                               std::uint32_t* flags) const {
    if (!detail::all_finite_of<Scalar>(w_cmd, w_B, w_dot_ff)) {
      *flags |= kFlagNonFiniteState;
      return Vector3::Zero();
    }
    return limited_acceleration(w_cmd, w_B, w_dot_ff, flags);
  }

  /// One rate-loop step: u_i = [K_w (w_cmd - w_B) + w_dot_ff; T] from an outer-loop
  /// command and the measured body rate w_B [rad/s]. The command's status and flags carry
  /// through; a non-finite w_B gives zero angular acceleration and kInvalidArgument.
  VirtualCommand<Scalar> update(const RateThrustCommand<Scalar>& cmd, const Vector3& w_B) const {
    VirtualCommand<Scalar> out;
    std::uint32_t flags = cmd.flags;
    const Vector3 w_dot = angular_acceleration(cmd.w_B, w_B, cmd.w_dot_B_ff, &flags);
    Scalar T = cmd.thrust;
    if (!(math::finite(T) && T >= Scalar(0))) {  // only a hand-made command can be like this
      T = Scalar(0);
      flags |= kFlagNonFiniteReference;
    }
    out.u_i = VirtualInput<Scalar>(w_dot(0), w_dot(1), w_dot(2), T);
    out.flags = flags;
    if (!usable(cmd.status) || (flags & (kFlagNonFiniteState | kFlagNonFiniteReference)) != 0u)
      out.status = Status::kInvalidArgument;
    else
      out.status = flags == kFlagNone ? Status::kOk : Status::kLimited;
    return out;
  }

 /// update() for a command known to be good: a usable status, every entry finite, thrust >=
  /// 0, and a finite w_B (what the PositionController returns with a usable status for a state
  /// it accepted, whose w_B it checked). The same result as update() for such inputs, without
  /// checking them again (the control chain's hot path, OuterLoop::update).
  VirtualCommand<Scalar> update_checked(const RateThrustCommand<Scalar>& cmd, const Vector3& w_B) const {
    VirtualCommand<Scalar> out;
    std::uint32_t flags = cmd.flags;
    const Vector3 w_dot = limited_acceleration(cmd.w_B, w_B, cmd.w_dot_B_ff, &flags);
    out.u_i = VirtualInput<Scalar>(w_dot(0), w_dot(1), w_dot(2), cmd.thrust);
    out.flags = flags;
    out.status = flags == kFlagNone ? Status::kOk : Status::kLimited;
    return out;
  }

 private:
  // w_dot = K_w (w_cmd - w_B) + w_dot_ff, each axis bounded by w_dot_max (flagged).
  Vector3 limited_acceleration(const Vector3& w_cmd, const Vector3& w_B, const Vector3& w_dot_ff,
                               std::uint32_t* flags) const {
    Vector3 w_dot = gains_.k_w.cwiseProduct(w_cmd - w_B) + w_dot_ff;
    FLATRATE_UNROLL
    for (int i = 0; i < 3; ++i) {
      const Scalar m = gains_.w_dot_max(i);
      if (!(w_dot(i) <= m && w_dot(i) >= -m)) {
        w_dot(i) = math::clamp(w_dot(i), -m, m);
        *flags |= kFlagRateLimited;
      }
    }
    return w_dot;
  }

  Gains gains_;
};

using RateControllerD = RateController<double>;
using RateControllerF = RateController<float>;

}  // namespace flatrate
