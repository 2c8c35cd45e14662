"""flatrate — a thin ctypes wrapper over the C ABI (include/flatrate/flatrate.h).

The shared library is found through the environment variable FLATRATE_C_LIB, or in
the build tree (build/src/libflatrate_c.so) next to this package. No compiled Python
extension is involved. docs/c_api.md describes the C functions; the classes here are
numpy-friendly views of them:

    Trajectory.plan(waypoints, vmax=2, amax=2.5)  -> a trajectory (paper Sec. IV)
    Vehicle.firefly(), Vehicle.from_urdf(path)      -> geometry, eq (15)-(18), allocation
    Controller(vehicle).step(reference, state, dt)  -> rotor speeds (eq 9-17)

Errors raise FlatrateError (with .status and the library's message). Handles are freed
when the Python object is collected, or explicitly with close() / a `with` block.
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
    "FlatrateError", "library", "version", "status_name", "check",
    "Trajectory", "Sample", "SAMPLE_COLUMNS", "Vehicle", "Allocation", "Controller", "Command",
    "OK", "LIMITED", "INVALID_ARGUMENT", "INFEASIBLE", "NOT_CONVERGED", "NUMERICAL_ERROR",
    "IO_ERROR", "PARSE_ERROR", "NOT_AVAILABLE", "INTERNAL_ERROR",
    "AXIS_ROLL", "AXIS_PITCH", "AXIS_YAW", "AXIS_THRUST",
]

_REPO = Path(__file__).resolve().parents[2]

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

_COSTS = {"velocity": 1, "acceleration": 2, "jerk": 3, "snap": 4}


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
                ("num_segment_times", c_int64), ("position_lower", _d(3)), ("position_upper", _d(3))]


class _TrajectoryInfo(ctypes.Structure):
    _fields_ = [("struct_size", c_uint64), ("total_time", c_double), ("num_segments", c_int32),
                ("dims", c_int32), ("order", c_int32), ("cost_derivative", c_int32), ("cost", c_double),
                ("kkt_residual", c_double), ("iterations", c_int32), ("reserved", c_int32),
                ("max_norm", _d(4)), ("position_min", _d(3)), ("position_max", _d(3))]


class _Sample(ctypes.Structure):
    _fields_ = [("struct_size", c_uint64), ("t", c_double), ("p", _d(3)), ("v", _d(3)), ("a", _d(3)),
                ("j", _d(3)), ("snap", _d(3)), ("yaw", c_double), ("yaw_rate", c_double)]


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


class _ControllerOptions(ctypes.Structure):
    _fields_ = [("struct_size", c_uint64), ("acceleration_bandwidth", c_double),
                ("acceleration_damping", c_double), ("jerk_bandwidth", c_double), ("jerk_damping", c_double),
                ("jerk_real_pole", c_double), ("yaw_gain", c_double), ("yaw_integral_gain", c_double),
                ("rate_gain", _d(3)), ("thrust_min", c_double), ("thrust_max", c_double)]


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
    env = os.environ.get("FLATRATE_C_LIB")
    if env:
        return env
    build = os.environ.get("FLATRATE_BUILD_DIR", str(_REPO / "build"))
    candidate = Path(build) / "src" / "libflatrate_c.so"
    if candidate.exists():
        return str(candidate)
    raise OSError("libflatrate_c.so not found: set FLATRATE_C_LIB or build the project (make test)")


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
    return library().flatrate_version().decode()


def status_name(status: int) -> str:
    return library().flatrate_status_name(int(status)).decode()


def _mask(mask) -> int:
    """A rotor failure mask as the uint32_t the library takes: refused, not cut to 32 bits."""
    try:
        m = operator.index(mask)
    except TypeError:
        raise TypeError(f"failure_mask must be an integer, got {type(mask).__name__}") from None
    if not 0 <= m < 1 << 32:
        raise ValueError(f"failure_mask must be in 0..2**32-1 (bit i: rotor i failed), got {m}")
    return m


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
        if self._h is None:
            raise ValueError(f"{type(self).__name__} is closed")
        return self._h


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


class Trajectory(_Handle):
    """A planned minimum-derivative trajectory (flatrate_trajectory)."""

    _destroy = "flatrate_trajectory_destroy"

    @classmethod
    def plan(cls, waypoints, *, cost="snap", order=11, continuity=4, rest=-1, vmax=0.0, amax=0.0, jmax=0.0,
             smax=0.0, per_axis=False, reduce_total_time=False, segment_times=None, floor=None,
             box=None) -> "Trajectory":
        """Plan through waypoints (n x 3, or n x 4 with yaw). Give limits (vmax, amax, jmax,
        smax; time allocation of eq 26-27) or fixed segment_times (n - 1 durations [s]).
        floor (z [m]) or box ((xmin, ymin, zmin), (xmax, ymax, zmax)): the position must stay
        inside, certified from the exact extrema; else FlatrateError (infeasible)."""
        lib = library()
        w = np.ascontiguousarray(waypoints, dtype=np.float64)
        if w.ndim != 2:
            raise ValueError(f"waypoints must be a 2-D array (n x 3 or n x 4), got shape {w.shape}")
        o = _PlanOptions()
        check(lib.flatrate_plan_options_init(byref(o)))
        o.cost = _COSTS[cost] if isinstance(cost, str) else int(cost)
        o.order, o.continuity, o.rest = int(order), int(continuity), int(rest)
        o.max_velocity, o.max_acceleration, o.max_jerk, o.max_snap = float(vmax), float(amax), float(jmax), float(smax)
        o.per_axis, o.reduce_total_time = int(bool(per_axis)), int(bool(reduce_total_time))
        if box is not None:
            lower, upper = (np.asarray(b, dtype=np.float64).reshape(3) for b in box)
            o.position_lower[:], o.position_upper[:] = list(lower), list(upper)
        if floor is not None:
            o.position_lower[2] = max(o.position_lower[2], float(floor))
        times = None
        if segment_times is not None:
            times = np.ascontiguousarray(segment_times, dtype=np.float64).reshape(-1)
            o.segment_times = _ptr(times)
            o.num_segment_times = times.size
        h = c_void_p()
        check(lib.flatrate_trajectory_plan(_ptr(w), w.shape[0], w.shape[1], byref(o), byref(h)))
        return cls(h)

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

    total_time = property(lambda self: self._info().total_time, doc="[s]")
    num_segments = property(lambda self: self._info().num_segments)
    dims = property(lambda self: self._info().dims)
    order = property(lambda self: self._info().order)
    cost = property(lambda self: self._info().cost, doc="eq (23), all dimensions")
    kkt_residual = property(lambda self: self._info().kkt_residual)
    iterations = property(lambda self: self._info().iterations)
    max_norm = property(lambda self: np.array(self._info().max_norm[:]),
                        doc="exact max norm of velocity, acceleration, jerk, snap")

    @property
    def segment_times(self) -> np.ndarray:
        out = np.empty(self.num_segments)
        check(library().flatrate_trajectory_segment_times(self.handle, _ptr(out), out.size))
        return out

    def coefficients(self, segment: int, dim: int) -> np.ndarray:
        """c_0..c_N of x(t) = sum c_i t^i in the segment's local time [s]."""
        out = np.empty(self.order + 1)
        check(library().flatrate_trajectory_coefficients(self.handle, segment, dim, _ptr(out), out.size))
        return out

    def sample(self, t: float) -> Sample:
        s = _new(_Sample)
        check(library().flatrate_trajectory_sample(self.handle, float(t), byref(s)))
        return Sample(s.t, np.array(s.p[:]), np.array(s.v[:]), np.array(s.a[:]), np.array(s.j[:]),
                      np.array(s.snap[:]), s.yaw, s.yaw_rate)

    def sample_times(self, times) -> np.ndarray:
        """Samples at the given times: an array (len(times), 18), columns SAMPLE_COLUMNS."""
        t = np.ascontiguousarray(times, dtype=np.float64).reshape(-1)
        out = np.empty((t.size, len(SAMPLE_COLUMNS)))
        check(library().flatrate_trajectory_sample_times(self.handle, _ptr(t), t.size, _ptr(out), out.size))
        return out

    def sample_uniform(self, dt: float, t0: float = 0.0, count: int | None = None) -> np.ndarray:
        """count samples t0, t0 + dt, ...; by default up to and including total_time."""
        if count is None:
            count = int(np.floor((self.total_time - t0) / dt + 1e-9)) + 1
        out = np.empty((max(count, 0), len(SAMPLE_COLUMNS)))
        check(library().flatrate_trajectory_sample_uniform(self.handle, float(t0), float(dt), int(count),
                                                           _ptr(out), out.size))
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
        h = c_void_p()
        check(library().flatrate_vehicle_create_firefly(byref(h)))
        return cls(h)

    @classmethod
    def from_urdf(cls, path) -> "Vehicle":
        h = c_void_p()
        check(library().flatrate_vehicle_load_urdf(os.fsencode(path), byref(h)))
        return cls(h)

    @classmethod
    def from_urdf_string(cls, xml: str) -> "Vehicle":
        h = c_void_p()
        check(library().flatrate_vehicle_parse_urdf(xml.encode(), byref(h)))
        return cls(h)

    def _info(self) -> _VehicleInfo:
        info = _new(_VehicleInfo)
        check(library().flatrate_vehicle_get_info(self.handle, byref(info)))
        return info

    mass = property(lambda self: self._info().mass, doc="[kg]")
    inertia = property(lambda self: np.array(self._info().inertia[:]).reshape(3, 3), doc="[kg m^2], body frame")
    num_rotors = property(lambda self: self._info().num_rotors)
    arm_length = property(lambda self: self._info().arm_length, doc="mean l of eq (16) [m]")
    lumped_k = property(lambda self: np.array(self._info().lumped_k[:]), doc="eq (18) [k_wx, k_wy, k_wz, k_T]")

    @property
    def rotors(self) -> list:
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


