"""flatrate-campaign as a user runs it (issue 24 part 4): every option checked up front (exit 2,
one line, no traceback), progress, batches that adapt to n and the workers, the report's
table (controller x vehicle x wind band, bands by number, NaN errors for crashes before the
measured part), shared figure axes, and non-zero exits for errored flights and failed writes."""
import io
import math
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "python"))

from flatrate import FlatrateError, campaign, sim  # noqa: E402

needs_sim = pytest.mark.skipif(not sim.available(), reason="built without the plant (libflatrate_sim)")


@pytest.mark.parametrize("args, message", [
    (["run", "--duration", "-1"], "--duration must be in [0.01, 3600] s, got -1"),
    (["run", "--duration", "nan"], "argument --duration: not a finite number: 'nan'"),
    (["run", "--wind-max", "100"], "need 0 <= --wind-min <= --wind-max <= 30 m/s"),
    (["run", "--wind-max", "inf"], "argument --wind-max: not a finite number: 'inf'"),
    (["run", "--model-error", "nan"], "argument --model-error: not a finite number"),
    (["run", "--model-error", "0.9"], "--model-error must be in [0, 0.5]"),
    (["run", "--floor", "nan"], "argument --floor: not a finite number"),
    (["run", "--floor", "1.5"], "--floor must be below the waypoint box's bottom (1 m) by more than the floor margin"),
    (["run", "--floor", "0.8"], "--floor must be below the waypoint box's bottom (1 m) by more than the floor margin"),
    (["run", "--seed", "-1"], "--seed must be in 0.."),
    (["run", "--seed", str(2**64 - 1)], "--seed must be in 0.."),
    (["run", "--first", "-3"], "--first must be >= 0, got -3"),
    (["run", "-n", "0"], "-n must be >= 1, got 0"),
    (["run", "--workers", "-1"], "--workers must be >= 1 (1: serial), got -1"),
    (["run", "--workers", "0"], "--workers must be >= 1 (1: serial), got 0"),
    (["run", "--scheduler", "garbage"], "--scheduler must be an address such as tcp://host:8786"),
    (["run", "--bogus"], "unrecognized arguments: --bogus"),
    (["replay", "--index", "-1"], "--index must be >= 0, got -1"),
    (["report", "/nonexistent/c.csv"], "cannot read /nonexistent/c.csv: No such file or directory"),
])
def test_bad_options_exit_2_with_one_line(args, message, capsys, tmp_path):
    if args[0] == "run":  # one flight at most, should an option slip through
        args = ["run", "-n", "1", "--out", str(tmp_path / "c.csv"), *args[1:]]
    assert campaign.main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("flatrate-campaign: ") and len(err.strip().splitlines()) == 1, err
    assert message in err


def test_short_or_foreign_csvs_to_report_exit_2_naming_the_file(tmp_path, capsys):
    short = tmp_path / "short.csv"
    short.write_text(",".join(campaign.ROW_KEYS) + "\n1,2,firefly\n")
    assert campaign.main(["report", str(short)]) == 2
    assert f"{short}:2: a short or damaged row" in capsys.readouterr().err
    other = tmp_path / "other.csv"
    other.write_text("a,b\n1,2\n")
    assert campaign.main(["report", str(other)]) == 2
    assert "is not a campaign CSV: no column" in capsys.readouterr().err


