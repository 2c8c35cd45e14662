"""The command-line programs (issue 24 part 3): one option table (examples/cli.hpp) behind
flatrate-fly, -sim, -autopilot, -plan, -vehicle and -identify: --help gives each option's
meaning, range, unit and default; --version; an unknown option is named as unknown, also one
that another program takes but this one would ignore; the same ranges as the flight runner and
Python; --settle on flatrate-fly and --model-error on flatrate-sim; a failed write to stdout
exits non-zero with a message."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("FLATRATE_BUILD_DIR", REPO / "build"))
URDF = str(REPO / "examples" / "models" / "firefly.urdf")
SQUARE = str(REPO / "tests" / "trajectory" / "data" / "square.csv")
PROGRAMS = ("fly", "sim", "autopilot", "plan", "vehicle", "identify")


def exe(name):
    p = BUILD / "examples" / f"flatrate-{name}"
    if not p.exists():
        pytest.skip(f"flatrate-{name} not built")
    return str(p)


def run(name, *args, stdout=subprocess.PIPE, timeout=120):
    return subprocess.run([exe(name), *args], stdout=stdout, stderr=subprocess.PIPE, text=True, timeout=timeout)


@pytest.mark.parametrize("name", PROGRAMS)
def test_version_and_unknown_option(name):
    r = run(name, "--version")
    assert r.returncode == 0 and r.stdout == f"flatrate-{name} 0.1.0\n"
    r = run(name, "--bogus")  # without a value: named as unknown, not "needs a value"
    assert r.returncode == 2 and r.stderr == f"flatrate-{name}: unknown option --bogus (--help lists the options)\n"


@pytest.mark.parametrize("name, line", [
    ("fly", "  --duration S                 the measured part, in [0.01, 3600] s (default: the scenario's)"),
    ("fly", "  --settle S                   hover before the measured part (the EKF converges), in [0, 60] s "
            "(default: 5 with noise, 1 without)"),
    ("sim", "  --wind SPEED                 steady wind along +x with Dryden gusts, in [0, 30] m/s (default: the "
            "scenario's)"),
    ("sim", "  --hold S                     realtime: idle the rotors after this long without a command, in "
            "(0, 3600] s (default: 0.1)"),
    ("autopilot", "  --controller inversion|se3|cascade|indi the outer loop (default: inversion)"),
    ("plan", "  --vmax V                     speed limit (time allocation, eq 26-27), in (0, inf] m/s (default: none)"),
    ("identify", "  --initial-scale S            start the estimators from S times the URDF's k, in [0.5, 2] "
                 "(default: 1)"),
    ("vehicle", "  --fail i,j,...               rotors (numbered from 1) removed; the hover allocation is repeated "
                "without them (default: none)"),
])
def test_help_lists_meaning_range_unit_and_default(name, line):
    r = run(name, "--help")
    assert r.returncode == 0 and r.stdout.startswith(f"usage: flatrate-{name}")
    assert line in r.stdout.splitlines()
    assert "  --version" in r.stdout


@pytest.mark.parametrize("name, args", [
    ("sim", ["--controller", "se3"]),      # the plant has no controller
    ("sim", ["--gain", "yaw_p=1"]),
    ("autopilot", ["--wind", "3"]),        # the autopilot has no wind
    ("autopilot", ["--model-error", "mass=0.1"]),
])
def test_an_option_the_program_does_not_use_is_refused(name, args):
    r = run(name, "--urdf", URDF, *args)
    assert r.returncode == 2 and r.stderr == f"flatrate-{name}: unknown option {args[0]} (--help lists the options)\n"


@pytest.mark.parametrize("name", ["fly", "autopilot"])
def test_drag_compensation_takes_three_numbers_or_identifys_file(name, tmp_path):
    """--drag-compensation (issue 26 part 2): "d_x,d_y,d_z" or flatrate-identify's JSON; a bad
    value, an axis without a number, a missing file are refused (exit 2) with the reason."""
    bad = [("0.2,x,0", "is not three numbers"), ("0.2,-1,0", "0.2,-1,0: rotor drag d must be finite and in [0, 100]"),
           (str(tmp_path / "none.json"), "cannot read drag file")]
    f = tmp_path / "d.json"
    f.write_text('{"drag": {"d": [0.17, null, 0.0], "status": "ok"}}')
    bad.append((str(f), "no number for d_y"))
    for value, message in bad:
        r = run(name, "--urdf", URDF, "--drag-compensation", value, "--duration", "0.005")
        assert r.returncode == 2 and message in r.stderr, (value, r.stderr)
    r = run(name, "--help")
    assert any(line.startswith("  --drag-compensation DX,DY,DZ|FILE.json") for line in r.stdout.splitlines())


@pytest.mark.parametrize("name", ["fly", "sim", "autopilot"])
def test_the_duration_range_is_the_runners_everywhere(name):
    r = run(name, "--urdf", URDF, "--duration", "0.005")
    assert r.returncode == 2
    assert r.stderr == f"flatrate-{name}: --duration must be in [0.01, 3600] s, got 0.005\n"
    r = run(name, "--urdf", URDF, "--settle", "61")
    assert r.returncode == 2 and "--settle must be in [0, 60] s, got 61" in r.stderr


@pytest.mark.parametrize("value", ["2,5", "0x10", "nan", "inf", "1e999", ""])
def test_numbers_are_read_whole_finite_and_in_the_c_locale(value):
    r = run("fly", "--urdf", URDF, "--wind", value)
    assert r.returncode == 2 and f"--wind: not a finite number: '{value}'" in r.stderr


def test_fly_takes_settle_and_sim_takes_model_error():
    r = run("fly", "--urdf", URDF, "--scenario", "hover", "--noise", "none", "--settle", "0.2", "--duration", "0.1")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["duration"] == pytest.approx(0.1)
    r = run("sim", "--urdf", URDF, "--model-error", "kn=-0.6")
    assert r.returncode == 2 and r.stderr == "flatrate-sim: model error: kn = -0.6 is outside [-0.5, 0.5]\n"


def test_values_inline_and_missing():
    r = run("plan", SQUARE, "--vmax=2")
    assert r.returncode == 0 and json.loads(r.stdout)["total_time"] > 0
    r = run("plan", SQUARE, "--vmax")
    assert r.returncode == 2 and r.stderr == "flatrate-plan: option --vmax needs a value (V)\n"
    r = run("plan", SQUARE, "--per-axis=1")
    assert r.returncode == 2 and "option --per-axis takes no value" in r.stderr


@pytest.mark.parametrize("name, args", [
    ("fly", ["--urdf", URDF, "--scenario", "hover", "--noise", "none", "--settle", "0", "--duration", "0.05"]),
    ("vehicle", [URDF]),
    ("plan", [SQUARE, "--vmax", "2"]),
    ("sim", ["--urdf", URDF, "--scenario", "hover", "--settle", "0", "--duration", "0.05", "--realtime",
             "--url", "memq://"]),
    ("fly", ["--help"]),
])
def test_stdout_on_a_full_device_exits_non_zero_with_a_message(name, args):
    with open("/dev/full", "w") as full:
        r = run(name, *args, stdout=full)
    assert r.returncode != 0, r.stderr
    assert f"flatrate-{name}: " in r.stderr and "No space left on device" in r.stderr, r.stderr


def test_identify_json_to_a_full_device(tmp_path):
    log = tmp_path / "id.csv"
    r = run("fly", "--urdf", URDF, "--scenario", "identify", "--noise", "none", "--settle", "0.5", "--duration",
            "2", "--sensor-log", str(log))
    assert r.returncode == 0, r.stderr
    with open("/dev/full", "w") as full:
        r = run("identify", str(log), "--urdf", URDF, "--no-batch", stdout=full)
    assert r.returncode == 1 and "flatrate-identify: cannot write to standard output: No space left on device" \
        in r.stderr, r.stderr


def test_the_console_script_maps_a_model_name_to_the_bundled_urdf():
    sys.path.insert(0, str(REPO / "python"))
    from flatrate import _cli, model
    assert _cli._arguments(["--urdf", "firefly", "--scenario", "hover"]) == ["--urdf", model("firefly"), "--scenario",
                                                                              "hover"]
    assert _cli._arguments(["--urdf", "my.urdf"]) == ["--urdf", "my.urdf"]
    with pytest.raises(ValueError, match="valid: fly, sim, autopilot, plan, vehicle, identify"):
        _cli.program("flyy")
