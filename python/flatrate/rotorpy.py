"""flatrate inside RotorPy (issue 26 part 5): flatrate's controller and its Autopilot as RotorPy
controller classes, for RotorPy 3 (https://github.com/spencerfolk/rotorpy; `pip install
flatrate[rotorpy]`).

    from rotorpy.vehicles.multirotor import Multirotor
    from rotorpy.vehicles.hummingbird_params import quad_params
    from flatrate.rotorpy import FlatrateController, FlatrateAutopilot

    # flatrate's control chain on the state RotorPy hands a controller (the truth, or the
    # motion capture's with use_mocap=True):
    controller = FlatrateController(quad_params)
    # the whole onboard stack on RotorPy's IMU and a motion-capture pose; give RotorPy its
    # sensor tap as the estimator:
    autopilot = FlatrateAutopilot(quad_params)
    simulate(world, x0, Multirotor(quad_params), autopilot, trajectory, wind, imu, mocap,
             autopilot.estimator, t_final, t_step, safety_margin, use_mocap=False)

Both command rotor speeds (RotorPy's 'cmd_motor_speeds' abstraction, the vehicle's default).
The vehicle comes from RotorPy's parameter dict (vehicle_urdf): mass, inertia, rotor positions
and directions, k_eta, k_m, the speed range and tau_m. RotorPy's rotor drag, flapping and
frame drag are not in flatrate's model.

Conventions (checked in tests/python/test_rotorpy.py): both use a z-up world and an x-forward,
z-up body; RotorPy's quaternions are (x, y, z, w), flatrate's (w, x, y, z); RotorPy's rotor
direction +1 makes +k_m n^2 of yaw moment, which is flatrate's spin cw (spin -1: the reaction
moment is -spin k_m F).
"""
from __future__ import annotations

import numpy as np

from . import Controller, Vehicle
from .autopilot import Autopilot

GRAVITY = 9.81
ACCELERATIONS = ("difference", "model", "model-drag", "dynamics", "zero")


def vehicle_urdf(params: dict, name: str = "rotorpy_vehicle") -> str:
    """A URDF (flatrate's rotor elements, docs/urdf.md) for a RotorPy parameter dict such as
    rotorpy.vehicles.hummingbird_params.quad_params. The rotors keep RotorPy's order."""
    def num(key):
        if key not in params:
            raise KeyError(f"RotorPy parameters lack {key!r}")
        v = float(params[key])
        if not np.isfinite(v):
            raise ValueError(f"RotorPy parameter {key!r} is not finite: {v}")
        return v

    positions = params["rotor_pos"]
    dirs = np.asarray(params["rotor_directions"], dtype=float).reshape(-1)
    keys = list(positions.keys())
    if len(keys) != int(params.get("num_rotors", len(keys))) or len(keys) != dirs.size:
        raise ValueError(f"RotorPy parameters: {len(keys)} rotor positions, {dirs.size} directions, "
                         f"num_rotors {params.get('num_rotors')}")
    if np.any(np.abs(np.abs(dirs) - 1.0) > 1e-12):
        raise ValueError(f"RotorPy rotor_directions must be +1 or -1, got {dirs.tolist()}")
    k_eta, k_m = num("k_eta"), num("k_m")
    if not (k_eta > 0 and k_m > 0):
        raise ValueError(f"RotorPy k_eta and k_m must be positive, got {k_eta}, {k_m}")
    tau = num("tau_m")
    out = ['<?xml version="1.0"?>',
           '<!-- made by flatrate.rotorpy.vehicle_urdf from RotorPy parameters -->',
           f'<robot name="{name}" xmlns:flatrate="https://github.com/flatrate/flatrate/urdf">',
           '  <link name="base_link">', '    <inertial>', '      <origin xyz="0 0 0" rpy="0 0 0"/>',
           f'      <mass value="{num("mass")!r}"/>',
           f'      <inertia ixx="{num("Ixx")!r}" ixy="{float(params.get("Ixy", 0.0))!r}" '
           f'ixz="{float(params.get("Ixz", 0.0))!r}" iyy="{num("Iyy")!r}" '
           f'iyz="{float(params.get("Iyz", 0.0))!r}" izz="{num("Izz")!r}"/>',
           '    </inertial>', '  </link>']
    for i, key in enumerate(keys):
        p = np.asarray(positions[key], dtype=float).reshape(-1)
        if p.size != 3 or not np.all(np.isfinite(p)):
            raise ValueError(f"RotorPy rotor position {key!r} must be 3 finite numbers, got {positions[key]}")
        out += [f'  <joint name="rotor_{i}_joint" type="continuous">',
                f'    <origin xyz="{float(p[0])!r} {float(p[1])!r} {float(p[2])!r}" rpy="0 0 0"/>', '    <axis xyz="0 0 1"/>',
                '    <parent link="base_link"/>', f'    <child link="rotor_{i}"/>', '  </joint>',
                f'  <link name="rotor_{i}"/>']
    for i in range(len(keys)):
        spin = "cw" if dirs[i] > 0 else "ccw"  # +1: +k_m n^2 about z, flatrate's -spin k_m F
        out.append(f'  <flatrate:rotor joint="rotor_{i}_joint" index="{i}" spin="{spin}" k_n="{k_eta!r}" '
                   f'k_m="{k_m / k_eta!r}" n_min="{num("rotor_speed_min")!r}" '
                   f'n_max="{num("rotor_speed_max")!r}" tau_up="{tau!r}" tau_down="{tau!r}"/>')
    out.append("</robot>")
    return "\n".join(out) + "\n"


