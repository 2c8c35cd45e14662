"""flatrate.sim — the Simbody plant and whole flights from Python, over libflatrate_sim
(include/flatrate/flatrate_sim.h).

    w = flatrate.sim.World(flatrate.model("firefly"), noise=True, seed=1)
    w.reset_hover([0, 0, 1]); r = w.step(n)   # sensors of the tick and the truth
    metrics = flatrate.sim.fly("hover", seed=1)   # the FireFly unless urdf= names another

The library is the package's own lib/libflatrate_sim.so, unless FLATRATE_SIM_LIB (a file) or
FLATRATE_BUILD_DIR (a build tree, plant/libflatrate_sim.so) says otherwise (flatrate's module
docstring). fly() returns the metrics as a dict parsed from the same JSON flatrate-fly prints
(fly(..., raw=True) returns the JSON text itself).
"""
from __future__ import annotations

import ctypes
import json
import os
from ctypes import POINTER, byref, c_char, c_char_p, c_double, c_int, c_int32, c_int64, c_uint64, c_void_p
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import (INT32, UINT64, FlatrateError, _bundled_lib, _choice, _cstr, _find_file, _float, _Handle, _int, _new,
               _ptr, _vec, model)

MAX_ROTOR_STOPS = 4
_P = POINTER(c_double)


def _d(n):
    return c_double * n


class _WorldOptions(ctypes.Structure):
    _fields_ = [("struct_size", c_uint64), ("noise", c_int32), ("ground", c_int32), ("seed", c_uint64),
                ("wind_speed", c_double), ("altitude", c_double), ("gust_airspeed", c_double),
                ("pose_latency", c_double), ("wind_step_time", c_double), ("wind_step", _d(3)),
                ("num_rotor_stops", c_int32), ("reserved", c_int32), ("stop_rotor", c_int32 * MAX_ROTOR_STOPS),
                ("stop_time", _d(MAX_ROTOR_STOPS)), ("dropout_time", c_double), ("dropout_length", c_double),
                ("model_error", c_char_p)]


class _Readings(ctypes.Structure):
    _fields_ = [("struct_size", c_uint64), ("t", c_double), ("num_rotors", c_int32), ("has_imu", c_int32),
                ("has_pose", c_int32), ("has_rotor_speeds", c_int32), ("imu_t", c_double), ("gyro", _d(3)),
                ("accel", _d(3)), ("pose_t_sample", c_double), ("pose_p", _d(3)), ("pose_q", _d(4)),
                ("rotor_speed_t", c_double), ("rotor_speeds", _d(16)), ("p_W", _d(3)), ("v_W", _d(3)),
                ("q_WB", _d(4)), ("w_B", _d(3)), ("a_W", _d(3)), ("wind_W", _d(3)), ("n", _d(16))]


class _FlightConfig(ctypes.Structure):
    _fields_ = [("struct_size", c_uint64), ("urdf_path", c_char_p), ("scenario", c_char_p),
                ("waypoints_file", c_char_p), ("log_path", c_char_p), ("controller", c_int32), ("noise", c_int32),
                ("seed", c_uint64), ("wind_speed", c_double), ("duration", c_double), ("settle_time", c_double),
                ("pose_latency", c_double), ("log_decimation", c_int32), ("reserved", c_int32),
                ("model_error", c_char_p), ("sensor_log_path", c_char_p), ("lumped_k", _d(4)),
                ("floor", c_double), ("floor_margin", c_double), ("vibration", c_double),
                ("fault_rotor", c_int32), ("reserved2", c_int32), ("fault_time", c_double)]


class _Metrics(ctypes.Structure):
    _fields_ = [("struct_size", c_uint64), ("rms_position_error", c_double), ("max_position_error", c_double),
                ("rms_position_error_xyz", _d(3)), ("max_z_error", c_double), ("rms_attitude_error", c_double),
                ("max_rotor_saturation", c_double), ("duration", c_double), ("rms_estimation_error", c_double),
                ("max_speed", c_double), ("max_tilt", c_double), ("event_time", c_double),
                ("altitude_loss", c_double), ("lateral_deviation", c_double), ("recovery_time", c_double),
                ("crashed", c_int32), ("has_event", c_int32), ("crash_reason", c_char * 64), ("json", c_char * 2048)]


_lib = None


def _find_library() -> str:
    return _find_file("FLATRATE_SIM_LIB", "plant/libflatrate_sim.so", _bundled_lib("libflatrate_sim"),
                      "libflatrate_sim")


