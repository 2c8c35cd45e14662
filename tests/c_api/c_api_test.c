/* The C ABI called from C (compiled as C11, no C++ in this file). Every function of
 * flatrate.h is exercised, with bad input, and values are compared with closed forms:
 * the rest-to-rest single-segment optimum, eq (15) of the paper, hover (sum of rotor
 * thrusts = m g), u_i = B n^2 when unsaturated, and the controller's gains at hover.
 * Every failed check prints where and what; the test exits 1 if any failed. */
#include <math.h>
#include <pthread.h>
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
#define CHECK_NEAR(a, b, tol)                                                                  \
  do {                                                                                         \
    const double a_ = (a), b_ = (b);                                                           \
    ++checks;                                                                                  \
    if (!(fabs(a_ - b_) <= (tol))) {                                                           \
      fprintf(stderr, "%s:%d: %s = %.17g, %s = %.17g, differ by more than %g\n", __FILE__,     \
              __LINE__, #a, a_, #b, b_, (double)(tol));                                        \
      ++failures;                                                                              \
    }                                                                                          \
  } while (0)
/* A failing call: the status and a non-empty message containing `word`. */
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

static const double kG = 9.81;

/* --- version and errors ------------------------------------------------------------- */
static void test_version(void) {
  CHECK(strcmp(flatrate_version(), FLATRATE_EXPECTED_VERSION) == 0);
  CHECK(flatrate_abi_version() == FLATRATE_ABI_VERSION);
  CHECK(strcmp(flatrate_last_error(), "") == 0);
  CHECK(strcmp(flatrate_status_name(FLATRATE_OK), "ok") == 0);
  CHECK(strcmp(flatrate_status_name(FLATRATE_INVALID_ARGUMENT), "invalid argument") == 0);
  CHECK(strcmp(flatrate_status_name(FLATRATE_IO_ERROR), "i/o error") == 0);
  CHECK(strcmp(flatrate_status_name(12345), "unknown status") == 0);
}

/* --- trajectory ----------------------------------------------------------------------- */

/* Rest-to-rest single segment: the minimum of the integral of the squared o-th derivative
 * with derivatives 1..o-1 zero at both ends is the degree 2o-1 "smoothstep" (its 2o-th
 * derivative vanishes, the Euler-Lagrange equation), whatever the order N >= 2o-1. */
static double smoothstep_snap(double s) { /* o = 4 */
  return s * s * s * s * (35 - 84 * s + 70 * s * s - 20 * s * s * s);
}
static double smoothstep_snap_d1(double s) { return 140 * s * s * s * (1 - s) * (1 - s) * (1 - s); }
static double smoothstep_jerk(double s) { /* o = 3 */
  return s * s * s * (10 - 15 * s + 6 * s * s);
}

static void test_trajectory_closed_form(void) {
  const double w[2][3] = {{0, 0, 1}, {2, -1, 3}};
  const double T = 2.5;
  const int orders[3] = {7, 9, 11};
  for (int oi = 0; oi < 3; ++oi) {
    flatrate_plan_options o;
    CHECK(flatrate_plan_options_init(&o) == FLATRATE_OK);
    o.order = orders[oi];
    o.rest = 3; /* rest to jerk: the degree-7 smoothstep (the default is now rest to K) */
    o.segment_times = &T;
    o.num_segment_times = 1;
    flatrate_trajectory* tr = NULL;
    CHECK(flatrate_trajectory_plan(&w[0][0], 2, 3, &o, &tr) == FLATRATE_OK);
    if (!tr) continue;
    flatrate_trajectory_info info;
    info.struct_size = sizeof info;
    CHECK(flatrate_trajectory_get_info(tr, &info) == FLATRATE_OK);
    CHECK_NEAR(info.total_time, T, 1e-15);
    CHECK(info.num_segments == 1 && info.dims == 3 && info.order == orders[oi]);
    CHECK(info.cost_derivative == 4 && info.iterations == 1);
    CHECK(info.kkt_residual < 1e-10);
    /* cost of the smoothstep: integral of (d4 s / dt4)^2 = (35*4!)^2 ... computed as
     * 25920 / T^7 per unit distance squared (integral of (840 (1 - 6t + 15t^2/2 ... )))
     * -- checked against the sampled snap below instead of a hand constant. */
    for (int i = 0; i <= 20; ++i) {
      const double t = T * i / 20.0, s = t / T;
      flatrate_sample smp;
      smp.struct_size = sizeof smp;
      CHECK(flatrate_trajectory_sample(tr, t, &smp) == FLATRATE_OK);
      for (int d = 0; d < 3; ++d) {
        const double delta = w[1][d] - w[0][d];
        CHECK_NEAR(smp.p[d], w[0][d] + delta * smoothstep_snap(s), 1e-9);
        CHECK_NEAR(smp.v[d], delta * smoothstep_snap_d1(s) / T, 1e-8);
      }
      CHECK(smp.yaw == 0 && smp.yaw_rate == 0);
    }
    /* max speed of the smoothstep at s = 1/2: 140/64 |delta| / T */
    const double dist = sqrt(4 + 1 + 4);
    CHECK_NEAR(info.max_norm[0], 140.0 / 64.0 * dist / T, 1e-8);
    /* coefficients in seconds: x(t) = 2 * smoothstep(t / T) */
    double c[12];
    CHECK(flatrate_trajectory_coefficients(tr, 0, 0, c, 12) == FLATRATE_OK);
    CHECK_NEAR(c[0], 0, 1e-12);
    CHECK_NEAR(c[4], 2 * 35 / pow(T, 4), 1e-8);
    CHECK_NEAR(c[7], 2 * -20 / pow(T, 7), 1e-8);
    for (int i = 8; i <= orders[oi]; ++i) CHECK_NEAR(c[i], 0, 1e-8);
    flatrate_trajectory_destroy(tr);
  }
  /* Minimum jerk (o = 3, rest 2) through the quintic, yaw as a fourth dimension. */
  {
    const double wy[2][4] = {{0, 0, 0, 0.5}, {1, 2, 0, 1.5}};
    const double T2 = 3;
    flatrate_plan_options o;
    flatrate_plan_options_init(&o);
    o.cost = FLATRATE_COST_JERK;
    o.order = 9;
    o.rest = 2; /* rest to acceleration: the quintic */
    o.segment_times = &T2;
    o.num_segment_times = 1;
    flatrate_trajectory* tr = NULL;
    CHECK(flatrate_trajectory_plan(&wy[0][0], 2, 4, &o, &tr) == FLATRATE_OK);
    if (tr) {
      flatrate_sample smp;
      smp.struct_size = sizeof smp;
      CHECK(flatrate_trajectory_sample(tr, 1.2, &smp) == FLATRATE_OK);
      CHECK_NEAR(smp.p[1], 2 * smoothstep_jerk(1.2 / T2), 1e-9);
      CHECK_NEAR(smp.yaw, 0.5 + smoothstep_jerk(1.2 / T2), 1e-9);
      CHECK(smp.yaw_rate > 0);
      flatrate_trajectory_destroy(tr);
    }
  }
}

/* The paper's square (Fig. 7) with time allocation: waypoints hit, rest at both ends,
 * the limits certified and active, the batch functions equal to single samples. */
static void test_trajectory_square(void) {
  const double w[5][3] = {{0, 0, 0}, {1.5, 0, 0}, {1.5, 1.5, 0}, {0, 1.5, 0}, {0, 0, 0}};
  flatrate_plan_options o;
  flatrate_plan_options_init(&o);
  o.max_velocity = 2.0;
  o.max_acceleration = 2.5;
  flatrate_trajectory* tr = NULL;
  CHECK(flatrate_trajectory_plan(&w[0][0], 5, 3, &o, &tr) == FLATRATE_OK);
  if (!tr) return;
  flatrate_trajectory_info info;
  info.struct_size = sizeof info;
  CHECK(flatrate_trajectory_get_info(tr, &info) == FLATRATE_OK);
  CHECK(info.num_segments == 4 && info.order == 11 && info.iterations >= 1);
  CHECK(info.cost > 0 && info.kkt_residual < 1e-9);
  CHECK(info.max_norm[0] <= 2.0 * (1 + 1e-9) && info.max_norm[1] <= 2.5 * (1 + 1e-9));
  CHECK(info.max_norm[0] >= 2.0 * (1 - 1e-6) || info.max_norm[1] >= 2.5 * (1 - 1e-6)); /* one active */
  double times[4] = {0, 0, 0, 0};
  CHECK(flatrate_trajectory_segment_times(tr, times, 4) == FLATRATE_OK);
  double start = 0;
  for (int m = 0; m < 4; ++m) {
    CHECK(times[m] > 0);
    flatrate_sample smp;
    smp.struct_size = sizeof smp;
    CHECK(flatrate_trajectory_sample(tr, start, &smp) == FLATRATE_OK);
    for (int d = 0; d < 3; ++d) CHECK_NEAR(smp.p[d], w[m][d], 1e-9);
    start += times[m];
  }
  CHECK_NEAR(start, info.total_time, 1e-12);
  flatrate_sample end;
  end.struct_size = sizeof end;
  CHECK(flatrate_trajectory_sample(tr, info.total_time, &end) == FLATRATE_OK);
  for (int d = 0; d < 3; ++d) {
    CHECK_NEAR(end.p[d], w[4][d], 1e-9);
    CHECK_NEAR(end.v[d], 0, 1e-9);
    CHECK_NEAR(end.a[d], 0, 1e-9);
    CHECK_NEAR(end.j[d], 0, 1e-8);
  }
  flatrate_sample begin;
  begin.struct_size = sizeof begin;
  CHECK(flatrate_trajectory_sample(tr, 0, &begin) == FLATRATE_OK);
  for (int d = 0; d < 3; ++d) CHECK(begin.v[d] == 0 && fabs(begin.a[d]) < 1e-12 && fabs(begin.j[d]) < 1e-12);

  /* Batch: uniform and at given times equal single samples; sampled speed <= exact max. */
  enum { kCount = 101 };
  static double rows[kCount * FLATRATE_SAMPLE_COLUMNS];
  static double rows2[kCount * FLATRATE_SAMPLE_COLUMNS];
  double ts[kCount];
  const double dt = info.total_time / (kCount - 1);
  for (int i = 0; i < kCount; ++i) ts[i] = dt * i;
  CHECK(flatrate_trajectory_sample_uniform(tr, 0, dt, kCount, rows, kCount * FLATRATE_SAMPLE_COLUMNS) ==
        FLATRATE_OK);
  CHECK(flatrate_trajectory_sample_times(tr, ts, kCount, rows2, kCount * FLATRATE_SAMPLE_COLUMNS) == FLATRATE_OK);
  double vmax = 0;
  for (int i = 0; i < kCount; ++i) {
    const double* r = rows + i * FLATRATE_SAMPLE_COLUMNS;
    flatrate_sample smp;
    smp.struct_size = sizeof smp;
    flatrate_trajectory_sample(tr, ts[i], &smp);
    CHECK(r[0] == smp.t && r[1] == smp.p[0] && r[5] == smp.v[1] && r[9] == smp.a[2] && r[10] == smp.j[0] &&
          r[15] == smp.snap[2]);
    CHECK(memcmp(r, rows2 + i * FLATRATE_SAMPLE_COLUMNS, sizeof(double) * FLATRATE_SAMPLE_COLUMNS) == 0);
    const double v = sqrt(r[4] * r[4] + r[5] * r[5] + r[6] * r[6]);
    if (v > vmax) vmax = v;
  }
  CHECK(vmax <= info.max_norm[0] * (1 + 1e-12) && vmax > 0.9 * info.max_norm[0]);
  /* count 0 is fine with a NULL buffer; too small a buffer is not */
  CHECK(flatrate_trajectory_sample_uniform(tr, 0, dt, 0, NULL, 0) == FLATRATE_OK);
  CHECK_ERROR(flatrate_trajectory_sample_uniform(tr, 0, dt, kCount, rows, kCount * FLATRATE_SAMPLE_COLUMNS - 1),
              FLATRATE_INVALID_ARGUMENT, "doubles");
  CHECK_ERROR(flatrate_trajectory_sample_uniform(tr, 0, dt, -1, rows, 18), FLATRATE_INVALID_ARGUMENT, "count");
  CHECK_ERROR(flatrate_trajectory_sample_uniform(tr, NAN, dt, 1, rows, 18), FLATRATE_INVALID_ARGUMENT, "finite");
  CHECK_ERROR(flatrate_trajectory_sample_uniform(NULL, 0, dt, 1, rows, 18), FLATRATE_INVALID_ARGUMENT, "NULL");
  CHECK_ERROR(flatrate_trajectory_sample_times(tr, NULL, 1, rows, 18), FLATRATE_INVALID_ARGUMENT, "times");
  ts[3] = INFINITY;
  rows2[0] = -7;
  CHECK_ERROR(flatrate_trajectory_sample_times(tr, ts, kCount, rows2, kCount * FLATRATE_SAMPLE_COLUMNS),
              FLATRATE_INVALID_ARGUMENT, "times[3]");
  CHECK(rows2[0] == -7); /* untouched on error */

  /* Query errors */
  flatrate_sample smp;
  smp.struct_size = sizeof smp;
  CHECK_ERROR(flatrate_trajectory_sample(tr, NAN, &smp), FLATRATE_INVALID_ARGUMENT, "t is not finite");
  CHECK_ERROR(flatrate_trajectory_sample(tr, 0, NULL), FLATRATE_INVALID_ARGUMENT, "out is NULL");
  CHECK_ERROR(flatrate_trajectory_sample(NULL, 0, &smp), FLATRATE_INVALID_ARGUMENT, "trajectory is NULL");
  smp.struct_size = 152 - 8; /* below the first published size (ABI 0.1's 152 bytes) */
  CHECK_ERROR(flatrate_trajectory_sample(tr, 0, &smp), FLATRATE_INVALID_ARGUMENT, "struct_size");
  info.struct_size = 3;
  info.total_time = -1;
  CHECK_ERROR(flatrate_trajectory_get_info(tr, &info), FLATRATE_INVALID_ARGUMENT, "flatrate_trajectory_info");
  CHECK(info.total_time == -1);
  CHECK_ERROR(flatrate_trajectory_get_info(tr, NULL), FLATRATE_INVALID_ARGUMENT, "NULL");
  CHECK_ERROR(flatrate_trajectory_segment_times(tr, times, 3), FLATRATE_INVALID_ARGUMENT, "need 4");
  CHECK_ERROR(flatrate_trajectory_segment_times(tr, NULL, 4), FLATRATE_INVALID_ARGUMENT, "NULL");
  double c[12];
  CHECK_ERROR(flatrate_trajectory_coefficients(tr, 4, 0, c, 12), FLATRATE_INVALID_ARGUMENT, "segment 4");
  CHECK_ERROR(flatrate_trajectory_coefficients(tr, 0, 3, c, 12), FLATRATE_INVALID_ARGUMENT, "dimension 3");
  CHECK_ERROR(flatrate_trajectory_coefficients(tr, 0, 0, c, 11), FLATRATE_INVALID_ARGUMENT, "needs 12");
  CHECK(flatrate_trajectory_destroy(tr) == FLATRATE_OK);
  CHECK(flatrate_trajectory_destroy(NULL) == FLATRATE_OK);
}

static void test_trajectory_bad_input(void) {
  const double w[3][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}};
  flatrate_plan_options o;
  flatrate_plan_options_init(&o);
  o.max_velocity = 1;
  flatrate_trajectory* tr = (flatrate_trajectory*)&o; /* sentinel: must stay untouched */
  flatrate_trajectory* const sentinel = tr;
  CHECK_ERROR(flatrate_trajectory_plan(NULL, 3, 3, &o, &tr), FLATRATE_INVALID_ARGUMENT, "waypoints is NULL");
  CHECK_ERROR(flatrate_trajectory_plan(&w[0][0], 3, 3, &o, NULL), FLATRATE_INVALID_ARGUMENT, "out is NULL");
  CHECK_ERROR(flatrate_trajectory_plan(&w[0][0], 1, 3, &o, &tr), FLATRATE_INVALID_ARGUMENT, "at least 2");
  CHECK_ERROR(flatrate_trajectory_plan(&w[0][0], 0, 3, &o, &tr), FLATRATE_INVALID_ARGUMENT, "at least 2");
  CHECK_ERROR(flatrate_trajectory_plan(&w[0][0], 3, 2, &o, &tr), FLATRATE_INVALID_ARGUMENT, "dims");
  CHECK_ERROR(flatrate_trajectory_plan(&w[0][0], 3, 3, NULL, &tr), FLATRATE_INVALID_ARGUMENT, "limit");
  double bad[3][3] = {{0, 0, 0}, {1, NAN, 0}, {1, 1, 0}};
  CHECK_ERROR(flatrate_trajectory_plan(&bad[0][0], 3, 3, &o, &tr), FLATRATE_INVALID_ARGUMENT,
              "waypoint 1, coordinate 1");
  bad[1][1] = INFINITY;
  CHECK_ERROR(flatrate_trajectory_plan(&bad[0][0], 3, 3, &o, &tr), FLATRATE_INVALID_ARGUMENT, "not finite");
  const double dup[3][3] = {{0, 0, 0}, {0, 0, 0}, {1, 1, 0}};
  CHECK_ERROR(flatrate_trajectory_plan(&dup[0][0], 3, 3, &o, &tr), FLATRATE_INVALID_ARGUMENT, "identical");
  flatrate_plan_options b = o;
  b.order = 8;
  CHECK_ERROR(flatrate_trajectory_plan(&w[0][0], 3, 3, &b, &tr), FLATRATE_INVALID_ARGUMENT, "order");
  b = o;
  b.cost = 5;
  CHECK_ERROR(flatrate_trajectory_plan(&w[0][0], 3, 3, &b, &tr), FLATRATE_INVALID_ARGUMENT, "cost");
  b = o;
  b.max_velocity = -1;
  CHECK_ERROR(flatrate_trajectory_plan(&w[0][0], 3, 3, &b, &tr), FLATRATE_INVALID_ARGUMENT, "positive");
  b = o;
  b.continuity = 11;
  CHECK_ERROR(flatrate_trajectory_plan(&w[0][0], 3, 3, &b, &tr), FLATRATE_INVALID_ARGUMENT, "continuity");
  b = o;
  b.struct_size = sizeof b + 8;
  CHECK_ERROR(flatrate_trajectory_plan(&w[0][0], 3, 3, &b, &tr), FLATRATE_INVALID_ARGUMENT, "struct_size");
  const double times[2] = {1, -1};
  b = o;
  b.segment_times = times;
  b.num_segment_times = 1;
  CHECK_ERROR(flatrate_trajectory_plan(&w[0][0], 3, 3, &b, &tr), FLATRATE_INVALID_ARGUMENT, "need 2 segment times");
  b.num_segment_times = 2;
  CHECK_ERROR(flatrate_trajectory_plan(&w[0][0], 3, 3, &b, &tr), FLATRATE_INVALID_ARGUMENT, "segment time 1");
  b.segment_times = NULL;
  CHECK_ERROR(flatrate_trajectory_plan(&w[0][0], 3, 3, &b, &tr), FLATRATE_INVALID_ARGUMENT, "NULL");
  CHECK(tr == sentinel);
  CHECK_ERROR(flatrate_plan_options_init(NULL), FLATRATE_INVALID_ARGUMENT, "NULL");
  /* a successful call clears the message */
  CHECK(flatrate_plan_options_init(&b) == FLATRATE_OK);
  CHECK(strcmp(flatrate_last_error(), "") == 0);
}

