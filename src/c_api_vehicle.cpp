// flatrate — the C ABI: vehicles (the vehicle model, allocation) and controllers (a thin door
// to the one control chain, autopilot/control_chain.hpp). flatrate.h, "Vehicle" and "Controller".
#include <cmath>
#include <cstring>
#include <memory>
#include <string>

#include "c_api_gains.hpp"
#include "c_api_internal.hpp"
#include "flatrate/allocation/allocation_matrix.hpp"
#include "flatrate/allocation/allocator.hpp"
#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/allocation/vehicle_model.hpp"
#include "flatrate/autopilot/control_chain.hpp"
#include "flatrate/control/controller_gains.hpp"
#include "flatrate/control/gain_design.hpp"
#include "flatrate/flatrate.h"
#include "flatrate/trajectory/vehicle_limits_model.hpp"
#include "flatrate/urdf.hpp"

using flatrate::Status;
namespace capi = flatrate::c_api;

static_assert(FLATRATE_MAX_ROTORS == flatrate::kMaxRotors, "flatrate.h and rotor_geometry.hpp disagree");
static_assert(FLATRATE_AXIS_ROLL == flatrate::kAxisRoll && FLATRATE_AXIS_PITCH == flatrate::kAxisPitch &&
                  FLATRATE_AXIS_YAW == flatrate::kAxisYaw && FLATRATE_AXIS_THRUST == flatrate::kAxisThrust,
              "axis bits");
static_assert(FLATRATE_FLAG_NON_FINITE_REFERENCE == flatrate::kFlagNonFiniteReference &&
                  FLATRATE_FLAG_NON_FINITE_STATE == flatrate::kFlagNonFiniteState &&
                  FLATRATE_FLAG_INVALID_ATTITUDE == flatrate::kFlagInvalidAttitude &&
                  FLATRATE_FLAG_THRUST_LIMITED == flatrate::kFlagThrustLimited &&
                  FLATRATE_FLAG_RATE_LIMITED == flatrate::kFlagRateLimited &&
                  FLATRATE_FLAG_NOT_CONFIGURED == flatrate::kFlagNotConfigured &&
                  FLATRATE_FLAG_NON_FINITE_OUTPUT == flatrate::kFlagNonFiniteOutput &&
                  FLATRATE_FLAG_YAW_INTEGRATOR_LIMITED == flatrate::kFlagYawIntegratorLimited,
              "control flags");

struct flatrate_vehicle : flatrate::c_api::Handle<flatrate_vehicle> {
  flatrate::VehicleModelD model;   // the vehicle, derived once (default options)
  flatrate::AllocatorD allocator;  // failure mask cached: recomputed only when it changes
};

struct flatrate_controller : flatrate::c_api::Handle<flatrate_controller> {
  flatrate::ControlChainD chain;  // the Autopilot's chain, on a copy of the vehicle's model
};

namespace {

using Vector4 = Eigen::Matrix<double, 4, 1>;

// A vehicle handle from a geometry (validated once, by the model).
int make_vehicle(const char* fn, const flatrate::RotorGeometryD& g, flatrate_vehicle** out) {
  auto v = std::make_unique<flatrate_vehicle>();
  flatrate::Error e = v->model.build(g);
  if (!flatrate::usable(e.status)) return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
  e = v->allocator.configure(v->model.nominal(), v->model.options().allocation);
  if (!flatrate::usable(e.status)) return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
  *out = capi::publish(std::move(v));
  return capi::report(Status::kOk, "");
}

int check_matrix_out(const char* fn, const flatrate_vehicle* vehicle, double* out, int64_t capacity,
                     int64_t per_rotor) {
  FLATRATE_C_REQUIRE_HANDLE(fn, vehicle);
  FLATRATE_C_REQUIRE_PTR(fn, out);
  const int64_t need = per_rotor * vehicle->model.num_rotors();
  if (capacity < need)
    return capi::fail(Status::kInvalidArgument, "%s: out holds %lld doubles, need %lld", fn,
                      static_cast<long long>(capacity), static_cast<long long>(need));
  return 0;
}

void write_row_major(const flatrate::AllocationMatrix<double>& M, double* out) {
  const int n = static_cast<int>(M.cols());
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < n; ++c) out[r * n + c] = M(r, c);
}

bool finite_array(const double* x, int n) {
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(x[i])) return false;
  return true;
}