def vehicle(params: dict) -> Vehicle:
    """flatrate's Vehicle for a RotorPy parameter dict (vehicle_urdf)."""
    return Vehicle.from_urdf_string(vehicle_urdf(params))


def rotor_drag(params: dict) -> np.ndarray:
    """The linear rotor drag d = [d_x, d_y, d_z] [1/s] of RotorPy's parameters at hover, for the
    controllers' rotor_drag option (Faessler et al., RA-L 2018): RotorPy's rotor drag is
    -(sum n) diag(k_d, k_d, k_z) v_B per unit of mass times m, so d = (k_d, k_d, k_z) N n_hover / m
    with n_hover = sqrt(m g / (N k_eta)). The frame's quadratic drag (c_D) and the translational
    lift (k_h) are not linear in v and are left out. ValueError for a missing or negative value."""
    vals = {k: float(params.get(k, 0.0)) for k in ("k_d", "k_z")}
    vals.update({k: float(params[k]) for k in ("mass", "k_eta", "num_rotors")})
    bad = [k for k, v in vals.items() if not (np.isfinite(v) and v >= 0)] + \
        [k for k in ("mass", "k_eta", "num_rotors") if not vals[k] > 0]
    if bad:
        raise ValueError(f"RotorPy parameters {sorted(set(bad))} must be finite and >= 0 (mass, k_eta, num_rotors > 0)")
    m, rotors = vals["mass"], vals["num_rotors"]
    n_hover = float(np.sqrt(m * GRAVITY / (rotors * vals["k_eta"])))
    return np.array([vals["k_d"], vals["k_d"], vals["k_z"]]) * rotors * n_hover / m


