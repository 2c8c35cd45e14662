/* NaN/Inf injection into the Autopilot's events (issue 13 part 4), through the C ABI, while
 * it flies the Simbody plant (libflatrate_sim) in a hover with wind:
 *
 *   autopilot_injection [INJECTIONS [SEED]]      (default 20000 injections, seed 1)
 *
 * Each tick, with probability 1/4, one event is corrupted before it reaches the autopilot:
 * a field of the IMU sample, the pose, the rotor-speed reading or an event time is replaced
 * by NaN, +-Inf, +-1e300, a denormal or a time in the past; or a corrupt call is added (hold
 * at NaN, a failure mask beyond the rotors, a tick at NaN time). Checked on every tick: every
 * rotor command is finite and in [0, n_max]; every non-finite, out-of-range (IMU) or
 * out-of-order event is rejected (a negative status; a tick at a non-finite time is run
 * with dt = 0 and flagged FLATRATE_AP_TIME_NOT_INCREASING). Huge finite poses and rotor
 * speeds may be accepted or gated (then only the commands are checked); a flight that
 * crashes or leaves the room restarts in a hover. Exit 0 when nothing non-finite came out; the numbers are printed (the
 * 1e6 run is in bench/README.md). ctest runs the default. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "flatrate/flatrate.h"
#include "flatrate/flatrate_sim.h"

static uint64_t rng_state = 1;
static uint64_t next_u64(void) { /* splitmix64 */
  uint64_t z = (rng_state += 0x9e3779b97f4a7c15ull);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}
static int uniform_int(int n) { return (int)(next_u64() % (uint64_t)n); }

static double bad_value(void) {
  switch (uniform_int(7)) {
    case 0: return NAN;
    case 1: return INFINITY;
    case 2: return -INFINITY;
    case 3: return 1e300;
    case 4: return -1e300;
    case 5: return -NAN;
    default: return 4.9e-324; /* a denormal: finite, accepted or not, never a NaN out */
  }
}

