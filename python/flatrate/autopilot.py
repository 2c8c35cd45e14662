"""flatrate.Autopilot — the onboard stack as one unit, over flatrate_autopilot_* (flatrate.h).

    ap = flatrate.Autopilot(flatrate.Vehicle.from_urdf("examples/models/firefly.urdf"))
    ap.initialize(0.0, p_W, q_WB)          # or: the first pose after an IMU sample
    ap.follow(trajectory, t_start=5.0)     # or ap.hold(p, yaw)
    every tick: ap.imu(t, gyro, accel); ap.pose(t_sample, p, q) when one arrives;
                ap.rotor_speeds(t, n) when measured; out = ap.tick(t); send out.n

Rejected events (NaN, time not increasing, a wrong rotor count) return their negative status
instead of raising: a flight loop goes on, and the next tick's flags say so. Bad calls
(wrong types, a failure mask naming rotors the vehicle does not have) raise.
"""
from __future__ import annotations

import ctypes
from ctypes import POINTER, byref, c_char, c_double, c_int, c_int32, c_int64, c_uint32, c_uint64, c_void_p
from dataclasses import dataclass

import numpy as np

from . import (Controller, FlatrateError, Sample, Trajectory, Vehicle, _float, _Gains, _Handle, _IndiGains, _mask,
               _new, _ptr, _Reference, _set_chain, _vec, check, last_error, library)

MODES = ("waiting", "tracking", "holding", "degraded-hold", "degraded-descent", "rotor-failure")
AP_FLAGS = {
    "not_configured": 1, "no_estimate": 2, "pose_stale": 4, "rotor_failed": 8, "yaw_dropped": 16,
    "saturated": 32, "rejected_input": 64, "time_not_increasing": 128, "no_trajectory": 256,
    "trajectory_finished": 512, "infeasible": 1024, "failure_detected": 2048,
    "clock_jump": 4096, "clock_resync": 8192, "imu_stale": 16384, "noise_adapted": 32768,
}
_P = POINTER(c_double)


def _d(n):
    return c_double * n


class _AutopilotOptions(ctypes.Structure):
    _fields_ = [("struct_size", c_uint64), ("outer_loop", c_int32), ("detect_rotor_failures", c_int32),
                ("gains", _Gains), ("position_sigma", c_double), ("attitude_sigma", c_double),
                ("gyro_noise_density", c_double), ("accel_noise_density", c_double),
                ("gyro_bias_random_walk", c_double), ("accel_bias_random_walk", c_double),
                ("pose_timeout", c_double), ("descent_timeout", c_double), ("descent_rate", c_double),
                ("failure_speed_fraction", c_double), ("failure_detection_time", c_double),
                ("lumped_k", _d(4)), ("reference_timeout", c_double), ("pose_latency", c_double),
                ("floor", c_double), ("max_time_jump", c_double), ("imu_timeout", c_double), ("indi", _IndiGains),
                ("accel_filter_hz", c_double), ("rotor_drag", _d(3)), ("rate_brake_angle", c_double)]


class _AutopilotOutput(ctypes.Structure):
    _fields_ = [("struct_size", c_uint64), ("n", _d(16)), ("num_rotors", c_int32), ("mode", c_int32),
                ("status", c_int32), ("flags", c_uint32), ("autopilot_flags", c_uint32), ("saturated", c_uint32),
                ("dropped", c_uint32), ("failure_mask", c_uint32), ("thrust", c_double), ("w_B", _d(3)),
                ("u_i", _d(4)), ("achieved", _d(4)), ("p_ref", _d(3)), ("v_ref", _d(3)), ("a_ref", _d(3)),
                ("j_ref", _d(3)), ("yaw_ref", c_double), ("p_est", _d(3)), ("v_est", _d(3)), ("q_est", _d(4)),
                ("rejected_events", c_uint64), ("reason", c_char * 96)]


_declared = False


def _declare():
    global _declared
    if _declared:
        return library()
    lib = library()
    sigs = {
        "flatrate_autopilot_options_init": (c_int, [POINTER(_AutopilotOptions)]),
        "flatrate_autopilot_create": (c_int, [c_void_p, POINTER(_AutopilotOptions), POINTER(c_void_p)]),
        "flatrate_autopilot_destroy": (c_int, [c_void_p]),
        "flatrate_autopilot_initialize": (c_int, [c_void_p, c_double, _P, _P, _P]),
        "flatrate_autopilot_imu": (c_int, [c_void_p, c_double, _P, _P]),
        "flatrate_autopilot_pose": (c_int, [c_void_p, c_double, _P, _P]),
        "flatrate_autopilot_position": (c_int, [c_void_p, c_double, _P]),
        "flatrate_autopilot_rotor_speeds": (c_int, [c_void_p, c_double, _P, c_int64]),
        "flatrate_autopilot_follow": (c_int, [c_void_p, c_void_p, c_double]),
        "flatrate_autopilot_hold": (c_int, [c_void_p, _P, c_double]),
        "flatrate_autopilot_reference_at": (c_int, [c_void_p, c_double, POINTER(_Reference)]),
        "flatrate_autopilot_handover": (c_int, [c_void_p, c_void_p, c_double]),
        "flatrate_autopilot_set_reference": (c_int, [c_void_p, c_double, POINTER(_Reference)]),
        "flatrate_autopilot_set_failure_mask": (c_int, [c_void_p, c_uint32]),
        "flatrate_autopilot_tick": (c_int, [c_void_p, c_double, POINTER(_AutopilotOutput)]),
    }
    for name, (res, args) in sigs.items():
        f = getattr(lib, name)
        f.restype = res
        f.argtypes = args
    _declared = True
    return lib