def test_a_dead_scheduler_is_one_line_not_a_traceback(capsys):
    pytest.importorskip("dask.distributed")
    assert campaign.main(["run", "-n", "1", "--scheduler", "tcp://127.0.0.1:9", "--out", "/dev/null"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("flatrate-campaign: no Dask scheduler at 'tcp://127.0.0.1:9'"), err


def test_the_batch_size_adapts_to_the_flights_and_the_workers():
    assert campaign.batch_size(20, 2) == 3       # 7 tasks: both workers busy to the end
    assert campaign.batch_size(200, 2) == 25
    assert campaign.batch_size(3, 8) == 1
    assert campaign.batch_size(100_000, 2) == 32  # capped: progress stays fine-grained


def test_progress_is_a_count_when_not_on_a_terminal():
    out = io.StringIO()
    p = campaign.Progress(20, stream=out)
    for _ in range(20):
        p.update()
    p.close()
    lines = out.getvalue().splitlines()
    assert lines[0] == "flatrate-campaign: 1/20 flights" and lines[-1] == "flatrate-campaign: 20/20 flights"
    assert len(lines) == 11  # 1, 3, 5, ..., 19 and the last
    quiet = io.StringIO()
    q = campaign.Progress(5, stream=quiet, quiet=True)
    q.update(5)
    assert quiet.getvalue() == ""


def _row(i, controller, vehicle, wind, rms, crashed=0, status="ok"):
    return {"index": i, "seed": i, "vehicle": vehicle, "controller": controller, "scenario": "diagonal",
            "wind": wind, "latency": 0.0, "model_error": 0.0, "num_waypoints": 3, "redraws": 0, "status": status,
            "crashed": crashed, "crash_reason": "", "rms_position_error": rms, "max_position_error": rms,
            "rms_attitude_error": 0.0, "max_rotor_saturation": 0.0, "max_tilt": 0.0, "altitude_loss": 0.0,
            "replay": ""}


def test_the_report_groups_by_controller_vehicle_and_numeric_wind_band():
    rows = [_row(0, "se3", "firefly", 12.0, 0.03), _row(1, "se3", "firefly", 7.0, 0.02),
            _row(2, "se3", "firefly", 7.5, 0.04), _row(3, "se3", "firefly", 8.0, math.nan, crashed=1),
            _row(4, "inversion", "quadrotor_x", 2.0, 0.01), _row(5, "inversion", "firefly", 1.0, 0.0, status="error")]
    s = campaign.summarize(rows)
    keys = [(g["controller"], g["vehicle"], g["wind"]) for g in s["groups"]]
    # the refused flight is a row of its class too (refused 1, flown 0), never a success
    assert keys == [("inversion", "firefly", "0-5"), ("inversion", "quadrotor_x", "0-5"), ("se3", "firefly", "5-10"),
                    ("se3", "firefly", "10-15")]
    assert (s["groups"][0]["refused"], s["groups"][0]["flown"]) == (1, 0)
    g = s["groups"][2]
    assert (g["n"], g["crashes"]) == (3, 1)
    assert g["median"] == pytest.approx(0.03) and g["p95"] == pytest.approx(0.039) and g["max"] == 0.04
    assert s["errors"] == 1 and s["flown"] == 5 and s["crashes"] == 1
    text = campaign.report_text(s)
    assert "| se3 | firefly | 5-10 | 3 | 3 | 1 | 33.3 % [0.84, 90.57] | 0 | 0 | 0 | 3.00 | 3.90 | 4.00 |" in text
    assert campaign.wind_band(math.nan) == "n/a"


def test_the_figure_shares_its_axes(tmp_path):
    pytest.importorskip("matplotlib")
    rows = [_row(0, "se3", "firefly", 12.0, 0.03), _row(1, "cascade", "quadrotor_x", 2.0, 0.5),
            _row(2, "inversion", "firefly", 5.0, math.nan, crashed=1)]
    fig = campaign.figure(rows, tmp_path / "c.png")
    a = fig.axes
    assert a[0].get_xlim() == a[1].get_xlim() == a[2].get_xlim()
    assert a[0].get_ylim() == a[1].get_ylim() == a[2].get_ylim()
    assert (tmp_path / "c.png").stat().st_size > 1000


@needs_sim
def test_a_run_with_errored_flights_exits_1_and_says_how_many(tmp_path, monkeypatch, capsys):
    real = campaign._fly

    def fly(flight, spec, log=None, times=None):
        if flight.index == 1:
            raise FlatrateError(-1, "the test's refusal")
        return real(flight, spec, log, times)
    monkeypatch.setattr(campaign, "_fly", fly)
    code = campaign.main(["run", "-n", "2", "--duration", "0.2", "--quiet", "--out", str(tmp_path / "c.csv")])
    out = capsys.readouterr()
    assert code == 1
    assert "flights 2, flown 1, crashes 0, controlled descents 0, refused before take-off 1, failed in flight 0" in out.out
    assert "flatrate-campaign: 1 of 2 flights ended in an error (the first, flight 1: the test's refusal" in out.err
    assert [r["status"] for r in campaign.read_rows(tmp_path / "c.csv")] == ["ok", "error"]


@needs_sim
def test_a_crash_before_the_measured_part_has_no_error_not_zero():
    # 50 % heavier with 50 % weaker rotors: it cannot hover and hits the ground while settling,
    # before the measured part. No error is known: NaN (null in the JSON), not a perfect 0.
    m = sim.fly("hover", noise=False, model_error="mass=0.5,kn=-0.5", settle_time=5.0, duration=1.0)
    assert m["crashed"] is True and m["duration"] == 0 and m["crash_reason"] == "ground hit", m
    assert math.isnan(m["rms_position_error"]) and math.isnan(m["max_position_error"])
    assert all(math.isnan(x) for x in m["rms_position_error_xyz"])
    assert '"rms_position_error": null' in sim.fly("hover", noise=False, model_error="mass=0.5,kn=-0.5",
                                                   settle_time=5.0, duration=1.0, raw=True)


def _report_csv(tmp_path):
    p = tmp_path / "c.csv"
    campaign.write_rows([_row(0, "se3", "firefly", 3.0, 0.02), _row(1, "se3", "firefly", 4.0, 0.03)], p)
    return p


def test_report_to_a_full_device_exits_1_with_a_message(tmp_path):
    pytest.importorskip("matplotlib")
    p = _report_csv(tmp_path)
    r = subprocess.run([sys.executable, "-m", "flatrate.campaign", "report", str(p), "--figure", "/dev/full"],
                       capture_output=True, text=True, cwd=REPO / "python")
    assert r.returncode == 1 and "No space left on device" in r.stderr and "Traceback" not in r.stderr, r.stderr
    with open("/dev/full", "w") as full:
        r = subprocess.run([sys.executable, "-m", "flatrate.campaign", "report", str(p)], stdout=full,
                           stderr=subprocess.PIPE, text=True, cwd=REPO / "python")
    assert r.returncode == 1 and "No space left on device" in r.stderr and "Traceback" not in r.stderr, r.stderr


@needs_sim
def test_a_spec_built_in_python_beyond_the_plant_gives_error_rows_not_a_traceback():
    row = campaign.run_one(campaign.CampaignSpec(wind_min=40.0, wind_max=40.0), 0)
    assert row["status"] == "error" and "wind_speed must be in [0, 30]" in row["crash_reason"]
    assert math.isnan(row["rms_position_error"])


@needs_sim
def test_out_onto_a_full_device_exits_1_naming_the_file(capsys):
    assert campaign.main(["run", "-n", "1", "--duration", "0.2", "--quiet", "--out", "/dev/full"]) == 1
    assert capsys.readouterr().err.splitlines()[-1] == "flatrate-campaign: cannot write /dev/full: No space left on device"
