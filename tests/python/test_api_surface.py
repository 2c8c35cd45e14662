"""The Python API's surface (issue 24 part 2): __all__, docstrings, reprs, errors that name
the valid values, integers and strings checked before ctypes could cut them, the World's
options validated, and where the package finds its libraries and models."""
import inspect
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "python"))

import flatrate  # noqa: E402
from flatrate import sim  # noqa: E402

needs_sim = pytest.mark.skipif(not sim.available(), reason="built without the plant (libflatrate_sim)")
WAYPOINTS = [[0, 0, 1], [1, 0, 1], [1, 1, 2]]


# --- __all__, docstrings, reprs -------------------------------------------------------------------
def test_all_names_every_public_class_and_function_of_the_package():
    assert {"Autopilot", "AutopilotOutput", "sim", "campaign", "model", "library_paths"} <= set(flatrate.__all__)
    for name in flatrate.__all__:
        assert hasattr(flatrate, name), name
    public = {n for n, v in vars(flatrate).items() if not n.startswith("_")
              and (inspect.isclass(v) or inspect.isfunction(v)) and getattr(v, "__module__", "").startswith("flatrate")}
    assert public - set(flatrate.__all__) == set()


def _public_members(cls):
    for name, v in vars(cls).items():
        if name.startswith("_") and name != "__init__":
            continue
        if inspect.isfunction(v) or isinstance(v, (property, classmethod, staticmethod)):
            yield name, v


@pytest.mark.parametrize("cls", [flatrate.Trajectory, flatrate.Vehicle, flatrate.Controller, flatrate.Autopilot,
                                 sim.World])
def test_classes_and_their_public_methods_have_docstrings(cls):
    assert cls.__doc__ and len(cls.__doc__) > 20
    missing = []
    for name, v in _public_members(cls):
        f = v.__func__ if isinstance(v, (classmethod, staticmethod)) else v
        if not (f.__doc__ or "").strip():
            missing.append(name)
    assert missing == [], f"{cls.__name__}: no docstring on {missing}"


def test_the_module_docstring_names_the_whole_package_and_not_a_build_tree():
    doc = flatrate.__doc__
    for word in ("Autopilot", "sim.fly", "campaign", "FLATRATE_BUILD_DIR", "library_paths"):
        assert word in doc
    assert "next to this package" not in doc


def test_reprs_show_the_content():
    t = flatrate.Trajectory.plan(WAYPOINTS, vmax=2.0, amax=2.5)
    r = repr(t)
    assert "2 segments" in r and "order 11" in r and f"{t.total_time:.4f} s" in r and "minimum snap" in r
    v = flatrate.Vehicle.firefly()
    assert repr(v) == f"<flatrate.Vehicle: 6 rotors, mass {v.mass:.4g} kg, arm length {v.arm_length:.4g} m>"
    assert "se3 outer loop, 6 rotors" in repr(flatrate.Controller(v, controller="se3"))
    v.close()
    assert repr(v) == "<flatrate.Vehicle (closed)>"


@needs_sim
def test_world_repr():
    w = sim.World(noise=False)
    assert repr(w) == "<flatrate.World: firefly.urdf, 6 rotors, t = 0.000 s>"


# --- errors that name the valid values ------------------------------------------------------------
def test_a_misspelled_cost_names_the_valid_costs():
    with pytest.raises(ValueError, match=r"unknown cost 'snapp' \(valid: velocity, acceleration, jerk, snap\)"):
        flatrate.Trajectory.plan(WAYPOINTS, cost="snapp", vmax=2.0, amax=2.5)
    with pytest.raises(ValueError, match=r"cost must be in 1\.\.4"):
        flatrate.Trajectory.plan(WAYPOINTS, cost=7, vmax=2.0, amax=2.5)


def test_unknown_controller_gain_and_model_name_the_valid_ones():
    v = flatrate.Vehicle.firefly()
    with pytest.raises(ValueError, match="valid: inversion, se3, cascade, indi"):
        flatrate.Controller(v, controller="pid")
    with pytest.raises(TypeError, match="valid: jerk_omega"):
        flatrate.Controller(v, gains={"jerk_omegaa": 1.0})
    with pytest.raises(ValueError, match="valid: firefly, hexacopter_tilted, quadrotor_x, quadrotor_plus"):
        flatrate.model("blimp")