def library() -> ctypes.CDLL:
    """The loaded simulation library, with argument and result types declared."""
    global _lib
    if _lib is None:
        lib = ctypes.CDLL(_find_library())
        sigs = {
            "flatrate_sim_last_error": (c_char_p, []),
            "flatrate_sim_world_options_init": (c_int, [POINTER(_WorldOptions)]),
            "flatrate_sim_world_create": (c_int, [c_char_p, POINTER(_WorldOptions), POINTER(c_void_p)]),
            "flatrate_sim_world_destroy": (c_int, [c_void_p]),
            "flatrate_sim_world_reset_hover": (c_int, [c_void_p, _P]),
            "flatrate_sim_world_step": (c_int, [c_void_p, _P, c_int64, POINTER(_Readings)]),
            "flatrate_sim_world_truth": (c_int, [c_void_p, POINTER(_Readings)]),
            "flatrate_sim_flight_config_init": (c_int, [POINTER(_FlightConfig)]),
            "flatrate_sim_fly": (c_int, [POINTER(_FlightConfig), POINTER(_Metrics)]),
        }
        for name, (res, args) in sigs.items():
            f = getattr(lib, name)
            f.restype = res
            f.argtypes = args
        _lib = lib
    return _lib


def available() -> bool:
    """True when libflatrate_sim can be loaded (a build with the plant)."""
    try:
        library()
        return True
    except OSError:
        return False


def check(status: int) -> int:
    """Raise FlatrateError (with the simulation library's message) for a negative status."""
    if status < 0:
        raise FlatrateError(status, library().flatrate_sim_last_error().decode())
    return status


@dataclass
class Readings:
    """One tick of the world: the sensors that produced a sample (None otherwise) and the truth."""
    t: float
    imu: tuple | None            # (t, gyro[3], accel[3])
    pose: tuple | None           # (t_sample, p[3], q[4] w, x, y, z)
    rotor_speeds: tuple | None   # (t, n[num_rotors]) measured, quantized (eq 19)
    p_W: np.ndarray
    v_W: np.ndarray
    q_WB: np.ndarray
    w_B: np.ndarray
    a_W: np.ndarray
    wind_W: np.ndarray
    n: np.ndarray                # actual rotor speeds


def _readings(r: _Readings) -> Readings:
    nr = r.num_rotors
    return Readings(
        r.t,
        (r.imu_t, np.array(r.gyro[:]), np.array(r.accel[:])) if r.has_imu else None,
        (r.pose_t_sample, np.array(r.pose_p[:]), np.array(r.pose_q[:])) if r.has_pose else None,
        (r.rotor_speed_t, np.array(r.rotor_speeds[:nr])) if r.has_rotor_speeds else None,
        np.array(r.p_W[:]), np.array(r.v_W[:]), np.array(r.q_WB[:]), np.array(r.w_B[:]), np.array(r.a_W[:]),
        np.array(r.wind_W[:]), np.array(r.n[:nr]))


