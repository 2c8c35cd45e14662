// flatrate — the C ABI: vehicles (geometry, allocation) and controllers (outer loop, rate
// loop, allocation in one step). flatrate.h, "Vehicle" and "Controller".
#include <cmath>
#include <cstring>
#include <memory>
#include <string>

#include "c_api_internal.hpp"
#include "flatrate/allocation/allocation_matrix.hpp"
#include "flatrate/allocation/allocator.hpp"
#include "flatrate/allocation/rotor_geometry.hpp"
#include "flatrate/control/controller_gains.hpp"
#include "flatrate/control/gain_design.hpp"
#include "flatrate/control/position_controller.hpp"
#include "flatrate/control/rate_controller.hpp"
#include "flatrate/flatrate.h"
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
  flatrate::RotorGeometryD geometry;
  flatrate::AllocatorD allocator;  // failure mask cached: recomputed only when it changes
};

struct flatrate_controller : flatrate::c_api::Handle<flatrate_controller> {
  flatrate::RotorGeometryD geometry;
  flatrate::PositionControllerD position;
  flatrate::RateControllerD rate;
  flatrate::AllocatorD allocator;
};

namespace {

using Vector4 = Eigen::Matrix<double, 4, 1>;

// A vehicle handle from a geometry (validated by the allocator).
int make_vehicle(const char* fn, const flatrate::RotorGeometryD& g, flatrate_vehicle** out) {
  auto v = std::make_unique<flatrate_vehicle>();
  v->geometry = g;
  const flatrate::Error e = v->allocator.set_geometry(g);
  if (!flatrate::usable(e.status)) return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
  *out = capi::publish(std::move(v));
  return capi::report(Status::kOk, "");
}

int check_matrix_out(const char* fn, const flatrate_vehicle* vehicle, double* out, int64_t capacity,
                     int64_t per_rotor) {
  FLATRATE_C_REQUIRE_HANDLE(fn, vehicle);
  FLATRATE_C_REQUIRE_PTR(fn, out);
  const int64_t need = per_rotor * vehicle->geometry.num_rotors;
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
  if ((mask & valid) == a.failure_mask()) {
    if (a.dropped_axes() == flatrate::kAxesAll)
      return flatrate::make_error(Status::kInfeasible, "allocator: the remaining rotors cannot produce thrust");
    if (a.dropped_axes() != 0u)
      return flatrate::make_error(Status::kLimited, "allocator: axes dropped (mask 0x%x) after rotor failure (mask 0x%x)",
                                  a.dropped_axes(), a.failure_mask());
    return flatrate::ok_error();
  }
  return a.set_failure_mask(mask);
}

// Lumped parameters (or, for NULL, the geometry's) on an allocator.
int set_lumped(const char* fn, flatrate::AllocatorD& a, const double* k) {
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
    const flatrate::RotorGeometryD& g = vehicle->geometry;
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
    if (index < 0 || index >= vehicle->geometry.num_rotors)
      return capi::fail(Status::kInvalidArgument, "%s: rotor index %d out of range 0..%d", fn,
                        static_cast<int>(index), vehicle->geometry.num_rotors - 1);
    const flatrate::RotorD& rr = vehicle->geometry.rotor(index);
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
    write_row_major(flatrate::allocation_matrix(vehicle->geometry), out);  // eq (15)
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_vehicle_effectiveness(const flatrate_vehicle* vehicle, double* out, int64_t capacity) {
  return capi::guarded([&] {
    if (const int rc = check_matrix_out("flatrate_vehicle_effectiveness", vehicle, out, capacity, 4)) return rc;
    write_row_major(flatrate::control_effectiveness(vehicle->geometry), out);
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_vehicle_hover_speeds(const flatrate_vehicle* vehicle, double* out, int64_t capacity) {
  return capi::guarded([&] {
    const char* fn = "flatrate_vehicle_hover_speeds";
    if (const int rc = check_matrix_out(fn, vehicle, out, capacity, 1)) return rc;
    // A fresh allocator: the handle's may carry a failure mask.
    flatrate::AllocatorD a;
    const flatrate::Error e = a.set_geometry(vehicle->geometry);
    if (!flatrate::usable(e.status)) return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
    const auto r = a.allocate(Vector4(0, 0, 0, flatrate::kGravity));
    if (!flatrate::usable(r.status))
      return capi::fail(r.status, "%s: allocation failed (%s)", fn, flatrate::status_name(r.status));
    for (int i = 0; i < vehicle->geometry.num_rotors; ++i) out[i] = r.n(i);
    if (r.status == Status::kLimited)
      return capi::fail(Status::kLimited, "%s: hover saturates the rotors (saturated axes 0x%x)", fn, r.saturated);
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
    const int n = vehicle->geometry.num_rotors;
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
    // The tuned defaults (control/controller_gains.hpp, the one source; docs/flight.md).
    const flatrate::ControllerGains k;
    o.acceleration_bandwidth = k.accel_omega;
    o.acceleration_damping = k.accel_zeta;
    o.jerk_bandwidth = k.jerk_omega;
    o.jerk_damping = k.jerk_zeta;
    o.jerk_real_pole = k.jerk_alpha;
    o.yaw_gain = k.yaw_p;
    o.yaw_integral_gain = 0;
    o.rate_gain[0] = k.rate_kp_xy;
    o.rate_gain[1] = k.rate_kp_xy;
    o.rate_gain[2] = k.rate_kp_z;
    const flatrate::PositionLimits<double> pl;
    o.thrust_min = pl.thrust_min;
    o.thrust_max = pl.thrust_max;
    *options = o;
    return capi::report(Status::kOk, "");
  });
}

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
    const auto acc = flatrate::place_acceleration_channel<double>(o.acceleration_bandwidth, o.acceleration_damping);
    if (acc.status != Status::kOk)
      return capi::fail(Status::kInvalidArgument,
                        "%s: acceleration_bandwidth and acceleration_damping must be positive and finite, got %g, %g",
                        fn, o.acceleration_bandwidth, o.acceleration_damping);
    const auto jerk = flatrate::place_jerk_channel<double>(o.jerk_bandwidth, o.jerk_damping, o.jerk_real_pole);
    if (jerk.status != Status::kOk)
      return capi::fail(Status::kInvalidArgument,
                        "%s: jerk_bandwidth, jerk_damping and jerk_real_pole must be positive and finite, got %g, "
                        "%g, %g",
                        fn, o.jerk_bandwidth, o.jerk_damping, o.jerk_real_pole);
    auto c = std::make_unique<flatrate_controller>();
    c->geometry = vehicle->geometry;
    flatrate::Error e = c->position.set_gains(flatrate::PositionGains<double>::from_channels(
        acc.gains, jerk.gains, o.yaw_gain, o.yaw_integral_gain));
    if (!e.ok()) return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
    flatrate::PositionLimits<double> lim;
    lim.thrust_min = o.thrust_min;
    lim.thrust_max = o.thrust_max;
    e = c->position.set_limits(lim);
    if (!e.ok()) return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
    flatrate::RateGains<double> rg;
    rg.k_w << o.rate_gain[0], o.rate_gain[1], o.rate_gain[2];
    e = c->rate.set_gains(rg);
    if (!e.ok()) return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
    e = c->allocator.set_geometry(c->geometry);
    if (!flatrate::usable(e.status)) return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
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
    controller->position.reset();
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_controller_set_failure_mask(flatrate_controller* controller, uint32_t failure_mask) {
  return capi::guarded([&] {
    const char* fn = "flatrate_controller_set_failure_mask";
    FLATRATE_C_REQUIRE_HANDLE(fn, controller);
    const int n = controller->geometry.num_rotors;
    if (n < 32 && (failure_mask >> n) != 0u)
      return capi::fail(Status::kInvalidArgument, "%s: failure_mask 0x%x names rotors beyond the %d of the vehicle",
                        fn, failure_mask, n);
    const flatrate::Error e = controller->allocator.set_failure_mask(failure_mask);
    if (e.ok()) return capi::report(Status::kOk, "");
    return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
  });
}

FLATRATE_API int flatrate_controller_set_lumped_parameters(flatrate_controller* controller, const double k[4]) {
  return capi::guarded([&] {
    FLATRATE_C_REQUIRE_HANDLE("flatrate_controller_set_lumped_parameters", controller);
    return set_lumped("flatrate_controller_set_lumped_parameters", controller->allocator, k);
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
    r.yaw_acceleration = 0;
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
    const flatrate::RateThrustCommand<double> cmd = controller->position.update(ref, st, dt);
    // The rate loop sees the measured rate only when it is usable (else zero feedback).
    const Eigen::Vector3d w_B = flatrate::detail::all_finite(st.w_B) ? st.w_B : Eigen::Vector3d::Zero();
    const flatrate::VirtualCommand<double> vc = controller->rate.update(cmd, w_B);
    const auto alloc = controller->allocator.allocate(vc.u_i);

    flatrate_command c{};
    c.struct_size = sizeof(c);
    const int n = controller->geometry.num_rotors;
    c.num_rotors = n;
    for (int i = 0; i < n; ++i) c.n[i] = alloc.n(i);
    c.thrust = cmd.thrust;
    for (int i = 0; i < 3; ++i) c.w_B[i] = cmd.w_B(i);
    for (int i = 0; i < 4; ++i) {
      c.u_i[i] = vc.u_i(i);
      c.achieved[i] = alloc.achieved(i);
    }
    c.flags = vc.flags;
    c.saturated = alloc.saturated;
    c.dropped = alloc.dropped;
    // Worst of the three stages: any error wins, then a limit.
    Status s = Status::kOk;
    const Status stages[3] = {cmd.status, vc.status, alloc.status};
    for (Status x : stages)
      if (!flatrate::usable(x) && flatrate::usable(s)) s = x;
    if (flatrate::usable(s))
      for (Status x : stages)
        if (x == Status::kLimited) s = Status::kLimited;
    c.status = static_cast<int32_t>(s);
    capi::write_struct(out, c);
    if (missing) return capi::fail(Status::kInvalidArgument, "%s: %s is NULL (safe command written)", fn, missing);
    if (s == Status::kOk) return capi::report(Status::kOk, "");
    return capi::fail(s, "%s: %s (flags 0x%x, saturated axes 0x%x, dropped axes 0x%x)", fn,
                      s == Status::kLimited ? "limited" : "invalid input, safe command written", c.flags,
                      c.saturated, c.dropped);
  });
}

}  // extern "C"

namespace flatrate {
namespace c_api {
/// The geometry of a vehicle handle, for the autopilot (c_api_autopilot.cpp).
const RotorGeometryD* vehicle_geometry(const flatrate_vehicle* v) {
  return v != nullptr && is_live(v) ? &v->geometry : nullptr;
}
}  // namespace c_api
}  // namespace flatrate
