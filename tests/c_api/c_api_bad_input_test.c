/* The C ABI against stale, forged and mistyped handles, struct sizes at the edges of the
 * accepted range, and oversized requests (issue 13, findings 4, 12, 15). Compiled as C11.
 * The forged-pointer cases run last: before handles were checked they crashed. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "flatrate/flatrate.h"

static int failures = 0;
static int checks = 0;
#define CHECK(cond)                                                              \
  do {                                                                           \
    ++checks;                                                                    \
    if (!(cond)) {                                                               \
      fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond);   \
      ++failures;                                                                \
    }                                                                            \
  } while (0)
#define CHECK_ERROR(call, status, word)                                                        \
  do {                                                                                         \
    const int rc_ = (call);                                                                    \
    ++checks;                                                                                  \
    if (rc_ != (status) || strstr(flatrate_last_error(), (word)) == NULL) {                    \
      fprintf(stderr, "%s:%d: %s returned %d (%s) \"%s\", expected %d with \"%s\"\n", __FILE__, \
              __LINE__, #call, rc_, flatrate_status_name(rc_), flatrate_last_error(), (status), \
              (word));                                                                         \
      ++failures;                                                                              \
    }                                                                                          \
  } while (0)

static const double kSquare[5][3] = {{0, 0, 1}, {1.5, 0, 1}, {1.5, 1.5, 1}, {0, 1.5, 1}, {0, 0, 1}};

static flatrate_trajectory* plan_square(void) {
  flatrate_plan_options o;
  flatrate_plan_options_init(&o);
  o.max_velocity = 2;
  o.max_acceleration = 2.5;
  flatrate_trajectory* tr = NULL;
  CHECK(flatrate_trajectory_plan(&kSquare[0][0], 5, 3, &o, &tr) == FLATRATE_OK);
  return tr;
}

/* Finding 15: a handle used after destroy, destroyed twice, or of the wrong type. */
static void test_stale_handles(void) {
  flatrate_vehicle* v = NULL;
  CHECK(flatrate_vehicle_create_firefly(&v) == FLATRATE_OK);
  flatrate_vehicle_info info;
  info.struct_size = sizeof info;
  CHECK(flatrate_vehicle_get_info(v, &info) == FLATRATE_OK);
  CHECK(fabs(info.mass - 1.53) < 0.01);
  flatrate_controller* c = NULL;
  CHECK(flatrate_controller_create(v, NULL, &c) == FLATRATE_OK);
  CHECK(flatrate_vehicle_destroy(v) == FLATRATE_OK);
  /* v is stale now (a new allocation could reuse its address only for another vehicle,
   * and none is made before these calls). */
  info.mass = -1;
  CHECK_ERROR(flatrate_vehicle_get_info(v, &info), FLATRATE_INVALID_ARGUMENT, "not a live flatrate_vehicle");
  CHECK(info.mass == -1); /* nothing written */
  double n[6] = {0};
  const double u[4] = {0, 0, 0, 9.81};
  CHECK_ERROR(flatrate_vehicle_allocate(v, u, 0, n, 6, NULL), FLATRATE_INVALID_ARGUMENT, "vehicle is not a live");
  CHECK_ERROR(flatrate_vehicle_hover_speeds(v, n, 6), FLATRATE_INVALID_ARGUMENT, "not a live");
  flatrate_controller* c2 = NULL;
  CHECK_ERROR(flatrate_controller_create(v, NULL, &c2), FLATRATE_INVALID_ARGUMENT, "not a live");
  CHECK(c2 == NULL);
  CHECK_ERROR(flatrate_vehicle_destroy(v), FLATRATE_INVALID_ARGUMENT, "flatrate_vehicle_destroy");

  /* The controller copied the vehicle and lives on. */
  CHECK(flatrate_controller_reset(c) == FLATRATE_OK);
  CHECK(flatrate_controller_destroy(c) == FLATRATE_OK);
  CHECK_ERROR(flatrate_controller_reset(c), FLATRATE_INVALID_ARGUMENT, "not a live flatrate_controller");
  CHECK_ERROR(flatrate_controller_set_failure_mask(c, 1), FLATRATE_INVALID_ARGUMENT, "not a live");
  CHECK_ERROR(flatrate_controller_destroy(c), FLATRATE_INVALID_ARGUMENT, "not a live");

  flatrate_trajectory* tr = plan_square();
  CHECK(flatrate_trajectory_destroy(tr) == FLATRATE_OK);
  flatrate_trajectory_info ti;
  ti.struct_size = sizeof ti;
  CHECK_ERROR(flatrate_trajectory_get_info(tr, &ti), FLATRATE_INVALID_ARGUMENT, "not a live flatrate_trajectory");
  CHECK_ERROR(flatrate_trajectory_destroy(tr), FLATRATE_INVALID_ARGUMENT, "not a live");
}

