/* flatrate — the C ABI (library flatrate_c, CMake target flatrate::c). docs/c_api.md.
 *
 * Callable from C, Python (ctypes) or any language with a C FFI. Conventions:
 *  - every function returns an int status: 0 ok, 1 a usable but limited result,
 *    negative an error (the values of flatrate::Status);
 *  - after a call that returns non-zero, flatrate_last_error() returns a message saying
 *    what was wrong or limited (per thread, valid until the next call on that thread);
 *  - on an error (negative status) no output is written, with two documented exceptions
 *    (flatrate_controller_step and flatrate_autopilot_tick always write a safe command);
 *  - objects are opaque handles created by a flatrate_X_create/_plan/_load function and
 *    released by flatrate_X_destroy (NULL is accepted and ignored); a destroyed, forged or
 *    mistyped handle is reported as FLATRATE_INVALID_ARGUMENT and never dereferenced
 *    (except a destroyed handle whose address a new handle of the same type reuses);
 *    arrays are passed as pointer + length, matrices row-major;
 *  - every struct starts with `uint64_t struct_size`, which the caller sets to
 *    sizeof(the struct) (the _init functions do it). The library accepts every size from
 *    the struct's first published one to its current one (later versions only append
 *    fields: an older caller's inputs get defaults for the missing fields, its outputs are
 *    written only up to its size) and rejects any other (FLATRATE_INVALID_ARGUMENT), so a
 *    caller built against another header version fails loudly instead of reading garbage;
 *  - nothing here throws, prints or aborts: every C++ exception is caught at the
 *    boundary and reported as FLATRATE_INTERNAL_ERROR.
 *
 * Ownership: a handle owns everything it holds; no function keeps a pointer passed to
 * it after returning (waypoints, options, paths are copied). A controller or an autopilot
 * copies the vehicle it is created for (and an autopilot the trajectory it follows): they
 * may be destroyed first.
 *
 * Thread safety: the library's only global mutable state is the per-thread last error
 * and the registry of live handles (behind a lock). A trajectory is immutable after planning, so its query and sampling functions
 * may run concurrently on one handle. Vehicle and controller handles may be used from
 * any thread, but from one at a time (flatrate_vehicle_allocate and the controller
 * functions modify the handle); distinct handles are independent.
 *
 * Units SI, rotor speeds in rad/s, thrust mass-normalized [m/s^2]; world frame z-up,
 * body frame x forward / y left / z up; quaternions Hamilton, stored w, x, y, z.
 */
#ifndef FLATRATE_FLATRATE_H
#define FLATRATE_FLATRATE_H

#include <stdint.h>

#if defined(FLATRATE_C_BUILDING)
#define FLATRATE_API __attribute__((visibility("default")))
#else
#define FLATRATE_API
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* Status codes, equal to flatrate::Status. */
#define FLATRATE_OK 0
#define FLATRATE_LIMITED 1
#define FLATRATE_INVALID_ARGUMENT (-1)
#define FLATRATE_INFEASIBLE (-2)
#define FLATRATE_NOT_CONVERGED (-3)
#define FLATRATE_NUMERICAL_ERROR (-4)
#define FLATRATE_IO_ERROR (-5)
#define FLATRATE_PARSE_ERROR (-6)
#define FLATRATE_NOT_AVAILABLE (-7)
#define FLATRATE_INTERNAL_ERROR (-99)

/* Version of this C interface; bumped whenever a function or struct changes. */
#define FLATRATE_ABI_VERSION 1

/* Largest number of rotors of a vehicle (flatrate::kMaxRotors). */
#define FLATRATE_MAX_ROTORS 16

/* Library version as "MAJOR.MINOR.PATCH" (static storage, never null). */
FLATRATE_API const char* flatrate_version(void);

/* FLATRATE_ABI_VERSION of the library that is loaded (compare with the header's). */
FLATRATE_API int flatrate_abi_version(void);

/* Message of the last non-zero call on this thread ("" if none; never null). */
FLATRATE_API const char* flatrate_last_error(void);

/* Short name of a status code (static storage, never null). */
FLATRATE_API const char* flatrate_status_name(int status);

/* ======================================================================================
 * Trajectory (paper Sec. IV): minimum-derivative piecewise polynomials through waypoints.
 * ====================================================================================== */

typedef struct flatrate_trajectory flatrate_trajectory;

/* Cost derivative of eq (23). */
#define FLATRATE_COST_VELOCITY 1
#define FLATRATE_COST_ACCELERATION 2
#define FLATRATE_COST_JERK 3
#define FLATRATE_COST_SNAP 4

