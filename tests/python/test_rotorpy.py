"""flatrate inside RotorPy (issue 26 part 5; python/flatrate/rotorpy.py), when RotorPy is
installed (scripts/install-deps puts it in .venv; skipped with a message otherwise).

- The vehicle: the effectiveness flatrate derives from RotorPy's parameters equals RotorPy's own
  wrench map (Multirotor.f_to_TM: thrust and moments per rotor thrust) and its inertia and mass,
  yaw signs included; the hover speeds are sqrt(m g / (4 k_eta)).
- Brief flights in RotorPy's plant (its rotor drag, motor lag, IMU and motion capture), against
  RotorPy's SE3Control on the same seed: in 3 m/s of wind, flatrate's controller on the true state
  and the Autopilot on the IMU and a 100 Hz pose both hold within 5 cm after the first second,
  where SE3 (no integrator) sits about 20 cm downwind; the Autopilot fuses every pose.
- Bad input is refused with the reason. Run as `make pytest` does (FLATRATE_C_LIB set)."""
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "python"))

pytest.importorskip("rotorpy", reason="RotorPy is not installed (pip install flatrate[rotorpy])")

from rotorpy.controllers.quadrotor_control import SE3Control  # noqa: E402
from rotorpy.estimators.nullestimator import NullEstimator  # noqa: E402
from rotorpy.sensors.external_mocap import MotionCapture  # noqa: E402
from rotorpy.sensors.imu import Imu  # noqa: E402
from rotorpy.simulate import simulate  # noqa: E402
from rotorpy.trajectories.hover_traj import HoverTraj  # noqa: E402
from rotorpy.vehicles.hummingbird_params import quad_params  # noqa: E402
from rotorpy.vehicles.multirotor import Multirotor  # noqa: E402
from rotorpy.wind.default_winds import ConstantWind  # noqa: E402
from rotorpy.world import World  # noqa: E402

from flatrate import FlatrateError  # noqa: E402
from flatrate import rotorpy as frp  # noqa: E402

RATE = 500


@pytest.mark.parametrize("module", ["hummingbird_params", "crazyflie_params", "crazyfliebrushless_params",
                                    "px4_sihsim_quadx_params"])
def test_the_vehicle_is_rotorpys(module):
    """flatrate's effectiveness B (u_i = [w_dot; T/m] = B n^2) against RotorPy's wrench map:
    [T; M] = f_to_TM (k_eta n^2), so B = diag(J^-1, 1/m) [M rows; T row] k_eta, for each of
    RotorPy's quadrotors (the PX4 one numbers and turns its rotors differently)."""
    p = __import__(f"rotorpy.vehicles.{module}", fromlist=["quad_params"]).quad_params
    v = frp.vehicle(p)
    assert v.num_rotors == 4
    W = Multirotor(p).f_to_TM * p["k_eta"]  # rows T, Mx, My, Mz per n^2
    J = np.array([[p["Ixx"], p["Ixy"], p["Ixz"]], [p["Ixy"], p["Iyy"], p["Iyz"]], [p["Ixz"], p["Iyz"], p["Izz"]]])
    B = np.vstack([np.linalg.solve(J, W[1:4]), W[0:1] / p["mass"]])
    np.testing.assert_allclose(v.effectiveness, B, rtol=1e-9, atol=1e-12 * np.abs(B).max())
    n_hover = np.sqrt(p["mass"] * 9.81 / (4 * p["k_eta"]))
    np.testing.assert_allclose(v.hover_speeds, np.full(4, n_hover), rtol=1e-6)
    assert [r["n_max"] for r in v.rotors] == [p["rotor_speed_max"]] * 4


def test_bad_parameters_and_options_are_refused():
    bad = dict(quad_params, k_eta=-1.0)
    with pytest.raises(ValueError, match="k_eta"):
        frp.vehicle_urdf(bad)
    bad = dict(quad_params, rotor_directions=np.array([1, -1, 1]))
    with pytest.raises(ValueError, match="directions"):
        frp.vehicle_urdf(bad)
    bad = dict(quad_params, mass=float("nan"))
    with pytest.raises(ValueError, match="mass"):
        frp.vehicle_urdf(bad)
    with pytest.raises(ValueError, match="acceleration"):
        frp.FlatrateController(quad_params, acceleration="guess")
    with pytest.raises(ValueError, match="multirotor"):
        frp.FlatrateController(quad_params, acceleration="dynamics")
    with pytest.raises(ValueError, match="pose_rate"):
        frp.FlatrateAutopilot(quad_params, pose_rate=0.0)
    with pytest.raises(TypeError):
        frp.FlatrateAutopilot(quad_params, no_such_option=1.0)