def vibrating_imu(rms: float, *, seed: int = 0, gyro_ratio: float = 0.01, second_harmonic_share: float = 0.25,
                  broadband_share: float = 0.25, num_rotors: int = 4, **imu_options):
    """RotorPy's Imu with rotor vibration added to its noisy measurement (issue 26 part 3), the
    model of flatrate's plant (plant/include/flatrate/plant/imu_vibration.hpp, docs/flight.md
    "Rotor vibration"): per axis, sum over the rotors of A1 sin(theta_i + psi1) + A2 sin(2 theta_i +
    psi2), theta_i integrated from the rotor's true speed, plus a white floor; the variance split
    into the fundamental, the 2nd harmonic and the floor by the shares; the phases of one axis
    within +-60 deg of a common one; A1, A2 such that at equal speeds each axis' RMS is `rms`
    [m/s^2] exactly, the gyroscope's gyro_ratio * rms [rad/s]. The ground-truth measurement
    (with_noise=False) has none. Seeded by `seed` (its own stream). imu_options: those of
    RotorPy's Imu (sampling_rate, ...). ValueError for bad values."""
    from rotorpy.sensors.imu import Imu  # RotorPy is an optional dependency

    vals = (rms, gyro_ratio, second_harmonic_share, broadband_share)
    if not (all(np.isfinite(v) and v >= 0 for v in vals) and second_harmonic_share + broadband_share <= 1.0
            and int(num_rotors) >= 1):
        raise ValueError("vibrating_imu needs rms, gyro_ratio >= 0, shares in [0, 1] summing to at most 1, "
                         "num_rotors >= 1")

    class VibratingImu(Imu):
        def __init__(self):
            super().__init__(**imu_options)
            rng = np.random.default_rng([int(seed), 4])
            n = int(num_rotors)
            shares = (max(0.0, 1.0 - second_harmonic_share - broadband_share), second_harmonic_share)
            self._phase = np.zeros((6, 2, n))
            self._amp = np.zeros((6, 2))
            for a in range(6):
                sigma = rms if a < 3 else rms * gyro_ratio
                for h in range(2):
                    psi = 2 * np.pi * rng.uniform() + (2 * rng.uniform(size=n) - 1) * np.pi / 3
                    self._phase[a, h] = psi
                    self._amp[a, h] = sigma * np.sqrt(2 * shares[h]) / abs(np.sum(np.exp(1j * psi)))
            self._floor = np.array([rms] * 3 + [rms * gyro_ratio] * 3) * np.sqrt(broadband_share)
            self._rng = rng
            self._theta = np.zeros(n)
            self._dt = 1.0 / float(imu_options.get("sampling_rate", 500))  # RotorPy's Imu default: 500 Hz

        def measurement(self, state, acceleration, with_noise=True):
            out = super().measurement(state, acceleration, with_noise=with_noise)
            if not with_noise or rms == 0:
                return out
            speeds = np.asarray(state.get("rotor_speeds", np.zeros(self._theta.size)), dtype=float)
            self._theta = np.mod(self._theta + speeds[: self._theta.size] * self._dt, 2 * np.pi)
            v = np.array([np.sum(self._amp[a, 0] * np.sin(self._theta + self._phase[a, 0]) +
                                 self._amp[a, 1] * np.sin(2 * self._theta + self._phase[a, 1])) for a in range(6)])
            v += self._floor * self._rng.standard_normal(6)
            return {"accel": np.asarray(out["accel"], dtype=float) + v[:3],
                    "gyro": np.asarray(out["gyro"], dtype=float) + v[3:]}

    return VibratingImu()


def _wxyz(q_xyzw) -> np.ndarray:
    q = np.asarray(q_xyzw, dtype=float).reshape(-1)
    return np.array([q[3], q[0], q[1], q[2]])


def _rotation(q_xyzw) -> np.ndarray:
    x, y, z, w = (float(c) for c in np.asarray(q_xyzw, dtype=float).reshape(-1))
    n = x * x + y * y + z * z + w * w
    s = 2.0 / n if n > 0 else 0.0
    return np.array([[1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
                     [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)],
                     [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)]])


def _reference(flat: dict) -> dict:
    z = np.zeros(3)
    return {"p": flat["x"], "v": flat.get("x_dot", z), "a": flat.get("x_ddot", z), "j": flat.get("x_dddot", z),
            "snap": flat.get("x_ddddot", z), "yaw": float(flat.get("yaw", 0.0)),
            "yaw_rate": float(flat.get("yaw_dot", 0.0)), "yaw_acceleration": float(flat.get("yaw_ddot", 0.0))}


def _command(n: np.ndarray, k_eta: float, w_B=None) -> dict:
    """RotorPy's control dict: every key its own controllers return (simulate merges them)."""
    thrusts = k_eta * n * n
    return {"cmd_motor_speeds": n, "cmd_motor_thrusts": thrusts, "cmd_thrust": float(np.sum(thrusts)),
            "cmd_moment": np.zeros(3), "cmd_q": np.array([0.0, 0.0, 0.0, 1.0]),
            "cmd_w": np.zeros(3) if w_B is None else np.asarray(w_B, dtype=float), "cmd_v": np.zeros(3),
            "cmd_acc": np.zeros(3)}