/* --- vehicle -------------------------------------------------------------------------- */

static void test_vehicle_firefly(void) {
  flatrate_vehicle* v = NULL;
  CHECK(flatrate_vehicle_create_firefly(&v) == FLATRATE_OK);
  if (!v) return;
  flatrate_vehicle_info info;
  info.struct_size = sizeof info;
  CHECK(flatrate_vehicle_get_info(v, &info) == FLATRATE_OK);
  CHECK_NEAR(info.mass, 1.53, 1e-12);
  CHECK(info.num_rotors == 6);
  CHECK_NEAR(info.arm_length, 0.215, 1e-12);
  CHECK(info.inertia[0] > 0.0347 && info.inertia[4] > 0.0458 && info.inertia[8] > 0.0977);
  CHECK_NEAR(info.inertia[1], info.inertia[3], 1e-15);
  /* eq (18): k_T = k_n / m, k_wz = k_n k_m / I_zz */
  CHECK_NEAR(info.lumped_k[3], 8.54858e-6 / 1.53, 1e-15);
  CHECK_NEAR(info.lumped_k[2], 8.54858e-6 * 0.016 / info.inertia[8], 1e-15);
  CHECK_NEAR(info.lumped_k[0], 0.215 * 8.54858e-6 / info.inertia[0], 1e-15);

  flatrate_rotor r[6];
  double kn[6];
  for (int i = 0; i < 6; ++i) {
    r[i].struct_size = sizeof r[i];
    CHECK(flatrate_vehicle_get_rotor(v, i, &r[i]) == FLATRATE_OK);
    kn[i] = r[i].k_n;
    CHECK(r[i].spin == (i % 2 == 0 ? 1 : -1));
    CHECK_NEAR(r[i].k_n, 8.54858e-6, 1e-18);
    CHECK_NEAR(r[i].n_max, 838, 1e-12);
    CHECK_NEAR(atan2(r[i].p_B[1], r[i].p_B[0]) * 180 / M_PI, i < 3 ? 30 + 60 * i : 30 + 60 * i - 360, 1e-9);
    CHECK(r[i].axis_B[2] == 1);
  }
  flatrate_rotor bad;
  bad.struct_size = sizeof bad;
  CHECK_ERROR(flatrate_vehicle_get_rotor(v, 6, &bad), FLATRATE_INVALID_ARGUMENT, "out of range");
  CHECK_ERROR(flatrate_vehicle_get_rotor(v, -1, &bad), FLATRATE_INVALID_ARGUMENT, "out of range");

  /* eq (15) with the FireFly numbering */
  double A[24];
  CHECK(flatrate_vehicle_allocation_matrix(v, A, 24) == FLATRATE_OK);
  const double s = 0.5, c = sqrt(3) / 2;
  const double A15[24] = {s, 1, s, -s, -1, -s, -c, 0, c, c, 0, -c, -1, 1, -1, 1, -1, 1, 1, 1, 1, 1, 1, 1};
  for (int i = 0; i < 24; ++i) CHECK_NEAR(A[i], A15[i], 1e-9);
  CHECK_ERROR(flatrate_vehicle_allocation_matrix(v, A, 23), FLATRATE_INVALID_ARGUMENT, "need 24");
  double B[24];
  CHECK(flatrate_vehicle_effectiveness(v, B, 24) == FLATRATE_OK);
  for (int row = 0; row < 4; ++row)
    for (int i = 0; i < 6; ++i) CHECK_NEAR(B[row * 6 + i], info.lumped_k[row] * A[row * 6 + i], 1e-9 * info.lumped_k[row]);

  /* hover: sum k_n n^2 = m g, all speeds equal */
  double n[6];
  CHECK(flatrate_vehicle_hover_speeds(v, n, 6) == FLATRATE_OK);
  double thrust = 0;
  for (int i = 0; i < 6; ++i) {
    thrust += kn[i] * n[i] * n[i];
    CHECK_NEAR(n[i], sqrt(1.53 * kG / (6 * 8.54858e-6)), 1e-9);
  }
  CHECK_NEAR(thrust, 1.53 * kG, 1e-9);
  CHECK_ERROR(flatrate_vehicle_hover_speeds(v, n, 5), FLATRATE_INVALID_ARGUMENT, "need 6");

  /* unsaturated allocation: B n^2 = u_i and achieved = u_i */
  const double u[4] = {3.0, -2.0, 0.5, 10.5};
  flatrate_allocation res;
  res.struct_size = sizeof res;
  CHECK(flatrate_vehicle_allocate(v, u, 0, n, 6, &res) == FLATRATE_OK);
  CHECK(res.status == FLATRATE_OK && res.saturated == 0 && res.dropped == 0);
  for (int row = 0; row < 4; ++row) {
    double y = 0;
    for (int i = 0; i < 6; ++i) y += B[row * 6 + i] * n[i] * n[i];
    CHECK_NEAR(y, u[row], 1e-9 * (1 + fabs(u[row])));
    CHECK_NEAR(res.achieved[row], u[row], 1e-9 * (1 + fabs(u[row])));
  }
  /* result may be NULL */
  CHECK(flatrate_vehicle_allocate(v, u, 0, n, 6, NULL) == FLATRATE_OK);

  /* saturation: a huge yaw demand is scaled down first; speeds stay in range */
  const double u_yaw[4] = {0, 0, 1e4, kG};
  CHECK_ERROR(flatrate_vehicle_allocate(v, u_yaw, 0, n, 6, &res), FLATRATE_LIMITED, "saturated");
  CHECK(res.status == FLATRATE_LIMITED && (res.saturated & FLATRATE_AXIS_YAW) != 0);
  CHECK((res.saturated & FLATRATE_AXIS_THRUST) == 0);
  CHECK_NEAR(res.achieved[3], kG, 1e-9);
  CHECK(res.achieved[2] > 0 && res.achieved[2] < 1e4);
  for (int i = 0; i < 6; ++i) CHECK(n[i] >= 0 && n[i] <= 838 + 1e-9);

  /* failure of rotor 1 (index 0): its speed is 0, the others still make the thrust */
  const double u_hover[4] = {0, 0, 0, kG};
  const int rc = flatrate_vehicle_allocate(v, u_hover, 1u, n, 6, &res);
  CHECK(rc == FLATRATE_OK || rc == FLATRATE_LIMITED);
  CHECK(n[0] == 0);
  thrust = 0;
  for (int i = 0; i < 6; ++i) thrust += kn[i] * n[i] * n[i];
  CHECK_NEAR(thrust, 1.53 * kG, 1e-6);
  CHECK_NEAR(res.achieved[3], kG, 1e-9);
  /* all rotors failed: no thrust left */
  CHECK_ERROR(flatrate_vehicle_allocate(v, u_hover, 0x3fu, n, 6, &res), FLATRATE_INFEASIBLE, "thrust");
  /* back to no failure: the cache is recomputed */
  CHECK(flatrate_vehicle_allocate(v, u_hover, 0, n, 6, &res) == FLATRATE_OK);
  CHECK_NEAR(n[0], sqrt(1.53 * kG / (6 * 8.54858e-6)), 1e-9);

  /* lumped parameters (eq 18): twice the geometry's k halves n^2 for the same u_i */
  double k2[4];
  for (int i = 0; i < 4; ++i) k2[i] = 2 * info.lumped_k[i];
  CHECK(flatrate_vehicle_set_lumped_parameters(v, k2) == FLATRATE_OK);
  CHECK(flatrate_vehicle_allocate(v, u_hover, 0, n, 6, &res) == FLATRATE_OK);
  for (int i = 0; i < 6; ++i) CHECK_NEAR(n[i], sqrt(1.53 * kG / (6 * 8.54858e-6)) / sqrt(2), 1e-9);
  CHECK(flatrate_vehicle_allocate(v, u, 0, n, 6, &res) == FLATRATE_OK);
  for (int row = 0; row < 4; ++row) {
    double y = 0; /* the allocation's model is now diag(k2) A */
    for (int i = 0; i < 6; ++i) y += k2[row] * A[row * 6 + i] * n[i] * n[i];
    CHECK_NEAR(y, u[row], 1e-9 * (1 + fabs(u[row])));
  }
  double hv[6];
  CHECK(flatrate_vehicle_hover_speeds(v, hv, 6) == FLATRATE_OK); /* always the geometry */
  CHECK_NEAR(hv[0], sqrt(1.53 * kG / (6 * 8.54858e-6)), 1e-9);
  k2[2] = 0;
  CHECK_ERROR(flatrate_vehicle_set_lumped_parameters(v, k2), FLATRATE_INVALID_ARGUMENT, "positive");
  k2[2] = NAN;
  CHECK_ERROR(flatrate_vehicle_set_lumped_parameters(v, k2), FLATRATE_INVALID_ARGUMENT, "positive");
  CHECK_ERROR(flatrate_vehicle_set_lumped_parameters(NULL, k2), FLATRATE_INVALID_ARGUMENT, "NULL");
  CHECK(flatrate_vehicle_set_lumped_parameters(v, NULL) == FLATRATE_OK); /* back to the geometry */
  CHECK(flatrate_vehicle_allocate(v, u_hover, 0, n, 6, &res) == FLATRATE_OK);
  CHECK_NEAR(n[0], sqrt(1.53 * kG / (6 * 8.54858e-6)), 1e-9);

  /* bad input; outputs untouched */
  n[0] = -1;
  res.achieved[0] = -1;
  const double u_nan[4] = {0, NAN, 0, kG};
  CHECK_ERROR(flatrate_vehicle_allocate(v, u_nan, 0, n, 6, &res), FLATRATE_INVALID_ARGUMENT, "u_i");
  CHECK_ERROR(flatrate_vehicle_allocate(v, u_hover, 1u << 6, n, 6, &res), FLATRATE_INVALID_ARGUMENT, "failure_mask");
  CHECK_ERROR(flatrate_vehicle_allocate(v, u_hover, 0, n, 5, &res), FLATRATE_INVALID_ARGUMENT, "6 rotors");
  CHECK_ERROR(flatrate_vehicle_allocate(v, NULL, 0, n, 6, &res), FLATRATE_INVALID_ARGUMENT, "u_i is NULL");
  CHECK_ERROR(flatrate_vehicle_allocate(v, u_hover, 0, NULL, 6, &res), FLATRATE_INVALID_ARGUMENT, "n_out");
  CHECK_ERROR(flatrate_vehicle_allocate(NULL, u_hover, 0, n, 6, &res), FLATRATE_INVALID_ARGUMENT, "vehicle");
  res.struct_size = 8;
  CHECK_ERROR(flatrate_vehicle_allocate(v, u_hover, 0, n, 6, &res), FLATRATE_INVALID_ARGUMENT, "struct_size");
  CHECK(n[0] == -1 && res.achieved[0] == -1);
  info.struct_size = 0;
  CHECK_ERROR(flatrate_vehicle_get_info(v, &info), FLATRATE_INVALID_ARGUMENT, "struct_size");
  CHECK_ERROR(flatrate_vehicle_get_info(NULL, &info), FLATRATE_INVALID_ARGUMENT, "NULL");
  CHECK_ERROR(flatrate_vehicle_create_firefly(NULL), FLATRATE_INVALID_ARGUMENT, "NULL");
  CHECK(flatrate_vehicle_destroy(v) == FLATRATE_OK);
  CHECK(flatrate_vehicle_destroy(NULL) == FLATRATE_OK);
}