/* Options of flatrate_trajectory_plan. Initialize with flatrate_plan_options_init. */
typedef struct flatrate_plan_options {
  uint64_t struct_size;       /* sizeof(flatrate_plan_options) */
  int32_t cost;               /* FLATRATE_COST_*, default snap */
  int32_t order;              /* polynomial order N: 7, 9 or 11 (default 11, the paper's) */
  int32_t continuity;         /* K: derivatives 0..K continuous at inner waypoints (default 4) */
  int32_t rest;               /* derivatives 1..rest zero at start and end; -1 (default): continuity
                               * (the paper's: every derivative up to K at rest, eq 24) */
  double max_velocity;        /* limits for the time allocation (eq 26-27); 0 = none [m/s] */
  double max_acceleration;    /* [m/s^2] */
  double max_jerk;            /* [m/s^3] */
  double max_snap;            /* [m/s^4] */
  int32_t per_axis;           /* non-zero: limits bound |x|, |y|, |z| instead of the norm */
  int32_t reduce_total_time;  /* non-zero: shorten segments while the limits still hold */
  /* Fixed segment durations [s], num_waypoints - 1 of them, or NULL (default) for the time
   * allocation from the limits (then at least one limit must be positive). Copied. */
  const double* segment_times;
  int64_t num_segment_times;  /* length of segment_times */
  /* Appended after ABI 0.1 (struct_size 128): the box the position must stay in, x, y, z [m]; lower[2] is
   * the floor. Default -INFINITY / +INFINITY (none). Every waypoint must lie inside; a plan
   * whose certified position extrema leave it fails with INFEASIBLE (axis, value, time named). */
  double position_lower[3];
  double position_upper[3];
  /* Appended in ABI 0.5 (struct_size 264; callers of 0.4 pass 128 and plan from rest): replanning
   * from a state in flight (issue 25 part 5). start_given non-zero: the first waypoint is not at
   * rest but has derivatives 1..4 start_state[4 * d + k - 1] (d = 0..3: x, y, z, yaw, the yaw row
   * read only with dims 4; k = 1..4:
   * velocity, acceleration, jerk, snap [unit/s^k]), fixed up to min(continuity, 4); a NaN leaves
   * that derivative and the ones above it free (only trailing NaNs per dimension; yaw from a
   * flatrate_reference has no jerk and snap: flatrate_plan_options_set_start fills them NaN).
   * A derivative above its limit is INFEASIBLE (named); one kept above it at every time scale
   * by the others, too. Default 0: from rest. */
  double start_state[16];
  int32_t start_given;
  int32_t reserved0; /* 0 */
  /* Appended in ABI 0.6 (struct_size 288; callers of 0.5 pass 264 and plan without them): the
   * limits the vehicle has (issue 25 part 6), certified like the derivative limits: the
   * mass-normalized thrust |a + g e_z| within [thrust_min, thrust_max] [m/s^2] and the body rate
   * perpendicular to the thrust, bounded by |j| / |a + g e_z|, at most body_rate_max [rad/s]; 0 =
   * none (default). flatrate_plan_options_set_vehicle derives them from a vehicle with margins for
   * control. Negative, NaN or infinite: INVALID_ARGUMENT; thrust_max not above g = 9.81 or
   * thrust_min not below it: INFEASIBLE (thrust named); thrust_min alone: INVALID_ARGUMENT. Only
   * with the time allocation (segment_times NULL) and dims >= 3. */
  double thrust_min;
  double thrust_max;
  double body_rate_max;
} flatrate_plan_options;

/* Fill *options with the defaults (and struct_size). */
FLATRATE_API int flatrate_plan_options_init(flatrate_plan_options* options);

/* Plan through num_waypoints waypoints (>= 2), given row-major as num_waypoints x dims
 * doubles, dims = 3 (x, y, z [m]) or 4 (x, y, z, yaw [rad]; yaw is unwrapped). Positions
 * are fixed at every waypoint, the start and end at rest (the start: options->start_state when
 * start_given, for replanning in flight). options may be NULL (defaults,
 * which have no limit: then it fails, give limits or segment times). On success *out is a
 * new handle (release with flatrate_trajectory_destroy); on error *out is untouched.
 * Errors: INVALID_ARGUMENT (NULL, NaN, < 2 waypoints, bad dims/order/options, identical
 * consecutive waypoints without segment times, a start_state with a NaN before a number or
 * an infinity), INFEASIBLE (also: a start state beyond the limits, named), NUMERICAL_ERROR,
 * NOT_CONVERGED (the limits could not be certified). */
FLATRATE_API int flatrate_trajectory_plan(const double* waypoints, int64_t num_waypoints, int32_t dims,
                                          const flatrate_plan_options* options, flatrate_trajectory** out);

/* Release a trajectory (NULL: nothing). Returns FLATRATE_OK. */
FLATRATE_API int flatrate_trajectory_destroy(flatrate_trajectory* trajectory);

/* What planning achieved. */
typedef struct flatrate_trajectory_info {
  uint64_t struct_size;     /* sizeof(flatrate_trajectory_info) */
  double total_time;        /* [s] */
  int32_t num_segments;     /* M = num_waypoints - 1 */
  int32_t dims;             /* 3 or 4 */
  int32_t order;            /* N */
  int32_t cost_derivative;  /* o of eq (23) */
  double cost;              /* eq (23), summed over all dimensions */
  double kkt_residual;      /* relative residual of the final KKT solve */
  int32_t iterations;       /* solves done (1 with fixed segment times) */
  int32_t reserved;         /* 0 */
  /* Maxima over the trajectory of the Euclidean norm over x, y, z of velocity,
   * acceleration, jerk and snap [m/s^k], k = 1..4 at index k - 1: certified upper bounds
   * (Bernstein bounds, not sampling), above the true maxima by at most 1e-12 relative plus
   * round-off. */
  double max_norm[4];
  /* Appended after ABI 0.1 (struct_size 136): minimum and maximum of x, y, z over the trajectory,
   * certified on the safe side (min <= the true minimum, max >= the true maximum, within 1e-12
   * relative plus round-off). */
  double position_min[3];
  double position_max[3];
} flatrate_trajectory_info;

/* The maxima (max_norm, position_min, position_max) are certified on the first call on a
 * handle, not by planning (with fixed durations they cost about twice the plan); later calls,
 * from any thread, copy them. If one overflows double precision (waypoints near 1e100 with
 * segment times near 1e-20), *info is still written in full, with +inf (-inf for a minimum)
 * where no bound could be certified, and the call returns NUMERICAL_ERROR naming them. */
FLATRATE_API int flatrate_trajectory_get_info(const flatrate_trajectory* trajectory, flatrate_trajectory_info* info);

/* Copy the M segment durations [s] into out (capacity >= M, else INVALID_ARGUMENT). */
FLATRATE_API int flatrate_trajectory_segment_times(const flatrate_trajectory* trajectory, double* out,
                                                   int64_t capacity);

/* Coefficients c_0..c_N of segment m, dimension d, in seconds of local time:
 * x(t) = sum_i c_i t^i, t in [0, T_m]. capacity >= order + 1. */