def test_model_drag_acceleration_is_rotorpys_dynamics_without_body_rates():
    """acceleration="model-drag" against RotorPy's own statedot (vdot) at random states with zero
    body rates, no wind and no flapping (what it leaves out), and the drag-free "model" off by
    the drag: the rotor drag, the frame's and the translational lift are RotorPy's."""
    rng = np.random.default_rng(7)
    params = dict(quad_params, k_flap=0.0)
    rotorpy_vehicle = Multirotor(params)
    ctrl = frp.FlatrateController(params, acceleration="model-drag")
    plain = frp.FlatrateController(params, acceleration="model")
    worst = 0.0
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        n = rng.uniform(500, 1500, size=4)
        state = {"x": np.zeros(3), "v": rng.uniform(-6, 6, size=3), "q": q, "w": np.zeros(3),
                 "wind": np.zeros(3), "rotor_speeds": n}
        # the command is the rotors' own speeds: RotorPy's motor lag then adds nothing
        vdot = rotorpy_vehicle.statedot(state, {"cmd_motor_speeds": n}, 1e-3)["vdot"]
        a = ctrl._acceleration(0.0, state)
        worst = max(worst, float(np.max(np.abs(a - vdot))))
        assert np.linalg.norm(plain._acceleration(0.0, state) - vdot) > 1e-3  # the drag is there to find
    assert worst < 1e-9, worst
    with pytest.raises(ValueError, match="model-drag"):
        frp.FlatrateController(dict(quad_params, k_d=-1.0), acceleration="model-drag")


def test_rotor_drag_is_rotorpys_linear_drag_at_hover():
    """frp.rotor_drag(params), the controllers' rotor_drag option (issue 26 part 2), against
    RotorPy's statedot: at the hover speeds, level, without the frame drag, the lift or flapping,
    the acceleration RotorPy gives a moving vehicle minus the one at rest is -R diag(d) R' v,
    tilted and turned too. Then the option reaches the thrust, and a bad value is refused."""
    rng = np.random.default_rng(3)
    params = dict(quad_params, k_flap=0.0, k_h=0.0, c_Dx=0.0, c_Dy=0.0, c_Dz=0.0)
    d = frp.rotor_drag(params)
    assert d[0] == d[1] and d[0] > 0.1 and d[2] > 0.1, d
    rotorpy_vehicle = Multirotor(params)
    n = np.full(4, np.sqrt(params["mass"] * 9.81 / (4 * params["k_eta"])))
    for _ in range(5):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        R = frp._rotation(q)
        v = rng.uniform(-4, 4, size=3)
        at = {"x": np.zeros(3), "q": q, "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": n}
        moving = rotorpy_vehicle.statedot(dict(at, v=v), {"cmd_motor_speeds": n}, 1e-3)["vdot"]
        rest = rotorpy_vehicle.statedot(dict(at, v=np.zeros(3)), {"cmd_motor_speeds": n}, 1e-3)["vdot"]
        np.testing.assert_allclose(moving - rest, -R @ np.diag(d) @ R.T @ v, rtol=1e-9, atol=1e-12)
    # the option: on a moving reference the thrust makes the drag's R D R' v too (level: z_B . D v = d_z v_z)
    ref = {"p": np.zeros(3), "v": np.array([3.0, 0.0, 1.0])}
    state = {"p_W": np.zeros(3), "v_W": ref["v"], "q_WB": np.array([1.0, 0, 0, 0]), "a_W": np.zeros(3),
             "w_B": np.zeros(3)}
    plain = frp.FlatrateController(params, acceleration="zero").chain.step(ref, state, 0.002)
    drag = frp.FlatrateController(params, acceleration="zero", rotor_drag=d).chain.step(ref, state, 0.002)
    assert drag.thrust - plain.thrust == pytest.approx(d[2] * 1.0, rel=1e-9)
    with pytest.raises(FlatrateError, match="rotor drag"):
        frp.FlatrateController(params, rotor_drag=[0.1, -0.1, 0.0])
    with pytest.raises(ValueError, match="rotor_drag needs 3"):
        frp.FlatrateAutopilot(params, rotor_drag=[0.1, 0.1])
    with pytest.raises(ValueError, match="k_d"):
        frp.rotor_drag(dict(params, k_d=-1.0))


