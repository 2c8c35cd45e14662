/* The limits the vehicle has through the C ABI, as plain C (issue 25 part 6): plan options with
 * thrust_min, thrust_max and body_rate_max (ABI 0.6), filled by flatrate_plan_options_set_vehicle
 * from the FireFly or given directly; the plan sampled densely keeps |a + g e_z| and
 * |j| / |a + g e_z| within them. Bad input: negative, NaN, a thrust limit below g (INFEASIBLE,
 * thrust named), bad margins, a dead vehicle, an ABI 0.5 options struct (264 bytes: planned without
 * the limits; set_vehicle refuses it), vehicle limits with fixed segment times. */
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

/* Worst ratios over 20001 samples: max c / thrust_max, max thrust_min / c, max |j| / c / rate. */
static void worst(const flatrate_trajectory* tr, const flatrate_plan_options* o, double* hi, double* lo, double* rate) {
  flatrate_trajectory_info info;
  memset(&info, 0, sizeof info);
  info.struct_size = sizeof info;
  CHECK(flatrate_trajectory_get_info(tr, &info) == FLATRATE_OK);
  *hi = *lo = *rate = 0;
  for (int i = 0; i <= 20000; ++i) {
    flatrate_sample s;
    memset(&s, 0, sizeof s);
    s.struct_size = sizeof s;
    CHECK(flatrate_trajectory_sample(tr, info.total_time * i / 20000.0, &s) == FLATRATE_OK);
    const double c = sqrt(s.a[0] * s.a[0] + s.a[1] * s.a[1] + (s.a[2] + 9.81) * (s.a[2] + 9.81));
    const double j = sqrt(s.j[0] * s.j[0] + s.j[1] * s.j[1] + s.j[2] * s.j[2]);
    if (o->thrust_max > 0 && c / o->thrust_max > *hi) *hi = c / o->thrust_max;
    if (o->thrust_min > 0 && o->thrust_min / c > *lo) *lo = o->thrust_min / c;
    if (o->body_rate_max > 0 && j / c / o->body_rate_max > *rate) *rate = j / c / o->body_rate_max;
  }
}