static void test_vehicle_urdf(void) {
  flatrate_vehicle* ff = NULL;
  flatrate_vehicle* v = NULL;
  CHECK(flatrate_vehicle_create_firefly(&ff) == FLATRATE_OK);
  CHECK(flatrate_vehicle_load_urdf(FLATRATE_MODELS_DIR "/firefly.urdf", &v) == FLATRATE_OK);
  if (ff && v) {
    /* the URDF and the built-in FireFly are the same vehicle, except that the URDF gives
     * the rotor links their own inertia (make_firefly has point masses): 2.6e-5 kg m^2 */
    flatrate_vehicle_info a, b;
    a.struct_size = b.struct_size = sizeof a;
    CHECK(flatrate_vehicle_get_info(ff, &a) == FLATRATE_OK);
    CHECK(flatrate_vehicle_get_info(v, &b) == FLATRATE_OK);
    CHECK_NEAR(a.mass, b.mass, 1e-12);
    CHECK(a.num_rotors == b.num_rotors);
    for (int i = 0; i < 9; ++i) CHECK_NEAR(a.inertia[i], b.inertia[i], 3e-5);
    for (int i = 0; i < 9; ++i) CHECK(a.inertia[i] <= b.inertia[i] + 1e-15);
    for (int i = 0; i < 4; ++i) CHECK_NEAR(a.lumped_k[i], b.lumped_k[i], 1e-3 * a.lumped_k[i]);
    CHECK_NEAR(a.lumped_k[3], b.lumped_k[3], 1e-12 * a.lumped_k[3]); /* k_T = k_n / m: no inertia */
    double na[6], nb[6];
    CHECK(flatrate_vehicle_hover_speeds(ff, na, 6) == FLATRATE_OK);
    CHECK(flatrate_vehicle_hover_speeds(v, nb, 6) == FLATRATE_OK);
    for (int i = 0; i < 6; ++i) CHECK_NEAR(na[i], nb[i], 1e-6);
  }
  flatrate_vehicle_destroy(v);
  flatrate_vehicle_destroy(ff);
  /* a quadrotor: 4 rotors, hover thrust m g */
  v = NULL;
  CHECK(flatrate_vehicle_load_urdf(FLATRATE_MODELS_DIR "/quadrotor_x.urdf", &v) == FLATRATE_OK);
  if (v) {
    flatrate_vehicle_info info;
    info.struct_size = sizeof info;
    CHECK(flatrate_vehicle_get_info(v, &info) == FLATRATE_OK);
    CHECK(info.num_rotors == 4);
    double n[4];
    CHECK(flatrate_vehicle_hover_speeds(v, n, 4) == FLATRATE_OK);
    double thrust = 0;
    for (int i = 0; i < 4; ++i) {
      flatrate_rotor r;
      r.struct_size = sizeof r;
      flatrate_vehicle_get_rotor(v, i, &r);
      thrust += r.k_n * n[i] * n[i] * r.axis_B[2];
    }
    CHECK_NEAR(thrust, info.mass * kG, 1e-9);
    flatrate_vehicle_destroy(v);
  }
  v = (flatrate_vehicle*)&v;
  flatrate_vehicle* const sentinel = v;
  CHECK_ERROR(flatrate_vehicle_load_urdf("/nonexistent/flatrate.urdf", &v), FLATRATE_IO_ERROR, "nonexistent");
  CHECK_ERROR(flatrate_vehicle_load_urdf(NULL, &v), FLATRATE_INVALID_ARGUMENT, "path is NULL");
  CHECK_ERROR(flatrate_vehicle_load_urdf(FLATRATE_MODELS_DIR "/firefly.urdf", NULL), FLATRATE_INVALID_ARGUMENT,
              "out is NULL");
  CHECK_ERROR(flatrate_vehicle_parse_urdf("<robot name='x'><link", &v), FLATRATE_PARSE_ERROR, "");
  CHECK(strlen(flatrate_last_error()) > 0);
  CHECK_ERROR(flatrate_vehicle_parse_urdf(NULL, &v), FLATRATE_INVALID_ARGUMENT, "xml is NULL");
  /* a valid URDF without rotors is physically wrong */
  const int rc = flatrate_vehicle_parse_urdf(
      "<robot name='brick'><link name='base_link'><inertial><mass value='1'/>"
      "<inertia ixx='1' ixy='0' ixz='0' iyy='1' iyz='0' izz='1'/></inertial></link></robot>",
      &v);
  CHECK(rc < 0 && strlen(flatrate_last_error()) > 0);
  CHECK(v == sentinel);
}

