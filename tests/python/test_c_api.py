"""The C ABI through ctypes (python/flatrate): values, not just calls.

Run as `make pytest` does: FLATRATE_C_LIB=<build>/src/libflatrate_c.so FLATRATE_BUILD_DIR=<build>.
The comparison with the C++ planner runs <build>/examples/flatrate-plan (skipped only when
that program was not built). Randomized cases: FLATRATE_TEST_CASES (default 200).
"""
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "python"))

import flatrate  # noqa: E402

MODELS = REPO / "examples" / "models"
G = 9.81
CASES = int(os.environ.get("FLATRATE_TEST_CASES", "200"))
SQUARE = np.array([[0, 0, 0], [1.5, 0, 0], [1.5, 1.5, 0], [0, 1.5, 0], [0, 0, 0]], dtype=float)


# --- library ---------------------------------------------------------------------------------
def test_version_is_semver():
    assert re.fullmatch(r"\d+\.\d+\.\d+", flatrate.version())
    assert flatrate.library().flatrate_abi_version() == flatrate.ABI_VERSION


def test_status_names_match_the_c_header():
    assert flatrate.status_name(0) == "ok"
    assert flatrate.status_name(-1) == "invalid argument"
    assert flatrate.status_name(-5) == "i/o error"
    assert flatrate.status_name(-99) == "internal error"
    assert flatrate.status_name(777) == "unknown status"


def test_check_raises_on_errors_only():
    assert flatrate.check(0) == 0
    assert flatrate.check(1) == 1
    with pytest.raises(flatrate.FlatrateError) as e:
        flatrate.check(-2)
    assert e.value.status == -2


# --- trajectory ------------------------------------------------------------------------------
def test_paper_square_hits_waypoints_starts_and_ends_at_rest_within_limits():
    tr = flatrate.Trajectory.plan(SQUARE, vmax=2.0, amax=2.5)
    info = tr.info
    assert info["num_segments"] == 4 and info["order"] == 11 and info["dims"] == 3
    assert info["kkt_residual"] < 1e-9
    times = tr.segment_times
    assert np.all(times > 0)
    assert math.isclose(times.sum(), tr.total_time, rel_tol=1e-14)
    knots = np.concatenate([[0.0], np.cumsum(times)])
    rows = tr.sample_times(knots)
    np.testing.assert_allclose(rows[:, 1:4], SQUARE, atol=1e-9)
    for r in (rows[0], rows[-1]):  # rest: v, a, j zero (rest = o - 1 = 3 for snap)
        np.testing.assert_allclose(r[4:13], 0, atol=1e-8)
    vmax, amax = tr.max_norm[:2]
    assert vmax <= 2.0 * (1 + 1e-9) and amax <= 2.5 * (1 + 1e-9)
    assert max(vmax / 2.0, amax / 2.5) > 1 - 1e-6  # the critical limit is active
    dense = tr.sample_uniform(1e-3)
    speed = np.linalg.norm(dense[:, 4:7], axis=1)
    assert speed.max() <= vmax * (1 + 1e-12) and speed.max() > vmax * (1 - 1e-4)
    assert dense[0, 0] == 0 and math.isclose(dense[-1, 0], tr.total_time, abs_tol=1e-3)


def test_sampling_equals_the_polynomial_coefficients():
    tr = flatrate.Trajectory.plan(SQUARE, vmax=2.0, amax=2.5)
    times = tr.segment_times
    starts = np.concatenate([[0.0], np.cumsum(times)[:-1]])
    rng = np.random.default_rng(7)
    for m in range(tr.num_segments):
        tl = rng.uniform(0, times[m], 5)
        rows = tr.sample_times(starts[m] + tl)
        for d in range(3):
            c = tr.coefficients(m, d)
            P = np.polynomial.Polynomial(c)
            np.testing.assert_allclose(rows[:, 1 + d], P(tl), atol=1e-9)
            np.testing.assert_allclose(rows[:, 4 + d], P.deriv(1)(tl), atol=1e-8)
            np.testing.assert_allclose(rows[:, 7 + d], P.deriv(2)(tl), atol=1e-7)


