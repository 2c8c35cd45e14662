/* The Autopilot C ABI (flatrate.h) and the simulation C ABI (flatrate_sim.h) called from C11:
 * bad input for every function, the modes, and the onboard stack flying the Simbody plant with a
 * rotor that stops mid-flight, all through C. Values are checked against the plant's truth
 * (altitude loss and lateral deviation after the failure, the paper's 0.1 m). Exits 1 on any
 * failed check. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "flatrate/flatrate.h"
#include "flatrate/flatrate_sim.h"

static int failures = 0;
static int checks = 0;
#define CHECK(cond)                                                            \
  do {                                                                         \
    ++checks;                                                                  \
    if (!(cond)) {                                                             \
      fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond); \
      ++failures;                                                              \
    }                                                                          \
  } while (0)
#define CHECK_ERROR(call, status, word, last)                                                  \
  do {                                                                                         \
    const int rc_ = (call);                                                                    \
    ++checks;                                                                                  \
    if (rc_ != (status) || strstr((last)(), (word)) == NULL) {                                 \
      fprintf(stderr, "%s:%d: %s returned %d \"%s\", expected %d with \"%s\"\n", __FILE__,      \
              __LINE__, #call, rc_, (last)(), (status), (word));                               \
      ++failures;                                                                              \
    }                                                                                          \
  } while (0)

static const char* firefly(void) { return FLATRATE_MODELS_DIR "/firefly.urdf"; }

static void test_autopilot_bad_input(void) {
  flatrate_vehicle* v = NULL;
  CHECK(flatrate_vehicle_load_urdf(firefly(), &v) == FLATRATE_OK);
  flatrate_autopilot* ap = NULL;
  CHECK_ERROR(flatrate_autopilot_create(NULL, NULL, &ap), FLATRATE_INVALID_ARGUMENT, "vehicle", flatrate_last_error);
  CHECK_ERROR(flatrate_autopilot_create(v, NULL, NULL), FLATRATE_INVALID_ARGUMENT, "out", flatrate_last_error);
  flatrate_autopilot_options o;
  CHECK(flatrate_autopilot_options_init(&o) == FLATRATE_OK);
  CHECK(o.struct_size == sizeof o && o.outer_loop == FLATRATE_OUTER_LOOP_INVERSION && o.gains.jerk_omega == 4.0);
  o.struct_size = 3;
  CHECK_ERROR(flatrate_autopilot_create(v, &o, &ap), FLATRATE_INVALID_ARGUMENT, "struct_size", flatrate_last_error);
  flatrate_autopilot_options_init(&o);
  o.outer_loop = 7;
  CHECK_ERROR(flatrate_autopilot_create(v, &o, &ap), FLATRATE_INVALID_ARGUMENT, "outer_loop", flatrate_last_error);
  flatrate_autopilot_options_init(&o);
  o.gains.se3_k_R = NAN;
  CHECK_ERROR(flatrate_autopilot_create(v, &o, &ap), FLATRATE_INVALID_ARGUMENT, "gain", flatrate_last_error);
  flatrate_autopilot_options_init(&o);
  o.descent_timeout = 0.1; /* below pose_timeout */
  CHECK_ERROR(flatrate_autopilot_create(v, &o, &ap), FLATRATE_INVALID_ARGUMENT, "timeout", flatrate_last_error);
  CHECK(ap == NULL);
  /* ABI 0.3's fields: the latency the EKF's horizon waits for, and the reference timeout */
  flatrate_autopilot_options_init(&o);
  CHECK(o.reference_timeout == 0.1 && o.pose_latency == 0.0);
  o.pose_latency = -0.1;
  CHECK_ERROR(flatrate_autopilot_create(v, &o, &ap), FLATRATE_INVALID_ARGUMENT, "pose_latency", flatrate_last_error);
  flatrate_autopilot_options_init(&o);
  o.reference_timeout = 0;
  CHECK_ERROR(flatrate_autopilot_create(v, &o, &ap), FLATRATE_INVALID_ARGUMENT, "reference_timeout",
              flatrate_last_error);
  flatrate_autopilot_options_init(&o);
  o.struct_size = 320; /* an ABI 0.2 caller: accepted, the new fields at their defaults */
  CHECK(flatrate_autopilot_create(v, &o, &ap) == FLATRATE_OK);
  CHECK(flatrate_autopilot_destroy(ap) == FLATRATE_OK);
  CHECK(flatrate_autopilot_create(v, NULL, &ap) == FLATRATE_OK && ap != NULL);

  /* waiting: idle command, NOT_AVAILABLE, the output written */
  flatrate_autopilot_output out;
  memset(&out, 0, sizeof out);
  out.struct_size = sizeof out;
  CHECK(flatrate_autopilot_tick(ap, 0.001, &out) == FLATRATE_NOT_AVAILABLE);
  CHECK(out.mode == FLATRATE_MODE_WAITING && out.num_rotors == 6 && (out.autopilot_flags & FLATRATE_AP_NO_ESTIMATE));
  flatrate_rotor r;
  memset(&r, 0, sizeof r);
  r.struct_size = sizeof r;
  CHECK(flatrate_vehicle_get_rotor(v, 0, &r) == FLATRATE_OK);
  CHECK(out.n[0] == r.n_min && strlen(out.reason) > 0);
  out.struct_size = 8;
  CHECK_ERROR(flatrate_autopilot_tick(ap, 0.002, &out), FLATRATE_INVALID_ARGUMENT, "struct_size", flatrate_last_error);
  out.struct_size = sizeof out;
  CHECK_ERROR(flatrate_autopilot_tick(NULL, 0.002, &out), FLATRATE_INVALID_ARGUMENT, "autopilot", flatrate_last_error);

  /* events: NULL, NaN, time not increasing, a wrong rotor count */
  const double w[3] = {0, 0, 0}, f[3] = {0, 0, 9.81}, p[3] = {0, 0, 1}, q[4] = {1, 0, 0, 0};
  const double wn[3] = {NAN, 0, 0};
  /* no estimate yet: the time is remembered, nothing to propagate */
  CHECK_ERROR(flatrate_autopilot_imu(ap, 0.001, w, f), FLATRATE_NOT_AVAILABLE, "not available", flatrate_last_error);
  CHECK_ERROR(flatrate_autopilot_imu(ap, 0.002, NULL, f), FLATRATE_INVALID_ARGUMENT, "w_B", flatrate_last_error);
  CHECK_ERROR(flatrate_autopilot_imu(ap, 0.002, wn, f), FLATRATE_INVALID_ARGUMENT, "rejected", flatrate_last_error);
  CHECK_ERROR(flatrate_autopilot_imu(ap, 0.001, w, f), FLATRATE_INVALID_ARGUMENT, "rejected", flatrate_last_error);
  CHECK(flatrate_autopilot_initialize(ap, 0.002, p, q, NULL) == FLATRATE_OK);
  CHECK(flatrate_autopilot_imu(ap, 0.003, w, f) == FLATRATE_OK);
  const double qz[4] = {0, 0, 0, 0};
  CHECK(flatrate_autopilot_pose(ap, 0.003, p, qz) < 0);
  const double n4[4] = {500, 500, 500, 500};
  CHECK_ERROR(flatrate_autopilot_rotor_speeds(ap, 0.003, n4, 4), FLATRATE_INVALID_ARGUMENT, "4 rotor speeds",
              flatrate_last_error);
  CHECK(flatrate_autopilot_tick(ap, 0.003, &out) == FLATRATE_LIMITED); /* rejected inputs flagged */
  CHECK(out.mode == FLATRATE_MODE_HOLDING && (out.autopilot_flags & FLATRATE_AP_REJECTED_INPUT));
  CHECK(out.rejected_events == 4);
  for (int i = 0; i < 6; ++i) CHECK(isfinite(out.n[i]) && out.n[i] > 0);
  /* the same tick time again */
  CHECK(flatrate_autopilot_tick(ap, 0.003, &out) == FLATRATE_LIMITED);
  CHECK(out.autopilot_flags & FLATRATE_AP_TIME_NOT_INCREASING);
  /* failure masks */
  CHECK_ERROR(flatrate_autopilot_set_failure_mask(ap, 1u << 6), FLATRATE_INVALID_ARGUMENT, "beyond",
              flatrate_last_error);
  CHECK_ERROR(flatrate_autopilot_set_failure_mask(ap, 0x3fu), FLATRATE_INFEASIBLE, "thrust", flatrate_last_error);
  CHECK(flatrate_autopilot_tick(ap, 0.004, &out) == FLATRATE_INFEASIBLE);
  for (int i = 0; i < 6; ++i) CHECK(out.n[i] == 0.0);
  CHECK(flatrate_autopilot_set_failure_mask(ap, 0) == FLATRATE_OK);
  /* what to fly */
  const double pn[3] = {0, NAN, 1};
  CHECK_ERROR(flatrate_autopilot_hold(ap, pn, 0), FLATRATE_INVALID_ARGUMENT, "hold", flatrate_last_error);
  CHECK_ERROR(flatrate_autopilot_follow(ap, NULL, 0), FLATRATE_INVALID_ARGUMENT, "trajectory", flatrate_last_error);
  const double wp[6] = {0, 0, 1, 1, 0, 1};
  flatrate_plan_options po;
  flatrate_plan_options_init(&po);
  po.max_velocity = 1;
  po.max_acceleration = 1;
  flatrate_trajectory* t = NULL;
  CHECK(flatrate_trajectory_plan(wp, 2, 3, &po, &t) == FLATRATE_OK);
  CHECK(flatrate_autopilot_follow(ap, t, 1.0) == FLATRATE_OK);
  CHECK(flatrate_trajectory_destroy(t) == FLATRATE_OK); /* the autopilot keeps its own copy */
  CHECK(flatrate_autopilot_imu(ap, 0.005, w, f) == FLATRATE_OK);
  CHECK(flatrate_autopilot_tick(ap, 0.005, &out) >= 0);
  CHECK(out.mode == FLATRATE_MODE_TRACKING && fabs(out.p_ref[0]) < 1e-12 && fabs(out.p_ref[2] - 1) < 1e-12);
  /* the caller's reference (set_reference): the table of bad input, then it is flown as given */
  flatrate_reference ref;
  memset(&ref, 0, sizeof ref);
  ref.struct_size = sizeof ref;
  ref.p[0] = 0.25;
  ref.p[2] = 1.5;
  ref.v[0] = 0.5;
  ref.yaw = 0.3;
  CHECK_ERROR(flatrate_autopilot_set_reference(NULL, 0.006, &ref), FLATRATE_INVALID_ARGUMENT, "autopilot",
              flatrate_last_error);
  CHECK_ERROR(flatrate_autopilot_set_reference(ap, 0.006, NULL), FLATRATE_INVALID_ARGUMENT, "reference",
              flatrate_last_error);
  ref.struct_size = 12;
  CHECK_ERROR(flatrate_autopilot_set_reference(ap, 0.006, &ref), FLATRATE_INVALID_ARGUMENT, "struct_size",
              flatrate_last_error);
  ref.struct_size = sizeof ref;
  ref.snap[1] = NAN;
  CHECK_ERROR(flatrate_autopilot_set_reference(ap, 0.006, &ref), FLATRATE_INVALID_ARGUMENT, "not finite",
              flatrate_last_error);
  ref.snap[1] = 0;
  ref.yaw_rate = INFINITY;
  CHECK_ERROR(flatrate_autopilot_set_reference(ap, 0.006, &ref), FLATRATE_INVALID_ARGUMENT, "not finite",
              flatrate_last_error);
  ref.yaw_rate = 0;
  CHECK_ERROR(flatrate_autopilot_set_reference(ap, NAN, &ref), FLATRATE_INVALID_ARGUMENT, "not finite",
              flatrate_last_error);
  CHECK(flatrate_autopilot_tick(ap, 0.006, &out) >= 0);
  CHECK(out.mode == FLATRATE_MODE_TRACKING && fabs(out.p_ref[0]) < 1e-12); /* still the trajectory */
  CHECK(flatrate_autopilot_set_reference(ap, 0.007, &ref) == FLATRATE_OK);
  CHECK_ERROR(flatrate_autopilot_set_reference(ap, 0.0065, &ref), FLATRATE_INVALID_ARGUMENT, "before",
              flatrate_last_error);
  CHECK(flatrate_autopilot_imu(ap, 0.007, w, f) == FLATRATE_OK);
  CHECK(flatrate_autopilot_tick(ap, 0.007, &out) >= 0);
  CHECK(out.mode == FLATRATE_MODE_TRACKING && out.p_ref[0] == 0.25 && out.p_ref[2] == 1.5 && out.v_ref[0] == 0.5 &&
        out.yaw_ref == 0.3);
  CHECK(strstr(out.reason, "caller's reference") != NULL);
  /* no new reference for longer than the timeout (0.1 s): braking from the last one, then a hold */
  CHECK(flatrate_autopilot_imu(ap, 0.2, w, f) >= 0);
  CHECK(flatrate_autopilot_tick(ap, 0.2, &out) >= 0);
  CHECK(out.mode == FLATRATE_MODE_HOLDING && strstr(out.reason, "stopped coming") != NULL);
  CHECK(fabs(out.v_ref[0] - 0.5) < 1e-12 && out.p_ref[0] == 0.25); /* the braking starts at the last state */
  CHECK(flatrate_autopilot_destroy(ap) == FLATRATE_OK);
  CHECK(flatrate_autopilot_destroy(NULL) == FLATRATE_OK);
  /* stale handles: reported, never used */
  CHECK_ERROR(flatrate_autopilot_tick(ap, 0.006, &out), FLATRATE_INVALID_ARGUMENT, "not a live", flatrate_last_error);
  CHECK_ERROR(flatrate_autopilot_destroy(ap), FLATRATE_INVALID_ARGUMENT, "not a live", flatrate_last_error);
  CHECK(flatrate_vehicle_destroy(v) == FLATRATE_OK);
  CHECK_ERROR(flatrate_autopilot_create(v, NULL, &ap), FLATRATE_INVALID_ARGUMENT, "not a live", flatrate_last_error);
}