int main(int argc, char** argv) {
  const long target = argc > 1 ? atol(argv[1]) : 20000;
  rng_state = argc > 2 ? strtoull(argv[2], NULL, 10) : 1;
  if (target <= 0) {
    fprintf(stderr, "autopilot_injection: INJECTIONS must be positive\n");
    return 2;
  }
  const char* urdf = FLATRATE_MODELS_DIR "/firefly.urdf";
  flatrate_vehicle* v = NULL;
  flatrate_autopilot* ap = NULL;
  flatrate_sim_world* w = NULL;
  if (flatrate_vehicle_load_urdf(urdf, &v) != FLATRATE_OK || flatrate_autopilot_create(v, NULL, &ap) != FLATRATE_OK) {
    fprintf(stderr, "autopilot_injection: setup failed: %s\n", flatrate_last_error());
    return 1;
  }
  flatrate_sim_world_options o;
  flatrate_sim_world_options_init(&o);
  o.noise = 1;
  o.wind_speed = 5.0;
  if (flatrate_sim_world_create(urdf, &o, &w) != FLATRATE_OK) {
    fprintf(stderr, "autopilot_injection: world: %s\n", flatrate_sim_last_error());
    return 1;
  }
  flatrate_rotor rotor;
  memset(&rotor, 0, sizeof rotor);
  rotor.struct_size = sizeof rotor;
  flatrate_vehicle_get_rotor(v, 0, &rotor);
  const double n_max = rotor.n_max;
  const double p0[3] = {0, 0, 2}, q0[4] = {1, 0, 0, 0};
  flatrate_sim_world_reset_hover(w, p0);
  flatrate_autopilot_initialize(ap, 0.0, p0, q0, NULL);
  flatrate_autopilot_hold(ap, p0, 0.0);

  flatrate_sim_readings r;
  memset(&r, 0, sizeof r);
  r.struct_size = sizeof r;
  flatrate_sim_world_truth(w, &r);
  const int nr = r.num_rotors;
  double n[FLATRATE_MAX_ROTORS];
  for (int i = 0; i < nr; ++i) n[i] = r.n[i];
  flatrate_autopilot_output out;
  memset(&out, 0, sizeof out);
  out.struct_size = sizeof out;

  long injections = 0, not_rejected = 0, nonfinite = 0, out_of_range = 0, ticks = 0, resets = 0;
  while (injections < target) {
    if (flatrate_sim_world_step(w, n, nr, &r) < 0) {
      fprintf(stderr, "autopilot_injection: plant step failed: %s\n", flatrate_sim_last_error());
      return 1;
    }
    const int inject = uniform_int(4) == 0;
    const int what = inject ? uniform_int(9) : -1;
    double gyro[3], accel[3], pp[3], pq[4], speeds[FLATRATE_MAX_ROTORS];
    memcpy(gyro, r.gyro, sizeof gyro);
    memcpy(accel, r.accel, sizeof accel);
    memcpy(pp, r.pose_p, sizeof pp);
    memcpy(pq, r.pose_q, sizeof pq);
    memcpy(speeds, r.rotor_speeds, sizeof speeds);
    double t_imu = r.imu_t, t_pose = r.pose_t_sample, t_n = r.rotor_speed_t, t_tick = r.t;
    int rc = 0;
    switch (what) {
      case 0: gyro[uniform_int(3)] = bad_value(); break;
      case 1: accel[uniform_int(3)] = bad_value(); break;
      case 2: t_imu = uniform_int(2) ? NAN : t_imu - 1.0; break;
      case 3: pp[uniform_int(3)] = bad_value(); break;
      case 4: pq[uniform_int(4)] = bad_value(); break;
      case 5: speeds[uniform_int(nr)] = bad_value(); break;
      default: break;
    }
    if (r.has_imu || what == 0 || what == 1 || what == 2) {
      rc = flatrate_autopilot_imu(ap, t_imu, gyro, accel);
      if (what == 0 || what == 1 || what == 2) {
        ++injections;
        /* non-finite, beyond the IMU's range (AutopilotOptions::max_gyro, max_specific_force)
         * or out-of-order samples must be refused; a denormal may pass */
        int ok = what != 2;
        for (int i = 0; i < 3; ++i) ok = ok && fabs(gyro[i]) <= 35 && fabs(accel[i]) <= 160;
        if (!ok && rc >= 0) ++not_rejected;
      }
    }
    if (r.has_pose || what == 3 || what == 4) {
      rc = flatrate_autopilot_pose(ap, t_pose, pp, pq);
      if (what == 3 || what == 4) {
        ++injections;
        int finite = 1;
        for (int i = 0; i < 3; ++i) finite = finite && isfinite(pp[i]);
        for (int i = 0; i < 4; ++i) finite = finite && isfinite(pq[i]);
        if (!finite && rc >= 0) ++not_rejected;
      }
    }
    if (r.has_rotor_speeds || what == 5) {
      rc = flatrate_autopilot_rotor_speeds(ap, t_n, speeds, nr);
      if (what == 5) {
        ++injections;
        int finite = 1;
        for (int i = 0; i < nr; ++i) finite = finite && isfinite(speeds[i]);
        if (!finite && rc >= 0) ++not_rejected;
      }
    }
    if (what == 6) { /* hold at a corrupt point: refused, the old reference kept */
      double ph[3] = {0, 0, 2};
      ph[uniform_int(3)] = bad_value();
      const double yaw = uniform_int(2) ? 0.0 : bad_value();
      rc = flatrate_autopilot_hold(ap, ph, yaw);
      ++injections;
      if (rc >= 0 && !(isfinite(ph[0]) && isfinite(ph[1]) && isfinite(ph[2]) && isfinite(yaw)))
        ++not_rejected;
    }
    if (what == 7) { /* a failure mask beyond the vehicle's rotors */
      rc = flatrate_autopilot_set_failure_mask(ap, 1u << (nr + uniform_int(32 - nr)));
      ++injections;
      if (rc >= 0) ++not_rejected;
    }
    if (what == 8) { /* a tick at a corrupt time, before the real one: dt = 0, flagged */
      rc = flatrate_autopilot_tick(ap, uniform_int(2) ? NAN : INFINITY, &out);
      ++injections;
      if (!(out.autopilot_flags & FLATRATE_AP_TIME_NOT_INCREASING)) ++not_rejected;
      for (int i = 0; i < nr; ++i) {
        if (!isfinite(out.n[i])) ++nonfinite;
        else if (out.n[i] < 0 || out.n[i] > n_max * (1 + 1e-12)) ++out_of_range;
      }
    }
    flatrate_autopilot_tick(ap, t_tick, &out);
    ++ticks;
    for (int i = 0; i < nr; ++i) {
      if (!isfinite(out.n[i])) ++nonfinite;
      else if (out.n[i] < 0 || out.n[i] > n_max * (1 + 1e-12)) ++out_of_range;
      n[i] = isfinite(out.n[i]) ? out.n[i] : 0.0;
    }
    /* Keep flying: when the plant has crashed or drifted away, start over in a hover. */
    if (r.p_W[2] < 0.2 || fabs(r.p_W[0]) > 20 || fabs(r.p_W[1]) > 20 || r.p_W[2] > 30) {
      flatrate_sim_world_reset_hover(w, p0);
      flatrate_sim_world_truth(w, &r);
      flatrate_autopilot_destroy(ap); /* a fresh autopilot: the world's clock may restart */
      ap = NULL;
      if (flatrate_autopilot_create(v, NULL, &ap) != FLATRATE_OK) return 1;
      flatrate_autopilot_initialize(ap, r.t, p0, q0, NULL);
      flatrate_autopilot_hold(ap, p0, 0.0);
      for (int i = 0; i < nr; ++i) n[i] = r.n[i];
      ++resets;
    }
  }
  printf("autopilot_injection: %ld injections over %ld ticks (%.1f s flown, %ld restarts): %ld non-finite commands, "
         "%ld out of [0, n_max], %ld corrupt events accepted, %llu events rejected in all\n",
         injections, ticks, r.t, resets, nonfinite, out_of_range, not_rejected,
         (unsigned long long)out.rejected_events);
  flatrate_sim_world_destroy(w);
  flatrate_autopilot_destroy(ap);
  flatrate_vehicle_destroy(v);
  return nonfinite == 0 && out_of_range == 0 && not_rejected == 0 ? 0 : 1;
}