FLATRATE_API int flatrate_trajectory_coefficients(const flatrate_trajectory* trajectory, int32_t segment,
                                                  int32_t dim, double* out, int64_t capacity);

/* One sample: the flat outputs and their derivatives. */
typedef struct flatrate_sample {
  uint64_t struct_size; /* sizeof(flatrate_sample) */
  double t;             /* [s] */
  double p[3];          /* position [m] */
  double v[3];          /* velocity [m/s] */
  double a[3];          /* acceleration [m/s^2] */
  double j[3];          /* jerk [m/s^3] */
  double snap[3];       /* snap [m/s^4] */
  double yaw;           /* [rad], 0 without a yaw dimension */
  double yaw_rate;      /* [rad/s] */
  double yaw_acceleration; /* [rad/s^2] (appended in ABI 0.5: a 0.4 caller's 152 bytes lack it) */
} flatrate_sample;

/* Columns of a batch-sampled row: t, p[3], v[3], a[3], j[3], snap[3], yaw, yaw_rate. */
#define FLATRATE_SAMPLE_COLUMNS 18

/* Sample at time t [s] (finite; clamped to [0, total_time]). */
FLATRATE_API int flatrate_trajectory_sample(const flatrate_trajectory* trajectory, double t, flatrate_sample* out);

/* Sample count times t0 + i dt into out, row-major count x FLATRATE_SAMPLE_COLUMNS
 * (capacity = number of doubles, >= count * FLATRATE_SAMPLE_COLUMNS). count >= 0. */
FLATRATE_API int flatrate_trajectory_sample_uniform(const flatrate_trajectory* trajectory, double t0, double dt,
                                                    int64_t count, double* out, int64_t capacity);

/* Sample at the count times in times[] (all finite), rows as above. */
FLATRATE_API int flatrate_trajectory_sample_times(const flatrate_trajectory* trajectory, const double* times,
                                                  int64_t count, double* out, int64_t capacity);

/* ======================================================================================
 * Vehicle: rotor geometry, allocation matrix (eq 15-18) and control allocation (eq 17).
 * ====================================================================================== */

typedef struct flatrate_vehicle flatrate_vehicle;

/* The AscTec FireFly hexacopter (the paper's vehicle, as RotorS models it). */
FLATRATE_API int flatrate_vehicle_create_firefly(flatrate_vehicle** out);

/* Load a vehicle from a URDF file (docs/urdf.md). IO_ERROR: unreadable file; PARSE_ERROR:
 * malformed; INVALID_ARGUMENT: physically wrong; INFEASIBLE: rotors without authority. */
FLATRATE_API int flatrate_vehicle_load_urdf(const char* path, flatrate_vehicle** out);

/* The same from URDF text (NUL-terminated) in memory. */
FLATRATE_API int flatrate_vehicle_parse_urdf(const char* xml, flatrate_vehicle** out);

FLATRATE_API int flatrate_vehicle_destroy(flatrate_vehicle* vehicle);

typedef struct flatrate_vehicle_info {
  uint64_t struct_size;   /* sizeof(flatrate_vehicle_info) */
  double mass;            /* [kg] */
  double inertia[9];      /* about the CoM, body frame, row-major [kg m^2] */
  int32_t num_rotors;     /* 1..FLATRATE_MAX_ROTORS */
  int32_t reserved;       /* 0 */
  double arm_length;      /* mean horizontal arm length l of eq (16) [m] */
  /* Lumped parameters k = [k_wx, k_wy, k_wz, k_T] of eq (18): u_i = diag(k) A n^2. */
  double lumped_k[4];
} flatrate_vehicle_info;

FLATRATE_API int flatrate_vehicle_get_info(const flatrate_vehicle* vehicle, flatrate_vehicle_info* info);

typedef struct flatrate_rotor {
  uint64_t struct_size; /* sizeof(flatrate_rotor) */
  double p_B[3];        /* hub position relative to the CoM, body frame [m] */
  double axis_B[3];     /* unit thrust axis, body frame */
  int32_t spin;         /* +1 counter-clockwise seen from above, -1 clockwise */
  int32_t reserved;     /* 0 */
  double k_n;           /* thrust constant, F = k_n n^2 [N/(rad/s)^2] */
  double k_m;           /* moment constant, M = k_m F [m] */
  double n_min, n_max;  /* commandable speed range [rad/s] */
  double tau_up, tau_down; /* motor time constants [s] */
} flatrate_rotor;

/* Rotor index (0-based, < num_rotors). */
FLATRATE_API int flatrate_vehicle_get_rotor(const flatrate_vehicle* vehicle, int32_t index, flatrate_rotor* out);

/* The dimensionless allocation matrix A of eq (15) (4 x num_rotors, row-major; rows roll,
 * pitch, yaw, thrust), capacity >= 4 * num_rotors. */
FLATRATE_API int flatrate_vehicle_allocation_matrix(const flatrate_vehicle* vehicle, double* out, int64_t capacity);

/* The control effectiveness B (4 x num_rotors, row-major): u_i = [w_dot; T] = B n^2 exactly
 * for any inertia (B = diag(J^-1, 1/m) W; equals diag(k) A for a diagonal inertia). */
FLATRATE_API int flatrate_vehicle_effectiveness(const flatrate_vehicle* vehicle, double* out, int64_t capacity);

/* Rotor speeds [rad/s] that hold hover (u_i = [0, 0, 0, g], all rotors working),
 * capacity >= num_rotors. LIMITED if hover saturates a rotor. */
FLATRATE_API int flatrate_vehicle_hover_speeds(const flatrate_vehicle* vehicle, double* out, int64_t capacity);

/* Axis bits of flatrate_allocation.saturated / .dropped (flatrate::AxisBit). */
#define FLATRATE_AXIS_ROLL 1u
#define FLATRATE_AXIS_PITCH 2u
#define FLATRATE_AXIS_YAW 4u
#define FLATRATE_AXIS_THRUST 8u

