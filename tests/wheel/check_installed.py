"""Run by scripts/wheel-check inside a fresh virtual environment holding only the flatrate wheel
(and numpy), from an empty folder, with no environment variable pointing anywhere: everything
below must come from the installed package. Asserts values; prints one line per check."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

import flatrate
from flatrate import sim

venv = Path(sys.prefix).resolve()
pkg = Path(flatrate.__file__).resolve().parent
checkout = Path(sys.argv[1]).resolve()  # only to prove that nothing is read from there


def inside_venv(path) -> bool:
    return Path(path).resolve().is_relative_to(venv)


def say(what):
    print(f"wheel-check: ok: {what}", flush=True)


def campaign_with_dask():
    exe = str(Path(sys.executable).parent / "flatrate-campaign")
    res = subprocess.run([exe, "run", "-n", "4", "--workers", "2", "--out", "dask.csv"], capture_output=True,
                         text=True)
    assert res.returncode == 0, res.stdout + res.stderr
    a, b = flatrate.campaign.read_rows("serial.csv"), flatrate.campaign.read_rows("dask.csv")
    same = ("index", "seed", "vehicle", "controller", "scenario", "status", "crashed", "rms_position_error")
    assert [[r[k] for k in same] for r in a] == [[r[k] for k in same] for r in b], (a, b)
    say("flatrate-campaign run -n 4 --workers 2 (Dask) gives the serial run's flights")


if sys.argv[2] == "dask":  # the second pass, after `pip install flatrate[campaign]`
    campaign_with_dask()
    sys.exit(0)

# --- where things come from --------------------------------------------------------------------
assert inside_venv(pkg), pkg
for var in ("FLATRATE_C_LIB", "FLATRATE_SIM_LIB", "FLATRATE_BUILD_DIR", "FLATRATE_MODELS_DIR", "PYTHONPATH"):
    assert var not in os.environ, var
paths = flatrate.library_paths()
assert all(inside_venv(p) for p in paths.values()), paths
assert inside_venv(flatrate.models_dir()) and not str(flatrate.models_dir()).startswith(str(checkout))
assert flatrate.version() == "0.1.0", flatrate.version()
say(f"package, libraries and models inside the venv ({pkg})")

# --- a trajectory --------------------------------------------------------------------------------
traj = flatrate.Trajectory.plan([[0, 0, 1], [1, 0, 1], [1, 1, 2]], vmax=2.0, amax=2.5)
s = traj.sample(traj.total_time)
assert np.allclose(s.p, [1, 1, 2], atol=1e-9) and np.allclose(s.v, 0, atol=1e-9)
assert traj.max_norm[0] <= 2.0 + 1e-6 and traj.kkt_residual < 1e-6
say(f"planned {traj!r}")

# --- a simulated flight, the bundled FireFly ------------------------------------------------------
m = sim.fly("hover", seed=1)
assert m["crashed"] is False and 0.0 < m["rms_position_error"] < 0.05, m
say(f"sim.fly('hover'): RMS {100 * m['rms_position_error']:.2f} cm over {m['duration']:g} s")

# --- the Autopilot on the world, closed loop -------------------------------------------------------
veh = flatrate.Vehicle.from_urdf(flatrate.model("firefly"))
world = sim.World(noise=False, seed=3)
world.reset_hover([0.0, 0.0, 1.0])
ap = flatrate.Autopilot(veh)
ap.initialize(0.0, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0])
ap.hold([0.5, 0.0, 1.5])
n = veh.hover_speeds
for _ in range(6000):  # 6 s
    r = world.step(n)
    if r.imu:
        ap.imu(r.imu[0], r.imu[1], r.imu[2])
    if r.pose:
        ap.pose(r.pose[0], r.pose[1], r.pose[2])
    if r.rotor_speeds:
        ap.rotor_speeds(r.rotor_speeds[0], r.rotor_speeds[1])
    out = ap.tick(r.t)
    n = out.n
err = np.linalg.norm(world.truth().p_W - [0.5, 0.0, 1.5])
assert err < 0.02 and out.mode == "holding", (err, out.mode, out.reason)
say(f"Autopilot holds [0.5, 0, 1.5] to {100 * err:.2f} cm after 6 s on the World")

# --- identification of a log ----------------------------------------------------------------------
log = Path("identify.csv").resolve()
sim.fly("identify", seed=2, sensor_log=log)
bindir = Path(sys.executable).parent
res = subprocess.run([str(bindir / "flatrate-identify"), str(log), "--urdf", "firefly"], capture_output=True,
                     text=True)
assert res.returncode == 0, res.stderr
ident = json.loads(res.stdout)
k, truth = np.array(ident["batch"]["k"]), np.array(ident["truth"])
assert np.all(np.abs(k / truth - 1) < 0.02), (k, truth)
say(f"flatrate-identify: batch k within {100 * np.max(np.abs(k / truth - 1)):.2f} % of the truth")

# --- the campaign without Dask ------------------------------------------------------------------
exe = str(bindir / "flatrate-campaign")
res = subprocess.run([exe, "run", "-n", "4", "--out", "serial.csv"], capture_output=True, text=True)
assert res.returncode == 0, res.stdout + res.stderr
rows = flatrate.campaign.read_rows("serial.csv")
assert [r["index"] for r in rows] == [0, 1, 2, 3] and all(r["status"] == "ok" for r in rows), rows
say("flatrate-campaign run -n 4 (serial, no Dask installed)")
res = subprocess.run([exe, "run", "-n", "4", "--workers", "2", "--out", "dask.csv"], capture_output=True, text=True)
assert res.returncode == 2 and "flatrate[campaign]" in res.stderr and len(res.stderr.splitlines()) == 1, res
say(f"--workers 2 without Dask: exit 2, {res.stderr.strip()!r}")
