"""The campaign's envelope of issue 27 part 6: a rotor fault at any time and rotor through
flatrate.sim.fly (fault_rotor / fault_time: refused when it cannot happen, flown when it can),
the draws (wind 0-25 m/s, a random rotor at a random time on the hexacopters only, every
controller), the outcome classes and the report's tables per class with their intervals."""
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
QUIET = dict(noise=False, settle_time=0.5)


@needs_sim
@pytest.mark.parametrize("kwargs, error, message", [
    (dict(fault_rotor=6, fault_time=1.0), flatrate.FlatrateError, "fault rotor 6 is beyond the vehicle's 6 rotors"),
    (dict(fault_rotor=1, fault_time=3.0), flatrate.FlatrateError, r"fault time 3 s is outside the flight: it must "
                                                                  r"be in \[0, 3\) s"),
    (dict(fault_rotor=1, fault_time=math.nan), ValueError, "fault_time must be a finite number"),
    (dict(fault_rotor=1, fault_time=-0.5), ValueError, "fault_time must be >= 0"),
    (dict(fault_rotor=-1, fault_time=1.0), ValueError, r"fault_rotor must be in 0\.\."),
    (dict(fault_rotor=1), ValueError, "fault_rotor and fault_time go together"),
])
def test_a_fault_that_cannot_happen_is_refused_with_the_reason(kwargs, error, message):
    with pytest.raises(error, match=message):
        sim.fly("hover", urdf=flatrate.model("firefly"), duration=3.0, **QUIET, **kwargs)


@needs_sim
def test_a_quadrotor_has_four_rotors_to_lose():
    with pytest.raises(flatrate.FlatrateError, match="beyond the vehicle's 4 rotors"):
        sim.fly("hover", urdf=flatrate.model("quadrotor_x"), duration=3.0, fault_rotor=4, fault_time=1.0, **QUIET)


@needs_sim
def test_the_fault_happens_at_its_time_on_its_rotor():
    urdf = flatrate.model("hexacopter_tilted")
    plain = sim.fly("hover", urdf=urdf, duration=4.0, **QUIET)
    assert "event_time" not in plain and "fault_rotor" not in plain
    hit = sim.fly("hover", urdf=urdf, duration=4.0, fault_rotor=3, fault_time=1.5, **QUIET)
    assert hit["fault_rotor"] == 3 and hit["fault_time"] == 1.5 and hit["event_time"] == 1.5
    assert not hit["crashed"]
    # the vehicle drops when the rotor stops and the autopilot catches it: height lost after the
    # event, an error far above the intact hover's
    assert hit["altitude_loss"] > 0.005
    assert hit["max_position_error"] > 5 * plain["max_position_error"]
    # the same stop through the plant's own rotor-failure scenario (rotor 0 at 2 s) and through
    # the fault on the hover scenario give the same flight
    a = sim.fly("rotor-failure", urdf=urdf, duration=4.0, **QUIET)
    b = sim.fly("hover", urdf=urdf, duration=4.0, fault_rotor=0, fault_time=2.0, **QUIET)
    assert b["altitude_loss"] == pytest.approx(a["altitude_loss"], rel=1e-9, abs=1e-9)
    assert b["max_position_error"] == pytest.approx(a["max_position_error"], rel=1e-9, abs=1e-9)


def test_the_envelope_draws_every_class_and_a_rotor_loss_only_on_hexacopters():
    spec = campaign.CampaignSpec(seed=5)
    assert spec.wind_max == 25.0 and spec.controllers == ("inversion", "se3", "cascade", "indi")
    fs = [campaign.draw(spec, i) for i in range(600)]
    assert {f.vehicle for f in fs} == set(campaign.VEHICLES)
    assert {f.controller for f in fs} == set(campaign.CONTROLLERS)
    assert {f.event for f in fs} == set(campaign.EVENTS)
    winds = [f.wind for f in fs]
    assert min(winds) < 1.0 and max(winds) > 24.0 and max(winds) <= 25.0
    losses = [f for f in fs if f.event == "rotor-loss"]
    assert all(f.vehicle in campaign.HEXACOPTERS and f.scenario == "diagonal" for f in losses)
    assert {f.fault_rotor for f in losses} == set(range(6))
    fractions = np.array([f.fault_fraction for f in losses])
    assert fractions.min() < 0.05 and fractions.max() > 0.95
    assert all(f.fault_rotor == -1 for f in fs if f.event != "rotor-loss")
    hexa = [f for f in fs if f.vehicle in campaign.HEXACOPTERS]
    assert 0.25 < len(losses) / len(hexa) < 0.42


def test_the_rotor_counts_are_the_models():
    for v, n in campaign.NUM_ROTORS.items():
        assert flatrate.Vehicle.from_urdf(flatrate.model(v)).num_rotors == n


def test_the_fault_time_covers_the_path_and_the_hover_and_the_flight_goes_on_after_it():
    spec = campaign.CampaignSpec(seed=5)
    f = next(campaign.draw(spec, i) for i in range(100) if campaign.draw(spec, i).event == "rotor-loss")
    path = campaign.path_time(f, spec)
    measured, t = campaign.timing(f, spec)
    assert t == pytest.approx(f.fault_fraction * (path + spec.duration), abs=1e-6)
    assert measured == pytest.approx(max(path + spec.duration, t + spec.fault_watch))
    plain = next(campaign.draw(spec, i) for i in range(100) if campaign.draw(spec, i).event == "none")
    assert campaign.timing(plain, spec) == (pytest.approx(campaign.path_time(plain, spec) + 2.0), -1.0)