typedef struct flatrate_allocation {
  uint64_t struct_size;  /* sizeof(flatrate_allocation) */
  double achieved[4];    /* u_i the speeds produce (model): [w_dot [rad/s^2]; T [m/s^2]] */
  uint32_t saturated;    /* FLATRATE_AXIS_* reduced by rotor speed limits */
  uint32_t dropped;      /* FLATRATE_AXIS_* without authority after failures */
  int32_t status;        /* the same value the call returns */
  int32_t reserved;      /* 0 */
} flatrate_allocation;

/* Allocation of eq (17) with saturation and failures: u_i = [w_dot_x, w_dot_y, w_dot_z
 * [rad/s^2], T [m/s^2]] (finite) to rotor speeds n_out[num_rotors] [rad/s]
 * (n_capacity >= num_rotors; failed rotors get 0). failure_mask bit i set: rotor i
 * (0-based) has failed; a new mask recomputes the pseudo-inverse (then cached in the
 * handle). result may be NULL. Returns OK, LIMITED (saturated or dropped axes; the
 * speeds are usable), or INFEASIBLE when the remaining rotors cannot make thrust. */
FLATRATE_API int flatrate_vehicle_allocate(flatrate_vehicle* vehicle, const double u_i[4], uint32_t failure_mask,
                                           double* n_out, int64_t n_capacity, flatrate_allocation* result);

/* Run the allocation on lumped parameters k = [k_wx, k_wy, k_wz, k_T] of eq (18) (each
 * positive and finite), e.g. estimated in flight (paper Sec. III-D): B = diag(k) A. k NULL:
 * back to the geometry's own parameters. The failure mask is kept.
 * flatrate_vehicle_hover_speeds and the matrices always use the geometry. */
FLATRATE_API int flatrate_vehicle_set_lumped_parameters(flatrate_vehicle* vehicle, const double k[4]);

/* ======================================================================================
 * Controller: the control chain alone (include/flatrate/autopilot/control_chain.hpp), for a
 * caller with their own estimator: the outer loop (inversion eq 9-14, SE(3), cascade or INDI), the
 * rate loop and the allocation (eq 15-17, with rotor-failure handling), from a reference and
 * a state estimate to rotor speeds in one step. The same chain, with the same defaults, as
 * the Autopilot's (height integral, braking rate bound, thrust limits from the rotors):
 * fed the same reference and state it gives bit-identical rotor commands.
 * ====================================================================================== */

typedef struct flatrate_controller flatrate_controller;

/* Outer loops. */
#define FLATRATE_OUTER_LOOP_INVERSION 0
#define FLATRATE_OUTER_LOOP_SE3 1
#define FLATRATE_OUTER_LOOP_CASCADE 2
#define FLATRATE_OUTER_LOOP_INDI 3 /* flatness-based INDI (Tal & Karaman 2018/2021); ABI 0.7 */

/* The gains of every outer loop, by the names of docs/flight.md (flatrate::ControllerGains;
 * defaults: the tuned values there). */
typedef struct flatrate_gains {
  double jerk_omega, jerk_zeta, jerk_alpha;  /* inversion jerk channel [rad/s], [1], [1] */
  double accel_omega, accel_zeta;            /* inversion acceleration channel [rad/s], [1] */
  double k_a_a;                              /* u_a on the acceleration error [1] */
  double yaw_p;                              /* yaw P gain [1/s] */
  double rate_kp_xy, rate_kp_z;              /* rate loop [1/s] */
  double se3_k_x, se3_k_v, se3_k_R, se3_k_W; /* SE(3) [1/s^2], [1/s], [1/s^2], [1/s] */
  double cas_k_p, cas_k_vp, cas_k_vi, cas_k_vd, cas_k_att, cas_k_wp, cas_k_wi, cas_k_wd; /* cascade */
  double accel_k_i;                          /* inversion: u_a,z on the integral of the height error [1/s^3] */
  double se3_k_i;                            /* SE(3): integral of the position error [1/s^3] */
} flatrate_gains;

/* The INDI outer loop's gains and settings (ABI 0.7; flatrate::ControllerGains indi_*, docs/flight.md):
 * position PD, attitude and body-rate P gains, the cutoff of the second-order low-pass on both
 * sides of the increments. */
typedef struct flatrate_indi_gains {
  double k_p, k_v;           /* position [1/s^2], velocity [1/s] (default 16, 6.4) */
  double k_att, k_att_z;     /* attitude roll/pitch, yaw [1/s] (default 12.5, 6.25) */
  double k_rate, k_rate_z;   /* body rate roll/pitch, yaw [1/s] (default 32, 16) */
  double filter_hz;          /* low-pass cutoff [Hz], (0, 1000] (default 30) */
  int32_t measured_rotors;   /* non-zero: the rotors' side corrected towards measured rotor speeds where
                                they are given (flatrate_autopilot_on_rotor_speeds); 0 (default): the
                                motor model of the achieved commands alone */
  int32_t reserved;          /* 0 */
} flatrate_indi_gains;

