#!/usr/bin/env python3
"""Fly the FireFly from Python: flatrate.sim.World (the Simbody plant) closed with
flatrate.Autopilot (the onboard stack) at 1 kHz, a hover and then a waypoint file, and plot
both flights against their references.

    FLATRATE_BUILD_DIR=build .venv/bin/python python/examples/fly.py [--waypoints FILE] [--out DIR]

Writes DIR/python_fly.png (default out/) and prints the RMS position error of each flight.
"""
import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "python"))

import flatrate  # noqa: E402
from flatrate import sim  # noqa: E402


def read_waypoints(path):
    rows = []
    for line in Path(path).read_text().splitlines():
        line = line.split("#", 1)[0].replace(",", " ").strip()
        if line:
            rows.append([float(x) for x in line.split()])
    return np.array(rows)


def fly(urdf, start, seconds, trajectory=None, t_start=1.0, seed=1):
    """Close the loop in Python: one World step and one Autopilot tick per millisecond."""
    vehicle = flatrate.Vehicle.from_urdf(urdf)
    ap = flatrate.Autopilot(vehicle)
    world = sim.World(urdf, seed=seed)
    world.reset_hover(start)
    ap.initialize(0.0, start, [1, 0, 0, 0])
    if trajectory is None:
        ap.hold(start, 0.0)
    else:
        ap.follow(trajectory, t_start)
    n = world.truth().n
    log = {"t": [], "p": [], "p_ref": [], "mode": []}
    for _ in range(int(round(seconds * 1000))):
        r = world.step(n)
        if r.imu:
            ap.imu(*r.imu)
        if r.pose:
            ap.pose(*r.pose)
        if r.rotor_speeds:
            ap.rotor_speeds(*r.rotor_speeds)
        out = ap.tick(r.t)
        n = out.n
        log["t"].append(r.t)
        log["p"].append(r.p_W)
        log["p_ref"].append(out.p_ref)
        log["mode"].append(out.mode)
    return {k: np.array(v) for k, v in log.items()}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--urdf", default=str(REPO / "examples" / "models" / "firefly.urdf"))
    ap.add_argument("--waypoints", default=str(REPO / "examples" / "data" / "square.csv"))
    ap.add_argument("--out", default=str(REPO / "out"))
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)

    hover = fly(a.urdf, np.array([0.0, 0.0, 1.0]), 10.0)
    wp = read_waypoints(a.waypoints)
    traj = flatrate.Trajectory.plan(wp, vmax=2.0, amax=2.5)
    path = fly(a.urdf, wp[0], traj.total_time + 3.0, trajectory=traj)
    for name, f in (("hover", hover), ("waypoints", path)):
        sel = f["t"] > 1.0
        e = np.linalg.norm(f["p"][sel] - f["p_ref"][sel], axis=1)
        print(f"{name}: RMS position error {100 * np.sqrt(np.mean(e ** 2)):.2f} cm, "
              f"max {100 * e.max():.2f} cm, final mode {f['mode'][-1]}")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    axes[0].plot(100 * (hover["p"][:, 0] - hover["p_ref"][:, 0]), 100 * (hover["p"][:, 1] - hover["p_ref"][:, 1]),
                 lw=0.6)
    axes[0].set(title="hover: horizontal error", xlabel="x [cm]", ylabel="y [cm]", aspect="equal")
    axes[1].plot(path["p_ref"][:, 0], path["p_ref"][:, 1], "k--", lw=0.8, label="reference")
    axes[1].plot(path["p"][:, 0], path["p"][:, 1], lw=1.2, label="flown")
    axes[1].set(title=f"waypoints: {Path(a.waypoints).name}", xlabel="x [m]", ylabel="y [m]", aspect="equal")
    axes[1].legend()
    axes[2].plot(path["t"], path["p_ref"][:, 2], "k--", lw=0.8, label="reference")
    axes[2].plot(path["t"], path["p"][:, 2], lw=1.0, label="flown")
    axes[2].set(title="waypoints: height", xlabel="t [s]", ylabel="z [m]")
    axes[2].legend()
    fig.tight_layout()
    fig.savefig(out / "python_fly.png", dpi=110)
    print(f"wrote {out / 'python_fly.png'}")


if __name__ == "__main__":
    main()
