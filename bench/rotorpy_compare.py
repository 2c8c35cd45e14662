#!/usr/bin/env python3
"""flatrate's controllers inside RotorPy against RotorPy's own SE3Control (issue 26 part 5).

RotorPy 3's Hummingbird, its plant (rotor drag, motor lag, frame drag), its trajectories, wind,
IMU and motion capture; 500 Hz. Per scenario and controller, the RMS position error against
RotorPy's flat output, over the whole flight and after the first second (the start from rest
onto a moving reference dominates the first), medians over the seeds, and the ratio to SE3's:

  se3          RotorPy's SE3Control (geometric PD on the true state, no integrator)
  perfect      flatrate.rotorpy.FlatrateController on the true state, with RotorPy's own
               acceleration (acceleration="dynamics": the Multirotor's statedot)
  difference   the same with the velocity's difference between steps (the default)
  model        the same with the rotors' thrust along z_B minus gravity (no drag: what a model knows)
  model-drag   the same with RotorPy's rotor drag, frame drag and translational lift on the body
               velocity added (acceleration="model-drag", issue 26 part 6)
  autopilot    flatrate.rotorpy.FlatrateAutopilot: the whole onboard stack on RotorPy's IMU
               (500 Hz) and a 100 Hz motion-capture pose, nothing of the truth but the start
  indi-perfect, indi-autopilot   perfect and autopilot with the INDI outer loop (controller="indi",
               issue 26 part 1; docs/comparison.md)
  drag-perfect, drag-autopilot, drag-indi-autopilot   the same with the rotor drag fed forward
               (rotor_drag=flatrate.rotorpy.rotor_drag(quad_params): RotorPy's k_d, k_z at hover;
               issue 26 part 2)

Usage: .venv/bin/python bench/rotorpy_compare.py [--seeds 1,2,3] [--seconds 5] [--json OUT]
       [--controllers se3,perfect,indi-perfect,...] [--vibration 0,1,3,6]
--vibration: the table per vibration level instead, rotor vibration on RotorPy's IMU
(flatrate.rotorpy.vibrating_imu, the plant's model) at each accelerometer RMS [m/s^2]; the
controllers on the truth are not affected by it. autopilot-filtered: the Autopilot with its
50 Hz accelerometer low-pass (accel_filter_hz).
(FLATRATE_C_LIB=build/src/libflatrate_c.so when flatrate is not installed). The figures and the
recipe are in bench/README.md ("RotorPy").
"""
from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))

warnings.simplefilter("ignore")  # RotorPy's trajectories warn on 0 * inf for a flat axis

from rotorpy.controllers.quadrotor_control import SE3Control  # noqa: E402
from rotorpy.estimators.nullestimator import NullEstimator  # noqa: E402
from rotorpy.sensors.external_mocap import MotionCapture  # noqa: E402
from rotorpy.sensors.imu import Imu  # noqa: E402
from rotorpy.simulate import simulate  # noqa: E402
from rotorpy.trajectories.circular_traj import ThreeDCircularTraj  # noqa: E402
from rotorpy.trajectories.hover_traj import HoverTraj  # noqa: E402
from rotorpy.trajectories.minsnap import MinSnap  # noqa: E402
from rotorpy.vehicles.hummingbird_params import quad_params  # noqa: E402
from rotorpy.vehicles.multirotor import Multirotor  # noqa: E402
from rotorpy.wind.default_winds import ConstantWind, NoWind  # noqa: E402
from rotorpy.world import World  # noqa: E402

from flatrate.rotorpy import FlatrateAutopilot, FlatrateController, rotor_drag, vibrating_imu  # noqa: E402

RATE = 500
CONTROLLERS = ("se3", "perfect", "difference", "model", "model-drag", "autopilot", "indi-perfect", "indi-autopilot",
               "drag-perfect", "drag-autopilot", "drag-indi-autopilot", "autopilot-filtered", "drag-autopilot-filtered")


def circle(speed: float, radius: float):
    f = speed / (2 * np.pi * radius)
    return ThreeDCircularTraj(center=np.array([0.0, 0.0, 0.0]), radius=np.array([radius, radius, 0.0]),
                              freq=np.array([f, f, 0.0]))