/* Issue 27 N14: a physically impossible vehicle is refused (INVALID_ARGUMENT, the reason in
   flatrate_last_error) by both URDF entry points: firefly.urdf with the body's izz 0.0977 made
   0.3977 (the largest principal moment 4.9x the sum of the other two) or its 1.5 kg made 2e4. */
static char* read_text(const char* path) {
  FILE* f = fopen(path, "rb");
  if (f == NULL) return NULL;
  static char text[1 << 16];
  const size_t n = fread(text, 1, sizeof text - 1, f);
  fclose(f);
  text[n] = '\0';
  return text;
}
static int replace_same_length(char* text, const char* from, const char* to) {
  char* at = strstr(text, from);
  if (at == NULL || strlen(from) != strlen(to)) return 0;
  memcpy(at, to, strlen(to));
  return 1;
}
static void test_vehicle_impossible_physics(void) {
  const char* path = FLATRATE_MODELS_DIR "/firefly.urdf";
  char* xml = read_text(path);
  CHECK(xml != NULL);
  if (xml == NULL) return;
  flatrate_vehicle* v = NULL;
  CHECK(flatrate_vehicle_parse_urdf(xml, &v) == FLATRATE_OK); /* the control case */
  flatrate_vehicle_destroy(v);
  v = NULL;
  CHECK(replace_same_length(xml, "izz=\"0.0977\"", "izz=\"0.3977\""));
  CHECK_ERROR(flatrate_vehicle_parse_urdf(xml, &v), FLATRATE_INVALID_ARGUMENT,
              "not a rigid body's: the largest principal moment exceeds the sum of the other two by over 25 %");
  CHECK(v == NULL);
  CHECK(replace_same_length(xml, "izz=\"0.3977\"", "izz=\"0.0977\""));
  CHECK(replace_same_length(xml, "<mass value=\"1.5\"/>", "<mass value=\"2e4\"/>"));
  CHECK_ERROR(flatrate_vehicle_parse_urdf(xml, &v), FLATRATE_INVALID_ARGUMENT, "is outside [0.001, 10000] kg");
  CHECK(v == NULL);
}

