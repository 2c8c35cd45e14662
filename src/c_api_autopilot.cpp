// flatrate — the C ABI: the Autopilot (flatrate.h, "Autopilot"; include/flatrate/autopilot/).
#include <cmath>
#include <cstring>
#include <memory>

#include "c_api_gains.hpp"
#include "c_api_internal.hpp"
#include "c_api_trajectory_share.hpp"
#include "flatrate/autopilot/autopilot.hpp"
#include "flatrate/flatrate.h"

using flatrate::Status;
namespace capi = flatrate::c_api;

static_assert(FLATRATE_MODE_WAITING == static_cast<int>(flatrate::AutopilotMode::kWaiting) &&
                  FLATRATE_MODE_TRACKING == static_cast<int>(flatrate::AutopilotMode::kTracking) &&
                  FLATRATE_MODE_HOLDING == static_cast<int>(flatrate::AutopilotMode::kHolding) &&
                  FLATRATE_MODE_DEGRADED_HOLD == static_cast<int>(flatrate::AutopilotMode::kDegradedHold) &&
                  FLATRATE_MODE_DEGRADED_DESCENT == static_cast<int>(flatrate::AutopilotMode::kDegradedDescent) &&
                  FLATRATE_MODE_ROTOR_FAILURE == static_cast<int>(flatrate::AutopilotMode::kRotorFailure),
              "modes");
static_assert(FLATRATE_AP_NOT_CONFIGURED == flatrate::kApNotConfigured && FLATRATE_AP_NO_ESTIMATE == flatrate::kApNoEstimate &&
                  FLATRATE_AP_POSE_STALE == flatrate::kApPoseStale && FLATRATE_AP_ROTOR_FAILED == flatrate::kApRotorFailed &&
                  FLATRATE_AP_YAW_DROPPED == flatrate::kApYawDropped && FLATRATE_AP_SATURATED == flatrate::kApSaturated &&
                  FLATRATE_AP_REJECTED_INPUT == flatrate::kApRejectedInput &&
                  FLATRATE_AP_TIME_NOT_INCREASING == flatrate::kApTimeNotIncreasing &&
                  FLATRATE_AP_NO_TRAJECTORY == flatrate::kApNoTrajectory &&
                  FLATRATE_AP_TRAJECTORY_FINISHED == flatrate::kApTrajectoryFinished &&
                  FLATRATE_AP_INFEASIBLE == flatrate::kApInfeasible &&
                  FLATRATE_AP_FAILURE_DETECTED == flatrate::kApFailureDetected &&
                  FLATRATE_AP_CLOCK_JUMP == flatrate::kApClockJump &&
                  FLATRATE_AP_CLOCK_RESYNC == flatrate::kApClockResync && FLATRATE_AP_IMU_STALE == flatrate::kApImuStale &&
                  FLATRATE_AP_NOISE_ADAPTED == flatrate::kApNoiseAdapted,
              "autopilot flags");
static_assert(FLATRATE_OUTER_LOOP_INVERSION == static_cast<int>(flatrate::OuterLoopType::kInversion) &&
                  FLATRATE_OUTER_LOOP_SE3 == static_cast<int>(flatrate::OuterLoopType::kSe3) &&
                  FLATRATE_OUTER_LOOP_CASCADE == static_cast<int>(flatrate::OuterLoopType::kCascade) &&
                  FLATRATE_OUTER_LOOP_INDI == static_cast<int>(flatrate::OuterLoopType::kIndi),
              "outer loops");

struct flatrate_autopilot : flatrate::c_api::Handle<flatrate_autopilot> {
  flatrate::AutopilotD ap;
  std::shared_ptr<const flatrate_trajectory> trajectory;  // the copy being followed (or handed over to)
  std::shared_ptr<const flatrate_trajectory> previous;    // the one followed until a hand-over happens
};