static void test_world_bad_input(void) {
  flatrate_sim_world* w = NULL;
  CHECK_ERROR(flatrate_sim_world_create(NULL, NULL, &w), FLATRATE_INVALID_ARGUMENT, "urdf_path",
              flatrate_sim_last_error);
  CHECK_ERROR(flatrate_sim_world_create(firefly(), NULL, NULL), FLATRATE_INVALID_ARGUMENT, "out",
              flatrate_sim_last_error);
  CHECK(flatrate_sim_world_create("/nonexistent.urdf", NULL, &w) < 0 && strlen(flatrate_sim_last_error()) > 0);
  flatrate_sim_world_options o;
  CHECK(flatrate_sim_world_options_init(&o) == FLATRATE_OK && o.noise == 1 && o.seed == 1);
  o.struct_size = 4;
  CHECK_ERROR(flatrate_sim_world_create(firefly(), &o, &w), FLATRATE_INVALID_ARGUMENT, "struct_size",
              flatrate_sim_last_error);
  flatrate_sim_world_options_init(&o);
  o.wind_speed = 99;
  CHECK_ERROR(flatrate_sim_world_create(firefly(), &o, &w), FLATRATE_INVALID_ARGUMENT, "wind",
              flatrate_sim_last_error);
  flatrate_sim_world_options_init(&o);
  o.num_rotor_stops = 1;
  o.stop_rotor[0] = 9;
  CHECK_ERROR(flatrate_sim_world_create(firefly(), &o, &w), FLATRATE_INVALID_ARGUMENT, "rotor 9",
              flatrate_sim_last_error);
  o.num_rotor_stops = 5;
  CHECK_ERROR(flatrate_sim_world_create(firefly(), &o, &w), FLATRATE_INVALID_ARGUMENT, "num_rotor_stops",
              flatrate_sim_last_error);
  CHECK(w == NULL);
  /* issue 24: what only Python refused before (an altitude <= 0, NaN event times) */
  flatrate_sim_world_options_init(&o);
  o.altitude = 0;
  CHECK_ERROR(flatrate_sim_world_create(firefly(), &o, &w), FLATRATE_INVALID_ARGUMENT, "altitude must be > 0",
              flatrate_sim_last_error);
  flatrate_sim_world_options_init(&o);
  o.wind_step_time = NAN;
  CHECK_ERROR(flatrate_sim_world_create(firefly(), &o, &w), FLATRATE_INVALID_ARGUMENT, "not NaN",
              flatrate_sim_last_error);
  flatrate_sim_world_options_init(&o);
  o.num_rotor_stops = 1;
  o.stop_rotor[0] = 0;
  o.stop_time[0] = NAN;
  CHECK_ERROR(flatrate_sim_world_create(firefly(), &o, &w), FLATRATE_INVALID_ARGUMENT, "event time",
              flatrate_sim_last_error);
  flatrate_sim_world_options_init(&o);
  o.dropout_time = 1.0;
  o.dropout_length = -1.0;
  CHECK_ERROR(flatrate_sim_world_create(firefly(), &o, &w), FLATRATE_INVALID_ARGUMENT, "dropout",
              flatrate_sim_last_error);
  CHECK(w == NULL);
  flatrate_sim_world_options_init(&o);
  o.noise = 0;
  CHECK(flatrate_sim_world_create(firefly(), &o, &w) == FLATRATE_OK);
  const double below[3] = {0, 0, -0.5}, on[3] = {0, 0, 0};
  CHECK_ERROR(flatrate_sim_world_reset_hover(w, below), FLATRATE_INVALID_ARGUMENT, "below the ground",
              flatrate_sim_last_error);
  CHECK_ERROR(flatrate_sim_world_reset_hover(w, on), FLATRATE_INVALID_ARGUMENT, "below the ground",
              flatrate_sim_last_error);
  const double p[3] = {0, 0, 1};
  CHECK(flatrate_sim_world_reset_hover(w, p) == FLATRATE_OK);
  flatrate_sim_readings r;
  memset(&r, 0, sizeof r);
  r.struct_size = sizeof r;
  CHECK(flatrate_sim_world_truth(w, &r) == FLATRATE_OK && r.num_rotors == 6 && fabs(r.p_W[2] - 1) < 1e-12);
  double n[6];
  for (int i = 0; i < 6; ++i) n[i] = r.n[i];
  CHECK_ERROR(flatrate_sim_world_step(w, n, 4, &r), FLATRATE_INVALID_ARGUMENT, "4 commands", flatrate_sim_last_error);
  CHECK_ERROR(flatrate_sim_world_step(NULL, n, 6, &r), FLATRATE_INVALID_ARGUMENT, "world", flatrate_sim_last_error);
  r.struct_size = 1;
  CHECK_ERROR(flatrate_sim_world_step(w, n, 6, &r), FLATRATE_INVALID_ARGUMENT, "struct_size", flatrate_sim_last_error);
  r.struct_size = sizeof r;
  /* hover speeds, exact sensors: one tick later the IMU reads gravity and the body is where it was */
  CHECK(flatrate_sim_world_step(w, n, 6, &r) == FLATRATE_OK);
  CHECK(r.has_imu == 1 && fabs(r.accel[2] - 9.81) < 1e-3 && fabs(r.t - 0.001) < 1e-12 && fabs(r.p_W[2] - 1) < 1e-6);
  n[2] = NAN; /* a non-finite command is replaced, LIMITED */
  CHECK(flatrate_sim_world_step(w, n, 6, &r) == FLATRATE_LIMITED);
  CHECK(isfinite(r.p_W[2]));
  CHECK(flatrate_sim_world_destroy(w) == FLATRATE_OK);
  CHECK(flatrate_sim_world_destroy(NULL) == FLATRATE_OK);
  /* a destroyed (stale) handle is reported, never used */
  CHECK_ERROR(flatrate_sim_world_step(w, n, 6, &r), FLATRATE_INVALID_ARGUMENT, "not a live", flatrate_sim_last_error);
  CHECK_ERROR(flatrate_sim_world_destroy(w), FLATRATE_INVALID_ARGUMENT, "not a live", flatrate_sim_last_error);
  int forged = 0;
  CHECK_ERROR(flatrate_sim_world_truth((const flatrate_sim_world*)&forged, &r), FLATRATE_INVALID_ARGUMENT,
              "not a live", flatrate_sim_last_error);
}