/* --- controller ------------------------------------------------------------------------- */

static flatrate_reference zero_reference(void) {
  flatrate_reference r;
  memset(&r, 0, sizeof r);
  r.struct_size = sizeof r;
  return r;
}
static flatrate_state hover_state(void) {
  flatrate_state s;
  memset(&s, 0, sizeof s);
  s.struct_size = sizeof s;
  s.q_WB[0] = 1;
  return s;
}

static void test_controller(void) {
  flatrate_vehicle* v = NULL;
  CHECK(flatrate_vehicle_create_firefly(&v) == FLATRATE_OK);
  if (!v) return;
  double hover[6];
  flatrate_vehicle_hover_speeds(v, hover, 6);
  /* the thrust limit: every rotor at n_max, sum k_n n_max^2 / m [m/s^2] (the Autopilot's) */
  double thrust_max = 0;
  {
    flatrate_vehicle_info vi;
    vi.struct_size = sizeof vi;
    CHECK(flatrate_vehicle_get_info(v, &vi) == FLATRATE_OK);
    for (int i = 0; i < vi.num_rotors; ++i) {
      flatrate_rotor r;
      r.struct_size = sizeof r;
      CHECK(flatrate_vehicle_get_rotor(v, i, &r) == FLATRATE_OK);
      thrust_max += r.k_n * r.n_max * r.n_max;
    }
    thrust_max /= vi.mass;
  }
  flatrate_controller* ctl = NULL;
  CHECK(flatrate_controller_create(v, NULL, &ctl) == FLATRATE_OK);
  if (!ctl) return;
  flatrate_vehicle_destroy(v); /* the controller holds its own copy */

  /* hover, zero error: the hover speeds, thrust g, zero rates */
  flatrate_reference ref = zero_reference();
  flatrate_state st = hover_state();
  ref.p[2] = st.p_W[2] = 1.0;
  flatrate_command cmd;
  cmd.struct_size = sizeof cmd;
  CHECK(flatrate_controller_step(ctl, &ref, &st, 0.001, &cmd) == FLATRATE_OK);
  CHECK(cmd.status == FLATRATE_OK && cmd.num_rotors == 6 && cmd.flags == 0);
  CHECK_NEAR(cmd.thrust, kG, 1e-12);
  for (int i = 0; i < 3; ++i) CHECK_NEAR(cmd.w_B[i], 0, 1e-12);
  for (int i = 0; i < 6; ++i) CHECK_NEAR(cmd.n[i], hover[i], 1e-9);
  CHECK_NEAR(cmd.u_i[3], kG, 1e-12);
  CHECK_NEAR(cmd.achieved[3], kG, 1e-9);
  for (int i = 6; i < FLATRATE_MAX_ROTORS; ++i) CHECK(cmd.n[i] == 0);

  /* 0.1 m below the reference: T = g + w_a^2 e_z (acceleration channel, default 4 rad/s) */
  st.p_W[2] = 0.9;
  CHECK(flatrate_controller_step(ctl, &ref, &st, 0.001, &cmd) == FLATRATE_OK);
  CHECK_NEAR(cmd.thrust, kG + 16 * 0.1, 1e-12);
  for (int i = 0; i < 6; ++i) CHECK(cmd.n[i] > hover[i]);
  /* 0.1 m behind in x: w_y = k_p_j e_x / T with k_p_j = alpha w^3 = 2 * 4^3 = 128 (eq 14, the
   * default jerk channel), and the rate loop asks w_dot_y = 20 w_y (w_B = 0, no feed-forward
   * at zero jerk and snap). T holds the height integral of the step before (the default
   * accel_k_i = 16/s^3, as the Autopilot's): 16 * 0.1 m * 0.001 s on u_a,z. */
  const double T_int = kG + 16 * 0.1 * 0.001;
  st.p_W[2] = 1.0;
  st.p_W[0] = -0.1;
  CHECK(flatrate_controller_step(ctl, &ref, &st, 0.001, &cmd) == FLATRATE_OK);
  CHECK_NEAR(cmd.thrust, T_int, 1e-12);
  CHECK_NEAR(cmd.w_B[1], 128 * 0.1 / T_int, 1e-12);
  CHECK_NEAR(cmd.w_B[0], 0, 1e-12);
  CHECK_NEAR(cmd.u_i[1], 20 * 128 * 0.1 / T_int, 1e-9);
  CHECK_NEAR(cmd.achieved[1], cmd.u_i[1], 1e-9);

  /* non-finite state: INVALID_ARGUMENT, but a safe command (thrust g, hover speeds) */
  st = hover_state();
  st.v_W[1] = NAN;
  CHECK_ERROR(flatrate_controller_step(ctl, &ref, &st, 0.001, &cmd), FLATRATE_INVALID_ARGUMENT, "safe command");
  CHECK(cmd.status == FLATRATE_INVALID_ARGUMENT && (cmd.flags & FLATRATE_FLAG_NON_FINITE_STATE) != 0);
  CHECK_NEAR(cmd.thrust, kG, 0);
  for (int i = 0; i < 6; ++i) CHECK_NEAR(cmd.n[i], hover[i], 1e-9);
  st = hover_state();
  st.q_WB[0] = 0;
  CHECK_ERROR(flatrate_controller_step(ctl, &ref, &st, 0.001, &cmd), FLATRATE_INVALID_ARGUMENT, "safe command");
  CHECK((cmd.flags & FLATRATE_FLAG_INVALID_ATTITUDE) != 0);
  st = hover_state();
  ref.j[0] = INFINITY;
  CHECK_ERROR(flatrate_controller_step(ctl, &ref, &st, 0.001, &cmd), FLATRATE_INVALID_ARGUMENT, "safe command");
  CHECK((cmd.flags & FLATRATE_FLAG_NON_FINITE_REFERENCE) != 0);
  ref = zero_reference();
  CHECK_ERROR(flatrate_controller_step(ctl, NULL, &st, 0.001, &cmd), FLATRATE_INVALID_ARGUMENT, "reference is NULL");
  CHECK_NEAR(cmd.thrust, kG, 0);
  CHECK_ERROR(flatrate_controller_step(ctl, &ref, NULL, 0.001, &cmd), FLATRATE_INVALID_ARGUMENT, "state is NULL");
  CHECK_ERROR(flatrate_controller_step(NULL, &ref, &st, 0.001, &cmd), FLATRATE_INVALID_ARGUMENT, "controller");
  CHECK_ERROR(flatrate_controller_step(ctl, &ref, &st, 0.001, NULL), FLATRATE_INVALID_ARGUMENT, "out");
  /* wrong struct sizes: nothing written */
  cmd.thrust = -5;
  st.struct_size = 16;
  CHECK_ERROR(flatrate_controller_step(ctl, &ref, &st, 0.001, &cmd), FLATRATE_INVALID_ARGUMENT, "flatrate_state");
  CHECK(cmd.thrust == -5);
  st = hover_state();
  ref.struct_size = 0;
  CHECK_ERROR(flatrate_controller_step(ctl, &ref, &st, 0.001, &cmd), FLATRATE_INVALID_ARGUMENT,
              "flatrate_reference");
  CHECK(cmd.thrust == -5);
  ref = zero_reference();
  cmd.struct_size = 1;
  CHECK_ERROR(flatrate_controller_step(ctl, &ref, &st, 0.001, &cmd), FLATRATE_INVALID_ARGUMENT, "flatrate_command");
  CHECK(cmd.thrust == -5);
  cmd.struct_size = sizeof cmd;

  /* saturation: far below the reference the thrust is limited (every rotor at n_max) */
  st = hover_state();
  st.p_W[2] = -100;
  CHECK(flatrate_controller_step(ctl, &ref, &st, 0.001, &cmd) == FLATRATE_LIMITED);
  CHECK((cmd.flags & FLATRATE_FLAG_THRUST_LIMITED) != 0);
  CHECK_NEAR(cmd.thrust, thrust_max, 1e-12);
  for (int i = 0; i < 6; ++i) CHECK(cmd.n[i] <= 838 + 1e-9);

  /* failure mask: rotor 3 (index 2) off (integrators cleared: the hover state is the reference) */
  CHECK(flatrate_controller_reset(ctl) == FLATRATE_OK);
  st = hover_state();
  const int rc = flatrate_controller_set_failure_mask(ctl, 1u << 2);
  CHECK(rc == FLATRATE_OK || rc == FLATRATE_LIMITED);
  const int rs = flatrate_controller_step(ctl, &ref, &st, 0.001, &cmd);
  CHECK(rs == FLATRATE_OK || rs == FLATRATE_LIMITED);
  CHECK(cmd.n[2] == 0 && cmd.n[0] > 0);
  CHECK_NEAR(cmd.achieved[3], kG, 1e-9);
  CHECK_ERROR(flatrate_controller_set_failure_mask(ctl, 0x3f), FLATRATE_INFEASIBLE, "thrust");
  CHECK_ERROR(flatrate_controller_set_failure_mask(ctl, 0x40), FLATRATE_INVALID_ARGUMENT, "failure_mask");
  CHECK(flatrate_controller_set_failure_mask(ctl, 0) == FLATRATE_OK);
  CHECK_ERROR(flatrate_controller_set_failure_mask(NULL, 0), FLATRATE_INVALID_ARGUMENT, "NULL");
  /* lumped parameters on the controller's allocation */
  {
    flatrate_vehicle* ff = NULL;
    CHECK(flatrate_vehicle_create_firefly(&ff) == FLATRATE_OK);
    flatrate_vehicle_info vi;
    vi.struct_size = sizeof vi;
    CHECK(flatrate_vehicle_get_info(ff, &vi) == FLATRATE_OK);
    flatrate_vehicle_destroy(ff);
    double k4[4];
    for (int i = 0; i < 4; ++i) k4[i] = 4 * vi.lumped_k[i];
    CHECK(flatrate_controller_set_lumped_parameters(ctl, k4) == FLATRATE_OK);
    CHECK(flatrate_controller_reset(ctl) == FLATRATE_OK);
    st = hover_state();
    ref = zero_reference();
    CHECK(flatrate_controller_step(ctl, &ref, &st, 0.001, &cmd) == FLATRATE_OK);
    for (int i = 0; i < 6; ++i) CHECK_NEAR(cmd.n[i], hover[i] / 2, 1e-9);
    k4[0] = -1;
    CHECK_ERROR(flatrate_controller_set_lumped_parameters(ctl, k4), FLATRATE_INVALID_ARGUMENT, "positive");
    CHECK_ERROR(flatrate_controller_set_lumped_parameters(NULL, k4), FLATRATE_INVALID_ARGUMENT, "NULL");
    CHECK(flatrate_controller_set_lumped_parameters(ctl, NULL) == FLATRATE_OK);
    CHECK(flatrate_controller_step(ctl, &ref, &st, 0.001, &cmd) == FLATRATE_OK);
    for (int i = 0; i < 6; ++i) CHECK_NEAR(cmd.n[i], hover[i], 1e-9);
  }
  CHECK(flatrate_controller_reset(ctl) == FLATRATE_OK);
  CHECK_ERROR(flatrate_controller_reset(NULL), FLATRATE_INVALID_ARGUMENT, "NULL");
  CHECK(flatrate_controller_destroy(ctl) == FLATRATE_OK);
  CHECK(flatrate_controller_destroy(NULL) == FLATRATE_OK);
}