class FlatrateController:
    """flatrate's control chain (the inversion controller by default: outer loop, rate loop,
    allocation; flatrate.Controller) as a RotorPy controller, on the state RotorPy gives.

    The paper's controller feeds back the measured acceleration; RotorPy hands a controller
    none, so `acceleration` says where it comes from:
      "difference" (default): (v_k - v_{k-1}) / (t_k - t_{k-1}) of the states given (zero at the
                   first call): the mean acceleration of the last step, one step late;
      "model":     the rotors' thrust along the body z axis from the state's rotor_speeds
                   (RotorPy's true state has them), minus gravity: no drag (what the model knows);
      "model-drag": the same plus the aerodynamics of RotorPy's parameters on the body velocity
                   v_B = R' v (the controller knows no wind): the rotor drag as Faessler et al.'s
                   linear drag in the body frame, -(sum n) diag(k_d, k_d, k_z) v_B (RA-L 2018), the
                   frame's -|v_B| diag(c_Dx, c_Dy, c_Dz) v_B, the translational lift
                   k_h |v_B,xy|^2 per rotor along z_B; without the hubs' w x r airspeed and flapping
                   (issue 26 part 6: an acceleration estimate that knows drag);
      "dynamics":  RotorPy's own dynamics, multirotor.statedot(state, last command, dt)['vdot'] with
                   the Multirotor given as `multirotor`: the perfect acceleration RotorPy's IMU sees;
      "zero", or a callable (t, state) -> a_W [m/s^2].
    Other keyword options: those of flatrate.Controller (controller="se3", gains, ...)."""

    def __init__(self, params: dict, *, acceleration="difference", multirotor=None, **options):
        if not callable(acceleration) and acceleration not in ACCELERATIONS:
            raise ValueError(f"acceleration must be one of {ACCELERATIONS} or a callable, got {acceleration!r}")
        if acceleration == "dynamics" and multirotor is None:
            raise ValueError('acceleration="dynamics" needs the RotorPy Multirotor as multirotor=')
        self.params = params
        self.k_eta = float(params["k_eta"])
        self.mass = float(params["mass"])
        self.acceleration = acceleration
        self.multirotor = multirotor
        if acceleration == "model-drag":
            aero = {k: float(params.get(k, 0.0)) for k in ("k_d", "k_z", "k_h", "c_Dx", "c_Dy", "c_Dz")}
            bad = [k for k, v in aero.items() if not (np.isfinite(v) and v >= 0)]
            if bad:
                raise ValueError(f"RotorPy parameters {bad} must be finite and >= 0 for acceleration='model-drag'")
            self._rotor_drag = np.array([aero["k_d"], aero["k_d"], aero["k_z"]])
            self._frame_drag = np.array([aero["c_Dx"], aero["c_Dy"], aero["c_Dz"]])
            self._lift = aero["k_h"]
        self.flatrate_vehicle = vehicle(params)
        self.chain = Controller(self.flatrate_vehicle, **options)
        self._t = None
        self._v = None
        self._last = None
        self.last_command = None  # flatrate.Command of the last update

    def _acceleration(self, t: float, state: dict) -> np.ndarray:
        a = self.acceleration
        if callable(a):
            return np.asarray(a(t, state), dtype=float).reshape(3)
        if a == "zero":
            return np.zeros(3)
        if a == "difference":
            v = np.asarray(state["v"], dtype=float)
            out = np.zeros(3) if self._t is None or not t > self._t else (v - self._v) / (t - self._t)
            self._v = v.copy()
            return out
        if a == "model":
            n = np.asarray(state["rotor_speeds"], dtype=float)
            return _rotation(state["q"])[:, 2] * (self.k_eta * float(np.sum(n * n)) / self.mass) - \
                np.array([0.0, 0.0, GRAVITY])
        if a == "model-drag":
            n = np.asarray(state["rotor_speeds"], dtype=float)
            R = _rotation(state["q"])
            v_B = R.T @ np.asarray(state["v"], dtype=float)
            f_B = -float(np.sum(n)) * self._rotor_drag * v_B - float(np.linalg.norm(v_B)) * self._frame_drag * v_B
            f_B[2] += self.k_eta * float(np.sum(n * n)) + n.size * self._lift * float(v_B[0] ** 2 + v_B[1] ** 2)
            return R @ f_B / self.mass - np.array([0.0, 0.0, GRAVITY])
        # "dynamics": RotorPy's, under the command being flown since the last update
        if self._last is None or self._t is None or not t > self._t:
            return np.zeros(3)
        return np.asarray(self.multirotor.statedot(state, self._last, t - self._t)["vdot"], dtype=float)

    def update(self, t: float, state: dict, flat_output: dict) -> dict:
        a_W = self._acceleration(t, state)
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        s = {"p_W": state["x"], "v_W": state["v"], "q_WB": _wxyz(state["q"]), "a_W": a_W, "w_B": state["w"]}
        cmd = self.chain.step(_reference(flat_output), s, dt)
        self._t = t
        self.last_command = cmd
        self._last = _command(np.asarray(cmd.n, dtype=float), self.k_eta, cmd.w_B)
        return self._last


