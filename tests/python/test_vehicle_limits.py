"""The limits the vehicle has from Python (issue 25 part 6): Trajectory.plan(vehicle=...,
thrust_max=..., body_rate_max=...) through ctypes. The plan is sampled densely and the thrust
|a + g e_z| and |j| / |a + g e_z| checked against the limits (independent of the library's
certificate); bad input is refused with the status and a message naming it. Run as `make
pytest` does (FLATRATE_C_LIB set)."""
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "python"))

import flatrate  # noqa: E402

G = 9.81
WAYPOINTS = [[0, 0, 1], [4, 1, 2], [5, -3, 1.2], [0, 0, 1]]


def _thrust_and_rate(tr):
    t = np.linspace(0.0, tr.total_time, 8001)
    s = tr.sample_times(t)
    cols = list(flatrate.SAMPLE_COLUMNS)
    a = s[:, [cols.index(f"a{x}") for x in "xyz"]]
    j = s[:, [cols.index(f"j{x}") for x in "xyz"]]
    c = np.linalg.norm(a + [0.0, 0.0, G], axis=1)
    return c, np.linalg.norm(j, axis=1) / c


def test_given_limits_hold_by_dense_sampling_and_bind():
    tr = flatrate.Trajectory.plan(WAYPOINTS, thrust_max=1.3 * G, thrust_min=0.8 * G, body_rate_max=0.7)
    c, rate = _thrust_and_rate(tr)
    assert c.max() <= 1.3 * G * (1 + 1e-6) and c.min() >= 0.8 * G * (1 - 1e-6)
    assert rate.max() <= 0.7 * (1 + 1e-6)
    # one of them is at its limit: the allocation is not merely conservative
    assert max(c.max() / (1.3 * G), 0.8 * G / c.min(), rate.max() / 0.7) > 0.99


def test_from_a_vehicle_with_margins():
    v = flatrate.Vehicle.firefly()
    tight = flatrate.Trajectory.plan(WAYPOINTS, vehicle=v, thrust_margin=0.3, body_rate_margin=0.2)
    loose = flatrate.Trajectory.plan(WAYPOINTS, vehicle=v)
    assert tight.total_time > loose.total_time  # more margin, slower
    c, rate = _thrust_and_rate(tight)
    assert c.min() > 0.3 * G / 2  # the lower end T_min + 0.3 T_max is well above 0
    # explicit values override the vehicle's
    over = flatrate.Trajectory.plan(WAYPOINTS, vehicle=v, body_rate_max=0.3)
    assert _thrust_and_rate(over)[1].max() <= 0.3 * (1 + 1e-6)


@pytest.mark.parametrize("kwargs, status, words", [
    ({"thrust_max": 9.0}, -2, "thrust limit"),
    ({"thrust_max": -1.0}, -1, "thrust_max"),
    ({"body_rate_max": float("inf"), "vmax": 1.0}, -1, "body_rate"),
    ({"thrust_min": 10.0, "vmax": 1.0}, -2, "minimum thrust"),
    ({"thrust_min": 5.0}, -1, "minimum thrust alone"),
    ({"thrust_max": 12.0, "segment_times": [1, 1, 1]}, -1, "need the time allocation"),
])
def test_bad_limits_are_refused_with_a_status(kwargs, status, words):
    with pytest.raises(flatrate.FlatrateError) as e:
        flatrate.Trajectory.plan(WAYPOINTS, **kwargs)
    assert e.value.status == status
    assert words in e.value.message


def test_bad_margins_and_arguments():
    v = flatrate.Vehicle.firefly()
    with pytest.raises(flatrate.FlatrateError) as e:
        flatrate.Trajectory.plan(WAYPOINTS, vehicle=v, thrust_margin=0.95)
    assert e.value.status == -2 and "thrust range" in e.value.message
    with pytest.raises(flatrate.FlatrateError) as e:
        flatrate.Trajectory.plan(WAYPOINTS, vehicle=v, body_rate_margin=0.0)
    assert e.value.status == -1 and "body_rate" in e.value.message
    with pytest.raises(ValueError):
        flatrate.Trajectory.plan(WAYPOINTS, thrust_max=float("nan"))
    with pytest.raises(TypeError):
        flatrate.Trajectory.plan(WAYPOINTS, vehicle="firefly")