/* The Autopilot on the Simbody plant, through C only: paper noise, hover at 2 m, rotor 1 stops
 * at t = 3 s; the autopilot detects it from the rotor speeds and holds within 0.1 m. */
static void test_rotor_failure_in_the_plant(void) {
  flatrate_vehicle* v = NULL;
  CHECK(flatrate_vehicle_load_urdf(firefly(), &v) == FLATRATE_OK);
  flatrate_autopilot* ap = NULL;
  CHECK(flatrate_autopilot_create(v, NULL, &ap) == FLATRATE_OK);
  flatrate_sim_world_options o;
  flatrate_sim_world_options_init(&o);
  o.seed = 3;
  o.num_rotor_stops = 1;
  o.stop_rotor[0] = 0;
  o.stop_time[0] = 3.0;
  flatrate_sim_world* w = NULL;
  CHECK(flatrate_sim_world_create(firefly(), &o, &w) == FLATRATE_OK);
  const double p0[3] = {0, 0, 2}, q0[4] = {1, 0, 0, 0};
  CHECK(flatrate_sim_world_reset_hover(w, p0) == FLATRATE_OK);
  CHECK(flatrate_autopilot_initialize(ap, 0.0, p0, q0, NULL) == FLATRATE_OK);
  CHECK(flatrate_autopilot_hold(ap, p0, 0.0) == FLATRATE_OK);
  flatrate_sim_readings r;
  memset(&r, 0, sizeof r);
  r.struct_size = sizeof r;
  CHECK(flatrate_sim_world_truth(w, &r) == FLATRATE_OK);
  double n[FLATRATE_MAX_ROTORS];
  for (int i = 0; i < 6; ++i) n[i] = r.n[i];
  flatrate_autopilot_output out;
  memset(&out, 0, sizeof out);
  out.struct_size = sizeof out;
  double alt_loss = 0, lateral = 0, t_detect = -1;
  int bad = 0;
  for (int k = 0; k < 9000 && w != NULL; ++k) {
    if (flatrate_sim_world_step(w, n, 6, &r) < 0) {
      ++bad;
      break;
    }
    if (r.has_imu) flatrate_autopilot_imu(ap, r.imu_t, r.gyro, r.accel);
    if (r.has_pose) flatrate_autopilot_pose(ap, r.pose_t_sample, r.pose_p, r.pose_q);
    if (r.has_rotor_speeds) flatrate_autopilot_rotor_speeds(ap, r.rotor_speed_t, r.rotor_speeds, 6);
    if (flatrate_autopilot_tick(ap, r.t, &out) < 0) ++bad;
    for (int i = 0; i < 6; ++i) n[i] = out.n[i];
    if (t_detect < 0 && out.failure_mask != 0) t_detect = r.t;
    if (r.t >= 3.0) {
      alt_loss = fmax(alt_loss, 2.0 - r.p_W[2]);
      lateral = fmax(lateral, hypot(r.p_W[0], r.p_W[1]));
    }
  }
  CHECK(bad == 0);
  CHECK(out.failure_mask == 1u && out.mode == FLATRATE_MODE_ROTOR_FAILURE);
  CHECK(t_detect > 3.0 && t_detect < 3.2);
  CHECK(out.dropped & FLATRATE_AXIS_YAW);
  CHECK(alt_loss < 0.1);
  CHECK(lateral < 0.1);
  printf("rotor failure through the C ABI: detected after %.3f s, altitude loss %.4f m, lateral %.4f m\n",
         t_detect - 3.0, alt_loss, lateral);
  flatrate_sim_world_destroy(w);
  flatrate_autopilot_destroy(ap);
  flatrate_vehicle_destroy(v);
}