/* A live handle of one type passed where another is expected. */
static void test_mistyped_handles(void) {
  flatrate_trajectory* tr = plan_square();
  flatrate_vehicle* v = NULL;
  CHECK(flatrate_vehicle_create_firefly(&v) == FLATRATE_OK);
  flatrate_vehicle_info info;
  info.struct_size = sizeof info;
  CHECK_ERROR(flatrate_vehicle_get_info((flatrate_vehicle*)(void*)tr, &info), FLATRATE_INVALID_ARGUMENT,
              "not a live flatrate_vehicle");
  CHECK_ERROR(flatrate_controller_reset((flatrate_controller*)(void*)v), FLATRATE_INVALID_ARGUMENT,
              "not a live flatrate_controller");
  CHECK_ERROR(flatrate_trajectory_destroy((flatrate_trajectory*)(void*)v), FLATRATE_INVALID_ARGUMENT, "not a live");
  CHECK(flatrate_vehicle_get_info(v, &info) == FLATRATE_OK); /* v is unharmed */
  CHECK(flatrate_vehicle_destroy(v) == FLATRATE_OK);
  CHECK(flatrate_trajectory_destroy(tr) == FLATRATE_OK);
}

/* Finding 12: count * 18 overflows int64_t; the message must not wrap. */
static void test_sample_count_overflow(void) {
  flatrate_trajectory* tr = plan_square();
  double out[18];
  const int64_t count = INT64_MAX / FLATRATE_SAMPLE_COLUMNS + 1;
  CHECK_ERROR(flatrate_trajectory_sample_uniform(tr, 0, 0.01, count, out, 18), FLATRATE_INVALID_ARGUMENT,
              "512409557603043101 samples need 512409557603043101 x 18");
  CHECK(strstr(flatrate_last_error(), "need -") == NULL);
  CHECK_ERROR(flatrate_trajectory_sample_uniform(tr, 0, 0.01, INT64_MAX, out, INT64_MAX), FLATRATE_INVALID_ARGUMENT,
              "x 18");
  CHECK_ERROR(flatrate_trajectory_sample_times(tr, out, INT64_MAX, out, 18), FLATRATE_INVALID_ARGUMENT, "x 18");
  flatrate_trajectory_destroy(tr);
}

/* Finding 4: limits so large that the plan's numbers overflow are an error, not inf. */
static void test_plan_overflow(void) {
  flatrate_plan_options o;
  flatrate_plan_options_init(&o);
  o.max_velocity = 1e300;
  flatrate_trajectory* tr = NULL;
  const int rc = flatrate_trajectory_plan(&kSquare[0][0], 5, 3, &o, &tr);
  if (rc == FLATRATE_OK && tr) { /* then every reported number must at least be finite */
    flatrate_trajectory_info info;
    info.struct_size = sizeof info;
    CHECK(flatrate_trajectory_get_info(tr, &info) == FLATRATE_OK);
    for (int k = 0; k < 4; ++k) CHECK(isfinite(info.max_norm[k]));
    CHECK(isfinite(info.cost) && isfinite(info.total_time) && info.total_time > 0);
    flatrate_trajectory_destroy(tr);
  } else {
    CHECK(tr == NULL);
    CHECK(rc == FLATRATE_NUMERICAL_ERROR || rc == FLATRATE_INVALID_ARGUMENT);
    CHECK(strlen(flatrate_last_error()) > 0);
  }
}

/* The maxima are certified on the first get_info. A plan whose numbers are finite can still
 * have maxima beyond double precision's squares: 1e100 m in 1e-20 s with the velocity cost
 * (cost 1.6e220, snap coefficients 1e240) has a squared jerk near 1e360. get_info then
 * writes everything, with +inf where nothing could be certified (never NaN), and says so. */