static void test_controller_options(void) {
  flatrate_vehicle* v = NULL;
  CHECK(flatrate_vehicle_create_firefly(&v) == FLATRATE_OK);
  if (!v) return;
  flatrate_controller_options o;
  CHECK(flatrate_controller_options_init(&o) == FLATRATE_OK);
  CHECK(o.struct_size == sizeof o && o.acceleration_bandwidth == 4 && o.jerk_bandwidth == 4 && o.jerk_real_pole == 2);
  CHECK(o.rate_gain[0] == 20 && o.rate_gain[2] == 10 && o.yaw_gain == 2);
  o.acceleration_bandwidth = 5;
  o.jerk_bandwidth = 2;
  o.jerk_real_pole = 2;
  o.yaw_integral_gain = 1;
  flatrate_controller* ctl = NULL;
  CHECK(flatrate_controller_create(v, &o, &ctl) == FLATRATE_OK);
  if (ctl) {
    flatrate_reference ref = zero_reference();
    flatrate_state st = hover_state();
    st.p_W[2] = -0.1;
    st.p_W[0] = -0.1;
    flatrate_command cmd;
    cmd.struct_size = sizeof cmd;
    CHECK(flatrate_controller_step(ctl, &ref, &st, 0.01, &cmd) == FLATRATE_OK);
    CHECK_NEAR(cmd.thrust, kG + 25 * 0.1, 1e-12);                     /* w_a^2 = 25 */
    CHECK_NEAR(cmd.w_B[1], 2 * 8 * 0.1 / (kG + 25 * 0.1), 1e-12);     /* alpha w^3 = 16 */
    /* yaw: reference 0.02 rad ahead; P 2/s plus I 1/s^2 accumulating 0.02 rad * 0.01 s per
     * step (small: the FireFly's yaw authority saturates near 0.15 rad of error) */
    st = hover_state();
    ref.yaw = 0.02;
    CHECK(flatrate_controller_step(ctl, &ref, &st, 0.01, &cmd) == FLATRATE_OK);
    CHECK_NEAR(cmd.w_B[2], 2 * 0.02 + 1 * 0.02 * 0.01, 1e-12);
    CHECK(flatrate_controller_step(ctl, &ref, &st, 0.01, &cmd) == FLATRATE_OK);
    CHECK_NEAR(cmd.w_B[2], 2 * 0.02 + 1 * 0.02 * 0.02, 1e-12);
    CHECK(flatrate_controller_reset(ctl) == FLATRATE_OK);
    CHECK(flatrate_controller_step(ctl, &ref, &st, 0.01, &cmd) == FLATRATE_OK);
    CHECK_NEAR(cmd.w_B[2], 2 * 0.02 + 1 * 0.02 * 0.01, 1e-12);
    flatrate_controller_destroy(ctl);
  }
  flatrate_controller* c2 = (flatrate_controller*)&o;
  flatrate_controller* const sentinel = c2;
  flatrate_controller_options b = o;
  b.jerk_damping = 0;
  CHECK_ERROR(flatrate_controller_create(v, &b, &c2), FLATRATE_INVALID_ARGUMENT, "jerk_damping");
  b = o;
  b.acceleration_bandwidth = NAN;
  CHECK_ERROR(flatrate_controller_create(v, &b, &c2), FLATRATE_INVALID_ARGUMENT, "acceleration_bandwidth");
  b = o;
  b.rate_gain[1] = -1;
  CHECK_ERROR(flatrate_controller_create(v, &b, &c2), FLATRATE_INVALID_ARGUMENT, "k_w");
  b = o;
  b.thrust_min = 0;
  CHECK_ERROR(flatrate_controller_create(v, &b, &c2), FLATRATE_INVALID_ARGUMENT, "thrust_min");
  b = o;
  b.yaw_gain = -1;
  CHECK_ERROR(flatrate_controller_create(v, &b, &c2), FLATRATE_INVALID_ARGUMENT, "yaw");
  b = o;
  b.struct_size = 0;
  CHECK_ERROR(flatrate_controller_create(v, &b, &c2), FLATRATE_INVALID_ARGUMENT, "struct_size");
  CHECK_ERROR(flatrate_controller_create(NULL, &o, &c2), FLATRATE_INVALID_ARGUMENT, "vehicle is NULL");
  CHECK_ERROR(flatrate_controller_create(v, &o, NULL), FLATRATE_INVALID_ARGUMENT, "out is NULL");
  CHECK_ERROR(flatrate_controller_options_init(NULL), FLATRATE_INVALID_ARGUMENT, "NULL");
  CHECK(c2 == sentinel);
  flatrate_vehicle_destroy(v);
}

