// flatrate — control allocation, part 3 of 3: the policy (DESIGN.md 4.3; docs/allocation.md).
//
// Which axes to give up, decided once per configuration (lumped parameters, failure mask):
//   * rank and condition: the candidate axis sets are tried in priority order, yaw first
//     given up, then one of roll/pitch, then both; thrust is never given up while any rotor
//     can lift (kAxisCandidates; the method's pseudo_inverse decides rank and condition);
//   * the hover margin rule: yaw is also given up when holding zero yaw moment at hover
//     leaves the live rotors less than min_hover_margin of their range from the limits and
//     giving yaw up buys margin (the method's hover_margin LP): the FireFly (PNPNPN) minus
//     any one rotor needs the opposite rotor at n = 0 to hover without yaw moment
//     (Michieletto, Ryll, Franchi, ICRA 2017), so it keeps roll, pitch and thrust instead.
// and, at every saturated step, the order in which the method gives axes up
// (kSaturationPriority: roll/pitch scaled together, then thrust, then yaw).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>

#include "flatrate/allocation/allocation_method.hpp"
#include "flatrate/allocation/effectiveness.hpp"
#include "flatrate/control/math.hpp"
#include "flatrate/control/types.hpp"
#include "flatrate/status.hpp"

namespace flatrate {

/// Options of the allocator.
template <class Scalar = double>
struct AllocatorOptions {
  /// Largest accepted condition number of the (dimensionless) allocation matrix of the
  /// axes kept; above it axes are dropped instead of amplified into huge gains.
  Scalar max_condition = Scalar(50);
  /// Saturated path: among all n^2 that produce the u_i the priority LPs decided, take the
  /// one closest (least squares) to the pseudo-inverse solution B^+ u_i (eq 17) instead of
  /// the LP vertex (unique and continuous in the demand). false: the LP vertex.
  bool least_squares_tie_break = true;
  /// Give up yaw when holding zero yaw moment at hover leaves less than this rotor margin
  /// (and giving yaw up raises it). The margin of an axis set is the largest s such that
  /// some n^2 with  B_kept n^2 = [0, 0, (0,) hover_thrust]  has every live rotor at least
  /// s (n_max^2 - n_min^2) away from both of its limits (a small LP, computed per
  /// configuration; 0.5 = all at mid range, 0 = some rotor on a limit, < 0 = beyond).
  /// Dimensionless, in n^2 (the roll/pitch authority left at hover is linear in it).
  /// The FireFly minus any one rotor has 0 with yaw (the opposite rotor must stop) and
  /// 0.28 without; intact vehicles 0.25 or more. The tilted hexacopter minus rotor 1 has
  /// 0.042 with yaw: kept, it survives with every controller; dropped (the default was 0.1
  /// before), the yaw acceleration left at hover (4.8 rad/s^2) spins it up and every
  /// controller crashed (docs/allocation.md). So the default only gives yaw up when zero
  /// yaw moment leaves (almost) no margin. <= 0 switches the check off (yaw is then only
  /// dropped for rank or condition, max_condition). Must be < 0.5.
  Scalar min_hover_margin = Scalar(0.02);
  /// The hover thrust of the margin check [m/s^2, mass-normalized like u_i(3)].
  Scalar hover_thrust = Scalar(kGravity);

