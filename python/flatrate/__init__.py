"""flatrate — Python bindings of flatrate's C ABI (ctypes; include/flatrate/flatrate.h).

flatrate flies multicopters along smooth trajectories with an inversion-based direct position
controller (Achtelik et al., IROS 2013). The installed package carries its compiled parts: the
C library libflatrate_c, the simulation library libflatrate_sim, the command-line programs and
the URDF vehicles (flatrate.model("firefly")). docs/python.md is the guide.

    traj = flatrate.Trajectory.plan(waypoints, vmax=2, amax=2.5)   # a trajectory (Sec. IV)
    veh = flatrate.Vehicle.firefly()                                # geometry, eq (15)-(18)
    ctl = flatrate.Controller(veh); ctl.step(reference, state, dt)  # rotor speeds (eq 9-17)
    ap = flatrate.Autopilot(veh)                                    # EKF + chain + failures
    flatrate.sim.fly("hover")                                       # a whole simulated flight
    flatrate.campaign                                               # Monte Carlo campaigns

Where the libraries come from, first match wins: FLATRATE_C_LIB / FLATRATE_SIM_LIB (a file),
FLATRATE_BUILD_DIR (a CMake build tree), the package's own lib/ folder, and, when the package
is imported from a checkout, the checkout's build/. library_paths() tells which was used.

Errors raise FlatrateError (with .status and the library's message) for a refusal by the
library, ValueError / TypeError for arguments refused before the call. Handles are freed when
the Python object is collected, or explicitly with close() / a `with` block.
"""
from __future__ import annotations

import ctypes
import operator
import os
from ctypes import POINTER, byref, c_char_p, c_double, c_int, c_int32, c_int64, c_uint32, c_uint64, c_void_p
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = [
    "FlatrateError", "library", "library_paths", "version", "status_name", "check", "last_error",
    "model", "models_dir", "MODELS",
    "Trajectory", "Sample", "SAMPLE_COLUMNS", "COSTS", "Vehicle", "Allocation", "Controller", "Command",
    "OUTER_LOOPS", "GAIN_NAMES", "Autopilot", "AutopilotOutput", "sim", "campaign",
    "OK", "LIMITED", "INVALID_ARGUMENT", "INFEASIBLE", "NOT_CONVERGED", "NUMERICAL_ERROR",
    "IO_ERROR", "PARSE_ERROR", "NOT_AVAILABLE", "INTERNAL_ERROR",
    "AXIS_ROLL", "AXIS_PITCH", "AXIS_YAW", "AXIS_THRUST",
]

_HERE = Path(__file__).resolve().parent
# The checkout this package sits in, when it is imported from python/flatrate (None once installed).
_REPO = _HERE.parents[1] if (_HERE.parents[1] / "include" / "flatrate" / "flatrate.h").is_file() else None


def _build_dirs() -> list:
    """Build trees to look in: FLATRATE_BUILD_DIR, else the checkout's build/ (source tree only)."""
    env = os.environ.get("FLATRATE_BUILD_DIR")
    if env:
        return [Path(env)]
    return [_REPO / "build"] if _REPO is not None else []


def _find_file(env_var: str, build_subpath: str, bundled: Path, what: str) -> str:
    """The first of: $env_var, <build dir>/build_subpath, the bundled file; OSError naming all."""
    env = os.environ.get(env_var)
    if env:
        return env
    for b in _build_dirs():
        if (b / build_subpath).exists():
            return str(b / build_subpath)
    if bundled.exists():
        return str(bundled)
    tried = [f"${env_var}"] + [str(b / build_subpath) for b in _build_dirs()] + [str(bundled)]
    raise OSError(f"{what} not found (looked at {', '.join(tried)}): install the package with "
                  f"`pip install .` from a checkout, or set {env_var} to the library's path or "
                  f"FLATRATE_BUILD_DIR to a build tree")


def _bundled_lib(stem: str) -> Path:
    """The package's own copy: lib/<stem>.so.<major> (its SONAME), as the wheel installs it."""
    found = sorted((_HERE / "lib").glob(stem + ".so*"), key=lambda p: len(p.name))
    return found[0] if found else _HERE / "lib" / (stem + ".so")


def models_dir() -> Path:
    """The folder of the URDF vehicles: $FLATRATE_MODELS_DIR, the package's models/, or the
    checkout's examples/models."""
    env = os.environ.get("FLATRATE_MODELS_DIR")
    if env:
        return Path(env)
    if (_HERE / "models").is_dir():
        return _HERE / "models"
    if _REPO is not None:
        return _REPO / "examples" / "models"
    raise OSError("no URDF models: the package was installed without them; set FLATRATE_MODELS_DIR")


MODELS = ("firefly", "hexacopter_tilted", "quadrotor_x", "quadrotor_plus")


def model(name: str = "firefly") -> str:
    """The path of a bundled URDF vehicle: one of MODELS."""
    if name not in MODELS:
        raise ValueError(f"unknown model {name!r} (valid: {', '.join(MODELS)})")
    return str(models_dir() / f"{name}.urdf")


def library_paths() -> dict:
    """Where the two libraries are (or would be) loaded from: {"c": path, "sim": path}; a path
    that cannot be found is given as the OSError's message."""
    out = {}
    for key, finder in (("c", _find_library), ("sim", lambda: _find_file(
            "FLATRATE_SIM_LIB", "plant/libflatrate_sim.so", _bundled_lib("libflatrate_sim"), "libflatrate_sim"))):
        try:
            out[key] = finder()
        except OSError as e:
            out[key] = str(e)
    return out