typedef struct flatrate_controller_options {
  uint64_t struct_size;        /* sizeof(flatrate_controller_options) */
  /* The inversion's gains by their first names; each is the same as a field of `gains` below
   * (acceleration_bandwidth = gains.accel_omega, acceleration_damping = accel_zeta,
   * jerk_bandwidth = jerk_omega, jerk_damping = jerk_zeta, jerk_real_pole = jerk_alpha,
   * yaw_gain = yaw_p, rate_gain[0] = rate_kp_xy, rate_gain[2] = rate_kp_z). Set either one:
   * the one changed from its default is taken; both changed to different values is
   * INVALID_ARGUMENT. Pole placement (docs/control.md): acceleration channel
   * s^2 + 2 zeta w s + w^2, jerk channel (s^2 + 2 zeta w s + w^2)(s + alpha w). Defaults (the
   * tuned gains of docs/flight.md): 4 rad/s, 0.8; 4 rad/s, 0.8, 2. */
  double acceleration_bandwidth; /* [rad/s] > 0 */
  double acceleration_damping;   /* > 0 */
  double jerk_bandwidth;         /* [rad/s] > 0 */
  double jerk_damping;           /* > 0 */
  double jerk_real_pole;         /* alpha > 0 */
  double yaw_gain;               /* yaw P gain [1/s] >= 0 (default 2) */
  double yaw_integral_gain;      /* yaw I gain [1/s^2] >= 0 (default 0) */
  double rate_gain[3];           /* rate loop P gains per body axis [1/s] >= 0 (default 20, 20, 10) */
  double thrust_min;             /* [m/s^2] (default 0.5) */
  double thrust_max;             /* [m/s^2]; 0 (default): every rotor at n_max (before issue 23: 4 g) */
  /* Appended after ABI 0.1 (issue 23; callers built before pass struct_size 104 and get the defaults): */
  int32_t outer_loop;            /* FLATRATE_OUTER_LOOP_* (default inversion) */
  int32_t reserved;              /* 0 */
  double rate_brake_angle;       /* roll/pitch rates bounded by what the rotors stop within this
                                    angle when braking starts 1 / rate_gain late: w with
                                    w tau + w^2 / (2 alpha) = angle, at most 10 rad/s [rad] (default 0.25) */
  flatrate_gains gains;          /* every gain (defaults: the Autopilot's, e.g. accel_k_i = 16) */
  /* Appended in ABI 0.7 (callers of 0.6 pass struct_size 304 and get the defaults): */
  flatrate_indi_gains indi;      /* FLATRATE_OUTER_LOOP_INDI's gains */
  double accel_filter_hz;        /* inversion: low-pass on the measured acceleration it feeds back [Hz],
                                    [0, 1000]; 0: unfiltered (see the default of _init) */
  /* Appended in ABI 0.8 (callers of 0.7 pass struct_size 376 and get the default): */
  double rotor_drag[3];          /* every outer loop: linear rotor drag D = diag(d_x, d_y, d_z) [1/s] fed
                                    forward (Faessler et al. 2018; flatrate-identify's "drag"), each in
                                    [0, 100]; 0 (default): none */
} flatrate_controller_options;

FLATRATE_API int flatrate_controller_options_init(flatrate_controller_options* options);

/* A controller for a vehicle's geometry (copied; the vehicle's failure mask and lumped
 * parameters are not: set them on the controller), with options (NULL: defaults). */
FLATRATE_API int flatrate_controller_create(const flatrate_vehicle* vehicle, const flatrate_controller_options* options,
                                            flatrate_controller** out);

FLATRATE_API int flatrate_controller_destroy(flatrate_controller* controller);

/* Clear the controller's memory (the integrators: height, yaw; the baselines' PIDs). */
FLATRATE_API int flatrate_controller_reset(flatrate_controller* controller);

/* Mark rotors as failed for the allocation (bit i: rotor i, 0-based). Returns OK, LIMITED
 * (axes dropped) or INFEASIBLE. */
FLATRATE_API int flatrate_controller_set_failure_mask(flatrate_controller* controller, uint32_t failure_mask);

/* Run the controller on lumped parameters k (see flatrate_vehicle_set_lumped_parameters; NULL:
 * the geometry's): the allocation and the braking rate bound (the authority depends on k)
 * follow them, as the Autopilot's lumped_k option does. The failure mask is kept. */
FLATRATE_API int flatrate_controller_set_lumped_parameters(flatrate_controller* controller, const double k[4]);

/* The reference (flat outputs), e.g. from flatrate_trajectory_sample. */
typedef struct flatrate_reference {
  uint64_t struct_size;    /* sizeof(flatrate_reference) */
  double p[3];             /* position, W [m] */
  double v[3];             /* velocity, W [m/s] */
  double a[3];             /* acceleration, W, without gravity [m/s^2] */
  double j[3];             /* jerk, W [m/s^3] */
  double snap[3];          /* snap, W [m/s^4] */
  double yaw;              /* [rad] */
  double yaw_rate;         /* [rad/s] */
  double yaw_acceleration; /* [rad/s^2] */
} flatrate_reference;

/* Fill a reference from a trajectory sample (yaw_acceleration 0 from an ABI < 0.5 sample). */
FLATRATE_API int flatrate_reference_from_sample(const flatrate_sample* sample, flatrate_reference* out);

/* Plan from the state of `reference` (e.g. flatrate_autopilot_reference_at's): sets start_given
 * and start_state from its v, a, j, snap, yaw_rate and yaw_acceleration (yaw's jerk and snap
 * NaN: free). The first waypoint should be reference->p (and yaw). INVALID_ARGUMENT for NULL
 * pointers or a non-finite field (options unchanged). */
FLATRATE_API int flatrate_plan_options_set_start(flatrate_plan_options* options, const flatrate_reference* reference);

/* Default margins of flatrate_plan_options_set_vehicle (flatrate::trajectory::VehicleMargins). */
#define FLATRATE_THRUST_MARGIN 0.2
#define FLATRATE_BODY_RATE_MARGIN 0.5

/* Plan within what `vehicle` has (ABI 0.6, issue 25 part 6): sets thrust_min, thrust_max and
 * body_rate_max from its model, thrust in [T_min + thrust_margin T_max, (1 - thrust_margin) T_max]
 * (T_max: all rotors at n_max, T_min: at n_min) and body_rate_max = body_rate_margin w_max (the
 * model's roll/pitch rate bound), the share left to the controller. INVALID_ARGUMENT for NULL, a
 * dead vehicle, an options struct older than 0.6, thrust_margin outside [0, 1) or
 * body_rate_margin outside (0, 1]; INFEASIBLE (thrust named) when that range does not contain g
 * (options unchanged on error). */