def test_vibrating_imu_has_the_requested_rms_at_the_rotor_frequency():
    """frp.vibrating_imu (issue 26 part 3, the plant's vibration model on RotorPy's Imu): at equal
    rotor speeds each accelerometer axis carries the requested RMS, the gyroscope gyro_ratio of
    it, half the variance at the rotors' frequency n / 2 pi (projection on sin / cos); the
    ground-truth call has none; seeded."""
    rate, n, rms = 500, 800.0, 3.0
    state = {"x": np.zeros(3), "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]), "w": np.zeros(3),
             "rotor_speeds": np.full(4, n)}
    acc = {"vdot": np.zeros(3), "wdot": np.zeros(3)}
    noise_free = {"initial_bias": np.zeros(3), "noise_density": np.zeros(3), "random_walk": np.zeros(3)}

    def record(seed):
        imu = frp.vibrating_imu(rms, seed=seed, sampling_rate=rate, accelerometer_params=noise_free,
                                gyroscope_params=noise_free)
        a, g = [], []
        for _ in range(4000):
            m = imu.measurement(state, acc, with_noise=True)
            gt = imu.measurement(state, acc, with_noise=False)
            np.testing.assert_allclose(gt["accel"], [0.0, 0.0, 9.81], atol=1e-9)
            a.append(np.asarray(m["accel"]) - gt["accel"])
            g.append(np.asarray(m["gyro"]) - gt["gyro"])
        return np.array(a), np.array(g)

    a, g = record(5)
    np.testing.assert_allclose(np.sqrt(np.mean(a ** 2, axis=0)), rms, rtol=0.05)
    np.testing.assert_allclose(np.sqrt(np.mean(g ** 2, axis=0)), 0.01 * rms, rtol=0.05)
    t = np.arange(1, 4001) / rate
    for j in range(3):
        a1 = 2 * abs(np.sum(a[:, j] * np.exp(-1j * n * t))) / len(t)
        assert a1 ** 2 / 2 / rms ** 2 == pytest.approx(0.5, abs=0.05)
    np.testing.assert_array_equal(record(5)[0], a)
    assert not np.array_equal(record(6)[0], a)
    with pytest.raises(ValueError, match="vibrating_imu"):
        frp.vibrating_imu(-1.0)


def _fly(controller, estimator, seconds=2.0, seed=3):
    np.random.seed(seed)
    x0 = {"x": np.zeros(3), "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]), "w": np.zeros(3),
          "wind": np.zeros(3), "rotor_speeds": np.full(4, 1788.53)}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = simulate(World.empty((-5, 5, -5, 5, -5, 5)), x0, Multirotor(quad_params), controller, HoverTraj(),
                       ConstantWind(3.0, 0.0, 0.0), Imu(sampling_rate=RATE), MotionCapture(sampling_rate=RATE),
                       estimator, seconds, 1.0 / RATE, 0.25, use_mocap=False, terminate=False)
    t, state, flat = out[0], out[1], out[3]
    assert t[-1] >= seconds - 2.0 / RATE, out[8]  # flown to the end, not stopped
    e = np.linalg.norm(state["x"] - flat["x"], axis=1)
    return float(np.sqrt(np.mean(e[t >= 1.0] ** 2)))


def test_in_wind_flatrate_holds_where_se3_drifts():
    se3 = _fly(SE3Control(quad_params), NullEstimator())
    chain = _fly(frp.FlatrateController(quad_params), NullEstimator())
    ap = frp.FlatrateAutopilot(quad_params)
    autopilot = _fly(ap, ap.estimator)
    assert se3 > 0.10, se3  # a PD law without integrator holds off downwind
    assert chain < 0.05, chain
    assert autopilot < 0.05, autopilot
    assert ap.poses_sent >= 190 and ap.poses_refused == 0, (ap.poses_sent, ap.poses_refused)
    assert {o.mode for o in ap.outputs} == {"tracking"}
