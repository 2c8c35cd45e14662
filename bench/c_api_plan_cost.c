/* flatrate — instructions of one plan through the C ABI (issue 12, part 4), for callgrind:
 *   c_api_plan_cost CASE M REPS [plan-only]
 * plans REPS times through flatrate_trajectory_plan, M segments of random 1-3 m steps (the
 * same generator recipe as trajectory_bench, but C's own: a 64-bit LCG), and exits.
 * CASE n7k6: N = 7, K = 6, rest 3, snap, fixed durations distance / 2 m/s (MINCO's
 * problem); CASE paper: N = 11, K = 4, rest = K, snap, fixed durations; CASE plan: the
 * paper's problem with the time allocation (v <= 2 m/s, a <= 2.5 m/s^2).
 * After each plan it calls flatrate_trajectory_get_info, which certifies the maxima on its
 * first call; with plan-only it does not (the cost of a caller that only samples).
 * (I(REPS2) - I(REPS1)) / ((REPS2 - REPS1) M) is the count per segment (bench/README.md). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "flatrate/flatrate.h"

static double uniform(unsigned long long* s) {
  *s = *s * 6364136223846793005ULL + 1442695040888963407ULL;
  return (double)(*s >> 11) / 9007199254740992.0;
}

int main(int argc, char** argv) {
  if (argc != 4 && !(argc == 5 && strcmp(argv[4], "plan-only") == 0)) {
    fprintf(stderr, "usage: c_api_plan_cost n7k6|paper|plan M REPS [plan-only]\n");
    return 2;
  }
  const int with_info = argc == 4;
  const char* which = argv[1];
  const int M = atoi(argv[2]), reps = atoi(argv[3]);
  if (M < 1 || reps < 1) return 2;
  double* w = calloc((size_t)(M + 1) * 3, sizeof(double));
  double* times = calloc((size_t)M, sizeof(double));
  if (!w || !times) return 1;
  unsigned long long seed = 12345;
  for (int i = 1; i <= M; ++i) {
    double dir[3], n = 0;
    do {
      n = 0;
      for (int d = 0; d < 3; ++d) {
        dir[d] = 2 * uniform(&seed) - 1;
        n += dir[d] * dir[d];
      }
    } while (n < 1e-6);
    const double step = 1 + 2 * uniform(&seed);
    for (int d = 0; d < 3; ++d) w[3 * i + d] = w[3 * (i - 1) + d] + step * dir[d] / sqrt(n);
    times[i - 1] = step / 2;
  }
  flatrate_plan_options o;
  flatrate_plan_options_init(&o);
  o.cost = FLATRATE_COST_SNAP;
  if (strcmp(which, "n7k6") == 0) {
    o.order = 7;
    o.continuity = 6;
    o.rest = 3;
    o.segment_times = times;
    o.num_segment_times = M;
  } else if (strcmp(which, "paper") == 0) {
    o.segment_times = times;
    o.num_segment_times = M;
  } else if (strcmp(which, "plan") == 0) {
    o.max_velocity = 2;
    o.max_acceleration = 2.5;
  } else {
    fprintf(stderr, "unknown case %s\n", which);
    return 2;
  }
  double sink = 0;
  for (int r = 0; r < reps; ++r) {
    flatrate_trajectory* t = NULL;
    const int st = flatrate_trajectory_plan(w, M + 1, 3, &o, &t);
    if (st != FLATRATE_OK) {
      fprintf(stderr, "plan failed: %s\n", flatrate_status_name(st));
      return 1;
    }
    if (with_info) {
      flatrate_trajectory_info info;
      memset(&info, 0, sizeof info);
      info.struct_size = sizeof info;
      if (flatrate_trajectory_get_info(t, &info) != FLATRATE_OK) {
        fprintf(stderr, "get_info failed: %s\n", flatrate_last_error());
        return 1;
      }
      sink += info.total_time + info.max_norm[0];
    } else {
      double c[12] = {0};
      if (flatrate_trajectory_coefficients(t, 0, 0, c, 12) != FLATRATE_OK) return 1;
      sink += c[1];
    }
    flatrate_trajectory_destroy(t);
  }
  printf("%.17g\n", sink);
  free(w);
  free(times);
  return 0;
}