# The LCM bridge's messages (plant/lcm/*.lcm) are generated by lcm-gen at build time; the wheel
# installs them inside this package, and a build tree's <build>/python/flatrate/ joins the
# package's path, so that `from flatrate.imu_t import imu_t` works either way (docs/lcm.md).
for _b in _build_dirs():
    if (_b / "python" / "flatrate").is_dir():
        __path__.append(str(_b / "python" / "flatrate"))

# Status codes (flatrate.h).
OK, LIMITED = 0, 1
INVALID_ARGUMENT, INFEASIBLE, NOT_CONVERGED, NUMERICAL_ERROR = -1, -2, -3, -4
IO_ERROR, PARSE_ERROR, NOT_AVAILABLE, INTERNAL_ERROR = -5, -6, -7, -99
AXIS_ROLL, AXIS_PITCH, AXIS_YAW, AXIS_THRUST = 1, 2, 4, 8
MAX_ROTORS = 16
ABI_VERSION = 1

# Columns of a batch-sampled row (FLATRATE_SAMPLE_COLUMNS).
SAMPLE_COLUMNS = ("t", "px", "py", "pz", "vx", "vy", "vz", "ax", "ay", "az", "jx", "jy", "jz",
                  "sx", "sy", "sz", "yaw", "yaw_rate")

COSTS = {"velocity": 1, "acceleration": 2, "jerk": 3, "snap": 4}


class FlatrateError(RuntimeError):
    """A flatrate call returned an error status; `status` holds the code."""

    def __init__(self, status: int, message: str):
        super().__init__(f"{message} (status {status}: {status_name(status)})")
        self.status = status
        self.message = message


# --- the C structs (same layout as flatrate.h) ----------------------------------------------
def _d(n):
    return c_double * n


class _PlanOptions(ctypes.Structure):
    _fields_ = [("struct_size", c_uint64), ("cost", c_int32), ("order", c_int32), ("continuity", c_int32),
                ("rest", c_int32), ("max_velocity", c_double), ("max_acceleration", c_double),
                ("max_jerk", c_double), ("max_snap", c_double), ("per_axis", c_int32),
                ("reduce_total_time", c_int32), ("segment_times", POINTER(c_double)),
                ("num_segment_times", c_int64), ("position_lower", _d(3)), ("position_upper", _d(3)),
                ("start_state", _d(16)), ("start_given", c_int32), ("reserved0", c_int32),
                ("thrust_min", c_double), ("thrust_max", c_double), ("body_rate_max", c_double)]


class _TrajectoryInfo(ctypes.Structure):
    _fields_ = [("struct_size", c_uint64), ("total_time", c_double), ("num_segments", c_int32),
                ("dims", c_int32), ("order", c_int32), ("cost_derivative", c_int32), ("cost", c_double),
                ("kkt_residual", c_double), ("iterations", c_int32), ("reserved", c_int32),
                ("max_norm", _d(4)), ("position_min", _d(3)), ("position_max", _d(3))]


class _Sample(ctypes.Structure):
    _fields_ = [("struct_size", c_uint64), ("t", c_double), ("p", _d(3)), ("v", _d(3)), ("a", _d(3)),
                ("j", _d(3)), ("snap", _d(3)), ("yaw", c_double), ("yaw_rate", c_double),
                ("yaw_acceleration", c_double)]


class _VehicleInfo(ctypes.Structure):
    _fields_ = [("struct_size", c_uint64), ("mass", c_double), ("inertia", _d(9)), ("num_rotors", c_int32),
                ("reserved", c_int32), ("arm_length", c_double), ("lumped_k", _d(4))]


class _Rotor(ctypes.Structure):
    _fields_ = [("struct_size", c_uint64), ("p_B", _d(3)), ("axis_B", _d(3)), ("spin", c_int32),
                ("reserved", c_int32), ("k_n", c_double), ("k_m", c_double), ("n_min", c_double),
                ("n_max", c_double), ("tau_up", c_double), ("tau_down", c_double)]


class _Allocation(ctypes.Structure):
    _fields_ = [("struct_size", c_uint64), ("achieved", _d(4)), ("saturated", c_uint32), ("dropped", c_uint32),
                ("status", c_int32), ("reserved", c_int32)]


OUTER_LOOPS = {"inversion": 0, "se3": 1, "cascade": 2, "indi": 3}
GAIN_NAMES = ("jerk_omega", "jerk_zeta", "jerk_alpha", "accel_omega", "accel_zeta", "k_a_a", "yaw_p",
              "rate_kp_xy", "rate_kp_z", "se3_k_x", "se3_k_v", "se3_k_R", "se3_k_W", "cas_k_p", "cas_k_vp",
              "cas_k_vi", "cas_k_vd", "cas_k_att", "cas_k_wp", "cas_k_wi", "cas_k_wd", "accel_k_i", "se3_k_i",
              "indi_k_p", "indi_k_v", "indi_k_att", "indi_k_att_z", "indi_k_rate", "indi_k_rate_z", "indi_filter_hz")
_STRUCT_GAINS = GAIN_NAMES[:23]  # flatrate_gains; the indi_* ones are flatrate_indi_gains (ABI 0.7)