// Set a failure mask on an allocator only when it changes; the Error of the change.
flatrate::Error apply_mask(flatrate::AllocatorD& a, uint32_t mask) {
  const uint32_t valid = a.num_rotors() >= 32 ? ~0u : ((1u << a.num_rotors()) - 1u);
  if ((mask & valid) == a.failure_mask()) return a.configuration_status();  // what that mask's recompute said
  return a.set_failure_mask(mask);
}

// Lumped parameters (or, for NULL, the geometry's) on an allocator or a control chain.
template <class Target>
int set_lumped(const char* fn, Target& a, const double* k) {
  flatrate::Error e;
  if (k == nullptr) {
    e = a.use_geometry_parameters();
  } else {
    if (!finite_array(k, 4) || !(k[0] > 0 && k[1] > 0 && k[2] > 0 && k[3] > 0))
      return capi::fail(Status::kInvalidArgument, "%s: lumped parameters must be positive and finite, got [%g, %g, %g, %g]",
                        fn, k[0], k[1], k[2], k[3]);
    e = a.set_lumped_parameters(Vector4(k[0], k[1], k[2], k[3]));
  }
  if (e.ok()) return capi::report(Status::kOk, "");
  return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
}

}  // namespace

extern "C" {

// --- vehicle -------------------------------------------------------------------------------

FLATRATE_API int flatrate_vehicle_create_firefly(flatrate_vehicle** out) {
  return capi::guarded([&] {
    FLATRATE_C_REQUIRE_PTR("flatrate_vehicle_create_firefly", out);
    return make_vehicle("flatrate_vehicle_create_firefly", flatrate::make_firefly<double>(), out);
  });
}

FLATRATE_API int flatrate_vehicle_load_urdf(const char* path, flatrate_vehicle** out) {
  return capi::guarded([&] {
    const char* fn = "flatrate_vehicle_load_urdf";
    FLATRATE_C_REQUIRE_PTR(fn, path);
    FLATRATE_C_REQUIRE_PTR(fn, out);
    flatrate::RotorGeometryD g;
    const flatrate::Error e = flatrate::load_urdf_geometry(path, &g);
    if (!e.ok()) return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
    return make_vehicle(fn, g, out);
  });
}

FLATRATE_API int flatrate_vehicle_parse_urdf(const char* xml, flatrate_vehicle** out) {
  return capi::guarded([&] {
    const char* fn = "flatrate_vehicle_parse_urdf";
    FLATRATE_C_REQUIRE_PTR(fn, xml);
    FLATRATE_C_REQUIRE_PTR(fn, out);
    flatrate::RotorGeometryD g;
    const flatrate::Error e = flatrate::parse_urdf_geometry(xml, &g);
    if (!e.ok()) return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
    return make_vehicle(fn, g, out);
  });
}

FLATRATE_API int flatrate_vehicle_destroy(flatrate_vehicle* vehicle) {
  return capi::guarded([&] { return capi::destroy_handle("flatrate_vehicle_destroy", "flatrate_vehicle", vehicle); });
}

FLATRATE_API int flatrate_vehicle_get_info(const flatrate_vehicle* vehicle, flatrate_vehicle_info* info) {
  return capi::guarded([&] {
    const char* fn = "flatrate_vehicle_get_info";
    FLATRATE_C_REQUIRE_HANDLE(fn, vehicle);
    FLATRATE_C_REQUIRE_STRUCT(fn, info);
    const flatrate::RotorGeometryD& g = vehicle->model.geometry();
    flatrate_vehicle_info r{};
    r.struct_size = sizeof(r);
    r.mass = g.mass;
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k) r.inertia[3 * i + k] = g.inertia(i, k);
    r.num_rotors = g.num_rotors;
    r.arm_length = flatrate::mean_arm_length(g);
    const Vector4 k = flatrate::lumped_parameters(g);  // eq (18)
    for (int i = 0; i < 4; ++i) r.lumped_k[i] = k(i);
    capi::write_struct(info, r);
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_vehicle_get_rotor(const flatrate_vehicle* vehicle, int32_t index, flatrate_rotor* out) {
  return capi::guarded([&] {
    const char* fn = "flatrate_vehicle_get_rotor";
    FLATRATE_C_REQUIRE_HANDLE(fn, vehicle);
    FLATRATE_C_REQUIRE_STRUCT(fn, out);
    if (index < 0 || index >= vehicle->model.geometry().num_rotors)
      return capi::fail(Status::kInvalidArgument, "%s: rotor index %d out of range 0..%d", fn,
                        static_cast<int>(index), vehicle->model.geometry().num_rotors - 1);
    const flatrate::RotorD& rr = vehicle->model.geometry().rotor(index);
    flatrate_rotor r{};
    r.struct_size = sizeof(r);
    for (int i = 0; i < 3; ++i) {
      r.p_B[i] = rr.p_B(i);
      r.axis_B[i] = rr.axis_B(i);
    }
    r.spin = rr.spin;
    r.k_n = rr.k_n;
    r.k_m = rr.k_m;
    r.n_min = rr.n_min;
    r.n_max = rr.n_max;
    r.tau_up = rr.tau_up;
    r.tau_down = rr.tau_down;
    capi::write_struct(out, r);
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_vehicle_allocation_matrix(const flatrate_vehicle* vehicle, double* out, int64_t capacity) {
  return capi::guarded([&] {
    if (const int rc = check_matrix_out("flatrate_vehicle_allocation_matrix", vehicle, out, capacity, 4)) return rc;
    write_row_major(flatrate::allocation_matrix(vehicle->model.geometry()), out);  // eq (15)
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_vehicle_effectiveness(const flatrate_vehicle* vehicle, double* out, int64_t capacity) {
  return capi::guarded([&] {
    if (const int rc = check_matrix_out("flatrate_vehicle_effectiveness", vehicle, out, capacity, 4)) return rc;
    write_row_major(flatrate::control_effectiveness(vehicle->model.geometry()), out);
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_vehicle_hover_speeds(const flatrate_vehicle* vehicle, double* out, int64_t capacity) {
  return capi::guarded([&] {
    const char* fn = "flatrate_vehicle_hover_speeds";
    if (const int rc = check_matrix_out(fn, vehicle, out, capacity, 1)) return rc;
    // The model's (no failure, the geometry's parameters; the handle's allocator may carry a mask).
    const flatrate::VehicleModelD& m = vehicle->model;
    for (int i = 0; i < m.num_rotors(); ++i) out[i] = m.hover_speeds()(i);
    if (m.hover_status() == Status::kInfeasible)
      return capi::fail(Status::kInfeasible, "%s: the vehicle cannot hover: these are the most its rotors do with zero "
                        "moments", fn);
    if (m.hover_status() == Status::kLimited)
      return capi::fail(Status::kLimited, "%s: hover saturates the rotors (saturated axes 0x%x)", fn, m.hover_saturated());
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_vehicle_allocate(flatrate_vehicle* vehicle, const double u_i[4], uint32_t failure_mask,
                                           double* n_out, int64_t n_capacity, flatrate_allocation* result) {
  return capi::guarded([&] {
    const char* fn = "flatrate_vehicle_allocate";
    FLATRATE_C_REQUIRE_HANDLE(fn, vehicle);
    FLATRATE_C_REQUIRE_PTR(fn, u_i);
    FLATRATE_C_REQUIRE_PTR(fn, n_out);
    if (result) FLATRATE_C_REQUIRE_STRUCT(fn, result);
    const int n = vehicle->model.geometry().num_rotors;
    if (n_capacity < n)
      return capi::fail(Status::kInvalidArgument, "%s: n_out holds %lld doubles, the vehicle has %d rotors", fn,
                        static_cast<long long>(n_capacity), n);
    if (!finite_array(u_i, 4)) return capi::fail(Status::kInvalidArgument, "%s: u_i is not finite", fn);
    if (n < 32 && (failure_mask >> n) != 0u)
      return capi::fail(Status::kInvalidArgument, "%s: failure_mask 0x%x names rotors beyond the %d of the vehicle",
                        fn, failure_mask, n);
    const flatrate::Error em = apply_mask(vehicle->allocator, failure_mask);
    if (!flatrate::usable(em.status)) return capi::fail(em.status, "%s: %s", fn, em.message.c_str());
    const auto r = vehicle->allocator.allocate(Vector4(u_i[0], u_i[1], u_i[2], u_i[3]));
    if (!flatrate::usable(r.status))
      return capi::fail(r.status, "%s: allocation failed (%s)", fn, flatrate::status_name(r.status));
    for (int i = 0; i < n; ++i) n_out[i] = r.n(i);
    if (result) {
      flatrate_allocation a{};
      a.struct_size = sizeof(a);
      for (int i = 0; i < 4; ++i) a.achieved[i] = r.achieved(i);
      a.saturated = r.saturated;
      a.dropped = r.dropped;
      a.status = static_cast<int32_t>(r.status);
      capi::write_struct(result, a);
    }
    if (r.status == Status::kLimited)
      return capi::fail(Status::kLimited, "%s: limited (saturated axes 0x%x, dropped axes 0x%x)", fn, r.saturated,
                        r.dropped);
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_plan_options_set_vehicle(flatrate_plan_options* options, const flatrate_vehicle* vehicle,
                                                   double thrust_margin, double body_rate_margin) {
  return capi::guarded([&] {
    const char* fn = "flatrate_plan_options_set_vehicle";
    FLATRATE_C_REQUIRE_STRUCT(fn, options);
    FLATRATE_C_REQUIRE_HANDLE(fn, vehicle);
    if (options->struct_size < sizeof(flatrate_plan_options))
      return capi::fail(Status::kInvalidArgument, "%s: options is an ABI < 0.6 struct (%llu bytes) without vehicle limits",
                        fn, static_cast<unsigned long long>(options->struct_size));
    flatrate::trajectory::VehicleMargins<double> margins;
    margins.thrust = thrust_margin;
    margins.body_rate = body_rate_margin;
    flatrate::trajectory::VehicleLimits<double> vl;
    const flatrate::Error e = flatrate::trajectory::vehicle_limits(vehicle->model, margins, &vl);
    if (!e.ok()) return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
    options->thrust_min = vl.thrust_min;
    options->thrust_max = vl.thrust_max;
    options->body_rate_max = vl.body_rate;
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_vehicle_set_lumped_parameters(flatrate_vehicle* vehicle, const double k[4]) {
  return capi::guarded([&] {
    FLATRATE_C_REQUIRE_HANDLE("flatrate_vehicle_set_lumped_parameters", vehicle);
    return set_lumped("flatrate_vehicle_set_lumped_parameters", vehicle->allocator, k);
  });
}

// --- controller ----------------------------------------------------------------------------

FLATRATE_API int flatrate_controller_options_init(flatrate_controller_options* options) {
  return capi::guarded([&] {
    FLATRATE_C_REQUIRE_PTR("flatrate_controller_options_init", options);
    flatrate_controller_options o{};
    o.struct_size = sizeof(o);
    // The tuned defaults (control/controller_gains.hpp, the one source; docs/flight.md), and
    // the chain's settings and the model's options at their defaults: the Autopilot's.
    const flatrate::ControllerGains k;
    o.acceleration_bandwidth = k.accel_omega;
    o.acceleration_damping = k.accel_zeta;
    o.jerk_bandwidth = k.jerk_omega;
    o.jerk_damping = k.jerk_zeta;
    o.jerk_real_pole = k.jerk_alpha;
    o.yaw_gain = k.yaw_p;
    const flatrate::OuterLoopSettings<double> settings;
    o.yaw_integral_gain = settings.yaw_integral_gain;
    o.rate_gain[0] = k.rate_kp_xy;
    o.rate_gain[1] = k.rate_kp_xy;
    o.rate_gain[2] = k.rate_kp_z;
    o.thrust_min = flatrate::PositionLimits<double>().thrust_min;
    o.thrust_max = settings.thrust_max;  // 0: every rotor at n_max (the model's)
    o.outer_loop = static_cast<int32_t>(flatrate::OuterLoopType::kInversion);
    o.rate_brake_angle = flatrate::VehicleModelOptions<double>().rate_brake_angle;
    capi::gains_to_c(k, settings.indi_measured_rotors, &o.gains, &o.indi);
    o.accel_filter_hz = settings.accel_filter_hz;
    for (int i = 0; i < 3; ++i) o.rotor_drag[i] = settings.rotor_drag(i);
    *options = o;
    return capi::report(Status::kOk, "");
  });
}

namespace {

// The options' first fields onto the gains (flatrate.h): the one changed from its default
// wins; both changed to different values is an error (0, else the reported status).
int merge_legacy_gains(const char* fn, const flatrate_controller_options& o, flatrate::ControllerGains* k) {
  const flatrate::ControllerGains d;
  struct Pair {
    const char* legacy;
    double legacy_value;
    const char* gain;
  };
  const Pair pairs[] = {{"acceleration_bandwidth", o.acceleration_bandwidth, "accel_omega"},
                        {"acceleration_damping", o.acceleration_damping, "accel_zeta"},
                        {"jerk_bandwidth", o.jerk_bandwidth, "jerk_omega"},
                        {"jerk_damping", o.jerk_damping, "jerk_zeta"},
                        {"jerk_real_pole", o.jerk_real_pole, "jerk_alpha"},
                        {"yaw_gain", o.yaw_gain, "yaw_p"},
                        {"rate_gain[0]", o.rate_gain[0], "rate_kp_xy"},
                        {"rate_gain[2]", o.rate_gain[2], "rate_kp_z"}};
  for (const Pair& p : pairs) {
    double def = 0, given = 0;
    d.get(p.gain, &def);
    k->get(p.gain, &given);
    if (!std::isfinite(p.legacy_value))
      return capi::fail(Status::kInvalidArgument, "%s: %s must be finite, got %g", fn, p.legacy, p.legacy_value);
    if (p.legacy_value == def) continue;  // the gain (changed or not) stands
    if (given != def && given != p.legacy_value)
      return capi::fail(Status::kInvalidArgument, "%s: %s = %g and gains.%s = %g disagree (set one of them)", fn,
                        p.legacy, p.legacy_value, p.gain, given);
    k->set(p.gain, p.legacy_value);
  }
  return 0;
}

}  // namespace

FLATRATE_API int flatrate_controller_create(const flatrate_vehicle* vehicle, const flatrate_controller_options* options,
                                            flatrate_controller** out) {
  return capi::guarded([&] {
    const char* fn = "flatrate_controller_create";
    FLATRATE_C_REQUIRE_HANDLE(fn, vehicle);
    FLATRATE_C_REQUIRE_PTR(fn, out);
    flatrate_controller_options o;
    flatrate_controller_options_init(&o);
    if (options) {
      FLATRATE_C_REQUIRE_STRUCT(fn, options);
      o = capi::read_struct(*options, o);
    }
    if (o.outer_loop < 0 || o.outer_loop > 3)
      return capi::fail(Status::kInvalidArgument, "%s: outer_loop %d is not one of FLATRATE_OUTER_LOOP_*", fn,
                        o.outer_loop);
    if (!capi::gains_finite(o.gains, o.indi))
      return capi::fail(Status::kInvalidArgument, "%s: every gain must be finite", fn);
    flatrate::ControlChainOptions<double> co;
    co.outer_loop = static_cast<flatrate::OuterLoopType>(o.outer_loop);
    co.gains = capi::gains_from_c(o.gains, o.indi);
    co.settings.indi_measured_rotors = o.indi.measured_rotors != 0;
    co.settings.accel_filter_hz = o.accel_filter_hz;
    co.settings.rotor_drag = Eigen::Vector3d(o.rotor_drag[0], o.rotor_drag[1], o.rotor_drag[2]);
    if (const int rc = merge_legacy_gains(fn, o, &co.gains)) return rc;
    const flatrate::ControllerGains& k = co.gains;
    if (co.outer_loop == flatrate::OuterLoopType::kInversion) {
      const auto acc = flatrate::place_acceleration_channel<double>(k.accel_omega, k.accel_zeta);
      if (acc.status != Status::kOk)
        return capi::fail(Status::kInvalidArgument,
                          "%s: acceleration_bandwidth and acceleration_damping must be positive and finite, got %g, %g",
                          fn, k.accel_omega, k.accel_zeta);
      const auto jerk = flatrate::place_jerk_channel<double>(k.jerk_omega, k.jerk_zeta, k.jerk_alpha);
      if (jerk.status != Status::kOk)
        return capi::fail(Status::kInvalidArgument,
                          "%s: jerk_bandwidth, jerk_damping and jerk_real_pole must be positive and finite, got %g, "
                          "%g, %g",
                          fn, k.jerk_omega, k.jerk_zeta, k.jerk_alpha);
    }
    if (!(std::isfinite(o.rate_gain[1]) && o.rate_gain[1] >= 0))
      return capi::fail(Status::kInvalidArgument, "%s: rate_gain[1] (the rate loop's pitch k_w) must be finite and >= 0, got %g", fn, o.rate_gain[1]);
    co.settings.yaw_integral_gain = o.yaw_integral_gain;
    co.settings.rate_kp_y = o.rate_gain[1] == o.rate_gain[0] ? -1.0 : o.rate_gain[1];
    if (!(std::isfinite(o.thrust_min) && o.thrust_min > 1e-3))
      return capi::fail(Status::kInvalidArgument, "%s: thrust_min must be finite and > 1e-3, got %g", fn, o.thrust_min);
    if (!(std::isfinite(o.thrust_max) && (o.thrust_max == 0 || o.thrust_max > o.thrust_min)))
      return capi::fail(Status::kInvalidArgument, "%s: thrust_max must be 0 (the rotors') or > thrust_min, got %g", fn,
                        o.thrust_max);
    co.settings.thrust_min = o.thrust_min;
    co.settings.thrust_max = o.thrust_max;
    // The vehicle's model with this rate_brake_angle and the rate loop's lag (the geometry is not validated again).
    flatrate::VehicleModelD model = vehicle->model;
    flatrate::VehicleModelOptions<double> mo = model.options();
    mo.rate_brake_angle = o.rate_brake_angle;
    mo.rate_brake_delay = co.rate_loop_delay();  // as the Autopilot's (AutopilotOptions::vehicle)
    flatrate::Error e = model.set_options(mo);
    if (!e.ok()) return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
    auto c = std::make_unique<flatrate_controller>();
    e = c->chain.configure(model, co);
    if (!e.ok()) return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
    *out = capi::publish(std::move(c));
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_controller_destroy(flatrate_controller* controller) {
  return capi::guarded(
      [&] { return capi::destroy_handle("flatrate_controller_destroy", "flatrate_controller", controller); });
}

FLATRATE_API int flatrate_controller_reset(flatrate_controller* controller) {
  return capi::guarded([&] {
    FLATRATE_C_REQUIRE_HANDLE("flatrate_controller_reset", controller);
    controller->chain.reset();
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_controller_set_failure_mask(flatrate_controller* controller, uint32_t failure_mask) {
  return capi::guarded([&] {
    const char* fn = "flatrate_controller_set_failure_mask";
    FLATRATE_C_REQUIRE_HANDLE(fn, controller);
    const flatrate::Error e = controller->chain.set_failure_mask(failure_mask);
    if (e.ok()) return capi::report(Status::kOk, "");
    return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
  });
}

FLATRATE_API int flatrate_controller_rotor_speeds(flatrate_controller* controller, const double* n, int num_rotors) {
  return capi::guarded([&] {
    const char* fn = "flatrate_controller_rotor_speeds";
    FLATRATE_C_REQUIRE_HANDLE(fn, controller);
    FLATRATE_C_REQUIRE_PTR(fn, n);
    const int want = controller->chain.model().num_rotors();
    if (num_rotors != want)
      return capi::fail(Status::kInvalidArgument, "%s: num_rotors %d, the vehicle has %d", fn, num_rotors, want);
    for (int i = 0; i < num_rotors; ++i)
      if (!(std::isfinite(n[i]) && n[i] >= 0))
        return capi::fail(Status::kInvalidArgument, "%s: rotor %d's speed %g must be finite and >= 0", fn, i, n[i]);
    controller->chain.observe_rotor_speeds(n, num_rotors);
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_controller_set_lumped_parameters(flatrate_controller* controller, const double k[4]) {
  return capi::guarded([&] {
    FLATRATE_C_REQUIRE_HANDLE("flatrate_controller_set_lumped_parameters", controller);
    return set_lumped("flatrate_controller_set_lumped_parameters", controller->chain, k);
  });
}

FLATRATE_API int flatrate_reference_from_sample(const flatrate_sample* sample, flatrate_reference* out) {
  return capi::guarded([&] {
    const char* fn = "flatrate_reference_from_sample";
    FLATRATE_C_REQUIRE_STRUCT(fn, sample);
    FLATRATE_C_REQUIRE_STRUCT(fn, out);
    const flatrate_sample in = capi::read_struct(*sample, flatrate_sample{});
    sample = &in;
    flatrate_reference r{};
    r.struct_size = sizeof(r);
    for (int i = 0; i < 3; ++i) {
      r.p[i] = sample->p[i];
      r.v[i] = sample->v[i];
      r.a[i] = sample->a[i];
      r.j[i] = sample->j[i];
      r.snap[i] = sample->snap[i];
    }
    r.yaw = sample->yaw;
    r.yaw_rate = sample->yaw_rate;
    r.yaw_acceleration = sample->yaw_acceleration;  // 0 from an ABI < 0.5 caller's sample
    capi::write_struct(out, r);
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_controller_step(flatrate_controller* controller, const flatrate_reference* reference,
                                          const flatrate_state* state, double dt, flatrate_command* out) {
  return capi::guarded([&] {
    const char* fn = "flatrate_controller_step";
    FLATRATE_C_REQUIRE_HANDLE(fn, controller);
    FLATRATE_C_REQUIRE_STRUCT(fn, out);
    // A NULL reference or state is bad input like a NaN: a safe command is still written.
    flatrate::FlatReference<double> ref;
    flatrate::VehicleState<double> st;
    const double nan = std::nan("");
    const char* missing = nullptr;
    if (reference == nullptr) {
      missing = "reference";
    } else if (const int rc = capi::check_struct(fn, reference)) {
      return rc;
    }
    if (state == nullptr) {
      if (!missing) missing = "state";
    } else if (const int rc = capi::check_struct(fn, state)) {
      return rc;
    }
    // Callers of an earlier ABI pass shorter structs: the fields they lack take defaults.
    flatrate_reference ref_in{};
    flatrate_state state_in{};
    state_in.q_WB[0] = 1;
    if (reference) {
      ref_in = capi::read_struct(*reference, ref_in);
      reference = &ref_in;
    }
    if (state) {
      state_in = capi::read_struct(*state, state_in);
      state = &state_in;
    }
    if (reference) {
      ref.p = Eigen::Map<const Eigen::Vector3d>(reference->p);
      ref.v = Eigen::Map<const Eigen::Vector3d>(reference->v);
      ref.a = Eigen::Map<const Eigen::Vector3d>(reference->a);
      ref.j = Eigen::Map<const Eigen::Vector3d>(reference->j);
      ref.snap = Eigen::Map<const Eigen::Vector3d>(reference->snap);
      ref.yaw = reference->yaw;
      ref.yaw_rate = reference->yaw_rate;
      ref.yaw_acceleration = reference->yaw_acceleration;
    } else {
      ref.p.setConstant(nan);
    }
    if (state) {
      st.p_W = Eigen::Map<const Eigen::Vector3d>(state->p_W);
      st.v_W = Eigen::Map<const Eigen::Vector3d>(state->v_W);
      st.q_WB = Eigen::Quaterniond(state->q_WB[0], state->q_WB[1], state->q_WB[2], state->q_WB[3]);
      st.a_W = Eigen::Map<const Eigen::Vector3d>(state->a_W);
      st.w_B = Eigen::Map<const Eigen::Vector3d>(state->w_B);
    } else {
      st.p_W.setConstant(nan);
    }
    const flatrate::ControlChainOutput<double> r = controller->chain.step(ref, st, dt);

    flatrate_command c{};
    c.struct_size = sizeof(c);
    const int n = controller->chain.model().num_rotors();
    c.num_rotors = n;
    for (int i = 0; i < n; ++i) c.n[i] = r.n(i);
    c.thrust = r.rate_thrust.thrust;
    for (int i = 0; i < 3; ++i) c.w_B[i] = r.rate_thrust.w_B(i);
    for (int i = 0; i < 4; ++i) {
      c.u_i[i] = r.u_i(i);
      c.achieved[i] = r.achieved(i);
    }
    c.flags = r.flags;
    c.saturated = r.saturated;
    c.dropped = r.dropped;
    const Status s = r.status;  // the chain's one rule
    c.status = static_cast<int32_t>(s);
    capi::write_struct(out, c);
    if (missing) return capi::fail(Status::kInvalidArgument, "%s: %s is NULL (safe command written)", fn, missing);
    if (s == Status::kOk) return capi::report(Status::kOk, "");
    return capi::fail(s, "%s: %s (flags 0x%x, saturated axes 0x%x, dropped axes 0x%x)", fn,
                      s == Status::kLimited      ? "limited"
                      : s == Status::kInfeasible ? "no rotor set left can make thrust, all commands 0"
                                                 : "invalid input, safe command written",
                      c.flags, c.saturated, c.dropped);
  });
}

}  // extern "C"

namespace flatrate {
namespace c_api {
/// The geometry of a vehicle handle, for the autopilot (c_api_autopilot.cpp).
const RotorGeometryD* vehicle_geometry(const flatrate_vehicle* v) {
  return v != nullptr && is_live(v) ? &v->model.geometry() : nullptr;
}
}  // namespace c_api
}  // namespace flatrate