def test_continuity_up_to_snap_at_inner_waypoints():
    tr = flatrate.Trajectory.plan(SQUARE, vmax=2.0, amax=2.5)
    knots = np.cumsum(tr.segment_times)[:-1]
    eps = 1e-9
    before, after = tr.sample_times(knots - eps), tr.sample_times(knots + eps)
    scale = np.abs(tr.sample_uniform(1e-2)[:, 1:16]).max(axis=0)
    assert np.all(np.abs(before[:, 1:16] - after[:, 1:16]) <= 1e-6 * (1 + scale))


def _plan_cli():
    build = os.environ.get("FLATRATE_BUILD_DIR")
    exe = Path(build) / "examples" / "flatrate-plan" if build else None
    if exe is None or not exe.exists():
        pytest.skip("flatrate-plan not built (set FLATRATE_BUILD_DIR to a build with examples)")
    return exe


@pytest.mark.parametrize("waypoints,args,kwargs", [
    (SQUARE, ["--vmax", "2", "--amax", "2.5"], dict(vmax=2.0, amax=2.5)),
    (SQUARE, ["--cost", "jerk", "--order", "9", "--vmax", "1.5", "--jmax", "20"],
     dict(cost="jerk", order=9, vmax=1.5, jmax=20.0)),
    (SQUARE, ["--cost", "acceleration", "--order", "7", "--continuity", "3", "--times", "1,2,1.5,1"],
     dict(cost="acceleration", order=7, continuity=3, segment_times=[1, 2, 1.5, 1])),
    (np.array([[0, 0, 1, 0], [2, 1, 1.5, 1.0], [3, -1, 2, -2.5]]), ["--vmax", "1", "--amax", "2", "--reduce-time"],
     dict(vmax=1.0, amax=2.0, reduce_total_time=True)),
    (SQUARE, ["--per-axis", "--vmax", "1.2", "--smax", "50", "--rest", "2"],
     dict(per_axis=True, vmax=1.2, smax=50.0, rest=2)),
])
def test_equals_the_cpp_planner_flatrate_plan(tmp_path, waypoints, args, kwargs):
    exe = _plan_cli()
    csv = tmp_path / "w.csv"
    csv.write_text("\n".join(",".join(repr(float(x)) for x in row) for row in waypoints) + "\n")
    out = subprocess.run([str(exe), str(csv), *args], check=True, capture_output=True, text=True).stdout
    ref = json.loads(out)
    tr = flatrate.Trajectory.plan(waypoints, **kwargs)
    info = tr.info
    np.testing.assert_allclose(tr.segment_times, ref["segment_times"], rtol=1e-12)
    assert math.isclose(info["total_time"], ref["total_time"], rel_tol=1e-12)
    assert math.isclose(info["cost"], ref["cost"], rel_tol=1e-9)
    assert info["iterations"] == ref["iterations"]
    assert info["kkt_residual"] <= max(1e-12, 10 * ref["kkt_residual"])
    for k, name in enumerate(["velocity", "acceleration", "jerk", "snap"]):
        assert math.isclose(info["max_norm"][k], ref["max_norm"][name], rel_tol=1e-9)
    for m, seg in enumerate(ref["coefficients"]):
        for d, coeffs in enumerate(seg):
            c = tr.coefficients(m, d)
            np.testing.assert_allclose(c, coeffs, rtol=1e-9, atol=1e-9 * np.abs(coeffs).max())


def test_yaw_is_a_fourth_dimension_and_is_unwrapped():
    w = np.array([[0, 0, 1, 3.0], [1, 0, 1, -3.0]])  # yaw 3 -> -3 rad: the short way, +0.28 rad
    tr = flatrate.Trajectory.plan(w, segment_times=[2.0])
    assert tr.dims == 4
    end = tr.sample(2.0)
    assert math.isclose(end.yaw, 2 * math.pi - 3.0, abs_tol=1e-9)
    mid = tr.sample(1.0)
    assert mid.yaw_rate > 0