class _Gains(ctypes.Structure):  # flatrate_gains
    _fields_ = [(name, c_double) for name in _STRUCT_GAINS]


class _IndiGains(ctypes.Structure):  # flatrate_indi_gains
    _fields_ = [(name[len("indi_"):], c_double) for name in GAIN_NAMES[23:]] + \
        [("measured_rotors", c_int32), ("reserved", c_int32)]


class _ControllerOptions(ctypes.Structure):
    _fields_ = [("struct_size", c_uint64), ("acceleration_bandwidth", c_double),
                ("acceleration_damping", c_double), ("jerk_bandwidth", c_double), ("jerk_damping", c_double),
                ("jerk_real_pole", c_double), ("yaw_gain", c_double), ("yaw_integral_gain", c_double),
                ("rate_gain", _d(3)), ("thrust_min", c_double), ("thrust_max", c_double),
                ("outer_loop", c_int32), ("reserved", c_int32), ("rate_brake_angle", c_double), ("gains", _Gains),
                ("indi", _IndiGains), ("accel_filter_hz", c_double), ("rotor_drag", c_double * 3)]


class _Reference(ctypes.Structure):
    _fields_ = [("struct_size", c_uint64), ("p", _d(3)), ("v", _d(3)), ("a", _d(3)), ("j", _d(3)),
                ("snap", _d(3)), ("yaw", c_double), ("yaw_rate", c_double), ("yaw_acceleration", c_double)]


class _State(ctypes.Structure):
    _fields_ = [("struct_size", c_uint64), ("p_W", _d(3)), ("v_W", _d(3)), ("q_WB", _d(4)), ("a_W", _d(3)),
                ("w_B", _d(3))]


class _Command(ctypes.Structure):
    _fields_ = [("struct_size", c_uint64), ("n", _d(MAX_ROTORS)), ("num_rotors", c_int32), ("status", c_int32),
                ("thrust", c_double), ("w_B", _d(3)), ("u_i", _d(4)), ("achieved", _d(4)), ("flags", c_uint32),
                ("saturated", c_uint32), ("dropped", c_uint32), ("reserved", c_uint32)]


def _new(cls):
    s = cls()
    s.struct_size = ctypes.sizeof(cls)
    return s


# --- the library ---------------------------------------------------------------------------
def _find_library() -> str:
    return _find_file("FLATRATE_C_LIB", "src/libflatrate_c.so", _bundled_lib("libflatrate_c"), "libflatrate_c")


_lib = None
_P = POINTER(c_double)


def _declare(lib):
    sigs = {
        "flatrate_version": (c_char_p, []),
        "flatrate_abi_version": (c_int, []),
        "flatrate_last_error": (c_char_p, []),
        "flatrate_status_name": (c_char_p, [c_int]),
        "flatrate_plan_options_init": (c_int, [POINTER(_PlanOptions)]),
        "flatrate_trajectory_plan": (c_int, [_P, c_int64, c_int32, POINTER(_PlanOptions), POINTER(c_void_p)]),
        "flatrate_plan_options_set_vehicle": (c_int, [POINTER(_PlanOptions), c_void_p, c_double, c_double]),
        "flatrate_trajectory_destroy": (c_int, [c_void_p]),
        "flatrate_trajectory_get_info": (c_int, [c_void_p, POINTER(_TrajectoryInfo)]),
        "flatrate_trajectory_segment_times": (c_int, [c_void_p, _P, c_int64]),
        "flatrate_trajectory_coefficients": (c_int, [c_void_p, c_int32, c_int32, _P, c_int64]),
        "flatrate_trajectory_sample": (c_int, [c_void_p, c_double, POINTER(_Sample)]),
        "flatrate_trajectory_sample_uniform": (c_int, [c_void_p, c_double, c_double, c_int64, _P, c_int64]),
        "flatrate_trajectory_sample_times": (c_int, [c_void_p, _P, c_int64, _P, c_int64]),
        "flatrate_vehicle_create_firefly": (c_int, [POINTER(c_void_p)]),
        "flatrate_vehicle_load_urdf": (c_int, [c_char_p, POINTER(c_void_p)]),
        "flatrate_vehicle_parse_urdf": (c_int, [c_char_p, POINTER(c_void_p)]),
        "flatrate_vehicle_destroy": (c_int, [c_void_p]),
        "flatrate_vehicle_get_info": (c_int, [c_void_p, POINTER(_VehicleInfo)]),
        "flatrate_vehicle_get_rotor": (c_int, [c_void_p, c_int32, POINTER(_Rotor)]),
        "flatrate_vehicle_allocation_matrix": (c_int, [c_void_p, _P, c_int64]),
        "flatrate_vehicle_effectiveness": (c_int, [c_void_p, _P, c_int64]),
        "flatrate_vehicle_hover_speeds": (c_int, [c_void_p, _P, c_int64]),
        "flatrate_vehicle_allocate": (c_int, [c_void_p, _P, c_uint32, _P, c_int64, POINTER(_Allocation)]),
        "flatrate_vehicle_set_lumped_parameters": (c_int, [c_void_p, _P]),
        "flatrate_controller_set_lumped_parameters": (c_int, [c_void_p, _P]),
        "flatrate_controller_options_init": (c_int, [POINTER(_ControllerOptions)]),
        "flatrate_controller_create": (c_int, [c_void_p, POINTER(_ControllerOptions), POINTER(c_void_p)]),
        "flatrate_controller_destroy": (c_int, [c_void_p]),
        "flatrate_controller_reset": (c_int, [c_void_p]),
        "flatrate_controller_set_failure_mask": (c_int, [c_void_p, c_uint32]),
        "flatrate_controller_rotor_speeds": (c_int, [c_void_p, _P, c_int]),
        "flatrate_reference_from_sample": (c_int, [POINTER(_Sample), POINTER(_Reference)]),
        "flatrate_controller_step": (c_int, [c_void_p, POINTER(_Reference), POINTER(_State), c_double,
                                             POINTER(_Command)]),
    }
    for name, (res, args) in sigs.items():
        f = getattr(lib, name)
        f.restype = res
        f.argtypes = args