@needs_sim
def test_the_campaign_flies_the_whole_path():
    # sim.fly's duration is the whole measured part; the campaign passes the path and the hover
    spec = campaign.CampaignSpec(seed=5, noise=False, settle_time=0.5)
    i = next(i for i in range(100) if campaign.draw(spec, i).event == "none")
    f = campaign.draw(spec, i)
    m = campaign._fly(f, spec)
    assert m["duration"] == pytest.approx(campaign.path_time(f, spec) + 2.0, abs=1e-3)
    runner = sim.fly("diagonal", urdf=flatrate.model(f.vehicle), controller=f.controller, seed=f.seed, noise=False,
                     settle_time=0.5, wind_speed=f.wind, pose_latency=f.latency, floor=spec.floor,
                     waypoints=_waypoints(f))
    assert runner["duration"] == pytest.approx(m["duration"], abs=2e-3)  # the runner's own path and 2 s hover


def _waypoints(f):
    import tempfile
    p = Path(tempfile.mkdtemp()) / "w.csv"
    p.write_text("".join(f"{x:.6f}, {y:.6f}, {z:.6f}\n" for x, y, z in f.waypoints))
    return p


@needs_sim
def test_a_rotor_loss_flight_row_carries_its_fault():
    spec = campaign.CampaignSpec(seed=5, noise=False, settle_time=0.5)
    i = next(i for i in range(100) if campaign.draw(spec, i).event == "rotor-loss")
    row = campaign.run_one(spec, i)
    f = campaign.draw(spec, i, row["redraws"])
    assert row["event"] == "rotor-loss" and row["fault_rotor"] == f.fault_rotor
    assert 0 <= row["fault_time"] < row["duration"] and row["duration"] >= row["fault_time"] + spec.fault_watch
    assert row["outcome"] in ("ok", "crash") and row["final_mode"] in ("rotor-failure", "holding", "tracking")
    assert math.isfinite(row["altitude_loss"])


def _row(i, event, outcome, controller="se3", vehicle="firefly", wind=3.0):
    status = "error" if outcome in ("refused", "error") else "ok"
    return {"index": i, "seed": i, "vehicle": vehicle, "controller": controller, "scenario": "diagonal",
            "wind": wind, "latency": 0.0, "model_error": 0.0, "num_waypoints": 3, "redraws": 0, "status": status,
            "crashed": int(outcome == "crash"), "crash_reason": "", "rms_position_error": 0.02,
            "max_position_error": 0.05, "rms_attitude_error": 0.0, "max_rotor_saturation": 0.0, "max_tilt": 0.0,
            "altitude_loss": 0.0, "replay": "", "event": event, "fault_rotor": -1, "fault_time": -1.0,
            "duration": 5.0, "descent_time": 0.0, "final_mode": "degraded-descent" if outcome == "descent" else "holding",
            "outcome": outcome}


def test_descents_and_refusals_are_counted_apart_never_as_successes():
    rows = ([_row(i, "rotor-loss", "ok") for i in range(7)] + [_row(7, "rotor-loss", "crash"),
            _row(8, "rotor-loss", "descent"), _row(9, "rotor-loss", "refused")]
            + [_row(10 + i, "none", "ok") for i in range(5)])
    s = campaign.summarize(rows)
    assert (s["flights"], s["flown"], s["crashes"], s["descents"], s["refused"]) == (15, 14, 1, 1, 1)
    ev = {g["event"]: g for g in s["events"]}
    assert list(ev) == ["rotor-loss", "none"]
    g = ev["rotor-loss"]
    assert (g["n"], g["flown"], g["crashes"], g["descents"], g["refused"]) == (10, 9, 1, 1, 1)
    assert g["crash_rate"] == pytest.approx(1 / 9)
    assert g["crash_rate_95"] == pytest.approx(list(campaign.clopper_pearson(1, 9)))
    assert ev["none"]["crash_rate_95"][0] == 0.0
    assert ev["none"]["crash_rate_95"][1] == pytest.approx(1 - 0.025 ** (1 / 5))
    text = campaign.report_text(s)
    assert "controlled descents 1, refused before take-off 1" in text
    assert "| rotor-loss | 10 | 9 | 1 | 11.1 % [" in text
    assert campaign.outcome("ok", False, "degraded-descent") == "descent"
    assert campaign.outcome("ok", True, "degraded-descent") == "crash"
    assert campaign.outcome("error", False, "", internal=True) == "error"


def test_a_csv_of_an_earlier_campaign_still_reports(tmp_path):
    old = _row(0, "none", "ok")
    for k in campaign.ROW_KEYS_6:
        old.pop(k)
    old["scenario"] = "rotor-failure"
    path = tmp_path / "old.csv"
    import csv
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=campaign.ROW_KEYS)
        w.writeheader()
        w.writerow(old)
    rows = campaign.read_rows(path)
    assert rows[0]["event"] == "rotor-loss" and rows[0]["outcome"] == "ok"
    rows2 = [_row(0, "dropout", "descent")]
    campaign.write_rows(rows2, tmp_path / "new.csv")
    back = campaign.read_rows(tmp_path / "new.csv")
    assert back[0]["outcome"] == "descent" and back[0]["event"] == "dropout" and back[0]["fault_time"] == -1.0


def test_report_reads_the_parts_of_a_split_run_as_one(tmp_path, capsys):
    campaign.write_rows([_row(0, "none", "ok"), _row(1, "none", "crash")], tmp_path / "a.csv")
    campaign.write_rows([_row(2, "rotor-loss", "descent")], tmp_path / "b.csv")
    assert campaign.main(["report", str(tmp_path / "a.csv"), str(tmp_path / "b.csv")]) == 0
    out = capsys.readouterr().out
    assert out.startswith("flights 3, flown 3, crashes 1, controlled descents 1, refused before take-off 0")
