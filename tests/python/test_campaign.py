"""flatrate.campaign (issue 13 part 4): the Clopper-Pearson interval against closed forms and
textbook values, the draw (deterministic per flight, inside the envelope), the position floor
through the C ABI, and a serial run against a Dask LocalCluster run of the same flights."""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "python"))

import flatrate  # noqa: E402
from flatrate import campaign, sim  # noqa: E402


needs_sim = pytest.mark.skipif(not sim.available(), reason="built without the plant (libflatrate_sim)")


def test_clopper_pearson_zero_and_all_successes_have_closed_forms():
    # x = 0: upper = 1 - (alpha/2)^(1/n); x = n: lower = (alpha/2)^(1/n).
    lo, hi = campaign.clopper_pearson(0, 3000)
    assert lo == 0.0
    assert hi == pytest.approx(1 - 0.025 ** (1 / 3000), rel=1e-9)
    assert hi < 0.00123  # 3000 flights without a crash: <= 0.123 % at 95 %
    lo, hi = campaign.clopper_pearson(50, 50)
    assert hi == 1.0
    assert lo == pytest.approx(0.025 ** (1 / 50), rel=1e-9)


def test_clopper_pearson_matches_textbook_values_and_is_symmetric():
    lo, hi = campaign.clopper_pearson(5, 100)  # the beta-quantile values, 0.016431 and 0.112835
    assert lo == pytest.approx(0.016431, abs=2e-6)
    assert hi == pytest.approx(0.112835, abs=2e-6)
    lo2, hi2 = campaign.clopper_pearson(95, 100)
    assert lo2 == pytest.approx(1 - hi, abs=1e-12)
    assert hi2 == pytest.approx(1 - lo, abs=1e-12)
    with pytest.raises(ValueError):
        campaign.clopper_pearson(3, 2)


def test_draw_is_deterministic_per_flight_and_inside_the_envelope():
    spec = campaign.CampaignSpec(seed=7)
    assert campaign.draw(spec, 11) == campaign.draw(spec, 11)
    assert campaign.draw(spec, 11) != campaign.draw(spec, 12)
    assert campaign.draw(spec, 11).waypoints != campaign.draw(spec, 11, attempt=1).waypoints
    assert campaign.draw(spec, 11).vehicle == campaign.draw(spec, 11, attempt=1).vehicle
    seen = set()
    for i in range(400):
        f = campaign.draw(spec, i)
        seen.add((f.vehicle, f.controller, f.event))
        w = np.array(f.waypoints)
        assert 3 <= len(w) <= 5
        assert np.all(w >= np.array(spec.box_lo) - 1e-9) and np.all(w <= np.array(spec.box_hi) + 1e-9)
        assert np.all(np.linalg.norm(np.diff(w, axis=0), axis=1) >= 0.5)
        assert 0 <= f.wind <= spec.wind_max and 0 <= f.latency <= spec.latency_max
        if f.event == "rotor-loss":
            assert f.vehicle in campaign.HEXACOPTERS and 0 <= f.fault_rotor < 6 and 0 <= f.fault_fraction < 1
    # every vehicle, controller and event class occurs
    assert {v for v, _, _ in seen} == set(campaign.VEHICLES)
    assert {c for _, c, _ in seen} == set(campaign.CONTROLLERS)
    assert {e for _, _, e in seen} == {"none", "dropout", "rotor-loss"}


def test_wind_band_vehicles_and_controllers_can_be_narrowed():
    spec = campaign.CampaignSpec(seed=3, wind_min=20.0, wind_max=25.0, vehicles=("firefly",),
                                 controllers=("inversion", "se3"))
    winds = [campaign.draw(spec, i).wind for i in range(200)]
    assert min(winds) >= 20.0 and max(winds) <= 25.0 and max(winds) - min(winds) > 4.0
    assert {campaign.draw(spec, i).vehicle for i in range(50)} == {"firefly"}
    assert {campaign.draw(spec, i).controller for i in range(50)} == {"inversion", "se3"}
    # wind_min = 0 draws what the default spec draws (the same stream)
    assert campaign.draw(campaign.CampaignSpec(seed=3, wind_min=0.0), 5) == campaign.draw(campaign.CampaignSpec(seed=3), 5)
    assert campaign.wind_band(22.0) == "20-25" and campaign.wind_band(12.0) == "10-15"
    assert campaign.wind_band(15.0) == "10-15" and campaign.wind_band(31.0) == ">30"


