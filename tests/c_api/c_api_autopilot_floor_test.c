/* The Autopilot through the C ABI, as plain C: the floor and the IMU clock (issue 27, N9 and
 * N10). hold() of a point below the floor is refused with INVALID_ARGUMENT and a message that
 * names the floor; ABI 0.4's options (floor, max_time_jump, imu_timeout) have their defaults,
 * are validated, and a caller of ABI 0.3 (struct_size 336) gets them too. One IMU sample
 * stamped 1e6 s ahead is refused and the samples after it are accepted. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "flatrate/flatrate.h"

static int failures = 0;
#define CHECK(cond)                                                   \
  do {                                                                \
    if (!(cond)) {                                                    \
      fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
      ++failures;                                                     \
    }                                                                 \
  } while (0)

int main(void) {
  flatrate_vehicle* v = NULL;
  CHECK(flatrate_vehicle_create_firefly(&v) == FLATRATE_OK);
  flatrate_autopilot_options o;
  CHECK(flatrate_autopilot_options_init(&o) == FLATRATE_OK);
  CHECK(o.floor == 0.0 && o.max_time_jump == 0.5 && o.imu_timeout == 0.05);
  flatrate_autopilot* ap = NULL;
  CHECK(flatrate_autopilot_create(v, &o, &ap) == FLATRATE_OK);
  const double q[4] = {1, 0, 0, 0}, start[3] = {0, 0, 1}, below[3] = {0, 0, -10}, ground[3] = {0, 0, 0};
  CHECK(flatrate_autopilot_initialize(ap, 0.0, start, q, NULL) == FLATRATE_OK);
  CHECK(flatrate_autopilot_hold(ap, below, 0.0) == FLATRATE_INVALID_ARGUMENT);
  CHECK(strstr(flatrate_last_error(), "below the floor") != NULL);
  CHECK(flatrate_autopilot_hold(ap, ground, 0.0) == FLATRATE_OK);
  /* the IMU clock: one sample 1e6 s ahead is refused, the next real one is not */
  const double w[3] = {0, 0, 0}, f[3] = {0, 0, 9.81};
  CHECK(flatrate_autopilot_imu(ap, 0.001, w, f) == FLATRATE_OK);
  CHECK(flatrate_autopilot_imu(ap, 1e6, w, f) == FLATRATE_INVALID_ARGUMENT);
  CHECK(flatrate_autopilot_imu(ap, 0.002, w, f) == FLATRATE_OK);
  flatrate_autopilot_output out;
  memset(&out, 0, sizeof out);
  out.struct_size = sizeof out;
  flatrate_autopilot_tick(ap, 0.002, &out);
  CHECK((out.autopilot_flags & FLATRATE_AP_CLOCK_JUMP) != 0 && out.rejected_events == 1);
  CHECK(flatrate_autopilot_destroy(ap) == FLATRATE_OK);
  /* a floor of -inf: no check; NaN and bad time options are refused */
  o.floor = -INFINITY;
  CHECK(flatrate_autopilot_create(v, &o, &ap) == FLATRATE_OK);
  CHECK(flatrate_autopilot_hold(ap, below, 0.0) == FLATRATE_OK);
  CHECK(flatrate_autopilot_destroy(ap) == FLATRATE_OK);
  o.floor = NAN;
  CHECK(flatrate_autopilot_create(v, &o, &ap) == FLATRATE_INVALID_ARGUMENT);
  CHECK(strstr(flatrate_last_error(), "floor") != NULL);
  flatrate_autopilot_options_init(&o);
  o.max_time_jump = 0.0;
  CHECK(flatrate_autopilot_create(v, &o, &ap) == FLATRATE_INVALID_ARGUMENT);
  flatrate_autopilot_options_init(&o);
  o.imu_timeout = -1.0;
  CHECK(flatrate_autopilot_create(v, &o, &ap) == FLATRATE_INVALID_ARGUMENT);
  /* seconds to the C++ options' integer microseconds: NaN and infinity named, a duration that
     rounds to 0 us refused as out of range, one that rounds to 1 us taken */
  flatrate_autopilot_options_init(&o);
  o.imu_timeout = NAN;
  CHECK(flatrate_autopilot_create(v, &o, &ap) == FLATRATE_INVALID_ARGUMENT);
  CHECK(strstr(flatrate_last_error(), "imu_timeout") != NULL);
  flatrate_autopilot_options_init(&o);
  o.pose_timeout = INFINITY;
  CHECK(flatrate_autopilot_create(v, &o, &ap) == FLATRATE_INVALID_ARGUMENT);
  CHECK(strstr(flatrate_last_error(), "pose_timeout") != NULL);
  flatrate_autopilot_options_init(&o);
  o.failure_detection_time = 4e-7;
  CHECK(flatrate_autopilot_create(v, &o, &ap) == FLATRATE_INVALID_ARGUMENT);
  CHECK(strstr(flatrate_last_error(), "failure_detection_time") != NULL);
  flatrate_autopilot_options_init(&o);
  o.failure_detection_time = 6e-7;
  CHECK(flatrate_autopilot_create(v, &o, &ap) == FLATRATE_OK);
  CHECK(flatrate_autopilot_destroy(ap) == FLATRATE_OK);
  /* an ABI 0.3 caller (no floor field): the default floor applies */
  flatrate_autopilot_options_init(&o);
  o.floor = -INFINITY; /* beyond its struct_size: not read */
  o.struct_size = 336;
  CHECK(flatrate_autopilot_create(v, &o, &ap) == FLATRATE_OK);
  CHECK(flatrate_autopilot_hold(ap, below, 0.0) == FLATRATE_INVALID_ARGUMENT);
  CHECK(flatrate_autopilot_destroy(ap) == FLATRATE_OK);
  flatrate_vehicle_destroy(v);
  if (failures == 0) printf("c_api_autopilot_floor_test: all checks passed\n");
  return failures == 0 ? 0 : 1;
}