class AtRestAfterTheEnd:
    """RotorPy's MinSnap holds its last point after the end (t clipped to the last keyframe) with
    the last segment's snap at that point: 403 m/s^4 on the 2.2 m/s square, with velocity,
    acceleration and jerk 0. A reference at rest has no snap, and a controller that feeds snap
    forward (flatrate's angular-acceleration feed-forward, eq 6's derivative) is told to turn
    at 41 rad/s^2 while holding: on the 2.2 m/s square the vehicle settled 16 cm off the end
    point. This wrapper gives 0 snap from the end on (every controller flies the same wrapped
    reference; SE3Control ignores snap)."""

    def __init__(self, traj):
        self.traj = traj
        self.t_end = float(traj.t_keyframes[-1])

    def update(self, t):
        out = self.traj.update(t)
        if t >= self.t_end:
            out["x_ddddot"] = np.zeros(3)
        return out


def square(speed: float, side: float = 2.0):
    c = np.array([[0, 0, 0], [side, 0, 0], [side, side, 0], [0, side, 0], [0, 0, 0]], dtype=float)
    return AtRestAfterTheEnd(MinSnap(c, v_avg=speed, v_max=2 * speed, verbose=False))


SCENARIOS = {  # name: (trajectory factory, wind factory)
    "square 2.2 m/s (2 m)": (lambda: square(2.2), NoWind),
    "square 4.3 m/s (4 m)": (lambda: square(4.3, 4.0), NoWind),
    "circle 2.2 m/s (r 1 m)": (lambda: circle(2.2, 1.0), NoWind),
    "circle 4.3 m/s (r 2 m)": (lambda: circle(4.3, 2.0), NoWind),
    "hover, 0.47 m offset": (lambda: HoverTraj(x0=np.array([0.47, 0.0, 0.0])), NoWind),
    "hover, 3 m/s wind": (lambda: HoverTraj(), lambda: ConstantWind(3.0, 0.0, 0.0)),
    "square 2.2 m/s (2 m), 3 m/s wind": (lambda: square(2.2), lambda: ConstantWind(3.0, 0.0, 0.0)),
}


