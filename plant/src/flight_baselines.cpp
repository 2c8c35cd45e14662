// flatrate — the comparison controllers of the flight runner (flight_baselines.hpp) and
// FlightGains::set.
#include "flight_baselines.hpp"

#include <cmath>
#include <cstring>

#include "flatrate/baselines/cascaded_controller.hpp"
#include "flatrate/baselines/se3_controller.hpp"

namespace flatrate {
namespace plant {

Error FlightGains::set(const std::string& name, double value) {
  struct Field {
    const char* name;
    double FlightGains::*member;
  };
  static const Field fields[] = {
      {"jerk_omega", &FlightGains::jerk_omega}, {"jerk_zeta", &FlightGains::jerk_zeta},
      {"jerk_alpha", &FlightGains::jerk_alpha}, {"accel_omega", &FlightGains::accel_omega},
      {"accel_zeta", &FlightGains::accel_zeta}, {"k_a_a", &FlightGains::k_a_a},
      {"yaw_p", &FlightGains::yaw_p},           {"rate_kp_xy", &FlightGains::rate_kp_xy},
      {"rate_kp_z", &FlightGains::rate_kp_z},   {"se3_k_x", &FlightGains::se3_k_x},
      {"se3_k_v", &FlightGains::se3_k_v},       {"se3_k_R", &FlightGains::se3_k_R},
      {"se3_k_W", &FlightGains::se3_k_W},       {"cas_k_p", &FlightGains::cas_k_p},
      {"cas_k_vp", &FlightGains::cas_k_vp},     {"cas_k_vi", &FlightGains::cas_k_vi},
      {"cas_k_vd", &FlightGains::cas_k_vd},     {"cas_k_att", &FlightGains::cas_k_att},
      {"cas_k_wp", &FlightGains::cas_k_wp},     {"cas_k_wi", &FlightGains::cas_k_wi},
      {"cas_k_wd", &FlightGains::cas_k_wd},
  };
  if (!std::isfinite(value)) return make_error(Status::kInvalidArgument, "gain %s must be finite", name.c_str());
  for (const Field& f : fields)
    if (name == f.name) {
      this->*f.member = value;
      return ok_error();
    }
  return make_error(Status::kInvalidArgument, "unknown gain '%s'", name.c_str());
}

namespace {

// A comparison controller ends in u_i directly (no rate loop): the runner's rate/thrust
// record gets zero rates and the thrust row.
template <class Controller>
class Baseline : public BaselineController {
 public:
  Controller c;
  VirtualCommand<double> update(const FlatReference<double>& ref, const VehicleState<double>& state, double dt,
                                RateThrustCommand<double>* rc) override {
    const VirtualCommand<double> v = c.update(ref, state, dt);
    rc->w_B.setZero();
    rc->thrust = v.u_i(3);
    return v;
  }
};
using Se3Baseline = Baseline<baselines::Se3ControllerD>;
using CascadeBaseline = Baseline<baselines::CascadedControllerD>;

double thrust_max_of(const RotorGeometryD& g) {
  double t = 0.0;
  for (int i = 0; i < g.num_rotors; ++i) t += g.rotor(i).k_n * g.rotor(i).n_max * g.rotor(i).n_max;
  return t / g.mass;
}

}  // namespace

Error make_baseline(ControllerType type, const RotorGeometryD& geometry, const FlightGains& k,
                    std::unique_ptr<BaselineController>* out) {
  out->reset();
  if (type == ControllerType::kSe3) {
    auto b = std::make_unique<Se3Baseline>();
    Error e = b->c.set_inertia(geometry.inertia);
    if (!e.ok()) return e;
    baselines::Se3Gains<double> g;
    g.k_x = k.se3_k_x;
    g.k_v = k.se3_k_v;
    g.k_R = k.se3_k_R;
    g.k_W = k.se3_k_W;
    g.thrust_max = std::max(2.0 * g.thrust_min, thrust_max_of(geometry));
    e = b->c.set_gains(g);
    if (!e.ok()) return e;
    *out = std::move(b);
    return ok_error();
  }
  if (type == ControllerType::kCascade) {
    auto b = std::make_unique<CascadeBaseline>();
    baselines::CascadedGains<double> g;
    g.k_p.setConstant(k.cas_k_p);
    g.k_vp.setConstant(k.cas_k_vp);
    g.k_vi.setConstant(k.cas_k_vi);
    g.k_vd.setConstant(k.cas_k_vd);
    g.k_att = Eigen::Vector3d(k.cas_k_att, k.cas_k_att, 0.5 * k.cas_k_att);
    g.k_wp = Eigen::Vector3d(k.cas_k_wp, k.cas_k_wp, 0.5 * k.cas_k_wp);
    g.k_wi = Eigen::Vector3d(k.cas_k_wi, k.cas_k_wi, 0.5 * k.cas_k_wi);
    g.k_wd = Eigen::Vector3d(k.cas_k_wd, k.cas_k_wd, 0.0);
    g.thrust_max = std::max(2.0 * g.thrust_min, thrust_max_of(geometry));
    Error e = b->c.set_gains(g);
    if (!e.ok()) return e;
    *out = std::move(b);
    return ok_error();
  }
  return make_error(Status::kInvalidArgument, "controller '%s' is not a baseline", controller_name(type));
}

}  // namespace plant
}  // namespace flatrate