def test_the_replay_command_draws_the_same_flight():
    spec = campaign.CampaignSpec(seed=3, wind_min=20.0, wind_max=24.0, vehicles=("firefly",),
                                 controllers=("inversion", "se3"), floor=0.25)
    cmd = campaign.replay_command(spec, 17).split()
    assert cmd[:2] == ["flatrate-campaign", "replay"]
    args = cmd[2:]
    parsed = {}
    p = __import__("argparse").ArgumentParser()
    for opt in ("--seed", "--index", "--wind-min", "--wind-max", "--model-error", "--floor", "--duration"):
        p.add_argument(opt, type=float)
    p.add_argument("--vehicles")
    p.add_argument("--controllers")
    parsed = p.parse_args(args)
    assert parsed.seed == 3 and parsed.index == 17 and parsed.wind_min == 20 and parsed.wind_max == 24
    assert parsed.floor == 0.25 and parsed.vehicles == "firefly" and parsed.controllers == "inversion,se3"
    assert campaign.replay_command(campaign.CampaignSpec(seed=3), 2) == "flatrate-campaign replay --seed 3 --index 2"


@pytest.mark.parametrize("args, message", [
    (["--vehicles", "firefly,blimp"], "unknown vehicle blimp"),
    (["--controllers", "pid"], "unknown controller pid"),
    (["--wind-min", "10", "--wind-max", "5"], "need 0 <= --wind-min <= --wind-max"),
])
def test_bad_campaign_options_are_refused_with_the_reason(args, message, capsys):
    assert campaign.main(["run", "-n", "1", *args]) == 2
    assert message in capsys.readouterr().err


def test_plan_floor_through_the_c_abi():
    w = np.array([[0, 0, 2.5], [0.6, 0, 0.5], [4, 0, 0.5]])
    free = flatrate.Trajectory.plan(w, vmax=2, amax=2.5)
    zmin = free.info["position_min"][2]
    rows = free.sample_times(np.linspace(0, free.total_time, 20001))
    sampled = rows[:, 3].min()  # column z
    assert zmin <= sampled + 1e-12 and zmin >= sampled - 1e-6
    assert zmin < 0.49
    with pytest.raises(flatrate.FlatrateError, match="below the floor 0.5 m"):
        flatrate.Trajectory.plan(w, vmax=2, amax=2.5, floor=0.5)
    ok = flatrate.Trajectory.plan(w, vmax=2, amax=2.5, floor=zmin - 1e-6)
    assert ok.info["position_min"][2] == pytest.approx(zmin, abs=1e-12)
    with pytest.raises(flatrate.FlatrateError, match="outside the position box"):
        flatrate.Trajectory.plan(w, vmax=2, amax=2.5, box=((-1, -1, 0), (1, 1, 3)))


@needs_sim
def test_serial_and_dask_runs_are_identical():
    import dask.distributed  # noqa: F401  (python/requirements.txt; a missing module is a failure)
    spec = campaign.CampaignSpec(seed=3, noise=False, duration=0.2, settle_time=0.5)
    serial = campaign.run(spec, 2, first=5)
    parallel = campaign.run(spec, 2, first=5, workers=2, batch=1)
    assert [r["index"] for r in serial] == [5, 6]
    assert all(r["status"] == "ok" for r in serial), serial
    for a, b in zip(serial, parallel):
        assert a == b or all((a[k] == b[k]) or (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k]))
                             for k in a), (a, b)
    assert serial[0]["rms_position_error"] > 0