def library() -> ctypes.CDLL:
    """The loaded C library, with argument and result types declared."""
    global _lib
    if _lib is None:
        lib = ctypes.CDLL(_find_library())
        _declare(lib)
        if lib.flatrate_abi_version() != ABI_VERSION:
            raise OSError(f"libflatrate_c has ABI version {lib.flatrate_abi_version()}, "
                          f"this wrapper speaks {ABI_VERSION}")
        _lib = lib
    return _lib


def check(status: int) -> int:
    """Raise FlatrateError for a negative status; return warnings (>= 0) unchanged."""
    if status < 0:
        raise FlatrateError(status, library().flatrate_last_error().decode())
    return status


def last_error() -> str:
    """Message of the last non-zero call on this thread."""
    return library().flatrate_last_error().decode()


def version() -> str:
    """The C library's version, e.g. "0.1.0"."""
    return library().flatrate_version().decode()


def status_name(status: int) -> str:
    """The name of a status code (OK, INVALID_ARGUMENT, ...)."""
    return library().flatrate_status_name(_int(status, "status", *INT32)).decode()


INT32 = (-(1 << 31), (1 << 31) - 1)
INT64 = (-(1 << 63), (1 << 63) - 1)
UINT32 = (0, (1 << 32) - 1)
UINT64 = (0, (1 << 64) - 1)


def _int(value, name: str, lo: int, hi: int, meaning: str = "", shown: str = "") -> int:
    """An integer argument checked before ctypes sees it: ctypes would cut 2**32 + 7 to 7 and
    9.7 to 9. TypeError for a non-integer (a bool included), ValueError outside [lo, hi]."""
    if isinstance(value, bool):
        raise TypeError(f"{name} must be an integer, got a bool")
    try:
        v = operator.index(value)
    except TypeError:
        raise TypeError(f"{name} must be an integer, got {type(value).__name__} {value!r}") from None
    if not lo <= v <= hi:
        raise ValueError(f"{name} must be in {shown or f'{lo}..{hi}'}{meaning}, got {v}")
    return v


def _mask(mask) -> int:
    """A rotor failure mask as the uint32_t the library takes: refused, not cut to 32 bits."""
    return _int(mask, "failure_mask", *UINT32, " (bit i: rotor i failed)", shown="0..2**32-1")