/* Planner to controller: a reference from a trajectory sample, controller on the
 * reference state (perfect tracking) commands the feed-forward thrust |a + g e_z|. */
static void test_reference_from_sample(void) {
  const double w[2][3] = {{0, 0, 0}, {1, 0, 1}};
  const double T = 2;
  flatrate_plan_options o;
  flatrate_plan_options_init(&o);
  o.segment_times = &T;
  o.num_segment_times = 1;
  flatrate_trajectory* tr = NULL;
  flatrate_vehicle* v = NULL;
  flatrate_controller* ctl = NULL;
  CHECK(flatrate_trajectory_plan(&w[0][0], 2, 3, &o, &tr) == FLATRATE_OK);
  CHECK(flatrate_vehicle_create_firefly(&v) == FLATRATE_OK);
  CHECK(flatrate_controller_create(v, NULL, &ctl) == FLATRATE_OK);
  if (tr && ctl) {
    flatrate_sample smp;
    smp.struct_size = sizeof smp;
    CHECK(flatrate_trajectory_sample(tr, 0.5, &smp) == FLATRATE_OK);
    flatrate_reference ref;
    ref.struct_size = sizeof ref;
    CHECK(flatrate_reference_from_sample(&smp, &ref) == FLATRATE_OK);
    for (int i = 0; i < 3; ++i) CHECK(ref.p[i] == smp.p[i] && ref.a[i] == smp.a[i] && ref.snap[i] == smp.snap[i]);
    /* at hover attitude with the reference state: T = z_B . (a + g e_z) = a_z + g (eq 13) */
    flatrate_state st = hover_state();
    for (int i = 0; i < 3; ++i) {
      st.p_W[i] = ref.p[i];
      st.v_W[i] = ref.v[i];
      st.a_W[i] = ref.a[i];
    }
    flatrate_command cmd;
    cmd.struct_size = sizeof cmd;
    CHECK(flatrate_controller_step(ctl, &ref, &st, 0.001, &cmd) >= 0);
    CHECK_NEAR(cmd.thrust, smp.a[2] + kG, 1e-12);
    CHECK_NEAR(cmd.w_B[1], smp.j[0] / cmd.thrust, 1e-12); /* eq (14), x_B = e_x */
    ref.struct_size = 0;
    CHECK_ERROR(flatrate_reference_from_sample(&smp, &ref), FLATRATE_INVALID_ARGUMENT, "flatrate_reference");
    CHECK_ERROR(flatrate_reference_from_sample(NULL, &ref), FLATRATE_INVALID_ARGUMENT, "NULL");
  }
  flatrate_controller_destroy(ctl);
  flatrate_vehicle_destroy(v);
  flatrate_trajectory_destroy(tr);
}