FLATRATE_API int flatrate_plan_options_set_vehicle(flatrate_plan_options* options, const flatrate_vehicle* vehicle,
                                                   double thrust_margin, double body_rate_margin);

/* The state estimate. */
typedef struct flatrate_state {
  uint64_t struct_size; /* sizeof(flatrate_state) */
  double p_W[3];        /* position of the CoM, W [m] */
  double v_W[3];        /* velocity, W [m/s] */
  double q_WB[4];       /* attitude, Hamilton quaternion w, x, y, z (normalized inside) */
  double a_W[3];        /* measured acceleration, W, gravity removed (0 at rest) [m/s^2] */
  double w_B[3];        /* angular velocity, body frame [rad/s] */
} flatrate_state;

/* Control flags (flatrate::ControlFlag) in flatrate_command.flags. */
#define FLATRATE_FLAG_NON_FINITE_REFERENCE 1u
#define FLATRATE_FLAG_NON_FINITE_STATE 2u
#define FLATRATE_FLAG_INVALID_ATTITUDE 4u
#define FLATRATE_FLAG_THRUST_LIMITED 8u
#define FLATRATE_FLAG_RATE_LIMITED 16u
#define FLATRATE_FLAG_NOT_CONFIGURED 32u
#define FLATRATE_FLAG_NON_FINITE_OUTPUT 64u
#define FLATRATE_FLAG_YAW_INTEGRATOR_LIMITED 128u

typedef struct flatrate_command {
  uint64_t struct_size;            /* sizeof(flatrate_command) */
  double n[FLATRATE_MAX_ROTORS];   /* rotor speed commands [rad/s]; the first num_rotors are used */
  int32_t num_rotors;
  int32_t status;                  /* the value the step returned */
  double thrust;                   /* mass-normalized collective thrust command (eq 13) [m/s^2] */
  double w_B[3];                   /* body-rate command (eq 14, 8) [rad/s] */
  double u_i[4];                   /* rate-loop output [w_dot [rad/s^2]; T [m/s^2]] asked of the allocation */
  double achieved[4];              /* u_i the rotor speeds produce (model) */
  uint32_t flags;                  /* FLATRATE_FLAG_* of the outer and rate loops */
  uint32_t saturated;              /* FLATRATE_AXIS_* limited by the allocation */
  uint32_t dropped;                /* FLATRATE_AXIS_* dropped after rotor failures */
  uint32_t reserved;               /* 0 */
} flatrate_command;

/* One control step: reference and state to rotor speeds. dt [s] is the time since the
 * last step (the integrators; <= 0 or >= 1 freezes them). When the allocation has given yaw
 * up (a rotor failure), the heading is followed (no yaw control). Returns the chain's one
 * status rule (flatrate::ControlChainOutput::status): OK; LIMITED (thrust/rate/saturation
 * limits hit or axes dropped, the command is usable); INVALID_ARGUMENT for a non-finite
 * reference or state or a zero quaternion; INFEASIBLE when no rotor set is left that can make
 * thrust (all commands 0). Exception to the no-output-on-error rule: whenever controller and out
 * are valid and struct sizes match, *out is written, on invalid input with the safe command
 * (zero body rates, thrust g, allocated) and flags saying why — a flight loop needs a
 * command every tick. */
FLATRATE_API int flatrate_controller_step(flatrate_controller* controller, const flatrate_reference* reference,
                                          const flatrate_state* state, double dt, flatrate_command* out);

/* Measured rotor speeds n[num_rotors] [rad/s] (ABI 0.7): with FLATRATE_OUTER_LOOP_INDI and
 * indi.measured_rotors set, the next step's rotors' side is corrected towards what they make;
 * the other outer loops ignore them. INVALID_ARGUMENT (nothing changes) for a wrong count or a
 * non-finite or negative speed. */
FLATRATE_API int flatrate_controller_rotor_speeds(flatrate_controller* controller, const double* n, int num_rotors);

/* ======================================================================================
 * Autopilot: the onboard stack as one unit (issue 9; the paper's Fig. 3): the pose EKF
 * (IMU prediction, pose updates), the reference (a trajectory or a hold point), the outer
 * loop (inversion eq 9-14, SE(3), cascade or INDI), the rate loop, the allocation (eq 15-17) with
 * rotor-failure handling, and the modes. Feed it sensor events as they arrive and call
 * flatrate_autopilot_tick at the control rate. docs/c_api.md, include/flatrate/autopilot/.
 * ====================================================================================== */

typedef struct flatrate_autopilot flatrate_autopilot;

/* Modes (flatrate::AutopilotMode). */
#define FLATRATE_MODE_WAITING 0          /* no converged estimate: rotors idle at n_min */
#define FLATRATE_MODE_TRACKING 1         /* following the trajectory */
#define FLATRATE_MODE_HOLDING 2          /* holding a point */
#define FLATRATE_MODE_DEGRADED_HOLD 3    /* no pose for pose_timeout: holding on the IMU alone */
#define FLATRATE_MODE_DEGRADED_DESCENT 4 /* no pose for descent_timeout: controlled descent */
#define FLATRATE_MODE_ROTOR_FAILURE 5    /* a rotor failed: flying on the others */