def _float(value, name: str, *, finite: bool = True) -> float:
    """A real argument; NaN (and, when finite, +-inf) refused with a ValueError."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number, got {type(value).__name__} {value!r}") from None
    if v != v or (finite and v in (float("inf"), float("-inf"))):
        raise ValueError(f"{name} must be a {'finite ' if finite else ''}number, got {v}")
    return v


def _cstr(value, name: str) -> bytes:
    """A str or path as the NUL-terminated bytes C takes: one holding NUL is refused (C would
    read only the part before it: "hover\\0garbage" would fly hover)."""
    b = os.fsencode(value) if isinstance(value, (os.PathLike, bytes)) else str(value).encode()
    if b"\0" in b:
        raise ValueError(f"{name} holds a NUL character: {value!r}")
    return b


def _choice(value, name: str, table) -> int:
    """The code of a named choice; ValueError naming the valid names."""
    if value not in table:
        raise ValueError(f"unknown {name} {value!r} (valid: {', '.join(table)})")
    return table[value]


def _vec(x, n, name):
    a = np.ascontiguousarray(x, dtype=np.float64).reshape(-1)
    if a.size != n:
        raise ValueError(f"{name} needs {n} values, got {a.size}")
    return a


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(_P)


class _Handle:
    """Owns one C handle; freed by close(), a `with` block or garbage collection."""

    _destroy = ""

    def __init__(self, handle: c_void_p):
        self._h = handle

    @staticmethod
    def _loaded():
        """The library that owns this handle type (None once unloaded)."""
        return _lib

    def close(self):
        h, self._h = getattr(self, "_h", None), None
        lib = self._loaded()
        if h is not None and h.value is not None and lib is not None:
            getattr(lib, self._destroy)(h)

    def __del__(self):
        self.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    @property
    def handle(self) -> c_void_p:
        """The C handle (ValueError once closed)."""
        if getattr(self, "_h", None) is None:
            raise ValueError(f"{type(self).__name__} is closed")
        return self._h

    def _describe(self) -> str:
        return ""

    def __repr__(self) -> str:
        if getattr(self, "_h", None) is None:
            return f"<flatrate.{type(self).__name__} (closed)>"
        return f"<flatrate.{type(self).__name__}: {self._describe()}>"


# --- trajectory ------------------------------------------------------------------------------
@dataclass
class Sample:
    """A trajectory sample: flat outputs and derivatives (numpy arrays of 3, SI units)."""
    t: float
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    j: np.ndarray
    snap: np.ndarray
    yaw: float
    yaw_rate: float
    yaw_acceleration: float = 0.0


def _start_state(start) -> np.ndarray:
    """The 16 numbers of flatrate_plan_options.start_state from a Sample or a (3 | 4) x 4 array."""
    if isinstance(start, Sample):
        st = np.full((4, 4), np.nan)
        st[:3] = np.column_stack([start.v, start.a, start.j, start.snap])
        st[3, :2] = start.yaw_rate, start.yaw_acceleration
        return st.reshape(16)
    a = np.asarray(start, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 4 or a.shape[0] not in (3, 4):
        raise ValueError("start must be a Sample or a 3 x 4 or 4 x 4 array (x, y, z[, yaw] by velocity, "
                         f"acceleration, jerk, snap), got shape {a.shape}")
    st = np.zeros((4, 4))
    st[:a.shape[0]] = a
    return st.reshape(16)


class Trajectory(_Handle):
    """A planned minimum-derivative trajectory (flatrate_trajectory)."""

    _destroy = "flatrate_trajectory_destroy"

    @classmethod
    def plan(cls, waypoints, *, cost="snap", order=11, continuity=4, rest=-1, vmax=0.0, amax=0.0, jmax=0.0,
             smax=0.0, per_axis=False, reduce_total_time=False, segment_times=None, floor=None,
             box=None, start=None, vehicle=None, thrust_margin=0.2, body_rate_margin=0.5, thrust_min=None,
             thrust_max=None, body_rate_max=None) -> "Trajectory":
        """Plan through waypoints (n x 3, or n x 4 with yaw). Give limits (vmax, amax, jmax,
        smax; time allocation of eq 26-27) or fixed segment_times (n - 1 durations [s]).
        floor (z [m]) or box ((xmin, ymin, zmin), (xmax, ymax, zmax)): the position must stay
        inside, certified from Bernstein bounds on the extrema; else FlatrateError (infeasible).
        start: replan from a state in flight instead of rest (issue 25 part 5): a Sample (e.g.
        Autopilot.reference_at(t) or Trajectory.sample(t); the first waypoint should be its p),
        or an array of 3 or 4 rows (x, y, z, yaw) by 4 columns (velocity, acceleration, jerk,
        snap), NaN for a free derivative (only the highest of a row), a missing yaw row at rest.
        Its derivatives up to min(continuity, 4) are fixed; one above a limit is infeasible.
        vehicle: plan within what a Vehicle has (issue 25 part 6): its mass-normalized thrust
        |a + g e_z| in [T_min + thrust_margin T_max, (1 - thrust_margin) T_max] and the body rate
        |j| / |a + g e_z| at most body_rate_margin times its rate bound, certified like the other
        limits (flatrate_plan_options_set_vehicle). thrust_min, thrust_max [m/s^2] and
        body_rate_max [rad/s] give them directly (and override the vehicle's); 0 or None: none.
        A thrust_max not above g (or thrust_min not below it) is infeasible."""
        lib = library()
        w = np.ascontiguousarray(waypoints, dtype=np.float64)
        if w.ndim != 2:
            raise ValueError(f"waypoints must be a 2-D array (n x 3 or n x 4), got shape {w.shape}")
        o = _PlanOptions()
        check(lib.flatrate_plan_options_init(byref(o)))
        o.cost = _choice(cost, "cost", COSTS) if isinstance(cost, str) else _int(
            cost, "cost", 1, 4, " (1 velocity .. 4 snap)")
        o.order = _int(order, "order", *INT32)
        o.continuity = _int(continuity, "continuity", *INT32)
        o.rest = _int(rest, "rest", *INT32)
        o.max_velocity, o.max_acceleration, o.max_jerk, o.max_snap = (
            _float(vmax, "vmax", finite=False), _float(amax, "amax", finite=False),
            _float(jmax, "jmax", finite=False), _float(smax, "smax", finite=False))
        o.per_axis, o.reduce_total_time = int(bool(per_axis)), int(bool(reduce_total_time))
        if box is not None:
            lower, upper = (np.asarray(b, dtype=np.float64).reshape(3) for b in box)
            o.position_lower[:], o.position_upper[:] = list(lower), list(upper)
        if floor is not None:
            o.position_lower[2] = max(o.position_lower[2], float(floor))
        if start is not None:
            o.start_state[:] = list(_start_state(start))
            o.start_given = 1
        if vehicle is not None:
            if not isinstance(vehicle, Vehicle):
                raise TypeError(f"vehicle must be a Vehicle, got {type(vehicle).__name__}")
            check(lib.flatrate_plan_options_set_vehicle(byref(o), vehicle.handle,
                                                        _float(thrust_margin, "thrust_margin"),
                                                        _float(body_rate_margin, "body_rate_margin")))
        if thrust_min is not None:
            o.thrust_min = _float(thrust_min, "thrust_min", finite=False)
        if thrust_max is not None:
            o.thrust_max = _float(thrust_max, "thrust_max", finite=False)
        if body_rate_max is not None:
            o.body_rate_max = _float(body_rate_max, "body_rate_max", finite=False)
        times = None
        if segment_times is not None:
            times = np.ascontiguousarray(segment_times, dtype=np.float64).reshape(-1)
            o.segment_times = _ptr(times)
            o.num_segment_times = times.size
        h = c_void_p()
        check(lib.flatrate_trajectory_plan(_ptr(w), w.shape[0], w.shape[1], byref(o), byref(h)))
        return cls(h)

    def _describe(self) -> str:
        i = self._info()
        cost = next((k for k, v in COSTS.items() if v == i.cost_derivative), str(i.cost_derivative))
        return (f"{i.num_segments} segments, {i.dims} dims, order {i.order}, minimum {cost}, "
                f"total_time {i.total_time:.4f} s, max speed {i.max_norm[0]:.3f} m/s")

    def _info(self) -> _TrajectoryInfo:
        info = _new(_TrajectoryInfo)
        check(library().flatrate_trajectory_get_info(self.handle, byref(info)))
        return info

    @property
    def info(self) -> dict:
        """Everything flatrate_trajectory_get_info reports, as a dict."""
        i = self._info()
        return {"total_time": i.total_time, "num_segments": i.num_segments, "dims": i.dims, "order": i.order,
                "cost_derivative": i.cost_derivative, "cost": i.cost, "kkt_residual": i.kkt_residual,
                "iterations": i.iterations, "max_norm": np.array(i.max_norm[:]),
                "position_min": np.array(i.position_min[:]), "position_max": np.array(i.position_max[:])}

    total_time = property(lambda self: self._info().total_time, doc="duration of the whole trajectory [s]")
    num_segments = property(lambda self: self._info().num_segments, doc="number of polynomial segments")
    dims = property(lambda self: self._info().dims, doc="3 (x, y, z) or 4 (with yaw)")
    order = property(lambda self: self._info().order, doc="polynomial order N (eq 22)")
    cost = property(lambda self: self._info().cost, doc="the cost of eq (23), all dimensions")
    kkt_residual = property(lambda self: self._info().kkt_residual, doc="residual of the KKT solve")
    iterations = property(lambda self: self._info().iterations, doc="time-allocation iterations (eq 26-27)")
    max_norm = property(lambda self: np.array(self._info().max_norm[:]),
                        doc="certified max norm (an upper bound) of velocity, acceleration, jerk, snap")

    @property
    def segment_times(self) -> np.ndarray:
        """Durations of the segments [s]."""
        out = np.empty(self.num_segments)
        check(library().flatrate_trajectory_segment_times(self.handle, _ptr(out), out.size))
        return out

    def coefficients(self, segment: int, dim: int) -> np.ndarray:
        """c_0..c_N of x(t) = sum c_i t^i in the segment's local time [s]."""
        out = np.empty(self.order + 1)
        check(library().flatrate_trajectory_coefficients(self.handle, _int(segment, "segment", *INT32),
                                                         _int(dim, "dim", *INT32), _ptr(out), out.size))
        return out

    def sample(self, t: float) -> Sample:
        """The flat outputs and their derivatives at time t [s] (a Sample)."""
        s = _new(_Sample)
        check(library().flatrate_trajectory_sample(self.handle, float(t), byref(s)))
        return Sample(s.t, np.array(s.p[:]), np.array(s.v[:]), np.array(s.a[:]), np.array(s.j[:]),
                      np.array(s.snap[:]), s.yaw, s.yaw_rate, s.yaw_acceleration)

    def sample_times(self, times) -> np.ndarray:
        """Samples at the given times: an array (len(times), 18), columns SAMPLE_COLUMNS."""
        t = np.ascontiguousarray(times, dtype=np.float64).reshape(-1)
        out = np.empty((t.size, len(SAMPLE_COLUMNS)))
        check(library().flatrate_trajectory_sample_times(self.handle, _ptr(t), t.size, _ptr(out), out.size))
        return out

    def sample_uniform(self, dt: float, t0: float = 0.0, count: int | None = None) -> np.ndarray:
        """count samples t0, t0 + dt, ...; by default up to and including total_time."""
        if count is None:
            count = max(0, int(np.floor((self.total_time - t0) / dt + 1e-9)) + 1)
        count = _int(count, "count", 0, INT64[1])
        out = np.empty((count, len(SAMPLE_COLUMNS)))
        check(library().flatrate_trajectory_sample_uniform(self.handle, float(t0), float(dt), count, _ptr(out),
                                                           out.size))
        return out


# --- vehicle ---------------------------------------------------------------------------------
@dataclass
class Allocation:
    n: np.ndarray          # rotor speeds [rad/s]
    achieved: np.ndarray   # u_i the speeds produce
    saturated: int         # AXIS_* bits
    dropped: int           # AXIS_* bits
    status: int            # OK or LIMITED


class Vehicle(_Handle):
    """A multicopter: rotor geometry, allocation matrices and allocation (flatrate_vehicle)."""

    _destroy = "flatrate_vehicle_destroy"

    @classmethod
    def firefly(cls) -> "Vehicle":
        """The AscTec FireFly hexacopter of the paper, built in (eq 15)."""
        h = c_void_p()
        check(library().flatrate_vehicle_create_firefly(byref(h)))
        return cls(h)

    @classmethod
    def from_urdf(cls, path) -> "Vehicle":
        """A vehicle from a URDF file (flatrate.model("firefly") names a bundled one)."""
        h = c_void_p()
        check(library().flatrate_vehicle_load_urdf(_cstr(path, "path"), byref(h)))
        return cls(h)

    @classmethod
    def from_urdf_string(cls, xml: str) -> "Vehicle":
        """A vehicle from URDF text."""
        h = c_void_p()
        check(library().flatrate_vehicle_parse_urdf(_cstr(xml, "xml"), byref(h)))
        return cls(h)

    def _describe(self) -> str:
        i = self._info()
        return f"{i.num_rotors} rotors, mass {i.mass:.4g} kg, arm length {i.arm_length:.4g} m"

    def _info(self) -> _VehicleInfo:
        info = _new(_VehicleInfo)
        check(library().flatrate_vehicle_get_info(self.handle, byref(info)))
        return info

    mass = property(lambda self: self._info().mass, doc="[kg]")
    inertia = property(lambda self: np.array(self._info().inertia[:]).reshape(3, 3), doc="[kg m^2], body frame")
    num_rotors = property(lambda self: self._info().num_rotors, doc="number of rotors")
    arm_length = property(lambda self: self._info().arm_length, doc="mean l of eq (16) [m]")
    lumped_k = property(lambda self: np.array(self._info().lumped_k[:]), doc="eq (18) [k_wx, k_wy, k_wz, k_T]")

    @property
    def rotors(self) -> list:
        """One dict per rotor: position p_B, axis_B, spin, k_n, k_m, speed limits, time constants."""
        out = []
        for i in range(self.num_rotors):
            r = _new(_Rotor)
            check(library().flatrate_vehicle_get_rotor(self.handle, i, byref(r)))
            out.append({"p_B": np.array(r.p_B[:]), "axis_B": np.array(r.axis_B[:]), "spin": r.spin, "k_n": r.k_n,
                        "k_m": r.k_m, "n_min": r.n_min, "n_max": r.n_max, "tau_up": r.tau_up,
                        "tau_down": r.tau_down})
        return out

    def _matrix(self, fn) -> np.ndarray:
        out = np.empty((4, self.num_rotors))
        check(getattr(library(), fn)(self.handle, _ptr(out), out.size))
        return out

    @property
    def allocation_matrix(self) -> np.ndarray:
        """A of eq (15), 4 x num_rotors, dimensionless."""
        return self._matrix("flatrate_vehicle_allocation_matrix")

    @property
    def effectiveness(self) -> np.ndarray:
        """B with u_i = B n^2 (4 x num_rotors)."""
        return self._matrix("flatrate_vehicle_effectiveness")

    @property
    def hover_speeds(self) -> np.ndarray:
        """Rotor speeds that hold the vehicle in hover [rad/s]."""
        out = np.empty(self.num_rotors)
        check(library().flatrate_vehicle_hover_speeds(self.handle, _ptr(out), out.size))
        return out

    def set_lumped_parameters(self, k=None) -> int:
        """Allocate on k = [k_wx, k_wy, k_wz, k_T] (eq 18); None: the geometry's own."""
        kk = None if k is None else _vec(k, 4, "k")
        return check(library().flatrate_vehicle_set_lumped_parameters(self.handle, None if kk is None else _ptr(kk)))

    def allocate(self, u_i, failure_mask: int = 0) -> Allocation:
        """Rotor speeds for u_i = [w_dot_x, w_dot_y, w_dot_z, T]; bit i of failure_mask: rotor i failed."""
        u = _vec(u_i, 4, "u_i")
        n = np.empty(self.num_rotors)
        r = _new(_Allocation)
        st = check(library().flatrate_vehicle_allocate(self.handle, _ptr(u), _mask(failure_mask), _ptr(n), n.size,
                                                       byref(r)))
        return Allocation(n, np.array(r.achieved[:]), r.saturated, r.dropped, st)


# --- controller ------------------------------------------------------------------------------
@dataclass
class Command:
    n: np.ndarray         # rotor speed commands [rad/s]
    thrust: float         # mass-normalized thrust [m/s^2]
    w_B: np.ndarray       # body-rate command [rad/s]
    u_i: np.ndarray       # [w_dot; T] asked of the allocation
    achieved: np.ndarray  # u_i the speeds produce
    flags: int
    saturated: int
    dropped: int
    status: int


def _set_chain(o, controller: str, gains: dict | None) -> None:
    """The outer loop and the gains of a controller's or an autopilot's options struct (the same
    control chain behind both)."""
    o.outer_loop = _choice(controller, "controller", OUTER_LOOPS)
    for k, v in (gains or {}).items():
        if k not in GAIN_NAMES:
            raise TypeError(f"unknown gain {k!r} (valid: {', '.join(GAIN_NAMES)})")
        if k.startswith("indi_"):
            setattr(o.indi, k[len("indi_"):], _float(v, f"gains[{k!r}]"))
        else:
            setattr(o.gains, k, _float(v, f"gains[{k!r}]"))


_CONTROLLER_FLOATS = tuple(k for k, t in _ControllerOptions._fields_ if t is c_double)


class Controller(_Handle):
    """The control chain for a vehicle (flatrate_controller): outer loop + rate loop + allocation,
    with the Autopilot's defaults (height integral, braking rate bound, thrust from the rotors).

    Keyword options: controller ("inversion", "se3", "cascade", "indi"), gains (dict of GAIN_NAMES), and
    the flatrate_controller_options fields by name: rate_brake_angle, thrust_min, thrust_max
    (0: the rotors'), yaw_integral_gain, rate_gain (3), accel_filter_hz, rotor_drag (3: the linear
    rotor drag d_x, d_y, d_z [1/s] every outer loop feeds forward, e.g. flatrate-identify's "drag";
    default 0, none), and the first names of inversion gains
    (acceleration_bandwidth, acceleration_damping, jerk_bandwidth, jerk_damping, jerk_real_pole,
    yaw_gain; the same as gains accel_omega, ..., yaw_p)."""

    _destroy = "flatrate_controller_destroy"

    def __init__(self, vehicle: Vehicle, *, controller: str = "inversion", gains: dict | None = None, **options):
        """The chain for `vehicle`; the options are those of the class docstring. ValueError for an
        unknown controller, TypeError for an unknown option or gain, FlatrateError for a value the
        library refuses."""
        lib = library()
        o = _ControllerOptions()
        check(lib.flatrate_controller_options_init(byref(o)))
        _set_chain(o, controller, gains)
        for k, v in options.items():
            if k in ("rate_gain", "rotor_drag"):
                getattr(o, k)[:] = [float(x) for x in _vec(v, 3, k)]
            elif k == "indi_measured_rotors":
                o.indi.measured_rotors = 1 if v else 0
            elif k in _CONTROLLER_FLOATS:
                setattr(o, k, _float(v, k))
            else:
                raise TypeError(f"unknown controller option {k!r} (valid: rate_gain, rotor_drag, indi_measured_rotors, "
                                f"{', '.join(_CONTROLLER_FLOATS)})")
        h = c_void_p()
        check(lib.flatrate_controller_create(vehicle.handle, byref(o), byref(h)))
        super().__init__(h)
        self.controller = controller
        self.num_rotors = vehicle.num_rotors

    def _describe(self) -> str:
        return f"{self.controller} outer loop, {self.num_rotors} rotors"

    def reset(self):
        """Forget the integrators and the filters' state."""
        check(library().flatrate_controller_reset(self.handle))

    def set_failure_mask(self, mask: int) -> int:
        """Rotors known to have failed (bit i: rotor i): the allocation flies without them."""
        return check(library().flatrate_controller_set_failure_mask(self.handle, _mask(mask)))

    def rotor_speeds(self, n) -> int:
        """Measured rotor speeds [rad/s], one per rotor: with controller="indi" and
        indi_measured_rotors=True its next step's rotors' side is corrected towards what they make
        (the other controllers ignore them). FlatrateError for a wrong count or a negative speed."""
        nn = _vec(n, self.num_rotors, "n")
        return check(library().flatrate_controller_rotor_speeds(self.handle, _ptr(nn), self.num_rotors))

    def set_lumped_parameters(self, k=None) -> int:
        """Allocate on k = [k_wx, k_wy, k_wz, k_T] (eq 18), e.g. estimated; None: the geometry's."""
        kk = None if k is None else _vec(k, 4, "k")
        return check(library().flatrate_controller_set_lumped_parameters(self.handle,
                                                                         None if kk is None else _ptr(kk)))

    @staticmethod
    def _reference(ref) -> _Reference:
        r = _new(_Reference)
        get = (lambda k, d=None: ref.get(k, d)) if isinstance(ref, dict) else (lambda k, d=None: getattr(ref, k, d))
        zero = np.zeros(3)
        for k in ("p", "v", "a", "j", "snap"):
            getattr(r, k)[:] = list(_vec(get(k, zero), 3, f"reference.{k}"))
        r.yaw = float(get("yaw", 0.0))
        r.yaw_rate = float(get("yaw_rate", 0.0))
        r.yaw_acceleration = float(get("yaw_acceleration", 0.0))
        return r

    @staticmethod
    def _state(state) -> _State:
        s = _new(_State)
        get = (lambda k, d: state.get(k, d)) if isinstance(state, dict) else (lambda k, d: getattr(state, k, d))
        zero = np.zeros(3)
        for k in ("p_W", "v_W", "a_W", "w_B"):
            getattr(s, k)[:] = list(_vec(get(k, zero), 3, f"state.{k}"))
        s.q_WB[:] = list(_vec(get("q_WB", (1.0, 0.0, 0.0, 0.0)), 4, "state.q_WB"))
        return s

    def step(self, reference, state, dt: float) -> Command:
        """One control step. reference: a Sample or a dict (p, v, a, j, snap, yaw, yaw_rate,
        yaw_acceleration; missing = 0); state: a dict or object with p_W, v_W, q_WB (w, x, y,
        z), a_W, w_B. Raises FlatrateError on invalid input; the safe command the library
        still computed is attached as the exception's .command."""
        c = _new(_Command)
        st = library().flatrate_controller_step(self.handle, byref(self._reference(reference)),
                                                byref(self._state(state)), float(dt), byref(c))
        cmd = Command(np.array(c.n[:c.num_rotors]), c.thrust, np.array(c.w_B[:]), np.array(c.u_i[:]),
                      np.array(c.achieved[:]), c.flags, c.saturated, c.dropped, st)
        if st < 0:
            err = FlatrateError(st, last_error())
            err.command = cmd
            raise err
        return cmd

# The onboard stack and the simulation (their own modules; sim loads libflatrate_sim on use).
from .autopilot import Autopilot, AutopilotOutput  # noqa: E402
from . import sim  # noqa: E402


def __getattr__(name):
    # flatrate.campaign on first use: imported here it would run twice under `python -m flatrate.campaign`.
    if name == "campaign":
        import importlib
        return importlib.import_module(".campaign", __name__)
    raise AttributeError(f"module 'flatrate' has no attribute {name!r}")