class World(_Handle):
    """The Simbody plant with its sensors, wind and faults (flatrate_sim_world).

    urdf: the vehicle's file (default: the bundled FireFly, flatrate.model()). Keyword options:
    noise (bool), ground (bool), seed (0..2**64-1), wind_speed [m/s], altitude (> 0, for the
    Dryden intensities) [m], gust_airspeed (> 0) [m/s], pose_latency [s],
    wind_step=(time, [wx, wy, wz]), rotor_stops=[(rotor, time), ...], dropout=(time, length),
    model_error="mass=0.2,kn=-0.15" (the plant's vehicle differs from the URDF; a SPEC as
    flatrate-fly --model-error takes, "random:F" drawn from seed). Event times must be finite
    and >= 0; a bad value raises ValueError before the library is called."""

    def __init__(self, urdf=None, *, wind_step=None, rotor_stops=(), dropout=None, model_error=None, **options):
        """A world for the vehicle of `urdf`, at rest at the origin until reset_hover(); the
        options are the class docstring's."""
        lib = library()
        o = _WorldOptions()
        check(lib.flatrate_sim_world_options_init(byref(o)))
        for k, v in options.items():
            if k in ("noise", "ground"):
                setattr(o, k, 1 if v else 0)
            elif k == "seed":
                o.seed = _int(v, "seed", *UINT64)
            elif k in ("wind_speed", "pose_latency"):
                setattr(o, k, _float(v, k))
            elif k in ("altitude", "gust_airspeed"):
                x = _float(v, k)
                if not x > 0:
                    raise ValueError(f"{k} must be > 0 (the Dryden gust model's), got {x}")
                setattr(o, k, x)
            else:
                raise TypeError(f"unknown world option {k!r} (valid: noise, ground, seed, wind_speed, altitude, "
                                f"gust_airspeed, pose_latency, wind_step, rotor_stops, dropout, model_error)")
        if wind_step is not None:
            o.wind_step_time = _event_time(wind_step[0], "wind_step time")
            o.wind_step[:] = [_float(x, "wind_step") for x in _vec(wind_step[1], 3, "wind_step")]
        stops = list(rotor_stops)
        if len(stops) > MAX_ROTOR_STOPS:
            raise ValueError(f"at most {MAX_ROTOR_STOPS} rotor stops, got {len(stops)}")
        o.num_rotor_stops = len(stops)
        for i, (rotor, time) in enumerate(stops):
            o.stop_rotor[i] = _int(rotor, "rotor_stops rotor", 0, INT32[1], " (0-based)")
            o.stop_time[i] = _event_time(time, "rotor_stops time")
        if dropout is not None:
            o.dropout_time = _event_time(dropout[0], "dropout time")
            o.dropout_length = _float(dropout[1], "dropout length")
            if not o.dropout_length > 0:
                raise ValueError(f"dropout length must be > 0 [s], got {o.dropout_length}")
        o.model_error = None if model_error is None else _cstr(model_error, "model_error")
        self.urdf = str(urdf if urdf is not None else model())
        self.ground = bool(o.ground)
        h = c_void_p()
        check(lib.flatrate_sim_world_create(_cstr(self.urdf, "urdf"), byref(o), byref(h)))
        super().__init__(h)
        self.num_rotors = self.truth().n.size

    def _describe(self) -> str:
        return f"{Path(self.urdf).name}, {self.num_rotors} rotors, t = {self.truth().t:.3f} s"

    _destroy = "flatrate_sim_world_destroy"

    @staticmethod
    def _loaded():
        return _lib  # libflatrate_sim owns the world handles

    def reset_hover(self, p_W) -> None:
        """Restart at t = 0 hovering at p_W [m], rotors at their hover speeds. With the ground
        on, p_W[2] must be > 0 (ValueError): a vehicle started at or below the ground would
        be thrown out of it by the contact springs."""
        p = _vec(p_W, 3, "p_W")
        if not np.all(np.isfinite(p)):
            raise ValueError(f"p_W must be finite, got {p.tolist()}")
        if self.ground and not p[2] > 0:
            raise ValueError(f"p_W[2] = {p[2]} m is not above the ground (z = 0); start higher or "
                             f"create the World with ground=False")
        check(library().flatrate_sim_world_reset_hover(self.handle, _ptr(p)))

    def step(self, n) -> Readings:
        """One 1 ms tick with the rotor speed commands n [rad/s] held over it."""
        a = np.ascontiguousarray(n, dtype=np.float64).reshape(-1)
        r = _new(_Readings)
        check(library().flatrate_sim_world_step(self.handle, _ptr(a), a.size, byref(r)))
        return _readings(r)

    def truth(self) -> Readings:
        """The truth now (the sensor fields None)."""
        r = _new(_Readings)
        check(library().flatrate_sim_world_truth(self.handle, byref(r)))
        return _readings(r)


CONTROLLERS = {"inversion": 0, "se3": 1, "cascade": 2, "indi": 3}


def _event_time(t, name: str) -> float:
    """An event's time [s]: finite and >= 0 (a NaN would silently mean "no event")."""
    x = _float(t, name)
    if x < 0:
        raise ValueError(f"{name} must be >= 0 [s], got {x}")
    return x


def _optional(value, name: str, lo: float, hi: float) -> float:
    """None: -1, the library's "the scenario's default"; else a finite value in [lo, hi]."""
    if value is None:
        return -1.0
    x = _float(value, name)
    if not lo <= x <= hi:
        raise ValueError(f"{name} must be in [{lo:g}, {hi:g}], got {x} (None: the scenario's default)")
    return x