def test_single_segment_is_the_rest_to_rest_smoothstep():
    # min-snap rest-to-rest: x = x0 + d (35 s^4 - 84 s^5 + 70 s^6 - 20 s^7), for any order
    for order in (7, 9, 11):
        tr = flatrate.Trajectory.plan([[0, 0, 0], [1, 2, -1]], order=order, rest=3, segment_times=[3.0])
        t = np.linspace(0, 3, 31)
        s = t / 3
        step = 35 * s**4 - 84 * s**5 + 70 * s**6 - 20 * s**7
        rows = tr.sample_times(t)
        np.testing.assert_allclose(rows[:, 1:4], np.outer(step, [1, 2, -1]), atol=1e-9)
        assert math.isclose(tr.max_norm[0], 140 / 64 * math.sqrt(6) / 3, rel_tol=1e-9)


@pytest.mark.parametrize("waypoints,kwargs,status,words", [
    ([[0, 0, 0]], dict(vmax=1), -1, "at least 2"),
    ([[0, 0, 0], [1, float("nan"), 0]], dict(vmax=1), -1, "waypoint 1, coordinate 1"),
    ([[0, 0, 0], [1, 0, float("inf")]], dict(vmax=1), -1, "not finite"),
    ([[0, 0, 0, 0, 0], [1, 0, 0, 0, 0]], dict(vmax=1), -1, "dims"),
    ([[0, 0, 0], [1, 0, 0]], dict(), -1, "limit"),
    ([[0, 0, 0], [1, 0, 0]], dict(order=10, vmax=1), -1, "order"),
    ([[0, 0, 0], [1, 0, 0]], dict(vmax=-1), -1, "positive"),
    ([[0, 0, 0], [0, 0, 0]], dict(vmax=1), -1, "identical"),
    ([[0, 0, 0], [1, 0, 0], [2, 0, 0]], dict(segment_times=[1]), -1, "need 2 segment times"),
    ([[0, 0, 0], [1, 0, 0]], dict(segment_times=[0.0]), -1, "segment time 0"),
])
def test_bad_plans_raise_with_a_message(waypoints, kwargs, status, words):
    with pytest.raises(flatrate.FlatrateError) as e:
        flatrate.Trajectory.plan(waypoints, **kwargs)
    assert e.value.status == status
    assert words in e.value.message


def test_bad_sampling_raises():
    tr = flatrate.Trajectory.plan(SQUARE, vmax=2.0)
    with pytest.raises(flatrate.FlatrateError, match="not finite"):
        tr.sample(float("nan"))
    with pytest.raises(flatrate.FlatrateError, match=r"times\[1\]"):
        tr.sample_times([0.0, float("inf")])
    with pytest.raises(flatrate.FlatrateError, match="segment 4"):
        tr.coefficients(4, 0)
    with pytest.raises(ValueError):
        flatrate.Trajectory.plan([0, 0, 0], vmax=1)  # not 2-D
    tr.close()
    with pytest.raises(ValueError, match="closed"):
        tr.sample(0.0)


# --- vehicle ---------------------------------------------------------------------------------
# Issue 27 N14: a vehicle no rigid body can be is refused by Vehicle.from_urdf and
# from_urdf_string (the core's validate(), through the C ABI) with the reason: the FireFly with
# its body's izz made 0.3977 (4.9x the sum of the other two principal moments), and with every
# link at 1e-300 kg (it used to load and crash at t = 0).
def test_physically_impossible_vehicles_are_refused(tmp_path):
    xml = (MODELS / "firefly.urdf").read_text()
    assert flatrate.Vehicle.from_urdf_string(xml).mass == pytest.approx(1.53)  # the control case
    bad_inertia = xml.replace('izz="0.0977"', 'izz="0.3977"')
    tiny = xml.replace('<mass value="1.5"/>', '<mass value="1e-300"/>').replace('<mass value="0.005"/>',
                                                                                '<mass value="1e-300"/>')
    assert bad_inertia != xml and tiny.count("1e-300") == 7
    for text, words in ((bad_inertia, "not a rigid body's: the largest principal moment exceeds the sum of the "
                                      "other two by over 25 %"),
                        (tiny, "vehicle mass 7e-300 kg is outside [0.001, 10000] kg")):
        with pytest.raises(flatrate.FlatrateError) as e:
            flatrate.Vehicle.from_urdf_string(text)
        assert e.value.status == -1 and words in str(e.value)
        path = tmp_path / "v.urdf"
        path.write_text(text)
        with pytest.raises(flatrate.FlatrateError) as e:
            flatrate.Vehicle.from_urdf(path)
        assert e.value.status == -1 and words in str(e.value)