static void test_info_overflow(void) {
  const double w[2][3] = {{0, 0, 0}, {1e100, 0, 0}};
  const double T = 1e-20;
  flatrate_plan_options o;
  flatrate_plan_options_init(&o);
  o.cost = FLATRATE_COST_VELOCITY;
  o.order = 7;
  o.continuity = 3;
  o.rest = 3;
  o.segment_times = &T;
  o.num_segment_times = 1;
  flatrate_trajectory* tr = NULL;
  CHECK(flatrate_trajectory_plan(&w[0][0], 2, 3, &o, &tr) == FLATRATE_OK);
  if (!tr) return;
  flatrate_trajectory_info info;
  memset(&info, 0, sizeof info);
  info.struct_size = sizeof info;
  CHECK_ERROR(flatrate_trajectory_get_info(tr, &info), FLATRATE_NUMERICAL_ERROR, "maxima are not finite");
  CHECK(info.total_time == T && info.num_segments == 1 && isfinite(info.cost));
  /* the top speed is finite: that of the degree-7 smoothstep, 140/64 * 1e100 / 1e-20 */
  CHECK(fabs(info.max_norm[0] / (140.0 / 64.0 * 1e120) - 1) < 1e-9);
  for (int k = 0; k < 4; ++k) CHECK(!isnan(info.max_norm[k]) && info.max_norm[k] > 0);
  CHECK(isinf(info.max_norm[3]));
  for (int d = 0; d < 3; ++d) CHECK(!isnan(info.position_min[d]) && !isnan(info.position_max[d]));
  flatrate_trajectory_destroy(tr);
}

/* Struct sizes: the accepted range is [first published size, sizeof]: one field more than
 * sizeof, one less than the first size (flatrate_sample: 152 bytes in ABI 0.1, 160 since 0.5
 * appended yaw_acceleration) or a size that is not a multiple of 8 is refused, and nothing is
 * written; a 0.4 caller's 152 bytes are written up to its size only. */
static void test_struct_sizes(void) {
  flatrate_trajectory* tr = plan_square();
  flatrate_sample s;
  memset(&s, 0, sizeof s);
  s.struct_size = sizeof s;
  CHECK(flatrate_trajectory_sample(tr, 0.5, &s) == FLATRATE_OK && s.struct_size == sizeof s);
  CHECK(sizeof s == 160);
  s.struct_size = 152;
  s.yaw_acceleration = -7;
  CHECK(flatrate_trajectory_sample(tr, 0.5, &s) == FLATRATE_OK && s.struct_size == 152 && s.yaw_acceleration == -7);
  const uint64_t bad[4] = {sizeof s + 8, 144, sizeof s + 1, 0};
  for (int i = 0; i < 4; ++i) {
    s.struct_size = bad[i];
    s.t = -5;
    CHECK_ERROR(flatrate_trajectory_sample(tr, 0.5, &s), FLATRATE_INVALID_ARGUMENT, "flatrate_sample.struct_size");
    CHECK(s.t == -5);
  }
  flatrate_plan_options o;
  flatrate_plan_options_init(&o);
  o.max_velocity = 2;
  o.struct_size = sizeof o + 8; /* a header newer than the library */
  flatrate_trajectory* t2 = NULL;
  CHECK_ERROR(flatrate_trajectory_plan(&kSquare[0][0], 5, 3, &o, &t2), FLATRATE_INVALID_ARGUMENT,
              "flatrate_plan_options.struct_size is");
  CHECK(t2 == NULL);
  flatrate_trajectory_destroy(tr);
}

/* Forged pointers: never dereferenced. Before handles were checked these crashed. */
static void test_forged_handles(void) {
  double junk[64];
  memset(junk, 0xab, sizeof junk);
  flatrate_vehicle_info info;
  info.struct_size = sizeof info;
  CHECK_ERROR(flatrate_vehicle_get_info((const flatrate_vehicle*)(void*)junk, &info), FLATRATE_INVALID_ARGUMENT,
              "not a live");
  CHECK_ERROR(flatrate_vehicle_get_info((const flatrate_vehicle*)(uintptr_t)0x10, &info), FLATRATE_INVALID_ARGUMENT,
              "not a live");
  flatrate_command cmd;
  cmd.struct_size = sizeof cmd;
  CHECK_ERROR(flatrate_controller_step((flatrate_controller*)(uintptr_t)0xdeadbeef, NULL, NULL, 0.001, &cmd),
              FLATRATE_INVALID_ARGUMENT, "not a live flatrate_controller");
  double row[18];
  CHECK_ERROR(flatrate_trajectory_sample_uniform((const flatrate_trajectory*)(void*)junk, 0, 0.1, 1, row, 18),
              FLATRATE_INVALID_ARGUMENT, "not a live");
  CHECK_ERROR(flatrate_vehicle_destroy((flatrate_vehicle*)(void*)junk), FLATRATE_INVALID_ARGUMENT, "not a live");
}

int main(void) {
  test_stale_handles();
  test_mistyped_handles();
  test_sample_count_overflow();
  test_plan_overflow();
  test_info_overflow();
  test_struct_sizes();
  test_forged_handles();
  if (failures == 0) printf("c_api_bad_input_test: all %d checks passed\n", checks);
  else fprintf(stderr, "c_api_bad_input_test: %d of %d checks failed\n", failures, checks);
  return failures == 0 ? 0 : 1;
}
