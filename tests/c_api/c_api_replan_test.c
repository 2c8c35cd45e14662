/* Replanning through the C ABI, as plain C (issue 25 part 5): an autopilot follows a planned
 * trajectory; at t_h its reference (flatrate_autopilot_reference_at) is the start state of a
 * new plan to another goal (flatrate_plan_options_set_start), handed over at t_h
 * (flatrate_autopilot_handover). The new trajectory starts at the reference in every
 * derivative up to snap (1e-9 of its scale), the tick at t_h flies it, and bad input is
 * refused: a trajectory from rest (its velocity steps), a time outside the trajectory, a start
 * state beyond the limits (INFEASIBLE, named), a NaN before a number, an ABI 0.4 options struct
 * (from rest, and refused by set_start). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "flatrate/flatrate.h"

static int failures = 0;
#define CHECK(cond)                                                            \
  do {                                                                         \
    if (!(cond)) {                                                             \
      fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
      ++failures;                                                              \
    }                                                                          \
  } while (0)

static double dist3(const double* a, const double* b) {
  return sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
}

/* The sensors of a vehicle that stays where it started (the reference logic is under test, not
 * the tracking): IMU every tick, a pose every 20 ms. */
static void tick(flatrate_autopilot* ap, double t, flatrate_autopilot_output* out) {
  const double w[3] = {0, 0, 0}, f[3] = {0, 0, 9.81}, p0[3] = {0, 0, 1}, q[4] = {1, 0, 0, 0};
  flatrate_autopilot_imu(ap, t, w, f);
  if (((long)llround(t * 1e3)) % 20 == 0) flatrate_autopilot_pose(ap, t, p0, q);
  memset(out, 0, sizeof *out);
  out->struct_size = sizeof *out;
  flatrate_autopilot_tick(ap, t, out);
}