def start_state(p) -> dict:
    return {"x": np.asarray(p, dtype=float), "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]),
            "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.full(4, 1788.53)}


def fly(controller: str, scenario: str, seed: int, seconds: float, vibration: float = 0.0) -> dict:
    make_traj, make_wind = SCENARIOS[scenario]
    np.random.seed(seed)
    traj = make_traj()
    vehicle = Multirotor(quad_params)
    estimator = NullEstimator()
    label = controller  # drag-X: X with the rotor drag fed forward
    opts = {"rotor_drag": rotor_drag(quad_params)} if controller.startswith("drag-") else {}
    controller = controller[len("drag-"):] if controller.startswith("drag-") else controller
    if controller.endswith("-filtered"):
        opts["accel_filter_hz"] = 50.0
        controller = controller[: -len("-filtered")]
    if controller.startswith("indi-"):
        opts["controller"] = "indi"
    if controller == "se3":
        ctrl = SE3Control(quad_params)
    elif controller in ("perfect", "indi-perfect"):
        ctrl = FlatrateController(quad_params, acceleration="dynamics", multirotor=vehicle, **opts)
    elif controller in ("difference", "model", "model-drag"):
        ctrl = FlatrateController(quad_params, acceleration=controller, **opts)
    else:
        ctrl = FlatrateAutopilot(quad_params, **opts)
        estimator = ctrl.estimator
    # the hover's offset is the error to correct: it starts at the origin; the others on the path
    p0 = np.zeros(3) if scenario.startswith("hover, 0.47") else traj.update(0.0)["x"]
    world = World.empty((-20, 20, -20, 20, -20, 20))
    t0 = time.perf_counter()
    imu = vibrating_imu(vibration, seed=seed, sampling_rate=RATE) if vibration > 0 else Imu(sampling_rate=RATE)
    out = simulate(world, start_state(p0), vehicle, ctrl, traj, make_wind(), imu,
                   MotionCapture(sampling_rate=RATE), estimator, seconds, 1.0 / RATE, 0.25, use_mocap=False,
                   terminate=False)
    wall = time.perf_counter() - t0
    t, state, flat = out[0], out[1], out[3]
    e = np.linalg.norm(state["x"] - flat["x"], axis=1)
    late = t >= 1.0
    r = {"controller": label, "scenario": scenario, "seed": seed, "seconds": float(t[-1]),
         "rms_cm": 100 * float(np.sqrt(np.mean(e ** 2))),
         "rms_after_1s_cm": 100 * float(np.sqrt(np.mean(e[late] ** 2))) if late.any() else float("nan"),
         "max_cm": 100 * float(np.max(e)), "exit": str(out[8]), "wall_s": wall}
    if controller.endswith("autopilot"):
        r["poses_not_fused"] = ctrl.poses_refused
        r["poses"] = ctrl.poses_sent
        r["modes"] = sorted({o.mode for o in ctrl.outputs})
    return r


def vibration_table(names, controllers, seeds, seconds, levels) -> int:
    """RMS after the first second [cm], median of the seeds, per scenario, controller and level
    (ratio to SE3Control's, which reads no IMU)."""
    print(f"RMS position error after 1 s [cm], median of seeds {seeds}, {seconds:g} s at {RATE} Hz, rotor "
          "vibration on RotorPy's IMU (ratio to SE3)\n")
    print("| scenario | controller | " + " | ".join(f"{v:g} m/s^2" for v in levels) + " |")
    print("|---|---|" + "---:|" * len(levels))
    for name in names:
        se3 = float(np.median([fly("se3", name, s, seconds)["rms_after_1s_cm"] for s in seeds]))
        print(f"| {name} | se3 | " + " | ".join(f"{se3:.2f}" for _ in levels) + " |", flush=True)
        for c in (c for c in controllers if c != "se3"):
            cells = []
            for v in levels:
                rs = [fly(c, name, s, seconds, v) for s in seeds]
                m = float(np.median([r["rms_after_1s_cm"] for r in rs]))
                lost = sum(r.get("poses_not_fused", 0) for r in rs)
                cells.append(f"{m:.2f} ({m / se3:.2f})" + (f", {lost} poses not fused" if lost else ""))
            print(f"| {name} | {c} | " + " | ".join(cells) + " |", flush=True)
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--scenarios", default="", help="names' prefixes separated by ';' (default: all)")
    ap.add_argument("--json", default="", help="write every flight's figures here")
    ap.add_argument("--vibration", default="", help="comma-separated accelerometer RMS levels [m/s^2]: the "
                    "vibration table instead")
    ap.add_argument("--controllers", default=",".join(CONTROLLERS),
                    help=f"comma-separated, se3 among them (default: all of {','.join(CONTROLLERS)})")
    a = ap.parse_args()
    controllers = [c for c in a.controllers.split(",") if c]
    if "se3" not in controllers or not set(controllers) <= set(CONTROLLERS):
        ap.error(f"--controllers: some of {', '.join(CONTROLLERS)}, se3 among them (the ratios' reference)")
    seeds = [int(s) for s in a.seeds.split(",") if s]
    names = [n for n in SCENARIOS if not a.scenarios or any(n.startswith(p) for p in a.scenarios.split(";") if p)]
    if a.vibration:
        return vibration_table(names, controllers, seeds, a.seconds, [float(v) for v in a.vibration.split(",") if v])
    rows = []
    for name in names:
        for c in controllers:
            for s in seeds:
                r = fly(c, name, s, a.seconds)
                rows.append(r)
                print(f"# {name:28s} {c:10s} seed {s}: {r['rms_cm']:7.2f} cm, after 1 s {r['rms_after_1s_cm']:7.2f} cm, "
                      f"{r['exit']}, {r['wall_s']:.1f} s" +
                      (f", poses not fused {r['poses_not_fused']}/{r['poses']}, modes {r['modes']}"
                       if c.endswith("autopilot") else ""), flush=True)
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))
    med = {}
    for name in names:
        for c in controllers:
            rs = [r for r in rows if r["scenario"] == name and r["controller"] == c]
            med[name, c] = (float(np.median([r["rms_cm"] for r in rs])),
                            float(np.median([r["rms_after_1s_cm"] for r in rs])))
    print(f"\nRMS position error [cm], median of seeds {seeds}, {a.seconds:g} s at {RATE} Hz; "
          "whole flight / after 1 s; (ratio to SE3, whole / after 1 s)\n")
    print("| scenario | " + " | ".join(controllers) + " |")
    print("|---|" + "---:|" * len(controllers))
    for name in names:
        s0, s1 = med[name, "se3"]
        cells = []
        for c in controllers:
            m0, m1 = med[name, c]
            cells.append(f"{m0:.2f} / {m1:.2f}" if c == "se3" else f"{m0:.2f} / {m1:.2f} ({m0 / s0:.2f} / {m1 / s1:.2f})")
        print(f"| {name} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