def test_firefly_hover_eq15_and_eq18():
    v = flatrate.Vehicle.firefly()
    assert v.num_rotors == 6 and math.isclose(v.mass, 1.53)
    rotors = v.rotors
    kn = np.array([r["k_n"] for r in rotors])
    n = v.hover_speeds
    assert math.isclose(float(kn @ n**2), v.mass * G, rel_tol=1e-12)  # sum k_n n^2 = m g
    np.testing.assert_allclose(n, math.sqrt(v.mass * G / (6 * 8.54858e-6)), rtol=1e-12)
    s, c = 0.5, math.sqrt(3) / 2
    A15 = np.array([[s, 1, s, -s, -1, -s], [-c, 0, c, c, 0, -c], [-1, 1, -1, 1, -1, 1], [1] * 6])
    np.testing.assert_allclose(v.allocation_matrix, A15, atol=1e-12)
    k = v.lumped_k
    J = v.inertia
    assert math.isclose(k[3], 8.54858e-6 / 1.53, rel_tol=1e-12)
    assert math.isclose(k[0], 0.215 * 8.54858e-6 / J[0, 0], rel_tol=1e-12)
    np.testing.assert_allclose(v.effectiveness, np.diag(k) @ A15, rtol=1e-9, atol=1e-15)


def test_allocation_reproduces_u_when_unsaturated_and_stays_in_range_otherwise():
    v = flatrate.Vehicle.firefly()
    B = v.effectiveness
    n_max = v.rotors[0]["n_max"]
    rng = np.random.default_rng(42)
    unsaturated = 0
    for _ in range(CASES):
        u = np.array([rng.normal(0, 20), rng.normal(0, 20), rng.normal(0, 2), rng.uniform(2, 25)])
        r = v.allocate(u)
        assert np.all(r.n >= 0) and np.all(r.n <= n_max * (1 + 1e-12))
        np.testing.assert_allclose(B @ r.n**2, r.achieved, rtol=1e-9, atol=1e-9)
        if r.status == flatrate.OK:
            unsaturated += 1
            assert r.saturated == 0
            np.testing.assert_allclose(r.achieved, u, rtol=1e-9, atol=1e-9)
        else:
            assert r.status == flatrate.LIMITED and r.saturated != 0
    assert 0 < unsaturated < CASES  # both branches were exercised


def test_allocation_failures_and_bad_input():
    v = flatrate.Vehicle.firefly()
    r = v.allocate([0, 0, 0, G], failure_mask=1 << 3)
    assert r.n[3] == 0
    kn = np.array([x["k_n"] for x in v.rotors])
    assert math.isclose(float(kn @ r.n**2), v.mass * G, rel_tol=1e-9)
    with pytest.raises(flatrate.FlatrateError) as e:
        v.allocate([0, 0, 0, G], failure_mask=0x3F)
    assert e.value.status == flatrate.INFEASIBLE
    with pytest.raises(flatrate.FlatrateError, match="failure_mask"):
        v.allocate([0, 0, 0, G], failure_mask=1 << 6)
    with pytest.raises(flatrate.FlatrateError, match="u_i is not finite"):
        v.allocate([0, float("nan"), 0, G])
    with pytest.raises(ValueError):
        v.allocate([0, 0, G])
    np.testing.assert_allclose(v.allocate([0, 0, 0, G]).n, v.hover_speeds, rtol=1e-12)