int main(void) {
  flatrate_vehicle* v = NULL;
  CHECK(flatrate_vehicle_create_firefly(&v) == FLATRATE_OK);
  flatrate_autopilot* ap = NULL;
  CHECK(flatrate_autopilot_create(v, NULL, &ap) == FLATRATE_OK);
  const double q[4] = {1, 0, 0, 0}, p0[3] = {0, 0, 1};
  CHECK(flatrate_autopilot_initialize(ap, 0.0, p0, q, NULL) == FLATRATE_OK);
  const double wp[9] = {0, 0, 1, 2, 1, 1.5, 3, -1, 1.2};
  flatrate_plan_options po;
  flatrate_plan_options_init(&po);
  CHECK(po.start_given == 0);
  po.max_velocity = 2.0;
  po.max_acceleration = 2.5;
  flatrate_trajectory* first = NULL;
  CHECK(flatrate_trajectory_plan(wp, 3, 3, &po, &first) == FLATRATE_OK);
  flatrate_trajectory_info info;
  memset(&info, 0, sizeof info);
  info.struct_size = sizeof info;
  CHECK(flatrate_trajectory_get_info(first, &info) == FLATRATE_OK);
  flatrate_reference r;
  memset(&r, 0, sizeof r);
  r.struct_size = sizeof r;
  CHECK(flatrate_autopilot_reference_at(ap, 0.5, &r) == FLATRATE_NOT_AVAILABLE); /* nothing followed */
  CHECK(flatrate_autopilot_follow(ap, first, 0.0) == FLATRATE_OK);
  flatrate_autopilot_output out;
  const double t_h = 0.4 * info.total_time;
  int k = 1;
  for (; k * 1e-3 < t_h - 0.5e-3; ++k) tick(ap, k * 1e-3, &out);
  const double t_next = k * 1e-3;
  CHECK(flatrate_autopilot_reference_at(ap, -1.0, &r) == FLATRATE_INVALID_ARGUMENT);
  CHECK(flatrate_autopilot_reference_at(ap, info.total_time + 1.0, &r) == FLATRATE_INVALID_ARGUMENT);
  CHECK(flatrate_autopilot_reference_at(ap, t_next, &r) == FLATRATE_OK);
  flatrate_sample s_old;
  memset(&s_old, 0, sizeof s_old);
  s_old.struct_size = sizeof s_old;
  CHECK(flatrate_trajectory_sample(first, t_next, &s_old) == FLATRATE_OK);
  CHECK(dist3(r.p, s_old.p) < 1e-12 && dist3(r.v, s_old.v) < 1e-12 && dist3(r.snap, s_old.snap) < 1e-9);
  CHECK(sqrt(r.v[0] * r.v[0] + r.v[1] * r.v[1] + r.v[2] * r.v[2]) > 0.3); /* in motion */
  /* the new plan from the reference to another goal */
  flatrate_plan_options po2 = po;
  CHECK(flatrate_plan_options_set_start(&po2, &r) == FLATRATE_OK);
  CHECK(po2.start_given == 1 && isnan(po2.start_state[14]) && po2.start_state[0] == r.v[0]);
  /* the first goal the limits allow from this state (a turn too sharp for them is INFEASIBLE) */
  const double goals[4][3] = {{3.5, 0.5, 1.4}, {3.0, 1.5, 1.5}, {2.5, -2.0, 1.2}, {-1.0, 2.0, 1.5}};
  double wp2[6] = {r.p[0], r.p[1], r.p[2], 0, 0, 0};
  flatrate_trajectory* next = NULL;
  for (int g = 0; g < 4 && next == NULL; ++g) {
    wp2[3] = goals[g][0];
    wp2[4] = goals[g][1];
    wp2[5] = goals[g][2];
    const int rc = flatrate_trajectory_plan(wp2, 2, 3, &po2, &next);
    CHECK(rc == FLATRATE_OK || (rc == FLATRATE_INFEASIBLE && next == NULL));
  }
  CHECK(next != NULL);
  flatrate_sample s0;
  memset(&s0, 0, sizeof s0);
  s0.struct_size = sizeof s0;
  CHECK(flatrate_trajectory_sample(next, 0.0, &s0) == FLATRATE_OK);
  CHECK(dist3(s0.p, r.p) < 1e-9 && dist3(s0.v, r.v) < 1e-9 * 2.0 && dist3(s0.a, r.a) < 1e-9 * 2.5);
  CHECK(dist3(s0.j, r.j) < 1e-8 && dist3(s0.snap, r.snap) < 1e-7);
  /* the same goal from rest: refused, the velocity steps; and outside the trajectory */
  flatrate_trajectory* rest = NULL;
  CHECK(flatrate_trajectory_plan(wp2, 2, 3, &po, &rest) == FLATRATE_OK);
  CHECK(flatrate_autopilot_handover(ap, rest, t_next) == FLATRATE_INVALID_ARGUMENT);
  CHECK(strstr(flatrate_last_error(), "velocity") != NULL);
  CHECK(flatrate_autopilot_handover(ap, next, info.total_time + 1.0) == FLATRATE_INVALID_ARGUMENT);
  CHECK(flatrate_autopilot_handover(ap, next, t_next - 0.01) == FLATRATE_INVALID_ARGUMENT); /* before the last tick */
  CHECK(flatrate_autopilot_handover(ap, next, t_next) == FLATRATE_OK);
  tick(ap, t_next, &out);
  CHECK(dist3(out.p_ref, s0.p) < 1e-12 && dist3(out.v_ref, s0.v) < 1e-12);
  for (int i = 1; i <= 500; ++i) tick(ap, t_next + i * 1e-3, &out);
  CHECK(out.mode == FLATRATE_MODE_TRACKING);
  flatrate_sample s5;
  memset(&s5, 0, sizeof s5);
  s5.struct_size = sizeof s5;
  CHECK(flatrate_trajectory_sample(next, 0.5, &s5) == FLATRATE_OK);
  CHECK(dist3(out.p_ref, s5.p) < 1e-9); /* the new trajectory, 0.5 s in */
  flatrate_trajectory_destroy(next); /* the autopilot keeps its own copy */
  tick(ap, t_next + 0.501, &out);
  CHECK(out.mode == FLATRATE_MODE_TRACKING && dist3(out.p_ref, s5.p) < 0.01);
  /* bad start states */
  flatrate_plan_options bad = po2;
  bad.start_state[0] = 3.0; /* x velocity above the 2 m/s limit */
  flatrate_trajectory* none = NULL;
  CHECK(flatrate_trajectory_plan(wp2, 2, 3, &bad, &none) == FLATRATE_INFEASIBLE && none == NULL);
  CHECK(strstr(flatrate_last_error(), "velocity") != NULL);
  bad = po2;
  bad.start_state[1] = NAN; /* x acceleration free, but its jerk given */
  CHECK(flatrate_trajectory_plan(wp2, 2, 3, &bad, &none) == FLATRATE_INVALID_ARGUMENT && none == NULL);
  bad = po2;
  bad.start_state[5] = INFINITY;
  CHECK(flatrate_trajectory_plan(wp2, 2, 3, &bad, &none) == FLATRATE_INVALID_ARGUMENT && none == NULL);
  flatrate_reference rnan = r;
  rnan.j[1] = NAN;
  bad = po;
  CHECK(flatrate_plan_options_set_start(&bad, &rnan) == FLATRATE_INVALID_ARGUMENT && bad.start_given == 0);
  /* an ABI 0.4 caller: 128 bytes, no start state (planned from rest); set_start refuses it */
  bad = po2;
  bad.struct_size = 128;
  flatrate_trajectory* old = NULL;
  CHECK(flatrate_trajectory_plan(wp2, 2, 3, &bad, &old) == FLATRATE_OK);
  flatrate_sample so;
  memset(&so, 0, sizeof so);
  so.struct_size = sizeof so;
  CHECK(flatrate_trajectory_sample(old, 0.0, &so) == FLATRATE_OK);
  CHECK(so.v[0] == 0.0 && so.v[1] == 0.0 && so.v[2] == 0.0);
  CHECK(flatrate_plan_options_set_start(&bad, &r) == FLATRATE_INVALID_ARGUMENT);
  flatrate_trajectory_destroy(old);
  flatrate_trajectory_destroy(rest);
  flatrate_trajectory_destroy(first);
  flatrate_autopilot_destroy(ap);
  flatrate_vehicle_destroy(v);
  if (failures == 0) printf("c_api_replan_test: all checks passed\n");
  return failures == 0 ? 0 : 1;
}
