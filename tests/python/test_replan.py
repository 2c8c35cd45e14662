"""Replanning in flight from Python (issue 25 part 5): Trajectory.plan(..., start=...),
Autopilot.reference_at and Autopilot.handover through ctypes.

A trajectory planned from a sample of another continues it with no step up to snap (checked
against the first trajectory's own sample, 1e-9 of each derivative's scale); the autopilot flies
the new one from the hand-over on; bad start states and hand-overs are refused with a message
naming what is wrong. Run as `make pytest` does (FLATRATE_C_LIB set)."""
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "python"))

import flatrate  # noqa: E402

WAYPOINTS = [[0, 0, 1], [2, 1, 1.5], [3, -1, 1.2]]


def _first():
    return flatrate.Trajectory.plan(WAYPOINTS, vmax=2.0, amax=2.5)


def test_plan_from_a_sample_continues_it_up_to_snap():
    """Random goals from random points of a trajectory: each plan made continues it; a start
    whose motion the limits cannot turn toward the goal on a minimum-snap path is refused as
    infeasible, with the derivative named (docs/trajectory.md 5a)."""
    first = _first()
    dense = [first.sample(t) for t in np.linspace(0, first.total_time, 801)]
    scale = {k: max(np.linalg.norm(getattr(s, k)) for s in dense) for k in ("v", "a", "j", "snap")}
    rng = np.random.default_rng(7)
    planned = 0
    for _ in range(40):
        t = first.total_time * rng.uniform(0.05, 0.95)
        s = first.sample(t)
        goal = s.p + rng.uniform(-2, 2, 3)
        try:
            nxt = flatrate.Trajectory.plan([s.p, goal], vmax=2.0, amax=2.5, start=s)
        except flatrate.FlatrateError as e:
            assert e.status == flatrate.INFEASIBLE, str(e)
            assert "velocity" in str(e) or "acceleration" in str(e), str(e)
            continue
        planned += 1
        s0 = nxt.sample(0.0)
        assert np.linalg.norm(s0.p - s.p) <= 1e-9 * 2
        for k in ("v", "a", "j", "snap"):
            assert np.linalg.norm(getattr(s0, k) - getattr(s, k)) <= 1e-9 * scale[k], k
        end = nxt.sample(nxt.total_time)
        np.testing.assert_allclose(end.p, goal, atol=1e-9)
        np.testing.assert_allclose(end.v, 0, atol=1e-9)
        assert nxt.max_norm[0] <= 2.0 * (1 + 1e-9) and nxt.max_norm[1] <= 2.5 * (1 + 1e-9)
    assert planned >= 10, planned


def test_start_as_an_array_and_bad_start_states():
    start = np.zeros((3, 4))
    start[:, 0] = [1.0, 0.5, 0.0]  # velocity
    t = flatrate.Trajectory.plan([[0, 0, 1], [3, 0, 1]], vmax=2.0, amax=2.5, start=start)
    np.testing.assert_allclose(t.sample(0).v, [1.0, 0.5, 0.0], atol=1e-12)
    too_fast = start.copy()
    too_fast[0, 0] = 2.5
    with pytest.raises(flatrate.FlatrateError) as e:
        flatrate.Trajectory.plan([[0, 0, 1], [3, 0, 1]], vmax=2.0, amax=2.5, start=too_fast)
    assert e.value.status == flatrate.INFEASIBLE and "velocity" in str(e.value)
    gap = start.copy()
    gap[1, 1] = np.nan  # acceleration free but jerk (0) given
    with pytest.raises(flatrate.FlatrateError) as e:
        flatrate.Trajectory.plan([[0, 0, 1], [3, 0, 1]], vmax=2.0, amax=2.5, start=gap)
    assert e.value.status == flatrate.INVALID_ARGUMENT
    with pytest.raises(ValueError):
        flatrate.Trajectory.plan([[0, 0, 1], [3, 0, 1]], vmax=2.0, start=np.zeros((2, 4)))


def _tick(ap, t):
    ap.imu(t, [0, 0, 0], [0, 0, 9.81])
    if round(t * 1000) % 20 == 0:
        ap.pose(t, [0, 0, 1], [1, 0, 0, 0])
    return ap.tick(t)


def test_autopilot_hands_over_to_a_trajectory_planned_from_its_reference():
    ap = flatrate.Autopilot(flatrate.Vehicle.firefly())
    ap.initialize(0.0, [0, 0, 1], [1, 0, 0, 0])
    with pytest.raises(flatrate.FlatrateError) as e:
        ap.reference_at(0.1)
    assert e.value.status == flatrate.NOT_AVAILABLE
    first = _first()
    ap.follow(first, 0.0)
    k = 1
    while k * 1e-3 < 1.0:
        _tick(ap, k * 1e-3)
        k += 1
    t_h = k * 1e-3
    s = ap.reference_at(t_h)
    np.testing.assert_allclose(s.v, first.sample(t_h).v, atol=1e-12)
    goal = None
    for g in ([3.5, 2.0, 1.5], [3.0, 0.5, 1.2], [1.5, 2.5, 1.8], [-1, 2, 1.5]):  # the first the limits allow
        try:
            nxt = flatrate.Trajectory.plan([s.p, g], vmax=2.0, amax=2.5, start=s)
            goal = g
            break
        except flatrate.FlatrateError as e:
            assert e.status == flatrate.INFEASIBLE, str(e)
    assert goal is not None
    rest = flatrate.Trajectory.plan([s.p, goal], vmax=2.0, amax=2.5)
    with pytest.raises(flatrate.FlatrateError) as e:
        ap.handover(rest, t_h)
    assert e.value.status == flatrate.INVALID_ARGUMENT and "velocity" in str(e.value)
    with pytest.raises(flatrate.FlatrateError):
        ap.handover(nxt, first.total_time + 1.0)
    with pytest.raises(flatrate.FlatrateError):
        ap.reference_at(-1.0)
    ap.handover(nxt, t_h)
    out = _tick(ap, t_h)
    np.testing.assert_allclose(out.p_ref, nxt.sample(0).p, atol=1e-12)
    np.testing.assert_allclose(out.v_ref, s.v, atol=1e-9)
    for i in range(1, 301):
        out = _tick(ap, t_h + i * 1e-3)
    assert out.mode == "tracking"
    np.testing.assert_allclose(out.p_ref, nxt.sample(0.3).p, atol=1e-9)
