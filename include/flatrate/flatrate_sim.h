/* flatrate — the simulation C ABI (library flatrate_sim, CMake target flatrate::sim), compiled
 * in plant/ (DESIGN.md section 2: the core's libflatrate_c never includes plant code).
 * docs/c_api.md, "Simulation". The conventions are those of flatrate.h: int status (0 ok,
 * 1 limited, negative errors, the values of FLATRATE_OK ...), struct_size first in every
 * struct, nothing thrown, printed or aborted; after a non-zero call flatrate_sim_last_error()
 * says why (per thread).
 *
 * Two levels:
 *  - a world (the Simbody plant with its sensors, wind and faults, built from a URDF) that a
 *    caller steps with rotor commands, reading the sensors and the truth back: close the loop
 *    with flatrate_autopilot_* (flatrate.h) or with your own controller;
 *  - flatrate_sim_fly: a whole scenario flown by flatrate's Autopilot, exactly as flatrate-fly
 *    flies it (the same metrics, the same JSON).
 */
#ifndef FLATRATE_FLATRATE_SIM_H
#define FLATRATE_FLATRATE_SIM_H

#include <stdint.h>

#include "flatrate/flatrate.h"

#if defined(FLATRATE_SIM_BUILDING)
#define FLATRATE_SIM_API __attribute__((visibility("default")))
#else
#define FLATRATE_SIM_API
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* Message of the last non-zero flatrate_sim_* call on this thread ("" if none; never null). */
FLATRATE_SIM_API const char* flatrate_sim_last_error(void);

/* --- a world ------------------------------------------------------------------------------ */

typedef struct flatrate_sim_world flatrate_sim_world;

#define FLATRATE_SIM_MAX_ROTOR_STOPS 4

typedef struct flatrate_sim_world_options {
  uint64_t struct_size;     /* sizeof(flatrate_sim_world_options) */
  int32_t noise;            /* non-zero (default): the paper's sensor noise; 0: exact sensors */
  int32_t ground;           /* non-zero (default): ground contact at z = 0 */
  uint64_t seed;            /* sensors and gusts (default 1) */
  double wind_speed;        /* steady wind along +x with Dryden gusts [m/s], [0, 30] (default 0) */
  double altitude;          /* for the Dryden intensities [m] (default 1) */
  double gust_airspeed;     /* for the gust correlation time [m/s] (default 2) */
  double pose_latency;      /* [s], [0, 0.2] (default 0) */
  double wind_step_time;    /* time of a wind step [s]; < 0 (default): none */
  double wind_step[3];      /* the wind added then [m/s] */
  int32_t num_rotor_stops;  /* how many of the stops below are used (default 0) */
  int32_t reserved;         /* 0 */
  int32_t stop_rotor[FLATRATE_SIM_MAX_ROTOR_STOPS];  /* rotor (0-based) that stops ... */
  double stop_time[FLATRATE_SIM_MAX_ROTOR_STOPS];    /* ... at this time [s] */
  double dropout_time;      /* no pose delivered from this time [s]; < 0 (default): none */
  double dropout_length;    /* ... for this long [s] */
  /* appended in ABI 0.2 (a caller of 0.1 passes struct_size 160 and gets the defaults): */
  const char* model_error;  /* NULL or "" (default): the plant is the URDF; else a model error SPEC as
                               flatrate-fly --model-error takes ("mass=0.2,kn=-0.15", "random:0.1"
                               drawn from seed); each quantity in [-0.5, 0.5], else INVALID_ARGUMENT */
} flatrate_sim_world_options;

FLATRATE_SIM_API int flatrate_sim_world_options_init(flatrate_sim_world_options* options);

/* A world for the vehicle of a URDF file (the same loader flatrate_vehicle_from_urdf uses),
 * at rest at the origin until flatrate_sim_world_reset_hover. Errors: INVALID_ARGUMENT (NULL,
 * sizes, options), IO_ERROR / PARSE_ERROR (the URDF). */
FLATRATE_SIM_API int flatrate_sim_world_create(const char* urdf_path, const flatrate_sim_world_options* options,
                                               flatrate_sim_world** out);
FLATRATE_SIM_API int flatrate_sim_world_destroy(flatrate_sim_world* world);

/* Restart at t = 0 hovering at p_W [m]: level, at rest, every rotor at its hover speed. */
FLATRATE_SIM_API int flatrate_sim_world_reset_hover(flatrate_sim_world* world, const double p_W[3]);

/* What one step returns: the sensor readings of this tick and the truth at its end. */
typedef struct flatrate_sim_readings {
  uint64_t struct_size;   /* sizeof(flatrate_sim_readings) */
  double t;               /* time at the end of the tick [s] */
  int32_t num_rotors;
  int32_t has_imu;        /* 1: imu_* hold a new sample */
  int32_t has_pose;       /* 1: pose_* hold a new sample (it may be late: pose_t_sample) */
  int32_t has_rotor_speeds; /* 1: rotor_speeds hold a new (quantized, eq 19) reading */
  double imu_t;           /* [s] */
  double gyro[3];         /* body rate [rad/s] */
  double accel[3];        /* specific force, body [m/s^2] */
  double pose_t_sample;   /* when the pose was true [s] */
  double pose_p[3];       /* [m] */
  double pose_q[4];       /* w, x, y, z */
  double rotor_speed_t;   /* [s] */
  double rotor_speeds[FLATRATE_MAX_ROTORS]; /* measured [rad/s] */
  /* truth */
  double p_W[3], v_W[3];  /* [m], [m/s] */
  double q_WB[4];         /* w, x, y, z */
  double w_B[3];          /* [rad/s] */
  double a_W[3];          /* [m/s^2] */
  double wind_W[3];       /* air velocity at the vehicle [m/s] */
  double n[FLATRATE_MAX_ROTORS]; /* actual rotor speeds [rad/s] */
} flatrate_sim_readings;