static void test_fly(void) {
  flatrate_sim_flight_config c;
  CHECK(flatrate_sim_flight_config_init(&c) == FLATRATE_OK && strcmp(c.scenario, "hover") == 0);
  flatrate_sim_metrics m;
  memset(&m, 0, sizeof m);
  m.struct_size = sizeof m;
  CHECK_ERROR(flatrate_sim_fly(&c, &m), FLATRATE_INVALID_ARGUMENT, "urdf_path", flatrate_sim_last_error);
  CHECK_ERROR(flatrate_sim_fly(NULL, &m), FLATRATE_INVALID_ARGUMENT, "config", flatrate_sim_last_error);
  c.urdf_path = firefly();
  c.scenario = "loop-the-loop";
  CHECK_ERROR(flatrate_sim_fly(&c, &m), FLATRATE_INVALID_ARGUMENT, "unknown scenario", flatrate_sim_last_error);
  c.scenario = "hover";
  c.controller = 9;
  CHECK_ERROR(flatrate_sim_fly(&c, &m), FLATRATE_INVALID_ARGUMENT, "controller", flatrate_sim_last_error);
  c.controller = FLATRATE_OUTER_LOOP_INVERSION;
  c.urdf_path = "/nonexistent.urdf";
  CHECK(flatrate_sim_fly(&c, &m) < 0);
  c.urdf_path = firefly();
  m.struct_size = 16;
  CHECK_ERROR(flatrate_sim_fly(&c, &m), FLATRATE_INVALID_ARGUMENT, "struct_size", flatrate_sim_last_error);
  m.struct_size = sizeof m;
  c.duration = 1.0;
  c.settle_time = 0.5;
  CHECK(flatrate_sim_fly(&c, &m) == FLATRATE_OK);
  CHECK(m.crashed == 0 && fabs(m.duration - 1.0) < 1e-9 && m.rms_position_error > 0 && m.rms_position_error < 0.05);
  const char* head = "{\"scenario\": \"hover\", \"controller\": \"inversion\"";
  CHECK(strncmp(m.json, head, strlen(head)) == 0);
}