/* Autopilot flags (flatrate::AutopilotFlag) in flatrate_autopilot_output.autopilot_flags. */
#define FLATRATE_AP_NOT_CONFIGURED 1u
#define FLATRATE_AP_NO_ESTIMATE 2u
#define FLATRATE_AP_POSE_STALE 4u
#define FLATRATE_AP_ROTOR_FAILED 8u
#define FLATRATE_AP_YAW_DROPPED 16u
#define FLATRATE_AP_SATURATED 32u
#define FLATRATE_AP_REJECTED_INPUT 64u
#define FLATRATE_AP_TIME_NOT_INCREASING 128u
#define FLATRATE_AP_NO_TRAJECTORY 256u
#define FLATRATE_AP_TRAJECTORY_FINISHED 512u
#define FLATRATE_AP_INFEASIBLE 1024u
#define FLATRATE_AP_FAILURE_DETECTED 2048u
#define FLATRATE_AP_CLOCK_JUMP 4096u     /* an input (or the tick) stamped beyond max_time_jump of the IMU clock */
#define FLATRATE_AP_CLOCK_RESYNC 8192u   /* the IMU clock restarted on a run of consistent samples */
#define FLATRATE_AP_IMU_STALE 16384u     /* no IMU sample accepted for imu_timeout: controlled descent */
#define FLATRATE_AP_NOISE_ADAPTED 32768u /* the EKF raised its IMU noise model (innovations too large: vibration) */

typedef struct flatrate_autopilot_options {
  uint64_t struct_size;          /* sizeof(flatrate_autopilot_options) */
  int32_t outer_loop;            /* FLATRATE_OUTER_LOOP_* (default inversion) */
  int32_t detect_rotor_failures; /* non-zero (default): mark a rotor failed from its measured speed */
  flatrate_gains gains;
  /* EKF sensor model (defaults: the ADIS16448 IMU and a 1 cm / 0.01 rad pose, the paper's) */
  double position_sigma;         /* [m] */
  double attitude_sigma;         /* [rad] */
  double gyro_noise_density;     /* [rad/s/sqrt(Hz)] */
  double accel_noise_density;    /* [m/s^2/sqrt(Hz)] */
  double gyro_bias_random_walk;  /* [rad/s^2/sqrt(Hz)] */
  double accel_bias_random_walk; /* [m/s^3/sqrt(Hz)] */
  double pose_timeout;           /* no pose for this long: degraded hold [s] (default 0.5) */
  double descent_timeout;        /* no pose for this long: controlled descent [s] (default 5) */
  double descent_rate;           /* [m/s] (default 0.5) */
  double failure_speed_fraction; /* measured below this fraction of the command ... (0.5) */
  double failure_detection_time; /* ... for this long: the rotor has failed [s] (0.05) */
  /* appended in ABI 0.2 (callers of 0.1 pass struct_size 272 and get the default): */
  double lumped_k[4];            /* all 0 (default): the vehicle's own k; else identified k = [k_wx, k_wy,
                                    k_wz, k_T] (eq 18, flatrate-identify) the allocation runs on, each > 0 */
  /* appended in ABI 0.3 (callers of 0.2 pass struct_size 320 and get the defaults): */
  double reference_timeout;      /* flatrate_autopilot_set_reference: none for this long: brake to a hold
                                    [s], (0, 10] (default 0.1) */
  double pose_latency;           /* expected latency of the poses [s], [0, 10]: the EKF's horizon waits at
                                    least this long (default 0: learned from the poses, and the first one
                                    later than any before is refused as too old); up to 0.255 s are kept */
  /* appended in ABI 0.4 (callers of 0.3 pass struct_size 336 and get the defaults): */
  double floor;                  /* hold, set_reference and follow refuse points below this z [m]
                                    (default 0, the ground; -INFINITY: no check) */
  double max_time_jump;          /* an IMU sample more than this after the newest accepted one (or not
                                    after it), a pose or rotor speeds more than this ahead of it, are
                                    refused [s], (0, 10] (default 0.5) */
  double imu_timeout;            /* no IMU sample accepted for this long: controlled descent [s], (0, 10]
                                    (default 0.05) */
  /* appended in ABI 0.7 (callers of 0.4 pass struct_size 360 and get the defaults): */
  flatrate_indi_gains indi;      /* FLATRATE_OUTER_LOOP_INDI's gains */
  double accel_filter_hz;        /* inversion: low-pass on the measured acceleration it feeds back [Hz],
                                    [0, 1000]; 0: unfiltered (see the default of _init) */
  /* appended in ABI 0.8 (callers of 0.7 pass struct_size 432 and get the default): */
  double rotor_drag[3];          /* every outer loop: linear rotor drag D = diag(d_x, d_y, d_z) [1/s] fed
                                    forward (Faessler et al. 2018; flatrate-identify's "drag"), each in
                                    [0, 100]; 0 (default): none */
  double rate_brake_angle;       /* inversion: roll/pitch rates bounded by what the rotors stop within this
                                    angle, as flatrate_controller_options' (default 0.25 rad; (0, 2]) */
} flatrate_autopilot_options;

FLATRATE_API int flatrate_autopilot_options_init(flatrate_autopilot_options* options);

/* An autopilot for a vehicle's geometry (copied), with options (NULL: defaults). It waits
 * (FLATRATE_MODE_WAITING, rotors idle) until flatrate_autopilot_initialize or a first pose
 * after a first IMU sample starts its estimate. */
FLATRATE_API int flatrate_autopilot_create(const flatrate_vehicle* vehicle, const flatrate_autopilot_options* options,
                                           flatrate_autopilot** out);
FLATRATE_API int flatrate_autopilot_destroy(flatrate_autopilot* autopilot);

/* Start the estimate at a known state at time t [s]: position p_W [m], attitude q_WB (w, x,
 * y, z), velocity v_W [m/s] (NULL: at rest). */
FLATRATE_API int flatrate_autopilot_initialize(flatrate_autopilot* autopilot, double t, const double p_W[3],
                                               const double q_WB[4], const double v_W[3]);

/* Sensor events. Each returns OK, LIMITED (usable: a gated pose outlier, a bridged IMU gap,
 * a failure just detected), or a negative status when the event was rejected (non-finite
 * values, time not increasing, a rotor count that is not the vehicle's): rejected events are
 * counted and flagged in the next tick's output, and never reach the controller. */
