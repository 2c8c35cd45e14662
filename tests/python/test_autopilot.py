"""flatrate.Autopilot and flatrate.sim (issue 9) through ctypes: the onboard stack flying the
Simbody plant from Python, bad input, and sim.fly() against flatrate-fly, bit for bit.

Run as `make pytest` does (FLATRATE_C_LIB, FLATRATE_BUILD_DIR set). The flight tests need the
plant (libflatrate_sim, flatrate-fly): skipped only when the build has none."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "python"))

import flatrate  # noqa: E402
from flatrate import sim  # noqa: E402

FIREFLY = REPO / "examples" / "models" / "firefly.urdf"


def _build_dir() -> Path:
    import os
    return Path(os.environ.get("FLATRATE_BUILD_DIR", REPO / "build"))


needs_sim = pytest.mark.skipif(not sim.available(), reason="built without the plant (libflatrate_sim)")


def test_autopilot_waits_with_idle_rotors_then_holds_where_the_first_pose_was():
    v = flatrate.Vehicle.from_urdf(FIREFLY)
    ap = flatrate.Autopilot(v)
    out = ap.tick(0.001)
    assert out.mode == "waiting" and out.status == flatrate.NOT_AVAILABLE and out.has("no_estimate")
    n_min = np.array([r["n_min"] for r in v.rotors])
    np.testing.assert_array_equal(out.n, n_min)
    assert ap.imu(0.001, [0, 0, 0], [0, 0, 9.81]) == flatrate.NOT_AVAILABLE  # time remembered
    assert ap.pose(0.001, [0.3, -0.2, 1.0], [1, 0, 0, 0]) == flatrate.OK
    assert ap.imu(0.002, [0, 0, 0], [0, 0, 9.81]) == flatrate.OK
    out = ap.tick(0.002)
    assert out.mode == "holding" and out.has("no_trajectory")
    np.testing.assert_allclose(out.p_ref, [0.3, -0.2, 1.0], atol=1e-9)
    assert np.all(np.isfinite(out.n)) and np.all(out.n > 0)


def test_autopilot_flies_the_callers_reference_then_brakes_when_it_stops():
    v = flatrate.Vehicle.firefly()
    ap = flatrate.Autopilot(v)
    ap.initialize(0.0, [0, 0, 1], [1, 0, 0, 0])
    ref = {"p": [0.1, 0.0, 1.0], "v": [0.4, 0.0, 0.0], "yaw": 0.2}
    ap.set_reference(0.001, ref)
    ap.imu(0.001, [0, 0, 0], [0, 0, 9.81])
    out = ap.tick(0.001)
    assert out.mode == "tracking" and "caller's reference" in out.reason
    np.testing.assert_array_equal(out.p_ref, [0.1, 0.0, 1.0])
    np.testing.assert_array_equal(out.v_ref, [0.4, 0.0, 0.0])
    assert out.yaw_ref == 0.2
    with pytest.raises(flatrate.FlatrateError):
        ap.set_reference(0.002, {"p": [0, float("nan"), 1]})
    with pytest.raises(flatrate.FlatrateError):
        ap.set_reference(0.0005, ref)  # before the previous one
    # none for longer than 0.1 s: braking from the last reference (velocity 0.4 m/s) to a hold
    reasons = []
    for k in range(2, 160):
        ap.imu(k * 1e-3, [0, 0, 0], [0, 0, 9.81])
        out = ap.tick(k * 1e-3)
        reasons.append(out.reason)
    assert any("stopped coming" in r for r in reasons)  # said when the braking begins
    assert out.mode == "holding"
    assert 0.0 < out.v_ref[0] < 0.4 and out.p_ref[0] > 0.1  # braking from the last reference


def test_autopilot_takes_the_pose_latency_and_refuses_a_bad_one():
    v = flatrate.Vehicle.firefly()
    ap = flatrate.Autopilot(v, pose_latency=0.05)
    ap.initialize(0.0, [0, 0, 1], [1, 0, 0, 0])
    for k in range(1, 101):
        assert ap.imu(k * 1e-3, [0, 0, 0], [0, 0, 9.81]) == flatrate.OK
    # a pose captured 50 ms ago is fused at once: the horizon waited for it (0: refused as too old)
    assert ap.pose(0.05, [0, 0, 1], [1, 0, 0, 0]) == flatrate.OK
    assert ap.tick(0.1).rejected_events == 0
    with pytest.raises(flatrate.FlatrateError):
        flatrate.Autopilot(v, pose_latency=-1.0)


def test_autopilot_refuses_a_hold_below_the_floor():
    """Issue 27, N9: hold([0, 0, -10]) used to return OK and descend into the ground."""
    v = flatrate.Vehicle.firefly()
    ap = flatrate.Autopilot(v)
    ap.initialize(0.0, [0, 0, 1], [1, 0, 0, 0])
    with pytest.raises(flatrate.FlatrateError) as e:
        ap.hold([0, 0, -10])
    assert e.value.status == flatrate.INVALID_ARGUMENT and "below the floor" in str(e.value)
    with pytest.raises(flatrate.FlatrateError):
        ap.set_reference(0.001, {"p": [0, 0, -0.5]})
    assert ap.hold([0, 0, 0]) == flatrate.OK  # on the floor is allowed
    low = flatrate.Autopilot(v, floor=-20.0)
    assert low.hold([0, 0, -10]) == flatrate.OK
    assert flatrate.Autopilot(v, floor=float("-inf")).hold([0, 0, -1e5]) == flatrate.OK
    with pytest.raises(ValueError):
        flatrate.Autopilot(v, floor=float("nan"))


def test_autopilot_a_future_stamped_imu_sample_cannot_freeze_it():
    """Issue 27, N10: one sample stamped 1e6 s ahead used to make every real one after it a
    refused "time not increasing" sample; now it alone is refused, the stream goes on."""
    v = flatrate.Vehicle.firefly()
    ap = flatrate.Autopilot(v)
    ap.initialize(0.0, [0, 0, 1], [1, 0, 0, 0])
    for k in range(1, 101):
        assert ap.imu(k * 1e-3, [0, 0, 0], [0, 0, 9.81]) == flatrate.OK
        ap.tick(k * 1e-3)
    assert ap.imu(1e6, [0, 0, 0], [0, 0, 9.81]) == flatrate.INVALID_ARGUMENT
    o = ap.tick(1e6)
    assert o.has("clock_jump") and o.has("time_not_increasing") and o.rejected_events == 1
    for k in range(101, 201):
        assert ap.imu(k * 1e-3, [0, 0, 0], [0, 0, 9.81]) == flatrate.OK
        o = ap.tick(k * 1e-3)
    assert o.mode == "holding" and o.status == flatrate.OK and o.rejected_events == 1
    # the watchdog: no IMU sample for more than 50 ms while ticking: controlled descent
    for k in range(201, 262):
        o = ap.tick(k * 1e-3)
    assert o.mode == "degraded-descent" and o.has("imu_stale") and "IMU" in o.reason


def test_autopilot_bad_input_gets_a_status_and_a_finite_command():
    v = flatrate.Vehicle.firefly()
    ap = flatrate.Autopilot(v)
    ap.initialize(0.0, [0, 0, 1], [1, 0, 0, 0])
    nan = float("nan")
    assert ap.imu(0.001, [nan, 0, 0], [0, 0, 9.81]) == flatrate.INVALID_ARGUMENT
    assert ap.imu(0.001, [0, 0, 0], [0, 0, 9.81]) == flatrate.OK
    assert ap.imu(0.001, [0, 0, 0], [0, 0, 9.81]) == flatrate.INVALID_ARGUMENT  # duplicate time
    assert ap.imu(0.0005, [0, 0, 0], [0, 0, 9.81]) == flatrate.INVALID_ARGUMENT  # backwards
    assert ap.pose(0.001, [0, 0, float("inf")], [1, 0, 0, 0]) < 0
    assert ap.rotor_speeds(0.001, [500.0] * 4) == flatrate.INVALID_ARGUMENT
    out = ap.tick(0.001)
    assert out.has("rejected_input") and out.rejected_events == 5
    assert np.all(np.isfinite(out.n))
    for bad in (0.001, 0.0, nan):  # tick time not increasing
        o = ap.tick(bad)
        assert o.has("time_not_increasing") and np.all(np.isfinite(o.n))
    with pytest.raises(flatrate.FlatrateError) as e:
        ap.set_failure_mask(1 << 6)
    assert e.value.status == flatrate.INVALID_ARGUMENT
    for mask in (1 << 40, 2 ** 32 + 1, -1):
        with pytest.raises(ValueError):
            ap.set_failure_mask(mask)
    with pytest.raises(flatrate.FlatrateError) as e:
        ap.set_failure_mask(0x3F)
    assert e.value.status == flatrate.INFEASIBLE
    o = ap.tick(0.002)
    assert o.status == flatrate.INFEASIBLE and np.all(o.n == 0)
    with pytest.raises(ValueError):
        flatrate.Autopilot(v, controller="pid")
    with pytest.raises(TypeError):
        flatrate.Autopilot(v, gains={"nope": 1})
    with pytest.raises(flatrate.FlatrateError):
        flatrate.Autopilot(v, pose_timeout=10.0, descent_timeout=1.0)


@needs_sim
def test_sim_fly_equals_flatrate_fly_bit_for_bit():
    fly = _build_dir() / "examples" / "flatrate-fly"
    if not fly.exists():
        pytest.skip("flatrate-fly not built")
    for scenario, controller in (("hover", "inversion"), ("diagonal", "se3"), ("rotor-failure", "inversion")):
        # the whole scenario as flatrate-fly flies it (hover: 60 s), the target
        args = [str(fly), "--urdf", str(FIREFLY), "--scenario", scenario, "--controller", controller, "--seed", "1"]
        cli = subprocess.run(args, check=True, capture_output=True, text=True).stdout.strip()
        py = sim.fly(scenario, urdf=FIREFLY, controller=controller, seed=1, raw=True)
        assert py == cli
        m = json.loads(py)
        assert m["scenario"] == scenario and not m["crashed"]


@needs_sim
def test_sim_fly_bad_input():
    with pytest.raises(flatrate.FlatrateError) as e:
        sim.fly("loop-the-loop", urdf=FIREFLY)
    assert e.value.status == flatrate.INVALID_ARGUMENT and "unknown scenario" in e.value.message
    with pytest.raises(flatrate.FlatrateError):
        sim.fly("hover", urdf="/nonexistent.urdf")
    with pytest.raises(ValueError):
        sim.fly("hover", urdf=FIREFLY, controller="pid")
    with pytest.raises(ValueError, match=r"duration must be in \[0.01, 3600\]"):  # refused before the library
        sim.fly("hover", urdf=FIREFLY, duration=1e-9)
    with pytest.raises(flatrate.FlatrateError):
        sim.World(FIREFLY, wind_speed=99)
    with pytest.raises(TypeError):
        sim.World(FIREFLY, colour="red")


@needs_sim
def test_python_autopilot_flies_the_plant_through_a_rotor_failure():
    """World + Autopilot composed in Python at 1 kHz: rotor 1 stops at 2 s; detected from the
    rotor speeds; the vehicle stays within 0.1 m (the runner's numbers)."""
    v = flatrate.Vehicle.from_urdf(FIREFLY)
    ap = flatrate.Autopilot(v)
    w = sim.World(FIREFLY, seed=2, rotor_stops=[(0, 2.0)])
    p0 = np.array([0.0, 0.0, 2.0])
    w.reset_hover(p0)
    ap.initialize(0.0, p0, [1, 0, 0, 0])
    ap.hold(p0, 0.0)
    n = w.truth().n
    alt_loss = lateral = 0.0
    t_detect = None
    for _ in range(6000):
        r = w.step(n)
        if r.imu:
            ap.imu(*r.imu)
        if r.pose:
            ap.pose(*r.pose)
        if r.rotor_speeds:
            ap.rotor_speeds(*r.rotor_speeds)
        out = ap.tick(r.t)
        n = out.n
        if t_detect is None and out.failure_mask:
            t_detect = r.t
        if r.t >= 2.0:
            alt_loss = max(alt_loss, p0[2] - r.p_W[2])
            lateral = max(lateral, float(np.hypot(r.p_W[0], r.p_W[1])))
    assert out.mode == "rotor-failure" and out.failure_mask == 1 and out.has("failure_detected")
    assert 2.0 < t_detect < 2.2
    assert out.dropped & flatrate.AXIS_YAW
    assert alt_loss < 0.1 and lateral < 0.1


@needs_sim
def test_world_exact_sensors_read_the_truth():
    w = sim.World(FIREFLY, noise=False)
    w.reset_hover([1.0, 2.0, 3.0])
    t0 = w.truth()
    np.testing.assert_allclose(t0.p_W, [1, 2, 3])
    r = w.step(t0.n)
    assert r.imu is not None and abs(r.t - 0.001) < 1e-12
    np.testing.assert_allclose(r.imu[1], r.w_B, atol=1e-12)  # exact gyro
    np.testing.assert_allclose(r.imu[2][2], 9.81, atol=1e-3)  # hover: specific force = g
    with pytest.raises(flatrate.FlatrateError):
        w.step([500.0] * 4)