@pytest.mark.parametrize("mask", [1 << 40, 2**32 + 1, 2**32, -1, 2**64 + 8])
def test_failure_masks_beyond_32_bits_are_refused_not_cut(mask):
    # Issue 13, finding 10: ctypes' c_uint32 keeps the low 32 bits, so 2**32 + 1 became
    # "rotor 1 failed" and 1 << 40 "no failure", silently.
    v = flatrate.Vehicle.firefly()
    with pytest.raises(ValueError, match="failure_mask must be in 0..2\\*\\*32-1"):
        v.allocate([0, 0, 0, G], failure_mask=mask)
    ctl = flatrate.Controller(v)
    with pytest.raises(ValueError, match="failure_mask"):
        ctl.set_failure_mask(mask)
    with pytest.raises(TypeError):
        v.allocate([0, 0, 0, G], failure_mask=1.5)
    # The largest valid uint32 still reaches the library (which names the extra rotors).
    with pytest.raises(flatrate.FlatrateError, match="failure_mask"):
        v.allocate([0, 0, 0, G], failure_mask=2**32 - 1)


def test_lumped_parameters_scale_the_speeds():
    v = flatrate.Vehicle.firefly()
    hover = v.hover_speeds
    v.set_lumped_parameters(3 * v.lumped_k)  # eq (18): n^2 scales with 1 / k_T
    np.testing.assert_allclose(v.allocate([0, 0, 0, G]).n, hover / math.sqrt(3), rtol=1e-12)
    c = flatrate.Controller(v)  # a new controller starts on the geometry
    np.testing.assert_allclose(c.step({}, {}, 1e-3).n, hover, rtol=1e-12)
    c.set_lumped_parameters(0.5 * v.lumped_k)
    np.testing.assert_allclose(c.step({}, {}, 1e-3).n, hover * math.sqrt(2), rtol=1e-12)
    with pytest.raises(flatrate.FlatrateError, match="positive"):
        c.set_lumped_parameters([1, 1, 0, 1])
    v.set_lumped_parameters(None)
    np.testing.assert_allclose(v.allocate([0, 0, 0, G]).n, hover, rtol=1e-12)


def test_urdf_firefly_is_the_builtin_firefly_and_quadrotor_hovers():
    ff = flatrate.Vehicle.firefly()
    u = flatrate.Vehicle.from_urdf(MODELS / "firefly.urdf")
    assert u.num_rotors == 6 and math.isclose(u.mass, ff.mass, rel_tol=1e-12)
    # the URDF gives the rotor links their own inertia; the built-in model has point masses
    np.testing.assert_allclose(u.inertia, ff.inertia, atol=3e-5)
    np.testing.assert_allclose(u.allocation_matrix, ff.allocation_matrix, atol=1e-9)
    np.testing.assert_allclose(u.hover_speeds, ff.hover_speeds, rtol=1e-9)
    q = flatrate.Vehicle.from_urdf_string((MODELS / "quadrotor_x.urdf").read_text())
    kn = np.array([x["k_n"] * x["axis_B"][2] for x in q.rotors])
    assert q.num_rotors == 4
    assert math.isclose(float(kn @ q.hover_speeds**2), q.mass * G, rel_tol=1e-9)


def test_urdf_errors():
    with pytest.raises(flatrate.FlatrateError) as e:
        flatrate.Vehicle.from_urdf("/nonexistent/robot.urdf")
    assert e.value.status == flatrate.IO_ERROR and "/nonexistent/robot.urdf" in e.value.message
    with pytest.raises(flatrate.FlatrateError) as e:
        flatrate.Vehicle.from_urdf_string("<robot name='x'><link")
    assert e.value.status == flatrate.PARSE_ERROR


# --- controller ------------------------------------------------------------------------------
def test_controller_at_hover_commands_hover_speeds():
    v = flatrate.Vehicle.firefly()
    c = flatrate.Controller(v)
    cmd = c.step({"p": [1, 2, 3]}, {"p_W": [1, 2, 3]}, 1e-3)
    assert cmd.status == flatrate.OK and cmd.flags == 0
    assert math.isclose(cmd.thrust, G, rel_tol=1e-15)
    np.testing.assert_allclose(cmd.w_B, 0, atol=1e-15)
    np.testing.assert_allclose(cmd.n, v.hover_speeds, rtol=1e-12)