class Controller(_Handle):
    """Position controller + rate loop + allocation for a vehicle (flatrate_controller).

    Keyword options (flatrate_controller_options): acceleration_bandwidth, acceleration_damping,
    jerk_bandwidth, jerk_damping, jerk_real_pole, yaw_gain, yaw_integral_gain, rate_gain (3),
    thrust_min, thrust_max."""

    _destroy = "flatrate_controller_destroy"

    def __init__(self, vehicle: Vehicle, **options):
        lib = library()
        o = _ControllerOptions()
        check(lib.flatrate_controller_options_init(byref(o)))
        for k, v in options.items():
            if k == "rate_gain":
                o.rate_gain[:] = [float(x) for x in _vec(v, 3, "rate_gain")]
            elif k in dict(_ControllerOptions._fields_) and k != "struct_size":
                setattr(o, k, float(v))
            else:
                raise TypeError(f"unknown controller option {k!r}")
        h = c_void_p()
        check(lib.flatrate_controller_create(vehicle.handle, byref(o), byref(h)))
        super().__init__(h)

    def reset(self):
        check(library().flatrate_controller_reset(self.handle))

    def set_failure_mask(self, mask: int) -> int:
        return check(library().flatrate_controller_set_failure_mask(self.handle, _mask(mask)))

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