@dataclass
class AutopilotOutput:
    n: np.ndarray          # rotor speed commands [rad/s]
    mode: str              # one of MODES
    reason: str
    status: int
    flags: int             # FLATRATE_FLAG_* of the outer and rate loops
    autopilot_flags: int   # AP_FLAGS bits
    saturated: int
    dropped: int
    failure_mask: int
    thrust: float
    w_B: np.ndarray
    u_i: np.ndarray
    achieved: np.ndarray
    p_ref: np.ndarray
    v_ref: np.ndarray
    a_ref: np.ndarray
    yaw_ref: float
    p_est: np.ndarray
    v_est: np.ndarray
    q_est: np.ndarray
    rejected_events: int

    def has(self, flag: str) -> bool:
        """True when the autopilot flag `flag` (a key of AP_FLAGS) is set."""
        return bool(self.autopilot_flags & AP_FLAGS[flag])


_OPTION_FLOATS = tuple(k for k, t in _AutopilotOptions._fields_ if t is c_double)


class Autopilot(_Handle):
    """The onboard stack (EKF + reference + outer loop + rate loop + allocation + failure handling).

    Keyword options: controller ("inversion", "se3", "cascade", "indi"), detect_rotor_failures (bool),
    indi_measured_rotors (bool: INDI corrects its motor model by the speeds of on_rotor_speeds,
    default False), gains (dict of GAIN_NAMES), rotor_drag (3: the linear rotor drag d_x, d_y, d_z
    [1/s] every outer loop feeds forward, e.g. flatrate-identify's "drag"; default 0, none), and the
    flatrate_autopilot_options fields by name (position_sigma, pose_timeout, descent_timeout,
    descent_rate, ...)."""

    _destroy = "flatrate_autopilot_destroy"

    def __init__(self, vehicle: Vehicle, *, controller: str = "inversion", gains: dict | None = None, **options):
        """The onboard stack for `vehicle`, in mode waiting until initialize() or a first pose.
        Options as in the class docstring; lumped_k: identified [k_wx, k_wy, k_wz, k_T] (eq 18).
        ValueError for an unknown controller, TypeError for an unknown option (the message names
        the valid ones), FlatrateError for a value the library refuses."""
        lib = _declare()
        o = _AutopilotOptions()
        check(lib.flatrate_autopilot_options_init(byref(o)))
        _set_chain(o, controller, gains)
        for k, v in options.items():
            if k == "detect_rotor_failures":
                o.detect_rotor_failures = 1 if v else 0
            elif k == "indi_measured_rotors":
                o.indi.measured_rotors = 1 if v else 0
            elif k == "lumped_k":  # identified k (eq 18), e.g. flatrate.sim.read_k("k.json")
                o.lumped_k[:] = [float(x) for x in _vec(v, 4, "lumped_k")]
            elif k == "rotor_drag":
                o.rotor_drag[:] = [float(x) for x in _vec(v, 3, "rotor_drag")]
            elif k in _OPTION_FLOATS:
                setattr(o, k, _float(v, k, finite=k != "floor"))  # floor: -inf is "no floor"
            else:
                raise TypeError(f"unknown autopilot option {k!r} (valid: controller, gains, detect_rotor_failures, "
                                f"indi_measured_rotors, lumped_k, rotor_drag, {', '.join(_OPTION_FLOATS)})")
        h = c_void_p()
        check(lib.flatrate_autopilot_create(vehicle.handle, byref(o), byref(h)))
        super().__init__(h)
        self.num_rotors = vehicle.num_rotors
        self.controller = controller
        self._trajectory = None

    def _describe(self) -> str:
        return f"{self.controller} outer loop, {self.num_rotors} rotors"

    def initialize(self, t: float, p_W, q_WB, v_W=None) -> int:
        """Start the estimate at a known state (q_WB as w, x, y, z)."""
        p, q = _vec(p_W, 3, "p_W"), _vec(q_WB, 4, "q_WB")
        v = None if v_W is None else _vec(v_W, 3, "v_W")
        return check(_declare().flatrate_autopilot_initialize(self.handle, float(t), _ptr(p), _ptr(q),
                                                              None if v is None else _ptr(v)))

    def imu(self, t: float, gyro, accel) -> int:
        """An IMU sample: body rate [rad/s] and specific force [m/s^2]. Returns the status (negative: rejected)."""
        w, f = _vec(gyro, 3, "gyro"), _vec(accel, 3, "accel")
        return _declare().flatrate_autopilot_imu(self.handle, float(t), _ptr(w), _ptr(f))

    def pose(self, t_sample: float, p_W, q_WB) -> int:
        """A pose measurement taken at t_sample [s] (it may arrive late): position [m], q_WB (w, x, y, z)."""
        p, q = _vec(p_W, 3, "p_W"), _vec(q_WB, 4, "q_WB")
        return _declare().flatrate_autopilot_pose(self.handle, float(t_sample), _ptr(p), _ptr(q))

    def position(self, t_sample: float, p_W) -> int:
        """A position-only measurement taken at t_sample [s] [m]."""
        p = _vec(p_W, 3, "p_W")
        return _declare().flatrate_autopilot_position(self.handle, float(t_sample), _ptr(p))

    def rotor_speeds(self, t: float, n) -> int:
        """Measured rotor speeds [rad/s] at t [s], one per rotor: failure detection, and with
        controller="indi", indi_measured_rotors=True the correction of its motor model."""
        a = np.ascontiguousarray(n, dtype=np.float64).reshape(-1)
        return _declare().flatrate_autopilot_rotor_speeds(self.handle, float(t), _ptr(a), a.size)

    def follow(self, trajectory: Trajectory, t_start: float) -> int:
        """Fly a trajectory (copied by the library) whose time 0 is t_start."""
        return check(_declare().flatrate_autopilot_follow(self.handle, trajectory.handle, float(t_start)))

    def reference_at(self, t: float) -> Sample:
        """Replanning in flight: the reference of the trajectory being followed at time t [s] on the
        autopilot's clock, the state to plan the next one from (Trajectory.plan(..., start=...),
        first waypoint its p), then handover(next, t). Raises FlatrateError: NOT_AVAILABLE when no
        trajectory is followed, INVALID_ARGUMENT for t outside it."""
        r = _new(_Reference)
        check(_declare().flatrate_autopilot_reference_at(self.handle, float(t), byref(r)))
        return Sample(float(t), np.array(r.p[:]), np.array(r.v[:]), np.array(r.a[:]), np.array(r.j[:]),
                      np.array(r.snap[:]), r.yaw, r.yaw_rate, r.yaw_acceleration)

    def handover(self, trajectory: Trajectory, t: float) -> int:
        """Hand over to trajectory (copied) at time t: its time 0 is t, and it must start at
        reference_at(t), so that no derivative up to snap steps. Raises FlatrateError
        (INVALID_ARGUMENT, naming the derivative that steps) and keeps the current trajectory for t
        outside it or before the last tick, or a trajectory not planned from reference_at(t)."""
        return check(_declare().flatrate_autopilot_handover(self.handle, trajectory.handle, float(t)))

    def hold(self, p_W, yaw: float = 0.0) -> int:
        """Fly to p_W [m] and hold there with heading yaw [rad]. Raises FlatrateError
        (INVALID_ARGUMENT) for a point below the floor (option floor, default 0 m), beyond 1e6 m,
        or not finite; the autopilot keeps what it was flying."""
        p = _vec(p_W, 3, "p_W")
        return check(_declare().flatrate_autopilot_hold(self.handle, _ptr(p), float(yaw)))

    def set_reference(self, t: float, reference) -> int:
        """Fly a reference the caller supplies (a dict or object with p, v, a, j, snap, yaw, yaw_rate,
        yaw_acceleration; missing fields 0), valid from time t [s], e.g. a setpoint stream every
        tick. When none arrives for reference_timeout (0.1 s), the reference brakes from the last
        one's position and velocity to a stop and holds there. Raises for a non-finite field or t,
        a position beyond 1e6 m, or t before the previous reference's."""
        r = Controller._reference(reference)
        return check(_declare().flatrate_autopilot_set_reference(self.handle, float(t), byref(r)))

    def set_failure_mask(self, mask: int) -> int:
        """Rotors known to have failed (bit i: rotor i). Raises for bits beyond the vehicle's rotors."""
        return check(_declare().flatrate_autopilot_set_failure_mask(self.handle, _mask(mask)))

    def tick(self, t: float) -> AutopilotOutput:
        """One control step. Never raises for a flight condition: the status and mode say what happened."""
        r = _new(_AutopilotOutput)
        st = _declare().flatrate_autopilot_tick(self.handle, float(t), byref(r))
        if r.struct_size != ctypes.sizeof(_AutopilotOutput) or r.num_rotors != self.num_rotors:
            raise FlatrateError(st, last_error())  # not written: a bad call, not a flight condition
        return AutopilotOutput(
            np.array(r.n[:r.num_rotors]), MODES[r.mode] if 0 <= r.mode < len(MODES) else str(r.mode),
            r.reason.decode(errors="replace"), st, r.flags, r.autopilot_flags, r.saturated, r.dropped,
            r.failure_mask, r.thrust, np.array(r.w_B[:]), np.array(r.u_i[:]), np.array(r.achieved[:]),
            np.array(r.p_ref[:]), np.array(r.v_ref[:]), np.array(r.a_ref[:]), r.yaw_ref, np.array(r.p_est[:]),
            np.array(r.v_est[:]), np.array(r.q_est[:]), r.rejected_events)