def test_controller_gains_follow_the_options():
    v = flatrate.Vehicle.firefly()
    c = flatrate.Controller(v, acceleration_bandwidth=4.0, jerk_bandwidth=3.0, jerk_real_pole=1.0,
                            rate_gain=[10, 10, 5])
    cmd = c.step({}, {"p_W": [0.0, 0.1, -0.1]}, 1e-3)  # 0.1 m right of and below the reference
    T = G + 16 * 0.1  # eq (13): w_a^2 e_z
    assert math.isclose(cmd.thrust, T, rel_tol=1e-14)
    assert math.isclose(cmd.w_B[0], 27 * 0.1 / T, rel_tol=1e-12)  # eq (14): -y_B . u_j / T, k_p_j = w^3
    # rate loop 10 (w_x - 0) plus the feed-forward of the derivative of eq (14) at zero snap:
    # w_dot_x = -2 T_dot w_x / T with T_dot = z_B . u_j = k_p_j e_z (docs/control.md)
    T_dot = 27 * 0.1
    assert math.isclose(cmd.u_i[0], 10 * cmd.w_B[0] - 2 * T_dot * cmd.w_B[0] / T, rel_tol=1e-12)
    with pytest.raises(flatrate.FlatrateError, match="jerk_damping"):
        flatrate.Controller(v, jerk_damping=0)
    with pytest.raises(TypeError):
        flatrate.Controller(v, nonsense=1)


def test_indi_controller_closed_form_first_step_and_rotor_speeds():
    # The first INDI step starts its filters on the inputs: the rotors taken as making what the
    # accelerometer shows (no external force), so T = g + k_p e_z along z_B (the thrust increment
    # of baselines/indi_controller.hpp), whatever the other gains.
    v = flatrate.Vehicle.firefly()
    c = flatrate.Controller(v, controller="indi", gains={"indi_k_p": 25.0, "indi_k_rate": 40.0})
    assert "indi outer loop" in repr(c)
    cmd = c.step({}, {"p_W": [0.0, 0.0, -0.1]}, 1e-3)
    assert cmd.status == flatrate.OK
    assert math.isclose(cmd.thrust, G + 25 * 0.1, rel_tol=1e-12)
    np.testing.assert_allclose(cmd.u_i[:3], 0, atol=1e-12)
    hover = flatrate.Controller(v, controller="indi")
    cmd = hover.step({"p": [1, 2, 3]}, {"p_W": [1, 2, 3]}, 1e-3)
    np.testing.assert_allclose(cmd.n, v.hover_speeds, rtol=1e-12)
    # Measured rotor speeds: accepted with the right count (the other outer loops ignore them),
    # refused with a message otherwise.
    m = flatrate.Controller(v, controller="indi", indi_measured_rotors=True)
    assert m.rotor_speeds(v.hover_speeds) == flatrate.OK
    with pytest.raises(ValueError, match="needs 6"):
        m.rotor_speeds([500.0] * 4)
    with pytest.raises(flatrate.FlatrateError, match="rotor 1"):
        m.rotor_speeds([500.0, -1, 500, 500, 500, 500])
    with pytest.raises(flatrate.FlatrateError, match="filter_hz"):
        flatrate.Controller(v, controller="indi", gains={"indi_filter_hz": 0.0})
    with pytest.raises(TypeError, match="indi_k_att"):
        flatrate.Controller(v, controller="indi", gains={"indi_nonsense": 1.0})


def test_indi_flies_the_fast_scenario_in_the_plant():
    from flatrate import sim
    if not sim.available():
        pytest.skip("built without the plant (libflatrate_sim)")
    m = sim.fly("fast", controller="indi", seed=1, noise=True)
    assert not m["crashed"]
    assert m["rms_position_error"] < 0.02, m["rms_position_error"]


def test_controller_invalid_input_gives_a_safe_command():
    v = flatrate.Vehicle.firefly()
    c = flatrate.Controller(v)
    with pytest.raises(flatrate.FlatrateError) as e:
        c.step({}, {"v_W": [0, float("nan"), 0]}, 1e-3)
    assert e.value.status == flatrate.INVALID_ARGUMENT
    cmd = e.value.command
    assert cmd.thrust == G and cmd.flags & 2
    np.testing.assert_allclose(cmd.n, v.hover_speeds, rtol=1e-12)