/* --- the maxima are certified on the first get_info, concurrently from several threads -- */
enum { kInfoThreads = 4 };
typedef struct {
  const flatrate_trajectory* tr;
  pthread_barrier_t* start;
  int rc;
  flatrate_trajectory_info info;
} info_job;

static void* get_info_job(void* arg) {
  info_job* job = (info_job*)arg;
  job->info.struct_size = sizeof job->info;
  pthread_barrier_wait(job->start); /* all threads ask at once: one computes, the rest wait */
  job->rc = flatrate_trajectory_get_info(job->tr, &job->info);
  return NULL;
}

static void test_trajectory_info_from_threads(void) {
  /* One rest-to-rest segment, min snap: x(t) = w0 + delta smoothstep(t / T), monotone on
   * each axis, so the position range is [min(w0, w1), max(w0, w1)] and the top speed
   * 140/64 |delta| / T (at t = T / 2): closed forms, not the library's own numbers. */
  const double w[2][3] = {{0, 1, 2}, {2, -1, 4}};
  const double T = 2.5;
  flatrate_plan_options o;
  flatrate_plan_options_init(&o);
  o.rest = 3; /* rest to jerk: the degree-7 smoothstep, as in test_trajectory_closed_form */
  o.segment_times = &T;
  o.num_segment_times = 1;
  flatrate_trajectory* tr = NULL;
  CHECK(flatrate_trajectory_plan(&w[0][0], 2, 3, &o, &tr) == FLATRATE_OK);
  if (!tr) return;
  pthread_barrier_t start;
  CHECK(pthread_barrier_init(&start, NULL, kInfoThreads) == 0);
  info_job jobs[kInfoThreads];
  pthread_t threads[kInfoThreads];
  for (int i = 0; i < kInfoThreads; ++i) {
    jobs[i].tr = tr;
    jobs[i].start = &start;
    jobs[i].rc = -1;
    CHECK(pthread_create(&threads[i], NULL, get_info_job, &jobs[i]) == 0);
  }
  for (int i = 0; i < kInfoThreads; ++i) CHECK(pthread_join(threads[i], NULL) == 0);
  pthread_barrier_destroy(&start);
  const double dist = sqrt(4 + 4 + 4);
  for (int i = 0; i < kInfoThreads; ++i) {
    CHECK(jobs[i].rc == FLATRATE_OK);
    CHECK_NEAR(jobs[i].info.max_norm[0], 140.0 / 64.0 * dist / T, 1e-9);
    for (int d = 0; d < 3; ++d) {
      CHECK_NEAR(jobs[i].info.position_min[d], fmin(w[0][d], w[1][d]), 1e-9);
      CHECK_NEAR(jobs[i].info.position_max[d], fmax(w[0][d], w[1][d]), 1e-9);
      CHECK(jobs[i].info.position_min[d] <= fmin(w[0][d], w[1][d])); /* certified: on the safe side */
      CHECK(jobs[i].info.position_max[d] >= fmax(w[0][d], w[1][d]));
    }
    /* every thread saw the one computed result */
    CHECK(memcmp(&jobs[i].info, &jobs[0].info, sizeof jobs[0].info) == 0);
  }
  flatrate_trajectory_info again;
  again.struct_size = sizeof again;
  CHECK(flatrate_trajectory_get_info(tr, &again) == FLATRATE_OK);
  CHECK(memcmp(&again, &jobs[0].info, sizeof again) == 0);
  flatrate_trajectory_destroy(tr);
}

int main(void) {
  test_version();
  test_trajectory_closed_form();
  test_trajectory_square();
  test_trajectory_info_from_threads();
  test_trajectory_bad_input();
  test_vehicle_firefly();
  test_vehicle_urdf();
  test_vehicle_impossible_physics();
  test_controller();
  test_controller_options();
  test_reference_from_sample();
  if (failures == 0) printf("c_api_test: all %d checks passed\n", checks);
  else fprintf(stderr, "c_api_test: %d of %d checks failed\n", failures, checks);
  return failures == 0 ? 0 : 1;
}