static_assert(sizeof(flatrate_autopilot_options) ==
                  flatrate::c_api::StructInfo<flatrate_autopilot_options>::first_size + 5 * sizeof(double) +
                      sizeof(flatrate_indi_gains) + 5 * sizeof(double),
              "ABI 0.2 + reference_timeout, pose_latency (0.3) + floor, max_time_jump, imu_timeout (0.4) + indi (0.7)"
              " + rotor_drag, rate_brake_angle (0.8)");
static_assert(sizeof(flatrate_autopilot_output) ==
                  flatrate::c_api::StructInfo<flatrate_autopilot_output>::first_size, "ABI 0.1");

// The geometry of a live vehicle handle, nullptr for anything else (c_api_vehicle.cpp).
namespace flatrate {
namespace c_api {
const RotorGeometryD* vehicle_geometry(const flatrate_vehicle* v);
}  // namespace c_api
}  // namespace flatrate

namespace {

using V3 = Eigen::Vector3d;

using flatrate::c_api::gains_finite;

bool finite_n(const double* v, int n) {
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(v[i])) return false;
  return true;
}

// A duration of the C++ options (integer microseconds) in the C struct's seconds, rounded once
// (0.05 s reads back as the literal 0.05).
double seconds_of(flatrate::Time t) { return static_cast<double>(t.us) / 1e6; }

flatrate::trajectory::Sample<double> sample_handle(const void* ctx, double t) {
  return capi::sample_trajectory(*static_cast<const flatrate_trajectory*>(ctx), t);
}

int status_of_event(const char* fn, Status s) {
  if (s == Status::kOk) return capi::report(Status::kOk, "");
  if (s == Status::kLimited) return capi::fail(Status::kLimited, "%s: accepted with a limit", fn);
  return capi::fail(s, "%s: event rejected (%s)", fn, flatrate::status_name(s));
}

}  // namespace

