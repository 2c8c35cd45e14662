// flatrate — the simulation C ABI (include/flatrate/flatrate_sim.h), libflatrate_sim.
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <exception>
#include <memory>
#include <string>

#include "../../src/c_api_internal.hpp"  // Handle<>, HandleRegistry (header-only parts)
#include "flatrate/flatrate_sim.h"
#include "flatrate/plant/flight.hpp"
#include "flatrate/plant/model_error.hpp"
#include "flatrate/plant/world.hpp"
#include "flatrate/urdf.hpp"

using flatrate::Status;
namespace fp = flatrate::plant;

struct flatrate_sim_world : flatrate::c_api::Handle<flatrate_sim_world> {
  std::unique_ptr<fp::World> world;
};

namespace {

thread_local char g_last_error[512] = "";

int report(Status s, const char* message) {
  std::snprintf(g_last_error, sizeof g_last_error, "%s", s == Status::kOk ? "" : message);
  return static_cast<int>(s);
}

#if defined(__GNUC__)
__attribute__((format(printf, 2, 3)))
#endif
int fail(Status s, const char* format, ...) {
  char buf[512];
  va_list args;
  va_start(args, format);
  std::vsnprintf(buf, sizeof buf, format, args);
  va_end(args);
  return report(s, buf);
}

template <class Body>
int guarded(Body&& body) noexcept {
  try {
    return body();
  } catch (const std::exception& e) {
    return report(Status::kInternalError, e.what());
  } catch (...) {
    return report(Status::kInternalError, "unknown C++ exception");
  }
}

int null_argument(const char* fn, const char* what) { return fail(Status::kInvalidArgument, "%s: %s is NULL", fn, what); }

int bad_size(const char* fn, const char* type, std::uint64_t given, std::uint64_t expected) {
  return fail(Status::kInvalidArgument, "%s: %s.struct_size is %llu, this library knows %llu (set it with the _init "
              "function or sizeof)", fn, type, static_cast<unsigned long long>(given),
              static_cast<unsigned long long>(expected));
}

#define SIM_REQUIRE_PTR(fn, p) \
  do {                         \
    if ((p) == nullptr) return null_argument(fn, #p); \
  } while (0)
// A live world handle of this library, never dereferenced otherwise (stale, destroyed twice,
// forged: INVALID_ARGUMENT), as libflatrate_c's handles (src/c_api_internal.hpp).
#define SIM_REQUIRE_WORLD(fn, w)                                                                  \
  do {                                                                                            \
    if ((w) == nullptr) return null_argument(fn, #w);                                             \
    if (!flatrate::c_api::HandleRegistry<flatrate_sim_world>::instance().live(w))                 \
      return fail(Status::kInvalidArgument, "%s: %s is not a live flatrate_sim_world handle "     \
                  "(destroyed already, or not made by this library)", fn, #w);                    \
  } while (0)
// ABI 0.1: every struct's first published size is its size; later versions append fields and
// keep accepting the sizes of earlier ones (docs/c_api.md, "Struct sizes").
#define SIM_REQUIRE_SIZE(fn, type, p) \
  do {                                \
    if ((p)->struct_size != sizeof(type)) return bad_size(fn, #type, (p)->struct_size, sizeof(type)); \
  } while (0)

// Input structs that grew: accepted from their first published size (ABI 0.1) up to sizeof, in
// steps of 8; fields the caller's version lacks keep their defaults (c_api::read_struct).
constexpr std::uint64_t kWorldOptionsFirstSize = 160;
constexpr std::uint64_t kFlightConfigFirstSize = 96;
static_assert(sizeof(flatrate_sim_world_options) == kWorldOptionsFirstSize + 8, "world options layout");
static_assert(sizeof(flatrate_sim_flight_config) == kFlightConfigFirstSize + 88, "flight config layout");

int bad_size_range(const char* fn, const char* type, std::uint64_t given, std::uint64_t first, std::uint64_t current) {
  return fail(Status::kInvalidArgument, "%s: %s.struct_size is %llu, this library accepts %llu..%llu in steps of 8 "
              "(set it with the _init function or sizeof)", fn, type, static_cast<unsigned long long>(given),
              static_cast<unsigned long long>(first), static_cast<unsigned long long>(current));
}

#define SIM_REQUIRE_SIZE_FROM(fn, type, p, first)                                                  \
  do {                                                                                             \
    const std::uint64_t given_ = (p)->struct_size;                                                 \
    if (given_ < (first) || given_ > sizeof(type) || given_ % 8 != 0)                              \
      return bad_size_range(fn, #type, given_, (first), sizeof(type));                             \
  } while (0)

/// The plant's vehicle: the URDF's geometry with the SPEC's model error (NULL/"": none).
flatrate::Error plant_geometry(const flatrate::RotorGeometryD& nominal, const char* spec, std::uint64_t seed,
                               flatrate::RotorGeometryD* out) {
  fp::ModelError me;
  flatrate::Error e = fp::parse_model_error(spec != nullptr ? spec : "", seed, &me);
  if (!e.ok()) return e;
  return fp::apply_model_error(nominal, me, out);
}

void copy3(const Eigen::Vector3d& v, double* out) {
  for (int i = 0; i < 3; ++i) out[i] = v(i);
}
void copy_q(const Eigen::Quaterniond& q, double* out) {
  out[0] = q.w();
  out[1] = q.x();
  out[2] = q.y();
  out[3] = q.z();
}

void fill_truth(const fp::GroundTruth& tr, int num_rotors, flatrate_sim_readings* r) {
  r->t = tr.t;
  r->num_rotors = num_rotors;
  copy3(tr.p_W, r->p_W);
  copy3(tr.v_W, r->v_W);
  copy_q(tr.q_WB.normalized(), r->q_WB);
  copy3(tr.w_B, r->w_B);
  copy3(tr.a_W, r->a_W);
  copy3(tr.wind_W, r->wind_W);
  for (int i = 0; i < num_rotors; ++i) r->n[i] = tr.rotor_speeds[static_cast<std::size_t>(i)];
}

}  // namespace

extern "C" {

FLATRATE_SIM_API const char* flatrate_sim_last_error(void) { return g_last_error; }

FLATRATE_SIM_API int flatrate_sim_world_options_init(flatrate_sim_world_options* options) {
  return guarded([&] {
    SIM_REQUIRE_PTR("flatrate_sim_world_options_init", options);
    flatrate_sim_world_options o{};
    o.struct_size = sizeof o;
    const fp::WorldConfig d;
    o.noise = d.noise ? 1 : 0;
    o.ground = d.ground ? 1 : 0;
    o.seed = d.seed;
    o.wind_speed = d.wind_speed;
    o.altitude = d.altitude;
    o.gust_airspeed = d.gust_airspeed;
    o.pose_latency = d.pose_latency;
    o.wind_step_time = -1.0;
    o.dropout_time = -1.0;
    *options = o;
    return report(Status::kOk, "");
  });
}

FLATRATE_SIM_API int flatrate_sim_world_create(const char* urdf_path, const flatrate_sim_world_options* options,
                                               flatrate_sim_world** out) {
  return guarded([&] {
    const char* fn = "flatrate_sim_world_create";
    SIM_REQUIRE_PTR(fn, urdf_path);
    SIM_REQUIRE_PTR(fn, out);
    flatrate_sim_world_options o;
    flatrate_sim_world_options_init(&o);
    if (options != nullptr) {
      SIM_REQUIRE_SIZE_FROM(fn, flatrate_sim_world_options, options, kWorldOptionsFirstSize);
      o = flatrate::c_api::read_struct(*options, o);
    }
    // "< 0: none" for the optional events; a NaN is neither a time nor "none" (it used to drop the
    // event without a word).
    if (std::isnan(o.wind_step_time) || std::isnan(o.dropout_time))
      return fail(Status::kInvalidArgument, "%s: wind_step_time and dropout_time must be a time >= 0 or < 0 (none), "
                  "not NaN", fn);
    if (o.num_rotor_stops < 0 || o.num_rotor_stops > FLATRATE_SIM_MAX_ROTOR_STOPS)
      return fail(Status::kInvalidArgument, "%s: num_rotor_stops %d is not in [0, %d]", fn, o.num_rotor_stops,
                  FLATRATE_SIM_MAX_ROTOR_STOPS);
    flatrate::RotorGeometryD g;
    flatrate::Error e = flatrate::load_urdf_geometry(urdf_path, &g);
    if (!e.ok()) return fail(e.status, "%s: %s", fn, e.message.c_str());
    fp::WorldConfig c;
    c.noise = o.noise != 0;
    c.ground = o.ground != 0;
    c.seed = o.seed;
    c.wind_speed = o.wind_speed;
    c.altitude = o.altitude;
    c.gust_airspeed = o.gust_airspeed;
    c.pose_latency = o.pose_latency;
    if (o.wind_step_time >= 0.0) {
      fp::ScenarioEvent ev;
      ev.type = fp::ScenarioEvent::Type::kWindStep;
      ev.time = o.wind_step_time;
      ev.wind_W = Eigen::Vector3d(o.wind_step[0], o.wind_step[1], o.wind_step[2]);
      c.events.push_back(ev);
    }
    for (int i = 0; i < o.num_rotor_stops; ++i) {
      fp::ScenarioEvent ev;
      ev.type = fp::ScenarioEvent::Type::kRotorStop;
      ev.time = o.stop_time[i];
      ev.rotor = o.stop_rotor[i];
      c.events.push_back(ev);
    }
    if (o.dropout_time >= 0.0) {
      fp::ScenarioEvent ev;
      ev.type = fp::ScenarioEvent::Type::kPoseDropout;
      ev.time = o.dropout_time;
      ev.length = o.dropout_length;
      c.events.push_back(ev);
    }
    flatrate::RotorGeometryD plant_g;
    e = plant_geometry(g, o.model_error, o.seed, &plant_g);
    if (!e.ok()) return fail(e.status, "%s: %s", fn, e.message.c_str());
    auto w = std::make_unique<flatrate_sim_world>();
    e = fp::World::create(plant_g, c, &w->world);
    if (!e.ok()) return fail(e.status, "%s: %s", fn, e.message.c_str());
    *out = flatrate::c_api::publish(std::move(w));
    return report(Status::kOk, "");
  });
}

FLATRATE_SIM_API int flatrate_sim_world_destroy(flatrate_sim_world* world) {
  return guarded([&] {
    if (world == nullptr) return report(Status::kOk, "");
    if (!flatrate::c_api::HandleRegistry<flatrate_sim_world>::instance().erase(world))
      return fail(Status::kInvalidArgument, "flatrate_sim_world_destroy: the handle is not a live flatrate_sim_world "
                  "(destroyed already, or not made by this library)");
    delete world;
    return report(Status::kOk, "");
  });
}

FLATRATE_SIM_API int flatrate_sim_world_reset_hover(flatrate_sim_world* world, const double p_W[3]) {
  return guarded([&] {
    const char* fn = "flatrate_sim_world_reset_hover";
    SIM_REQUIRE_WORLD(fn, world);
    SIM_REQUIRE_PTR(fn, p_W);
    const flatrate::Error e = world->world->reset_hover(Eigen::Vector3d(p_W[0], p_W[1], p_W[2]));
    if (!e.ok()) return fail(e.status, "%s: %s", fn, e.message.c_str());
    return report(Status::kOk, "");
  });
}

FLATRATE_SIM_API int flatrate_sim_world_step(flatrate_sim_world* world, const double* n, int64_t num_rotors,
                                             flatrate_sim_readings* out) {
  return guarded([&] {
    const char* fn = "flatrate_sim_world_step";
    SIM_REQUIRE_WORLD(fn, world);
    SIM_REQUIRE_PTR(fn, n);
    SIM_REQUIRE_PTR(fn, out);
    SIM_REQUIRE_SIZE(fn, flatrate_sim_readings, out);
    const int nr = world->world->num_rotors();
    if (num_rotors != nr)
      return fail(Status::kInvalidArgument, "%s: %lld commands for a vehicle with %d rotors", fn,
                  static_cast<long long>(num_rotors), nr);
    const fp::StepOutput s = world->world->step(n, nr);
    if (!flatrate::usable(s.status)) return fail(s.status, "%s: %s", fn, s.message.c_str());
    flatrate_sim_readings r{};
    r.struct_size = sizeof r;
    fill_truth(s.truth, nr, &r);
    r.has_imu = s.has_imu ? 1 : 0;
    r.imu_t = s.imu.t;
    copy3(s.imu.w_B, r.gyro);
    copy3(s.imu.f_B, r.accel);
    r.has_pose = s.has_pose ? 1 : 0;
    r.pose_t_sample = s.pose.t_sample;
    copy3(s.pose.p_W, r.pose_p);
    copy_q(s.pose.q_WB, r.pose_q);
    r.has_rotor_speeds = s.has_rotor_speeds ? 1 : 0;
    r.rotor_speed_t = s.rotor_speeds.t;
    for (int i = 0; i < nr; ++i) r.rotor_speeds[i] = s.rotor_speeds.speeds[static_cast<std::size_t>(i)];
    *out = r;
    if (s.status == Status::kLimited) return fail(Status::kLimited, "%s: %s", fn, s.message.c_str());
    return report(Status::kOk, "");
  });
}

FLATRATE_SIM_API int flatrate_sim_world_truth(const flatrate_sim_world* world, flatrate_sim_readings* out) {
  return guarded([&] {
    const char* fn = "flatrate_sim_world_truth";
    SIM_REQUIRE_WORLD(fn, world);
    SIM_REQUIRE_PTR(fn, out);
    SIM_REQUIRE_SIZE(fn, flatrate_sim_readings, out);
    flatrate_sim_readings r{};
    r.struct_size = sizeof r;
    fill_truth(world->world->plant().truth(), world->world->num_rotors(), &r);
    *out = r;
    return report(Status::kOk, "");
  });
}

FLATRATE_SIM_API int flatrate_sim_flight_config_init(flatrate_sim_flight_config* config) {
  return guarded([&] {
    SIM_REQUIRE_PTR("flatrate_sim_flight_config_init", config);
    const fp::FlightConfig d;
    flatrate_sim_flight_config c{};
    c.struct_size = sizeof c;
    c.scenario = "hover";
    c.controller = static_cast<int32_t>(d.controller);
    c.noise = d.noise ? 1 : 0;
    c.seed = d.seed;
    c.wind_speed = d.wind_speed;
    c.duration = d.duration;
    c.settle_time = d.settle_time;
    c.pose_latency = d.pose_latency;
    c.log_decimation = d.log_decimation;
    c.floor = d.floor;
    c.floor_margin = d.floor_margin;
    c.vibration = d.vibration;
    c.fault_rotor = d.fault_rotor;
    c.fault_time = d.fault_time;
    *config = c;
    return report(Status::kOk, "");
  });
}

FLATRATE_SIM_API int flatrate_sim_fly(const flatrate_sim_flight_config* config, flatrate_sim_metrics* metrics) {
  return guarded([&] {
    const char* fn = "flatrate_sim_fly";
    SIM_REQUIRE_PTR(fn, config);
    SIM_REQUIRE_PTR(fn, metrics);
    SIM_REQUIRE_SIZE_FROM(fn, flatrate_sim_flight_config, config, kFlightConfigFirstSize);
    SIM_REQUIRE_SIZE(fn, flatrate_sim_metrics, metrics);
    flatrate_sim_flight_config defaults;
    flatrate_sim_flight_config_init(&defaults);
    const flatrate_sim_flight_config cfg = flatrate::c_api::read_struct(*config, defaults);
    config = &cfg;
    if (config->urdf_path == nullptr) return null_argument(fn, "config->urdf_path");
    if (config->controller < 0 || config->controller > 3)
      return fail(Status::kInvalidArgument, "%s: controller %d is not one of FLATRATE_OUTER_LOOP_*", fn,
                  config->controller);
    fp::FlightConfig c;
    c.urdf_path = config->urdf_path;
    c.scenario = config->scenario != nullptr ? config->scenario : "hover";
    if (config->waypoints_file != nullptr) c.waypoints_file = config->waypoints_file;
    if (config->log_path != nullptr) c.log_path = config->log_path;
    c.controller = static_cast<fp::ControllerType>(config->controller);
    c.noise = config->noise != 0;
    c.seed = config->seed;
    c.wind_speed = config->wind_speed;
    c.duration = config->duration;
    c.settle_time = config->settle_time;
    c.pose_latency = config->pose_latency;
    c.log_decimation = config->log_decimation;
    c.floor = config->floor;
    c.floor_margin = config->floor_margin;
    c.vibration = config->vibration;
    c.fault_rotor = config->fault_rotor;
    c.fault_time = config->fault_time;
    if (config->model_error != nullptr) c.model_error = config->model_error;
    if (config->sensor_log_path != nullptr) c.sensor_log_path = config->sensor_log_path;
    c.lumped_k = Eigen::Vector4d(config->lumped_k[0], config->lumped_k[1], config->lumped_k[2], config->lumped_k[3]);
    fp::FlightMetrics m;
    const flatrate::Error e = fp::fly(c, &m);
    if (!e.ok()) return fail(e.status, "%s: %s", fn, e.message.c_str());
    flatrate_sim_metrics r{};
    r.struct_size = sizeof r;
    r.rms_position_error = m.rms_position_error;
    r.max_position_error = m.max_position_error;
    for (int i = 0; i < 3; ++i) r.rms_position_error_xyz[i] = m.rms_position_error_xyz[static_cast<std::size_t>(i)];
    r.max_z_error = m.max_z_error;
    r.rms_attitude_error = m.rms_attitude_error;
    r.max_rotor_saturation = m.max_rotor_saturation;
    r.duration = m.duration;
    r.rms_estimation_error = m.rms_estimation_error;
    r.max_speed = m.max_speed;
    r.max_tilt = m.max_tilt;
    r.event_time = m.event_time;
    r.altitude_loss = m.altitude_loss;
    r.lateral_deviation = m.lateral_deviation;
    r.recovery_time = m.recovery_time;
    r.crashed = m.crashed ? 1 : 0;
    r.has_event = m.has_event ? 1 : 0;
    std::snprintf(r.crash_reason, sizeof r.crash_reason, "%s", m.crash_reason.c_str());
    const std::string json = fp::metrics_json(c, m);
    if (json.size() + 1 > sizeof r.json)
      return fail(Status::kInternalError, "%s: the metrics JSON (%zu bytes) does not fit", fn, json.size());
    std::memcpy(r.json, json.c_str(), json.size() + 1);
    *metrics = r;
    return report(Status::kOk, "");
  });
}

}  // extern "C"