/* One tick (1 ms) with the rotor speed commands n[num_rotors] [rad/s] held over it. A
 * non-finite command is replaced (LIMITED, the message says which). */
FLATRATE_SIM_API int flatrate_sim_world_step(flatrate_sim_world* world, const double* n, int64_t num_rotors,
                                             flatrate_sim_readings* out);

/* The truth now (the has_* flags 0), e.g. after a reset. */
FLATRATE_SIM_API int flatrate_sim_world_truth(const flatrate_sim_world* world, flatrate_sim_readings* out);

/* --- a whole flight -------------------------------------------------------------------------- */

typedef struct flatrate_sim_flight_config {
  uint64_t struct_size;       /* sizeof(flatrate_sim_flight_config) */
  const char* urdf_path;      /* the vehicle (and plant) model; required */
  const char* scenario;       /* a built-in scenario (flatrate-fly --help lists them); default "hover" */
  const char* waypoints_file; /* NULL or "": the scenario's own waypoints */
  const char* log_path;       /* NULL or "": no CSV log */
  int32_t controller;         /* FLATRATE_OUTER_LOOP_* (default inversion) */
  int32_t noise;              /* non-zero (default): the paper's noise */
  uint64_t seed;              /* default 1 */
  double wind_speed;          /* < 0 (default): the scenario's */
  double duration;            /* measured time [s]; < 0 (default): the scenario's */
  double settle_time;         /* [s]; < 0 (default): 5 s with noise, 1 s without */
  double pose_latency;        /* [s] (default 0) */
  int32_t log_decimation;     /* log every n-th tick (default 10) */
  int32_t reserved;           /* 0 */
  /* appended in ABI 0.2 (a caller of 0.1 passes struct_size 96 and gets the defaults): */
  const char* model_error;    /* NULL or "" (default): none; else a model error SPEC (see the world options);
                                 the autopilot flies the URDF, the plant the URDF with this error */
  const char* sensor_log_path; /* NULL or "" (default): none; else the identification readings of the
                                 measured part (flatrate-fly --sensor-log, docs/identification.md) */
  double lumped_k[4];         /* all 0 (default): the URDF's k; else identified k = [k_wx, k_wy, k_wz,
                                 k_T] (eq 18) the autopilot allocates with, each > 0 */
  double floor;               /* the planned reference must stay above this z [m] (default 0, the
                               * ground; -INFINITY: no check): a plan below it is INFEASIBLE */
  double floor_margin;        /* appended (issue 27 part 2): the reference keeps this far above the
                               * floor [m], in [0, 10] (default 0.3; a shorter caller's struct: 0.3) */
  double vibration;           /* appended (issue 27 part 4): rotor vibration on the IMU, accelerometer
                               * RMS per axis [m/s^2], in [0, 100] (default 0, none; flatrate-fly
                               * --vibration; a shorter caller's struct: 0) */
  int32_t fault_rotor;        /* appended (issue 27 part 6): this rotor (0-based, below the vehicle's
                               * count) stops fault_time [s] into the measured part, in any scenario;
                               * < 0 (default, and a shorter caller's struct): none */
  int32_t reserved2;          /* 0 */
  double fault_time;          /* [s] in [0, the measured time), finite; < 0 (default) with no
                               * fault_rotor; else INVALID_ARGUMENT (flatrate-fly --fault ROTOR@TIME) */
} flatrate_sim_flight_config;

FLATRATE_SIM_API int flatrate_sim_flight_config_init(flatrate_sim_flight_config* config);

typedef struct flatrate_sim_metrics {
  uint64_t struct_size;        /* sizeof(flatrate_sim_metrics) */
  double rms_position_error;   /* [m] */
  double max_position_error;   /* [m] */
  double rms_position_error_xyz[3];
  double max_z_error;
  double rms_attitude_error;   /* [rad] */
  double max_rotor_saturation; /* 1 = at n_max */
  double duration;             /* measured [s] */
  double rms_estimation_error; /* [m] */
  double max_speed;            /* [m/s] */
  double max_tilt;             /* [rad] */
  double event_time, altitude_loss, lateral_deviation, recovery_time; /* when has_event */
  int32_t crashed;
  int32_t has_event;
  char crash_reason[64];
  /* The metrics as flatrate-fly prints them (one JSON object). Truncation is an error. */
  char json[2048];
} flatrate_sim_metrics;

/* Fly one scenario with flatrate's Autopilot on the Simbody plant (flatrate-fly does the
 * same). A crash is a result (crashed = 1), not an error. Errors: INVALID_ARGUMENT (NULL,
 * sizes, an unknown scenario, bad options), the URDF loader's, INFEASIBLE (no trajectory),
 * IO_ERROR (the log or waypoints file). */
FLATRATE_SIM_API int flatrate_sim_fly(const flatrate_sim_flight_config* config, flatrate_sim_metrics* metrics);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* FLATRATE_FLATRATE_SIM_H */