def fly(scenario: str = "hover", *, urdf=None, controller: str = "inversion", seed: int = 1, noise: bool = True,
        wind_speed: float | None = None, duration: float | None = None, settle_time: float | None = None,
        pose_latency: float = 0.0, waypoints=None, log=None, log_decimation: int = 10, model_error=None,
        sensor_log=None, k=None, floor: float = 0.0, floor_margin: float = 0.3, vibration: float = 0.0,
        fault_rotor: int | None = None, fault_time: float | None = None, raw: bool = False):
    """Fly a scenario with flatrate's Autopilot on the Simbody plant, as flatrate-fly does.

    model_error: a SPEC as flatrate-fly --model-error takes ("mass=0.2,kn=-0.15", "random:0.1"):
    the plant's vehicle differs from the URDF the autopilot flies. sensor_log: a path for the
    identification readings (flatrate-fly --sensor-log). k: identified [k_wx, k_wy, k_wz, k_T]
    (eq 18) to fly with, or the path of flatrate-identify's JSON (its batch k, else ekf / ml).

    wind_speed [m/s], duration (the measured part) [s], settle_time [s]: None (default) takes
    the scenario's. log_decimation: log every n-th tick (1..1000000).

    Returns the metrics as a dict (the JSON flatrate-fly prints; raw=True: that JSON text).
    urdf defaults to the bundled FireFly (flatrate.model()). floor: the planned reference must
    stay above it [m] (certified before flight; float('-inf'): no check), else FlatrateError;
    floor_margin [m] in [0, 10]: it keeps that much above it (default 0.3, issue 27 part 2).
    vibration [m/s^2] in [0, 100]: rotor vibration on the IMU, accelerometer RMS per axis
    (flatrate-fly --vibration; default 0, none; issue 27 part 4).
    fault_rotor, fault_time: rotor fault_rotor (0-based) stops fault_time [s] into the measured
    part, in any scenario (flatrate-fly --fault ROTOR@TIME; issue 27 part 6); both or neither.
    The library refuses (FlatrateError) a rotor beyond the vehicle's or a time outside the
    measured part; the metrics then carry fault_rotor, fault_time and the recovery metrics
    (event_time, altitude_loss, ...) of the fault.
    A bad argument raises ValueError or TypeError before the library is called."""
    lib = library()
    c = _FlightConfig()
    check(lib.flatrate_sim_flight_config_init(byref(c)))
    keep = [_cstr(urdf if urdf is not None else model(), "urdf"), _cstr(scenario, "scenario"),
            None if waypoints is None else _cstr(waypoints, "waypoints"),
            None if log is None else _cstr(log, "log"),
            None if model_error is None else _cstr(model_error, "model_error"),
            None if sensor_log is None else _cstr(sensor_log, "sensor_log")]
    c.urdf_path, c.scenario, c.waypoints_file, c.log_path, c.model_error, c.sensor_log_path = keep
    if k is not None:
        c.lumped_k[:] = [float(x) for x in (read_k(k) if isinstance(k, (str, os.PathLike)) else _vec(k, 4, "k"))]
    c.controller = _choice(controller, "controller", CONTROLLERS)
    c.noise = 1 if noise else 0
    c.seed = _int(seed, "seed", *UINT64)
    c.wind_speed = _optional(wind_speed, "wind_speed", 0.0, 30.0)
    c.duration = _optional(duration, "duration", 0.01, 3600.0)
    c.settle_time = _optional(settle_time, "settle_time", 0.0, 60.0)
    c.pose_latency = _float(pose_latency, "pose_latency")
    c.log_decimation = _int(log_decimation, "log_decimation", 1, 1_000_000)
    c.floor = _float(floor, "floor", finite=False)
    if c.floor == float("inf"):
        raise ValueError(f"floor must be a height [m] or float('-inf') (no check), got {c.floor}")
    c.floor_margin = _float(floor_margin, "floor_margin")
    if not 0.0 <= c.floor_margin <= 10.0:
        raise ValueError(f"floor_margin must be in [0, 10] m, got {c.floor_margin}")
    c.vibration = _float(vibration, "vibration")
    if not 0.0 <= c.vibration <= 100.0:
        raise ValueError(f"vibration must be in [0, 100] m/s^2 RMS per axis, got {c.vibration}")
    if (fault_rotor is None) != (fault_time is None):
        raise ValueError(f"fault_rotor and fault_time go together (a rotor stops at a time), got fault_rotor="
                         f"{fault_rotor!r}, fault_time={fault_time!r}")
    if fault_rotor is not None:
        c.fault_rotor = _int(fault_rotor, "fault_rotor", 0, INT32[1], " (0-based)")
        c.fault_time = _event_time(fault_time, "fault_time")
    m = _new(_Metrics)
    check(lib.flatrate_sim_fly(byref(c), byref(m)))
    text = m.json.decode()
    if raw:
        return text
    # null in the JSON is a metric that has no value (e.g. nothing measured before a crash): NaN.
    return {key: _nan_for_null(v) for key, v in json.loads(text).items()}


def _nan_for_null(v):
    if v is None:
        return float("nan")
    return [_nan_for_null(x) for x in v] if isinstance(v, list) else v


def read_k(path) -> np.ndarray:
    """k = [k_wx, k_wy, k_wz, k_T] from flatrate-identify's JSON output (the batch k; an axis the
    batch gave no number takes the ekf / ml one) or from {"k": [...]}. ValueError when one is missing."""
    with open(path) as f:
        d = json.load(f)
    if "batch" in d:
        k = list(d["batch"].get("k", [None] * 4))
        for a, name in enumerate(("k_wx", "k_wy", "k_wz")):
            if k[a] is None:
                k[a] = d.get("ekf", {}).get(name)
        if k[3] is None:
            k[3] = d.get("ml", {}).get("k_T")
    else:
        k = d.get("k")
    if k is None or len(k) != 4 or any(x is None or not x > 0 for x in k):
        raise ValueError(f"{path}: no positive k_wx, k_wy, k_wz, k_T in it (not identified?)")
    return np.array(k, dtype=float)