FLATRATE_API int flatrate_autopilot_options_init(flatrate_autopilot_options* options) {
  return capi::guarded([&] {
    FLATRATE_C_REQUIRE_PTR("flatrate_autopilot_options_init", options);
    const flatrate::AutopilotOptions<double> d;
    flatrate_autopilot_options o{};
    o.struct_size = sizeof(o);
    o.outer_loop = static_cast<int32_t>(d.outer_loop);
    o.detect_rotor_failures = d.detect_rotor_failures ? 1 : 0;
    capi::gains_to_c(d.gains, flatrate::OuterLoopSettings<double>().indi_measured_rotors, &o.gains, &o.indi);
    o.position_sigma = d.ekf.position_sigma;
    o.attitude_sigma = d.ekf.attitude_sigma;
    o.gyro_noise_density = d.ekf.gyro_noise_density;
    o.accel_noise_density = d.ekf.accel_noise_density;
    o.gyro_bias_random_walk = d.ekf.gyro_bias_random_walk;
    o.accel_bias_random_walk = d.ekf.accel_bias_random_walk;
    o.pose_timeout = seconds_of(d.pose_timeout);
    o.descent_timeout = seconds_of(d.descent_timeout);
    o.descent_rate = d.descent_rate;
    o.failure_speed_fraction = d.failure_speed_fraction;
    o.failure_detection_time = seconds_of(d.failure_detection_time);
    o.reference_timeout = seconds_of(d.reference_timeout);
    o.pose_latency = d.ekf.pose_latency;
    o.floor = d.floor;
    o.max_time_jump = seconds_of(d.max_time_jump);
    o.imu_timeout = seconds_of(d.imu_timeout);
    o.accel_filter_hz = d.accel_filter_hz;
    for (int i = 0; i < 3; ++i) o.rotor_drag[i] = d.rotor_drag(i);
    o.rate_brake_angle = d.rate_brake_angle;
    *options = o;
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_autopilot_create(const flatrate_vehicle* vehicle, const flatrate_autopilot_options* options,
                                           flatrate_autopilot** out) {
  return capi::guarded([&] {
    const char* fn = "flatrate_autopilot_create";
    FLATRATE_C_REQUIRE_PTR(fn, vehicle);
    FLATRATE_C_REQUIRE_PTR(fn, out);
    flatrate_autopilot_options o;
    flatrate_autopilot_options_init(&o);
    if (options != nullptr) {
      FLATRATE_C_REQUIRE_STRUCT(fn, options);
      o = capi::read_struct(*options, o);
    }
    const flatrate::RotorGeometryD* g = capi::vehicle_geometry(vehicle);
    if (g == nullptr) return capi::invalid_handle(fn, "vehicle", "flatrate_vehicle");
    if (o.outer_loop < 0 || o.outer_loop > 3)
      return capi::fail(Status::kInvalidArgument, "%s: outer_loop %d is not one of FLATRATE_OUTER_LOOP_*", fn,
                        o.outer_loop);
    if (!gains_finite(o.gains, o.indi)) return capi::fail(Status::kInvalidArgument, "%s: every gain must be finite", fn);
    flatrate::AutopilotOptions<double> ao;
    ao.outer_loop = static_cast<flatrate::OuterLoopType>(o.outer_loop);
    ao.detect_rotor_failures = o.detect_rotor_failures != 0;
    ao.gains = capi::gains_from_c(o.gains, o.indi);
    ao.indi_measured_rotors = o.indi.measured_rotors != 0;
    ao.accel_filter_hz = o.accel_filter_hz;
    ao.rotor_drag = Eigen::Vector3d(o.rotor_drag[0], o.rotor_drag[1], o.rotor_drag[2]);
    ao.rate_brake_angle = o.rate_brake_angle;
    ao.ekf.position_sigma = o.position_sigma;
    ao.ekf.attitude_sigma = o.attitude_sigma;
    ao.ekf.gyro_noise_density = o.gyro_noise_density;
    ao.ekf.accel_noise_density = o.accel_noise_density;
    ao.ekf.gyro_bias_random_walk = o.gyro_bias_random_walk;
    ao.ekf.accel_bias_random_walk = o.accel_bias_random_walk;
    ao.descent_rate = o.descent_rate;
    ao.failure_speed_fraction = o.failure_speed_fraction;
    ao.lumped_k = Eigen::Vector4d(o.lumped_k[0], o.lumped_k[1], o.lumped_k[2], o.lumped_k[3]);
    ao.ekf.pose_latency = o.pose_latency;
    ao.floor = o.floor;
    // The durations: seconds here, integer microseconds in the C++ options (rounded to the
    // nearest; one that rounds to 0 is refused by validate() as out of range).
    const struct {
      const char* name;
      double seconds;
      flatrate::Time* us;
    } durations[] = {{"pose_timeout", o.pose_timeout, &ao.pose_timeout},
                     {"descent_timeout", o.descent_timeout, &ao.descent_timeout},
                     {"failure_detection_time", o.failure_detection_time, &ao.failure_detection_time},
                     {"reference_timeout", o.reference_timeout, &ao.reference_timeout},
                     {"max_time_jump", o.max_time_jump, &ao.max_time_jump},
                     {"imu_timeout", o.imu_timeout, &ao.imu_timeout}};
    for (const auto& d : durations)
      if (!flatrate::Time::from_seconds(d.seconds, d.us))
        return capi::fail(Status::kInvalidArgument, "%s: %s = %g s must be a finite duration", fn, d.name, d.seconds);
    auto a = std::make_unique<flatrate_autopilot>();
    const flatrate::Error e = a->ap.configure(*g, ao);
    if (!e.ok()) return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
    *out = capi::publish(std::move(a));
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_autopilot_destroy(flatrate_autopilot* autopilot) {
  return capi::guarded(
      [&] { return capi::destroy_handle("flatrate_autopilot_destroy", "flatrate_autopilot", autopilot); });
}

FLATRATE_API int flatrate_autopilot_initialize(flatrate_autopilot* autopilot, double t, const double p_W[3],
                                               const double q_WB[4], const double v_W[3]) {
  return capi::guarded([&] {
    const char* fn = "flatrate_autopilot_initialize";
    FLATRATE_C_REQUIRE_HANDLE(fn, autopilot);
    FLATRATE_C_REQUIRE_PTR(fn, p_W);
    FLATRATE_C_REQUIRE_PTR(fn, q_WB);
    const V3 v = v_W != nullptr ? V3(v_W[0], v_W[1], v_W[2]) : V3::Zero();
    const flatrate::Error e = autopilot->ap.initialize(t, V3(p_W[0], p_W[1], p_W[2]),
                                                       Eigen::Quaterniond(q_WB[0], q_WB[1], q_WB[2], q_WB[3]), v);
    if (!e.ok()) return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_autopilot_imu(flatrate_autopilot* autopilot, double t, const double w_B[3],
                                        const double f_B[3]) {
  return capi::guarded([&] {
    const char* fn = "flatrate_autopilot_imu";
    FLATRATE_C_REQUIRE_HANDLE(fn, autopilot);
    FLATRATE_C_REQUIRE_PTR(fn, w_B);
    FLATRATE_C_REQUIRE_PTR(fn, f_B);
    return status_of_event(fn, autopilot->ap.on_imu(t, V3(w_B[0], w_B[1], w_B[2]), V3(f_B[0], f_B[1], f_B[2])));
  });
}

FLATRATE_API int flatrate_autopilot_pose(flatrate_autopilot* autopilot, double t_sample, const double p_W[3],
                                         const double q_WB[4]) {
  return capi::guarded([&] {
    const char* fn = "flatrate_autopilot_pose";
    FLATRATE_C_REQUIRE_HANDLE(fn, autopilot);
    FLATRATE_C_REQUIRE_PTR(fn, p_W);
    FLATRATE_C_REQUIRE_PTR(fn, q_WB);
    return status_of_event(fn, autopilot->ap.on_pose(t_sample, V3(p_W[0], p_W[1], p_W[2]),
                                                     Eigen::Quaterniond(q_WB[0], q_WB[1], q_WB[2], q_WB[3])));
  });
}

FLATRATE_API int flatrate_autopilot_position(flatrate_autopilot* autopilot, double t_sample, const double p_W[3]) {
  return capi::guarded([&] {
    const char* fn = "flatrate_autopilot_position";
    FLATRATE_C_REQUIRE_HANDLE(fn, autopilot);
    FLATRATE_C_REQUIRE_PTR(fn, p_W);
    return status_of_event(fn, autopilot->ap.on_position(t_sample, V3(p_W[0], p_W[1], p_W[2])));
  });
}

FLATRATE_API int flatrate_autopilot_rotor_speeds(flatrate_autopilot* autopilot, double t, const double* n,
                                                 int64_t num_rotors) {
  return capi::guarded([&] {
    const char* fn = "flatrate_autopilot_rotor_speeds";
    FLATRATE_C_REQUIRE_HANDLE(fn, autopilot);
    FLATRATE_C_REQUIRE_PTR(fn, n);
    if (num_rotors != autopilot->ap.num_rotors()) {
      autopilot->ap.on_rotor_speeds(t, nullptr, -1);  // counted as rejected
      return capi::fail(Status::kInvalidArgument, "%s: %lld rotor speeds for a vehicle with %d rotors", fn,
                        static_cast<long long>(num_rotors), autopilot->ap.num_rotors());
    }
    return status_of_event(fn, autopilot->ap.on_rotor_speeds(t, n, static_cast<int>(num_rotors)));
  });
}

// follow (handover false) and handover share everything but the call and what is kept: a
// hand-over keeps the trajectory flown until it happens (`previous`), unless it replaces a
// pending one (then `previous` already is that trajectory).
static int fly_trajectory(const char* fn, flatrate_autopilot* autopilot, const flatrate_trajectory* trajectory,
                          double t, bool handover) {
  FLATRATE_C_REQUIRE_HANDLE(fn, autopilot);
  FLATRATE_C_REQUIRE_PTR(fn, trajectory);
  std::shared_ptr<const flatrate_trajectory> copy = capi::share_trajectory(trajectory);
  if (!copy) return capi::invalid_handle(fn, "trajectory", "flatrate_trajectory");
  const int dims = capi::trajectory_dims(*copy);
  if (dims < 3) return capi::fail(Status::kInvalidArgument, "%s: the trajectory has %d dimensions, need 3 or 4", fn, dims);
  const double duration = capi::trajectory_total_time(*copy);
  const bool replaces_pending = autopilot->ap.handover_pending();
  const flatrate::Error e = handover ? autopilot->ap.handover(&sample_handle, copy.get(), duration, dims >= 4, t)
                                     : autopilot->ap.follow(&sample_handle, copy.get(), duration, dims >= 4, t);
  if (!e.ok()) return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
  if (!handover)
    autopilot->previous.reset();
  else if (!replaces_pending)
    autopilot->previous = std::move(autopilot->trajectory);  // flown until t
  autopilot->trajectory = std::move(copy);
  return capi::report(Status::kOk, "");
}

FLATRATE_API int flatrate_autopilot_follow(flatrate_autopilot* autopilot, const flatrate_trajectory* trajectory,
                                           double t_start) {
  return capi::guarded(
      [&] { return fly_trajectory("flatrate_autopilot_follow", autopilot, trajectory, t_start, false); });
}

FLATRATE_API int flatrate_autopilot_reference_at(const flatrate_autopilot* autopilot, double t,
                                                 flatrate_reference* out) {
  return capi::guarded([&] {
    const char* fn = "flatrate_autopilot_reference_at";
    FLATRATE_C_REQUIRE_HANDLE(fn, autopilot);
    FLATRATE_C_REQUIRE_STRUCT(fn, out);
    flatrate::trajectory::Sample<double> s;
    const flatrate::Error e = autopilot->ap.reference_at(t, &s);
    if (!e.ok()) return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
    flatrate_reference r{};
    r.struct_size = sizeof(r);
    for (int i = 0; i < 3; ++i) {
      r.p[i] = s.p(i);
      r.v[i] = s.v(i);
      r.a[i] = s.a(i);
      r.j[i] = s.j(i);
      r.snap[i] = s.snap(i);
    }
    r.yaw = s.yaw;
    r.yaw_rate = s.yaw_rate;
    r.yaw_acceleration = s.yaw_acceleration;
    capi::write_struct(out, r);
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_autopilot_handover(flatrate_autopilot* autopilot, const flatrate_trajectory* trajectory,
                                             double t) {
  return capi::guarded([&] { return fly_trajectory("flatrate_autopilot_handover", autopilot, trajectory, t, true); });
}

FLATRATE_API int flatrate_autopilot_hold(flatrate_autopilot* autopilot, const double p_W[3], double yaw) {
  return capi::guarded([&] {
    const char* fn = "flatrate_autopilot_hold";
    FLATRATE_C_REQUIRE_HANDLE(fn, autopilot);
    FLATRATE_C_REQUIRE_PTR(fn, p_W);
    const flatrate::Error e = autopilot->ap.hold(V3(p_W[0], p_W[1], p_W[2]), yaw);
    if (!e.ok()) return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
    autopilot->trajectory.reset();
    autopilot->previous.reset();
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_autopilot_set_reference(flatrate_autopilot* autopilot, double t,
                                                  const flatrate_reference* reference) {
  return capi::guarded([&] {
    const char* fn = "flatrate_autopilot_set_reference";
    FLATRATE_C_REQUIRE_HANDLE(fn, autopilot);
    FLATRATE_C_REQUIRE_STRUCT(fn, reference);
    const flatrate_reference in = capi::read_struct(*reference, flatrate_reference{});
    flatrate::FlatReference<double> r;
    r.p = V3(in.p[0], in.p[1], in.p[2]);
    r.v = V3(in.v[0], in.v[1], in.v[2]);
    r.a = V3(in.a[0], in.a[1], in.a[2]);
    r.j = V3(in.j[0], in.j[1], in.j[2]);
    r.snap = V3(in.snap[0], in.snap[1], in.snap[2]);
    r.yaw = in.yaw;
    r.yaw_rate = in.yaw_rate;
    r.yaw_acceleration = in.yaw_acceleration;
    if (!std::isfinite(t)) return capi::fail(Status::kInvalidArgument, "%s: t is not finite", fn);
    const flatrate::Error e = autopilot->ap.set_reference(t, r);
    if (!e.ok()) return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
    autopilot->trajectory.reset();
    autopilot->previous.reset();
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_autopilot_set_failure_mask(flatrate_autopilot* autopilot, uint32_t failure_mask) {
  return capi::guarded([&] {
    const char* fn = "flatrate_autopilot_set_failure_mask";
    FLATRATE_C_REQUIRE_HANDLE(fn, autopilot);
    const flatrate::Error e = autopilot->ap.set_failure_mask(failure_mask);
    if (!e.ok()) return capi::fail(e.status, "%s: %s", fn, e.message.c_str());
    return capi::report(Status::kOk, "");
  });
}

FLATRATE_API int flatrate_autopilot_tick(flatrate_autopilot* autopilot, double t, flatrate_autopilot_output* out) {
  return capi::guarded([&] {
    const char* fn = "flatrate_autopilot_tick";
    FLATRATE_C_REQUIRE_HANDLE(fn, autopilot);
    FLATRATE_C_REQUIRE_STRUCT(fn, out);
    const flatrate::AutopilotOutput<double> o = autopilot->ap.tick(t);
    flatrate_autopilot_output r{};
    r.struct_size = sizeof(r);
    const int n = autopilot->ap.num_rotors();
    for (int i = 0; i < n; ++i) r.n[i] = o.n(i);
    r.num_rotors = n;
    r.mode = static_cast<int32_t>(o.mode);
    r.status = static_cast<int32_t>(o.status);
    r.flags = o.flags;
    r.autopilot_flags = o.autopilot_flags;
    r.saturated = o.saturated;
    r.dropped = o.dropped;
    r.failure_mask = o.failure_mask;
    r.thrust = o.rate_thrust.thrust;
    for (int k = 0; k < 3; ++k) {
      r.w_B[k] = o.rate_thrust.w_B(k);
      r.p_ref[k] = o.reference.p(k);
      r.v_ref[k] = o.reference.v(k);
      r.a_ref[k] = o.reference.a(k);
      r.j_ref[k] = o.reference.j(k);
      r.p_est[k] = o.state.p_W(k);
      r.v_est[k] = o.state.v_W(k);
    }
    for (int k = 0; k < 4; ++k) {
      r.u_i[k] = o.u_i(k);
      r.achieved[k] = o.achieved(k);
    }
    r.yaw_ref = o.reference.yaw;
    r.q_est[0] = o.state.q_WB.w();
    r.q_est[1] = o.state.q_WB.x();
    r.q_est[2] = o.state.q_WB.y();
    r.q_est[3] = o.state.q_WB.z();
    const flatrate::AutopilotCounters& c = autopilot->ap.counters();
    r.rejected_events = c.imu_rejected + c.poses_rejected + c.rotor_speeds_rejected;
    std::snprintf(r.reason, sizeof r.reason, "%s", o.reason);
    if (!finite_n(r.n, n)) {  // cannot happen (the Autopilot guarantees it): never hand one out
      for (int i = 0; i < n; ++i) r.n[i] = 0.0;
      capi::write_struct(out, r);
      return capi::fail(Status::kInternalError, "%s: non-finite rotor command replaced by 0", fn);
    }
    capi::write_struct(out, r);
    if (o.status == Status::kOk) return capi::report(Status::kOk, "");
    return capi::fail(o.status, "%s: %s (%s)", fn, flatrate::autopilot_mode_name(o.mode), o.reason);
  });
}