int main(void) {
  const double wp[12] = {0, 0, 1, 4, 1, 2, 5, -3, 1.2, 0, 0, 1};
  flatrate_vehicle* v = NULL;
  CHECK(flatrate_vehicle_create_firefly(&v) == FLATRATE_OK);
  flatrate_plan_options po;
  flatrate_plan_options_init(&po);
  CHECK(sizeof po == 288 && po.thrust_min == 0 && po.thrust_max == 0 && po.body_rate_max == 0);
  CHECK(flatrate_plan_options_set_vehicle(&po, v, FLATRATE_THRUST_MARGIN, FLATRATE_BODY_RATE_MARGIN) == FLATRATE_OK);
  CHECK(po.thrust_max > 9.81 && po.thrust_min > 0 && po.thrust_min < 9.81 && po.body_rate_max > 0);
  flatrate_trajectory* tr = NULL;
  CHECK(flatrate_trajectory_plan(wp, 4, 3, &po, &tr) == FLATRATE_OK);
  double hi, lo, rate;
  if (tr) {
    worst(tr, &po, &hi, &lo, &rate);
    CHECK(hi <= 1 + 1e-6 && lo <= 1 + 1e-6 && rate <= 1 + 1e-6);
    CHECK(hi > 0.99 || lo > 0.99 || rate > 0.99); /* one binds */
  }
  /* given directly, tight */
  flatrate_plan_options pt;
  flatrate_plan_options_init(&pt);
  pt.thrust_max = 1.2 * 9.81;
  pt.thrust_min = 0.8 * 9.81;
  pt.body_rate_max = 0.5;
  flatrate_trajectory* tight = NULL;
  CHECK(flatrate_trajectory_plan(wp, 4, 3, &pt, &tight) == FLATRATE_OK);
  if (tight) {
    worst(tight, &pt, &hi, &lo, &rate);
    CHECK(hi <= 1 + 1e-6 && lo <= 1 + 1e-6 && rate <= 1 + 1e-6);
  }
  /* bad input, each with its status and message; *out untouched */
  flatrate_trajectory* none = NULL;
  flatrate_plan_options bad = pt;
  bad.thrust_max = -1;
  CHECK(flatrate_trajectory_plan(wp, 4, 3, &bad, &none) == FLATRATE_INVALID_ARGUMENT && none == NULL);
  CHECK(strstr(flatrate_last_error(), "thrust_max") != NULL);
  bad = pt;
  bad.body_rate_max = NAN;
  CHECK(flatrate_trajectory_plan(wp, 4, 3, &bad, &none) == FLATRATE_INVALID_ARGUMENT && none == NULL);
  CHECK(strstr(flatrate_last_error(), "body_rate") != NULL);
  bad = pt;
  bad.thrust_max = 9.0;
  CHECK(flatrate_trajectory_plan(wp, 4, 3, &bad, &none) == FLATRATE_INFEASIBLE && none == NULL);
  CHECK(strstr(flatrate_last_error(), "thrust limit") != NULL);
  bad = pt;
  bad.thrust_min = 10.0;
  CHECK(flatrate_trajectory_plan(wp, 4, 3, &bad, &none) == FLATRATE_INFEASIBLE && none == NULL);
  CHECK(strstr(flatrate_last_error(), "minimum thrust") != NULL);
  bad = pt;
  const double times[3] = {1, 1, 1};
  bad.segment_times = times;
  bad.num_segment_times = 3;
  CHECK(flatrate_trajectory_plan(wp, 4, 3, &bad, &none) == FLATRATE_INVALID_ARGUMENT && none == NULL);
  CHECK(strstr(flatrate_last_error(), "time allocation") != NULL);
  bad = pt;
  CHECK(flatrate_plan_options_set_vehicle(&bad, v, 0.9, 0.5) == FLATRATE_INFEASIBLE);
  CHECK(strstr(flatrate_last_error(), "thrust range") != NULL && bad.thrust_max == pt.thrust_max);
  CHECK(flatrate_plan_options_set_vehicle(&bad, v, -0.1, 0.5) == FLATRATE_INVALID_ARGUMENT);
  CHECK(flatrate_plan_options_set_vehicle(&bad, v, 0.2, 1.5) == FLATRATE_INVALID_ARGUMENT);
  CHECK(flatrate_plan_options_set_vehicle(&bad, v, NAN, 0.5) == FLATRATE_INVALID_ARGUMENT);
  CHECK(flatrate_plan_options_set_vehicle(NULL, v, 0.2, 0.5) == FLATRATE_INVALID_ARGUMENT);
  CHECK(flatrate_plan_options_set_vehicle(&bad, NULL, 0.2, 0.5) == FLATRATE_INVALID_ARGUMENT);
  /* an ABI 0.5 caller: 264 bytes, no vehicle limits (planned without them); set_vehicle refuses it */
  bad = pt;
  bad.struct_size = 264;
  flatrate_trajectory* old = NULL;
  CHECK(flatrate_trajectory_plan(wp, 4, 3, &bad, &old) == FLATRATE_INVALID_ARGUMENT); /* no limit at all then */
  bad.max_velocity = 2;
  CHECK(flatrate_trajectory_plan(wp, 4, 3, &bad, &old) == FLATRATE_OK);
  CHECK(flatrate_plan_options_set_vehicle(&bad, v, 0.2, 0.5) == FLATRATE_INVALID_ARGUMENT);
  CHECK(strstr(flatrate_last_error(), "0.6") != NULL);
  flatrate_trajectory_destroy(old);
  flatrate_trajectory_destroy(tight);
  flatrate_trajectory_destroy(tr);
  flatrate_vehicle_destroy(v);
  CHECK(flatrate_plan_options_set_vehicle(&po, v, 0.2, 0.5) == FLATRATE_INVALID_ARGUMENT); /* dead vehicle */
  if (failures == 0) printf("c_api_vehicle_limits_test: all checks passed\n");
  return failures == 0 ? 0 : 1;
}