# --- integers: range-checked before ctypes --------------------------------------------------------
def test_integers_that_ctypes_would_cut_are_refused():
    with pytest.raises(ValueError, match=r"order must be in -2147483648\.\.2147483647, got 4294967303"):
        flatrate.Trajectory.plan(WAYPOINTS, order=2**32 + 7, vmax=2.0, amax=2.5)
    with pytest.raises(TypeError, match="order must be an integer, got float 9.7"):
        flatrate.Trajectory.plan(WAYPOINTS, order=9.7, vmax=2.0, amax=2.5)
    t = flatrate.Trajectory.plan(WAYPOINTS, order=np.int64(9), vmax=2.0, amax=2.5)  # numpy ints are integers
    assert t.order == 9
    with pytest.raises(ValueError, match="segment must be in"):
        t.coefficients(2**32, 0)
    with pytest.raises(ValueError, match="count must be in 0"):
        t.sample_uniform(0.1, count=-1)
    with pytest.raises(TypeError, match="failure_mask must be an integer, got a bool"):
        flatrate.Vehicle.firefly().allocate([0, 0, 0, 9.81], failure_mask=True)


@needs_sim
def test_sim_integers_are_range_checked():
    with pytest.raises(ValueError, match=r"rotor_stops rotor must be in 0\.\.2147483647 \(0-based\), got 4294967297"):
        sim.World(rotor_stops=[(2**32 + 1, 1.0)])
    with pytest.raises(ValueError, match=r"log_decimation must be in 1\.\.1000000, got 4294967306"):
        sim.fly("hover", log_decimation=2**32 + 10)
    with pytest.raises(ValueError, match="seed must be in 0..18446744073709551615"):
        sim.fly("hover", seed=-1)


# --- strings with NUL ------------------------------------------------------------------------------
def test_strings_holding_nul_are_refused():
    with pytest.raises(ValueError, match="path holds a NUL character"):
        flatrate.Vehicle.from_urdf(flatrate.model("firefly") + "\0.bak")


@needs_sim
@pytest.mark.parametrize("kwargs, what", [
    ({"scenario": "hover\0garbage"}, "scenario"),
    ({"model_error": "mass=0.1\0x"}, "model_error"),
    ({"urdf": flatrate.model("firefly") + "\0.bak"}, "urdf"),
])
def test_fly_refuses_nul_in_strings(kwargs, what):
    with pytest.raises(ValueError, match=f"{what} holds a NUL character"):
        sim.fly(**kwargs)


@needs_sim
def test_world_refuses_nul_in_the_model_error():
    with pytest.raises(ValueError, match="model_error holds a NUL character"):
        sim.World(model_error="mass=0.1\0x")


# --- the World's options ---------------------------------------------------------------------------
@needs_sim
@pytest.mark.parametrize("kwargs, message", [
    ({"wind_step": (math.nan, [1, 0, 0])}, "wind_step time must be a finite number, got nan"),
    ({"wind_step": (-1.0, [1, 0, 0])}, "wind_step time must be >= 0"),
    ({"dropout": (math.nan, 1.0)}, "dropout time must be a finite number"),
    ({"dropout": (1.0, 0.0)}, "dropout length must be > 0"),
    ({"rotor_stops": [(0, math.nan)]}, "rotor_stops time must be a finite number"),
    ({"altitude": -5.0}, "altitude must be > 0"),
    ({"gust_airspeed": 0.0}, "gust_airspeed must be > 0"),
    ({"wind_speed": math.inf}, "wind_speed must be a finite number"),
    ({"bogus": 1}, "unknown world option 'bogus' (valid: noise"),
])
def test_bad_world_options_are_refused(kwargs, message):
    with pytest.raises((ValueError, TypeError)) as e:
        sim.World(**kwargs)
    assert message in str(e.value)


@needs_sim
def test_a_reset_at_or_below_the_ground_is_refused():
    w = sim.World(noise=False)
    for z in (-5.0, 0.0):
        with pytest.raises(ValueError, match="is not above the ground"):
            w.reset_hover([0, 0, z])
    w.reset_hover([0, 0, 1.0])
    assert w.truth().p_W[2] == pytest.approx(1.0)
    free = sim.World(noise=False, ground=False)
    free.reset_hover([0, 0, -5.0])  # no ground: any height
    assert free.truth().p_W[2] == pytest.approx(-5.0)


@needs_sim
def test_fly_refuses_out_of_range_times_instead_of_flying_the_default():
    with pytest.raises(ValueError, match=r"duration must be in \[0.01, 3600\], got -1.0 \(None: the scenario's default\)"):
        sim.fly("hover", duration=-1)
    with pytest.raises(ValueError, match="wind_speed must be in"):
        sim.fly("hover", wind_speed=100)
    with pytest.raises(ValueError, match="floor must be a number, got nan"):
        sim.fly("hover", floor=math.nan)
    with pytest.raises(ValueError, match="floor must be a height"):
        sim.fly("hover", floor=math.inf)
    with pytest.raises(ValueError, match=r"floor_margin must be in \[0, 10\] m, got -1.0"):
        sim.fly("hover", floor_margin=-1)
    with pytest.raises(ValueError, match=r"vibration must be in \[0, 100\] m/s\^2 RMS per axis, got -1.0"):
        sim.fly("hover", vibration=-1)