class _SensorTap:
    """RotorPy's estimator slot: keeps the newest IMU sample, motion-capture pose and true rotor
    speeds for FlatrateAutopilot.update, which runs right after it each step."""

    def __init__(self):
        self.imu = None
        self.mocap = None
        self.rotor_speeds = None

    def step(self, ground_truth_state, controller_command, imu_measurement, mocap_measurement):
        self.imu = imu_measurement
        self.mocap = mocap_measurement
        self.rotor_speeds = ground_truth_state.get("rotor_speeds")
        return {"filter_state": [], "covariance": []}


class FlatrateAutopilot:
    """flatrate's Autopilot (pose EKF, reference, control chain, failure handling) as a RotorPy
    controller, on RotorPy's IMU and a motion-capture pose: pass `estimator` (a sensor tap) as
    RotorPy's estimator. Each update(t, ...) gives the Autopilot the step's IMU sample (time t),
    the true rotor speeds (rotor_speed_feedback, for its failure detection), a pose every
    1 / pose_rate s delivered pose_latency s after it was taken, flat_output as its reference
    (set_reference), and returns its tick's rotor speeds.

    At the first update the estimate starts at the state given there (RotorPy's initial state),
    as a vehicle placed at a surveyed spot. The floor is off by default (option floor, -inf):
    RotorPy has no ground. Other keyword options: those of flatrate.Autopilot."""

    def __init__(self, params: dict, *, pose_rate: float = 100.0, pose_latency: float = 0.0,
                 rotor_speed_feedback: bool = True, **options):
        if not (np.isfinite(pose_rate) and pose_rate > 0):
            raise ValueError(f"pose_rate must be positive, got {pose_rate}")
        if not (np.isfinite(pose_latency) and pose_latency >= 0):
            raise ValueError(f"pose_latency must be >= 0, got {pose_latency}")
        options.setdefault("floor", float("-inf"))
        self.params = params
        self.k_eta = float(params["k_eta"])
        self.flatrate_vehicle = vehicle(params)
        self.autopilot = Autopilot(self.flatrate_vehicle, **options)
        self.estimator = _SensorTap()
        self.pose_period = 1.0 / pose_rate
        self.pose_latency = pose_latency
        self.rotor_speed_feedback = rotor_speed_feedback
        self._started = False
        self._next_pose = 0.0
        self._queue = []  # (t_sample, p, q_wxyz) taken, not delivered yet
        self.outputs = []  # flatrate AutopilotOutput of every update
        self.poses_sent = 0
        self.poses_refused = 0  # the Autopilot's status < 0 or gated (> 0 and not fused)

    def update(self, t: float, state: dict, flat_output: dict) -> dict:
        ap = self.autopilot
        tap = self.estimator
        if not self._started:
            ap.initialize(t, state["x"], _wxyz(state["q"]), state["v"])
            self._started = True
            self._next_pose = t + self.pose_period
        else:
            if tap.imu is not None:
                ap.imu(t, tap.imu["gyro"], tap.imu["accel"])
            if self.rotor_speed_feedback and tap.rotor_speeds is not None:
                ap.rotor_speeds(t, tap.rotor_speeds)
            if tap.mocap is not None and t >= self._next_pose - 1e-9:
                self._queue.append((t, np.asarray(tap.mocap["x"], dtype=float), _wxyz(tap.mocap["q"])))
                self._next_pose += self.pose_period
            while self._queue and self._queue[0][0] + self.pose_latency <= t + 1e-9:
                ts, p, q = self._queue.pop(0)
                st = ap.pose(ts, p, q)
                self.poses_sent += 1
                self.poses_refused += st != 0
        ap.set_reference(t, _reference(flat_output))
        out = ap.tick(t)
        self.outputs.append(out)
        return _command(np.asarray(out.n, dtype=float), self.k_eta, out.w_B)
