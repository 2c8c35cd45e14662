#!/usr/bin/env python3
"""A rotor lost at a random time (issue 27 part 5): a hexacopter on a random path in steady wind
0-10 m/s with Dryden gusts, one of its rotors stopped at a time drawn over the whole flight
(the settle hover included), on a plan certified above a 0.5 m floor, flown by the Autopilot in a Python loop over the Simbody world
(flatrate.sim.World + flatrate.Autopilot: the EKF on the plant's noisy sensors, the failure
found from the rotor speeds). A crash: the vehicle below 5 cm or 2 m from its reference.

Usage: FLATRATE_BUILD_DIR=build .venv/bin/python bench/rotor_loss_probe.py N [controller] [vehicle] [first]
Flight i draws from numpy's default_rng([i, 99]): the same N flights for every controller.
Figures in bench/README.md ("A rotor lost at a random time")."""
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))

import flatrate  # noqa: E402
from flatrate import sim  # noqa: E402
from flatrate.autopilot import Autopilot  # noqa: E402

SETTLE = 3.0        # [s] hover at (0, 0, 2) before the path
AFTER = 3.0         # [s] hover at the path's end
CRASH_ERROR = 2.0   # [m] from the reference
CRASH_Z = 0.05      # [m] above the ground
FLOOR = 0.5         # [m] the plan stays above it (the campaign's)


def one(i: int, vehicle: str = "hexacopter_tilted", controller: str = "inversion", wind_max: float = 10.0) -> dict:
    """Flight i: its draw and outcome (crashed: None, or (t, why, mode))."""
    r = np.random.default_rng([i, 99])
    urdf = flatrate.model(vehicle)
    wind = float(r.uniform(0, wind_max))
    u_fail = float(r.uniform())
    rotor = int(r.integers(6))  # the hexacopters' rotors
    for attempt in range(50):  # waypoints whose plan dips below the floor are drawn again
        rw = np.random.default_rng([i, 99, attempt])
        nwp = int(rw.integers(3, 6))
        wp = np.vstack([[0, 0, 2.0], np.array([-2, -2, 1.0]) + np.array([4, 4, 2.0]) * rw.uniform(size=(nwp - 1, 3))])
        try:
            traj = flatrate.Trajectory.plan(wp, vmax=2.0, amax=2.5, floor=FLOOR)  # certified above the floor
            break
        except flatrate.FlatrateError:
            continue
    else:
        raise RuntimeError(f"draw {i}: no plan above the floor in 50 attempts")
    T = SETTLE + traj.total_time + AFTER
    t_fail = 0.5 + u_fail * (T - 2.5)  # anywhere from the settle hover to 2 s before the end
    w = sim.World(urdf, seed=1000 + i, wind_speed=wind, noise=True, ground=True, rotor_stops=[(rotor, t_fail)])
    w.reset_hover([0, 0, 2.0])
    ap = Autopilot(flatrate.Vehicle.from_urdf(urdf), controller=controller)
    tr = w.truth()
    ap.initialize(0.0, tr.p_W, tr.q_WB, tr.v_W)
    ap.hold([0, 0, 2.0])
    n = tr.n.copy()
    followed = False
    maxerr = 0.0
    crashed = None
    for _ in range(int(T * 1000)):
        rd = w.step(n)
        t = rd.t
        if rd.imu:
            ap.imu(*rd.imu)
        if rd.rotor_speeds:
            ap.rotor_speeds(*rd.rotor_speeds)
        if rd.pose:
            ap.pose(*rd.pose)
        if not followed and t >= SETTLE:
            ap.follow(traj, t)
            followed = True
        o = ap.tick(t)
        n = o.n
        e = float(np.linalg.norm(rd.p_W - o.p_ref))
        maxerr = max(maxerr, e)
        if rd.p_W[2] < CRASH_Z or e > CRASH_ERROR:
            crashed = (t, "ground" if rd.p_W[2] < CRASH_Z else "error > 2 m", o.mode)
            break
    return dict(i=i, wind=wind, t_fail=t_fail, rotor=rotor, T=T, redraws=attempt, crashed=crashed, maxerr=maxerr)


if __name__ == "__main__":
    n = int(sys.argv[1])
    ctrl = sys.argv[2] if len(sys.argv) > 2 else "inversion"
    veh = sys.argv[3] if len(sys.argv) > 3 else "hexacopter_tilted"
    first = int(sys.argv[4]) if len(sys.argv) > 4 else 0
    t0 = time.time()
    bad = []
    worst = 0.0
    for i in range(first, first + n):
        d = one(i, veh, ctrl)
        worst = max(worst, d["maxerr"]) if d["crashed"] is None else worst
        if d["crashed"]:
            bad.append(d)
            print("CRASH", d, flush=True)
    print(f"{veh} {ctrl}: {len(bad)} of {n} crashed (draws {first}..{first + n - 1}); largest error of the others "
          f"{100 * worst:.1f} cm; {time.time() - t0:.0f} s", flush=True)