  /// kInvalidArgument with the reason when an option is out of range.
  FLATRATE_COLD Error validate() const {
    if (!(max_condition > Scalar(1) && math::finite(max_condition)))
      return make_error(Status::kInvalidArgument, "allocator: max_condition must be finite and > 1");
    if (!(min_hover_margin < Scalar(0.5) && math::finite(min_hover_margin)))
      return make_error(Status::kInvalidArgument, "allocator: min_hover_margin must be finite and < 0.5");
    if (!(hover_thrust > Scalar(0) && math::finite(hover_thrust)))
      return make_error(Status::kInvalidArgument, "allocator: hover_thrust must be finite and > 0");
    return ok_error();
  }
};

/// Candidate axis sets (AxisBit) in priority order: the first one the method can invert is kept.
constexpr std::uint32_t kAxisCandidates[5] = {kAxesAll, kAxisRoll | kAxisPitch | kAxisThrust, kAxisRoll | kAxisThrust,
                                              kAxisPitch | kAxisThrust, kAxisThrust};

/// The order in which saturation gives axes up: roll/pitch (scaled together, direction
/// kept), then thrust (moved as little as needed), then yaw (the nearest feasible value).
constexpr SaturationPriority kSaturationPriority{};

/// What the policy decided for one configuration, but the pseudo-inverse.
template <class Scalar = double>
struct AxisDecision {
  std::uint32_t dropped = kAxesAll;   ///< AxisBit given up
  bool infeasible = true;             ///< not even thrust can be controlled
  Scalar condition = std::numeric_limits<Scalar>::infinity();
  Scalar hover_margin = Scalar(-1);       ///< of the axes kept
  Scalar hover_margin_zero_yaw = Scalar(-1);  ///< with zero yaw moment held
  bool yaw_dropped_for_hover = false;
  bool cannot_hover = false;          ///< no allocation of hover within the rotors' range
  Error status;                       ///< kOk, kLimited (axes dropped: why), kInfeasible
};

/// What the policy decided for one configuration.
template <class Scalar = double, int Rotors = Eigen::Dynamic>
struct AxisChoice : AxisDecision<Scalar> {
  static constexpr int kCapacity = Effectiveness<Scalar, Rotors>::kCapacity;
  using Inverse = Eigen::Matrix<Scalar, Rotors, 4, Eigen::ColMajor, kCapacity, 4>;
  Inverse P;                          ///< pseudo-inverse of the kept axes (dropped columns zero)
};

/// The policy for an effectiveness in use: rank/condition over kAxisCandidates, then the
/// hover margin rule (see the file comment).
/// On a view (Cap its storage class, capacity_class): P (e.num x 4, column-major, zero on
/// entry) receives the pseudo-inverse, *out the rest.
template <class Scalar, int Cap>
FLATRATE_NOINLINE FLATRATE_COLD void choose_axes_view(const EffectivenessView<Scalar>& e, const AllocatorOptions<Scalar>& options,
                                        Scalar* P, AxisDecision<Scalar>* out) {
  AxisDecision<Scalar>& c = *out;
  for (std::uint32_t keep : kAxisCandidates)
    if (allocation::pseudo_inverse_view<Scalar, Cap>(e, keep, options.max_condition, P, &c.condition)) {
      c.dropped = kAxesAll & ~keep;
      c.infeasible = false;
      break;
    }
  if (c.infeasible) {
    c.status = error_text(Status::kInfeasible, "allocator: the remaining rotors cannot produce thrust");
    return;
  }
  // Yaw for the hover margin (docs/allocation.md): when all four axes passed the rank check
  // but zero yaw moment at hover leaves less than min_hover_margin, and giving yaw up buys
  // margin, keep roll, pitch and thrust (their pseudo-inverse) instead.
  constexpr std::uint32_t kRpt = kAxisRoll | kAxisPitch | kAxisThrust;
  c.hover_margin_zero_yaw = allocation::hover_margin_view<Scalar, Cap>(e, kAxesAll, options.hover_thrust);
  c.hover_margin =
      c.dropped == 0u ? c.hover_margin_zero_yaw : allocation::hover_margin_view<Scalar, Cap>(e, kAxesAll & ~c.dropped, options.hover_thrust);
  const Scalar gain_tol = Scalar(1e-4);  // round-off of the two LPs (float too)
  if (c.dropped == 0u && options.min_hover_margin > Scalar(0) && c.hover_margin_zero_yaw < options.min_hover_margin) {
    const Scalar m3 = allocation::hover_margin_view<Scalar, Cap>(e, kRpt, options.hover_thrust);
    // roll, pitch, thrust alone ill-conditioned: stay with all four
    if (m3 >= Scalar(0) && m3 > c.hover_margin_zero_yaw + gain_tol &&
        allocation::pseudo_inverse_view<Scalar, Cap>(e, kRpt, options.max_condition, P, &c.condition)) {
      c.dropped = kAxisYaw;
      c.hover_margin = m3;
      c.yaw_dropped_for_hover = true;
    }
  }
  // Hover impossible with the axes kept: no n^2 within the rotors' range gives the hover
  // thrust with zero kept moments (margin below 0: a rotor beyond a limit; -1: no solution at
  // all, e.g. the FireFly without rotors 1-3, or thrust short of the weight, 7.8 of 9.81 m/s^2
  // without rotors 1 and 2). Still allocated as well as it can be (the controlled fall of a
  // vehicle that lost too much), but kInfeasible: nothing may take it for a flyable vehicle.
  c.cannot_hover = c.hover_margin < -gain_tol;
  // the messages without the printf family: this runs in flight when a failure is found
  if (c.cannot_hover) {
    c.status.status = Status::kInfeasible;
    c.status.message.append("allocator: the rotors left cannot hover (failure mask ").append_hex(e.failed);
    c.status.message.append("): hover thrust with zero moments needs a rotor beyond its range (rotor margin ");
    c.status.message.append_fixed(c.hover_margin, 3).append(" < 0)");
  } else if (c.yaw_dropped_for_hover) {
    c.status.status = Status::kLimited;
    c.status.message.append("allocator: yaw dropped (failure mask ").append_hex(e.failed);
    c.status.message.append("): zero yaw moment at hover leaves a rotor margin of ");
    c.status.message.append_fixed(c.hover_margin_zero_yaw, 3).append(" < min_hover_margin ");
    c.status.message.append_fixed(options.min_hover_margin, 3).append("; without yaw ");
    c.status.message.append_fixed(c.hover_margin, 3);
  } else if (c.dropped != 0u) {
    c.status.status = Status::kLimited;
    c.status.message.append("allocator: axes dropped (mask ").append_hex(c.dropped);
    c.status.message.append(") after rotor failure (mask ").append_hex(e.failed).append(")");
  }  // else kOk, as constructed
}

/// The policy for an effectiveness in use (choose_axes_view on its view).
template <class Scalar, int Rotors>
AxisChoice<Scalar, Rotors> choose_axes(const Effectiveness<Scalar, Rotors>& e, const AllocatorOptions<Scalar>& options) {
  AxisChoice<Scalar, Rotors> c;
  c.P.setZero(e.num, 4);
  choose_axes_view<Scalar, allocation::capacity_class(Rotors)>(view_of(e), options, c.P.data(), &c);
  return c;
}

}  // namespace flatrate