FLATRATE_API int flatrate_autopilot_imu(flatrate_autopilot* autopilot, double t, const double w_B[3],
                                        const double f_B[3]);
FLATRATE_API int flatrate_autopilot_pose(flatrate_autopilot* autopilot, double t_sample, const double p_W[3],
                                         const double q_WB[4]);
FLATRATE_API int flatrate_autopilot_position(flatrate_autopilot* autopilot, double t_sample, const double p_W[3]);
FLATRATE_API int flatrate_autopilot_rotor_speeds(flatrate_autopilot* autopilot, double t, const double* n,
                                                 int64_t num_rotors);

/* What to fly: a trajectory (copied) whose time 0 is t_start on the autopilot's clock, or a
 * point p_W [m] with heading yaw [rad]. */
FLATRATE_API int flatrate_autopilot_follow(flatrate_autopilot* autopilot, const flatrate_trajectory* trajectory,
                                           double t_start);
FLATRATE_API int flatrate_autopilot_hold(flatrate_autopilot* autopilot, const double p_W[3], double yaw);

/* Replanning in flight (issue 25 part 5): the reference of the trajectory being followed at time
 * t [s] on the autopilot's clock (out: p, v, a, j, snap, yaw, yaw_rate, yaw_acceleration; a
 * three-dimensional trajectory: the held yaw at rest). Plan the next trajectory from it
 * (flatrate_plan_options_set_start, first waypoint out->p) and hand it over at t.
 * NOT_AVAILABLE when no trajectory is followed; INVALID_ARGUMENT for t outside
 * [t_start, t_start + duration] of the trajectory (out untouched). */
FLATRATE_API int flatrate_autopilot_reference_at(const flatrate_autopilot* autopilot, double t,
                                                 flatrate_reference* out);
/* Hand over to `trajectory` (copied) at time t: its time 0 is t, and it must start at
 * flatrate_autopilot_reference_at(t), so no derivative up to snap steps. INVALID_ARGUMENT (the
 * current trajectory goes on) for t outside it or before the last tick, or a trajectory that
 * does not start at the reference at t (the derivative that steps is named); NOT_AVAILABLE when
 * no trajectory is followed (use flatrate_autopilot_follow). */
FLATRATE_API int flatrate_autopilot_handover(flatrate_autopilot* autopilot, const flatrate_trajectory* trajectory,
                                             double t);

/* Fly a reference the caller supplies (another planner, a ground station, a setpoint stream),
 * valid from time t [s] on the autopilot's clock: p, v, a, j, snap, yaw, yaw_rate and
 * yaw_acceleration are flown as given until the next call (every tick, or slower). When none
 * arrives for 0.1 s (AutopilotOptions::reference_timeout), the reference brakes from the last
 * one's position and velocity to a stop and holds there. Ends a trajectory or a hold; follow
 * or hold end it. INVALID_ARGUMENT (nothing changes) for a NULL or wrongly sized reference, a
 * non-finite field or t, a position beyond 1e6 m, or t before the previous reference's. */
FLATRATE_API int flatrate_autopilot_set_reference(flatrate_autopilot* autopilot, double t,
                                                  const flatrate_reference* reference);

/* Rotors known to have failed (bit i: rotor i, 0-based). INVALID_ARGUMENT (nothing changes)
 * for bits beyond the vehicle's rotors; LIMITED when axes were given up; INFEASIBLE when no
 * rotor set is left that can make thrust. */
FLATRATE_API int flatrate_autopilot_set_failure_mask(flatrate_autopilot* autopilot, uint32_t failure_mask);

typedef struct flatrate_autopilot_output {
  uint64_t struct_size;           /* sizeof(flatrate_autopilot_output) */
  double n[FLATRATE_MAX_ROTORS];  /* rotor speed commands [rad/s]; the first num_rotors are used */
  int32_t num_rotors;
  int32_t mode;                   /* FLATRATE_MODE_* */
  int32_t status;                 /* the value the tick returned */
  uint32_t flags;                 /* FLATRATE_FLAG_* of the outer and rate loops */
  uint32_t autopilot_flags;       /* FLATRATE_AP_* */
  uint32_t saturated;             /* FLATRATE_AXIS_* limited by the allocation */
  uint32_t dropped;               /* FLATRATE_AXIS_* given up after rotor failures */
  uint32_t failure_mask;          /* rotors treated as failed */
  double thrust;                  /* mass-normalized collective thrust command [m/s^2] */
  double w_B[3];                  /* body-rate command [rad/s] (baselines: 0) */
  double u_i[4];                  /* asked of the allocation [w_dot; T] */
  double achieved[4];             /* what the rotor speeds produce (model) */
  double p_ref[3], v_ref[3], a_ref[3], j_ref[3]; /* the reference flown [m, m/s, m/s^2, m/s^3] */
  double yaw_ref;                 /* [rad] (the heading itself when yaw is given up) */
  double p_est[3], v_est[3];      /* the estimate the controller saw [m, m/s] */
  double q_est[4];                /* w, x, y, z */
  uint64_t rejected_events;       /* events rejected since create */
  char reason[96];                /* why this mode (NUL-terminated, truncated) */
} flatrate_autopilot_output;

/* One control step at time t [s]. Whenever autopilot and out are valid (and the struct size
 * is accepted) *out is written, also on a negative status: WAITING (NOT_AVAILABLE, rotors
 * idle), INFEASIBLE (all commands 0), INVALID_ARGUMENT (a safe command). Returns OK or
 * LIMITED (a limit, a saturation, a degraded mode or a failure: the command is usable). */
FLATRATE_API int flatrate_autopilot_tick(flatrate_autopilot* autopilot, double t, flatrate_autopilot_output* out);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* FLATRATE_FLATRATE_H */
