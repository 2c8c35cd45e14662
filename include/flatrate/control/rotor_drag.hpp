// flatrate — the rotor-drag feed-forward every outer loop can add (issue 26 part 2).
//
// Linear rotor drag in the body frame (Faessler, Franchi, Scaramuzza, "Differential Flatness of
// Quadrotor Dynamics Subject to Rotor Drag for Accurate Tracking of High-Speed Trajectories",
// RA-L 2018, eq 2): the mass-normalized drag is a_drag = -R D R' v with D = diag(d_x, d_y, d_z)
// [1/s]; the blade flapping and induced drag of the rotors, proportional to the velocity across
// them. With it the translational dynamics are a = T z_B - g e_z - R D R' v, so to fly the
// reference the thrust vector must make a_ref + g e_z + R D R' v_ref: the thrust's
// feed-forward gets
//   a_ff = R D R' v_ref
// and its time derivative, the jerk the thrust vector must add (R-dot = R [w]x):
//   j_ff = d/dt (R D R' v_ref) = R (w x (D v_B) - D (w x v_B) + D a_B),  v_B = R' v_ref, a_B = R' a_ref.
// w is the measured body rate, R the current attitude: the feed-forward rotates with the vehicle
// as the drag does (Faessler et al. use the reference attitude; at the reference the two are
// the same). D is what flatrate-identify's batch drag fit reports (fit_rotor_drag, the same
// model) or what the vehicle's rotor drag coefficient gives (docs/control.md, "Rotor drag").
#pragma once

#include <Eigen/Core>

#include "flatrate/control/types.hpp"
#include "flatrate/status.hpp"

namespace flatrate {

/// The thrust vector's feed-forward against the rotor drag [m/s^2], [m/s^3] (W).
template <class Scalar = double>
struct DragFeedForward {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  Vector3 a = Vector3::Zero();  ///< R D R' v_ref
  Vector3 j = Vector3::Zero();  ///< d/dt of it
};

/// The feed-forward above for D = diag(d), attitude R (body to world), measured body rate w_B,
/// the reference's velocity and acceleration (W). Finite inputs give a finite result. (Out of
/// line it made the firmware's .text 144 B larger under -fwhole-program: left inline.)
template <class Scalar>
inline DragFeedForward<Scalar> rotor_drag_feedforward(const Eigen::Matrix<Scalar, 3, 1>& d,
                                                      const Eigen::Matrix<Scalar, 3, 3>& R,
                                                      const Eigen::Matrix<Scalar, 3, 1>& w_B,
                                                      const Eigen::Matrix<Scalar, 3, 1>& v_ref,
                                                      const Eigen::Matrix<Scalar, 3, 1>& a_ref) {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  const Vector3 v_B = R.transpose() * v_ref;
  const Vector3 a_B = R.transpose() * a_ref;
  const Vector3 Dv = d.cwiseProduct(v_B);
  DragFeedForward<Scalar> ff;
  ff.a = R * Dv;
  ff.j = R * (w_B.cross(Dv) - d.cwiseProduct(w_B.cross(v_B)) + d.cwiseProduct(a_B));
  return ff;
}

/// kInvalidArgument unless every d_i is finite and in [0, 100] 1/s (`who` names the caller).
template <class Scalar>
FLATRATE_COLD inline Error check_rotor_drag(const Eigen::Matrix<Scalar, 3, 1>& d, const char* who) {
  for (int i = 0; i < 3; ++i)
    if (!(d(i) >= Scalar(0) && d(i) <= Scalar(100)))  // also false for NaN
      return make_error(Status::kInvalidArgument, "%s: rotor drag d must be finite and in [0, 100] 1/s", who);
  return ok_error();
}

/// A controller's rotor drag setting: D's diagonal, checked, and whether any term is on (with
/// D = 0 no feed-forward is computed: the step is the one without drag, bit for bit).
template <class Scalar = double>
class RotorDrag {
 public:
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  /// check_rotor_drag, then take d; on error the previous value stays.
  Error set(const Vector3& d, const char* who) {
    Error e = check_rotor_drag(d, who);
    if (!e.ok()) return e;
    d_ = d;
    on_ = !(d.array() == Scalar(0)).all();
    return ok_error();
  }
  const Vector3& d() const { return d_; }
  bool on() const { return on_; }
  DragFeedForward<Scalar> feedforward(const Eigen::Matrix<Scalar, 3, 3>& R, const Vector3& w_B, const Vector3& v_ref,
                                      const Vector3& a_ref) const {
    return rotor_drag_feedforward<Scalar>(d_, R, w_B, v_ref, a_ref);
  }

 private:
  Vector3 d_ = Vector3::Zero();
  bool on_ = false;
};

}  // namespace flatrate