/* Issue 27 part 6: a rotor fault in any scenario (fault_rotor, fault_time), checked against the
 * vehicle and the flight, and really flown: the FireFly loses height after it, not without it. */
static void test_fly_with_a_fault(void) {
  flatrate_sim_flight_config c;
  CHECK(flatrate_sim_flight_config_init(&c) == FLATRATE_OK);
  CHECK(c.fault_rotor < 0 && c.fault_time < 0);
  flatrate_sim_metrics m;
  memset(&m, 0, sizeof m);
  m.struct_size = sizeof m;
  c.urdf_path = firefly();
  c.noise = 0;
  c.settle_time = 0.5;
  c.duration = 4.0;
  c.fault_rotor = 6;
  c.fault_time = 1.0;
  CHECK_ERROR(flatrate_sim_fly(&c, &m), FLATRATE_INVALID_ARGUMENT, "beyond the vehicle's 6 rotors",
              flatrate_sim_last_error);
  c.fault_rotor = 2;
  c.fault_time = 4.0;
  CHECK_ERROR(flatrate_sim_fly(&c, &m), FLATRATE_INVALID_ARGUMENT, "outside the flight", flatrate_sim_last_error);
  c.fault_time = NAN;
  CHECK_ERROR(flatrate_sim_fly(&c, &m), FLATRATE_INVALID_ARGUMENT, "not NaN", flatrate_sim_last_error);
  c.fault_rotor = -1;
  c.fault_time = 1.0;
  CHECK_ERROR(flatrate_sim_fly(&c, &m), FLATRATE_INVALID_ARGUMENT, "without a fault rotor", flatrate_sim_last_error);
  /* a caller of the struct before the fault fields: no fault, whatever lies beyond its size */
  c.struct_size = 168;
  c.fault_rotor = 99;
  CHECK(flatrate_sim_fly(&c, &m) == FLATRATE_OK);
  CHECK(m.has_event == 0 && strstr(m.json, "fault_rotor") == NULL);
  const double still = m.max_z_error;
  c.struct_size = sizeof c;
  c.fault_rotor = 2;
  c.fault_time = 1.0;
  CHECK(flatrate_sim_fly(&c, &m) == FLATRATE_OK);
  CHECK(m.crashed == 0 && m.has_event == 1 && fabs(m.event_time - 1.0) < 1e-9);
  CHECK(strstr(m.json, "\"fault_rotor\": 2, \"fault_time\": 1") != NULL);
  CHECK(m.altitude_loss > 0.005 && m.max_z_error > 3.0 * still);
  printf("a fault through flatrate_sim_fly: altitude loss %.4f m, max z error %.4f m (%.4f m without)\n",
         m.altitude_loss, m.max_z_error, still);
}

int main(void) {
  test_autopilot_bad_input();
  test_world_bad_input();
  test_rotor_failure_in_the_plant();
  test_fly();
  test_fly_with_a_fault();
  printf("%d checks, %d failed\n", checks, failures);
  return failures == 0 ? 0 : 1;
}