def _quat_from_R(R):
    w = math.sqrt(max(0.0, 1 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    x = math.copysign(math.sqrt(max(0.0, 1 + R[0, 0] - R[1, 1] - R[2, 2])) / 2, R[2, 1] - R[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1 - R[0, 0] + R[1, 1] - R[2, 2])) / 2, R[0, 2] - R[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1 - R[0, 0] - R[1, 1] + R[2, 2])) / 2, R[1, 0] - R[0, 1])
    return [w, x, y, z]


def _expm_so3(w, dt):
    th = np.linalg.norm(w) * dt
    K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]) * dt
    if th < 1e-12:
        return np.eye(3) + K
    return np.eye(3) + math.sin(th) / th * K + (1 - math.cos(th)) / th**2 * K @ K


def test_closed_loop_follows_the_paper_square_on_the_inverted_model():
    # The model the outer loop inverts (paper Sec. III-A): a = T z_B - g e_z, R' = R [w]x, with
    # the commanded body rates and thrust applied at once (ideal inner loop), 1 kHz. Start 5 cm
    # off; the controller must converge to the planned trajectory and follow it closely.
    tr = flatrate.Trajectory.plan(SQUARE + [0, 0, 1], vmax=2.0, amax=2.5)
    c = flatrate.Controller(flatrate.Vehicle.firefly())
    dt = 1e-3
    refs = tr.sample_uniform(dt, count=int(tr.total_time / dt) + 2001)  # 2 s hover at the end
    p = np.array([0.05, -0.05, 1.0])
    v = np.zeros(3)
    a = np.zeros(3)
    R = np.eye(3)
    err = []
    for row in refs:
        ref = {"p": row[1:4], "v": row[4:7], "a": row[7:10], "j": row[10:13], "snap": row[13:16]}
        cmd = c.step(ref, {"p_W": p, "v_W": v, "q_WB": _quat_from_R(R), "a_W": a, "w_B": np.zeros(3)}, dt)
        assert cmd.status >= 0
        a = cmd.thrust * R[:, 2] - [0, 0, G]
        p = p + v * dt + 0.5 * a * dt**2
        v = v + a * dt
        R = R @ _expm_so3(cmd.w_B, dt)
        err.append(np.linalg.norm(p - row[1:4]))
    err = np.array(err)
    assert err[0] > 0.07  # it did start off
    # measured: 1.8 mm max after 3 s, 0.8 um after the final 2 s hover
    assert err[3000:].max() < 5e-3, err[3000:].max()
    assert err[-1] < 1e-4, err[-1]


def test_one_trajectory_sampled_from_several_threads_gives_the_serial_result():
    # ctypes releases the GIL during the call: the samples really run concurrently.
    from concurrent.futures import ThreadPoolExecutor
    tr = flatrate.Trajectory.plan(SQUARE, vmax=2.0, amax=2.5)
    chunks = np.array_split(np.linspace(0, tr.total_time, 40000), 8)
    serial = [tr.sample_times(t) for t in chunks]
    with ThreadPoolExecutor(max_workers=4) as pool:
        parallel = list(pool.map(tr.sample_times, chunks))
    for a, b in zip(serial, parallel):
        assert np.array_equal(a, b)


def test_sampling_outside_the_trajectory_clamps_the_time():
    tr = flatrate.Trajectory.plan(SQUARE, vmax=2.0, amax=2.5)
    T = tr.total_time
    rows = tr.sample_times([-1.0, 0.0, T, T + 5.0])
    assert rows[0, 0] == -1.0 and rows[3, 0] == T + 5.0  # t is reported as asked
    np.testing.assert_array_equal(rows[0, 1:], rows[1, 1:])
    np.testing.assert_allclose(rows[3, 1:], rows[2, 1:], atol=1e-9)  # round-off of the local time at T
    np.testing.assert_allclose(rows[3, 1:4], SQUARE[-1], atol=1e-9)