@needs_sim
def test_fly_with_rotor_vibration_adapts_the_ekf_and_keeps_the_poses():
    """Issue 27 part 4: 6 m/s^2 RMS of rotor vibration on the IMU; the EKF raises its noise model
    (noise_adaptations), gates at most 5 % of the poses and never goes to a degraded mode."""
    m = sim.fly("hover", vibration=6.0, duration=2.0)
    assert m["vibration"] == 6.0 and m["noise_adaptations"] >= 1 and m["degraded_time"] == 0.0
    assert m["poses_gated"] <= 0.05 * (m["poses_gated"] + m["poses_fused"])
    assert not m["crashed"] and m["rms_estimation_error"] < 0.03


@needs_sim
def test_fly_keeps_the_reference_a_margin_above_the_floor():
    """Issue 27 part 2: the diagonal at 1 m is refused above a floor at 0.8 m with the default
    0.3 m margin (the message names both), and flown with the margin 0 or a floor at 0.6 m."""
    with pytest.raises(flatrate.FlatrateError) as e:
        sim.fly("diagonal", floor=0.8, duration=0.5, settle_time=0.2)
    assert e.value.status == flatrate.INFEASIBLE
    assert "the floor 0.8 m plus the margin 0.3 m" in str(e.value)
    assert not sim.fly("diagonal", floor=0.8, floor_margin=0.0, duration=0.5, settle_time=0.2)["crashed"]
    assert not sim.fly("diagonal", floor=0.6, duration=0.5, settle_time=0.2)["crashed"]


# --- where the package finds its parts ----------------------------------------------------------------
def _fake_install(tmp_path):
    """python/flatrate copied to a folder outside the checkout with the built libraries and the
    models where the wheel puts them (lib/, models/): an installed package in all but name."""
    build = Path(os.environ.get("FLATRATE_BUILD_DIR", REPO / "build"))
    pkg = tmp_path / "site" / "flatrate"
    shutil.copytree(REPO / "python" / "flatrate", pkg, ignore=shutil.ignore_patterns("__pycache__"))
    (pkg / "lib").mkdir()
    shutil.copy(build / "src" / "libflatrate_c.so", pkg / "lib" / "libflatrate_c.so.0")
    if (build / "plant" / "libflatrate_sim.so").exists():
        shutil.copy(build / "plant" / "libflatrate_sim.so", pkg / "lib" / "libflatrate_sim.so.0")
    shutil.copytree(REPO / "examples" / "models", pkg / "models")
    return pkg


def _run_outside(tmp_path, code, **env_extra):
    env = {k: v for k, v in os.environ.items() if not k.startswith("FLATRATE_") and k != "PYTHONPATH"}
    env.update(PYTHONPATH=str(tmp_path / "site"), **env_extra)
    return subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True)


def test_an_installed_package_finds_its_own_libraries_and_models_without_a_variable(tmp_path):
    pkg = _fake_install(tmp_path)
    r = _run_outside(tmp_path, "import flatrate; p = flatrate.library_paths(); print(p['c']); print(p['sim']); "
                               "print(flatrate.model()); print(flatrate.Vehicle.firefly().num_rotors)")
    assert r.returncode == 0, r.stderr
    c, s, m, n = r.stdout.split("\n")[:4]
    assert c == str(pkg / "lib" / "libflatrate_c.so.0")
    assert m == str(pkg / "models" / "firefly.urdf") and n == "6"
    if (pkg / "lib" / "libflatrate_sim.so.0").exists():
        assert s == str(pkg / "lib" / "libflatrate_sim.so.0")


def test_the_variables_still_override_and_a_missing_library_names_every_place(tmp_path):
    _fake_install(tmp_path)
    r = _run_outside(tmp_path, "import flatrate; print(flatrate.library_paths()['c'])",
                     FLATRATE_C_LIB="/nonexistent/libflatrate_c.so")
    assert r.stdout.strip() == "/nonexistent/libflatrate_c.so"
    shutil.rmtree(tmp_path / "site" / "flatrate" / "lib")
    r = _run_outside(tmp_path, "import flatrate; flatrate.library()")
    assert r.returncode != 0
    last = r.stderr.strip().splitlines()[-1]
    assert "libflatrate_c not found" in last and "$FLATRATE_C_LIB" in last and "pip install ." in last
    assert "FLATRATE_BUILD_DIR" in last
