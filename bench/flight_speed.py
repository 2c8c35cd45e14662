#!/usr/bin/env python3
"""Flights' speed and integrator accuracy (issue 27 part 7; results in bench/README.md).

  bench/flight_speed.py accuracy [--fly build/examples/flatrate-fly] [--integrators Heun,AdamsBashforth2]
  bench/flight_speed.py speed [--fly ...] [--runs 5] [--integrators Heun,RungeKuttaMerson]

accuracy: each scenario (hover, fast, gust, rotor-failure, outdoor) flown with each integrator
  and with the tight reference (RungeKuttaMerson, error control --accuracy 1e-10, landing on
  every tick), the same seed and paper noise; the truth traces (--truth, exact hex floats) give
  |p - p_ref| at 10 s of the measured part (settle 5 s + 10 s, or the end when the flight is
  shorter) and its largest value over the flight [mm]. The reference's own error is shown by
  the row "RungeKuttaMerson 1e-12" (against 1e-10).
speed: the whole flatrate-fly process without --out (URDF, planning, flight, JSON), wall time
  per run; median of --runs runs per integrator, runs interleaved so that the machine's load
  hits every integrator alike; real-time factor = simulated time / median wall time.
  --baseline EXE adds a row for another flatrate-fly binary with its default integrator
  (e.g. one built from the commit before the change).
"""
import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
URDF = os.path.join(ROOT, "examples", "models", "firefly.urdf")
SETTLE = 5.0  # flatrate-fly's settle phase with paper noise [s]


def fly(exe, scenario, extra, truth=None):
    args = [exe, "--urdf", URDF, "--scenario", scenario] + extra
    if truth:
        args += ["--truth", truth]
    t0 = time.perf_counter()
    r = subprocess.run(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        sys.exit(f"{' '.join(args)}: exit {r.returncode}: {r.stderr.strip()}")
    return wall, r.stdout


def read_trace(path):
    rows = []
    with open(path) as f:
        for line in f:
            if line.startswith("#"):
                continue
            v = line.split()
            rows.append((float.fromhex(v[0]), float.fromhex(v[1]), float.fromhex(v[2]), float.fromhex(v[3])))
    return rows


def errors(a, b):
    n = min(len(a), len(b))
    e = [math.dist(a[i][1:], b[i][1:]) for i in range(n)]
    t_at = SETTLE + 10.0
    k = min(range(n), key=lambda i: abs(a[i][0] - t_at)) if a[n - 1][0] >= t_at - 1e-9 else n - 1
    return a[k][0], e[k] * 1e3, max(e) * 1e3


def integrator_args(name):
    if name == "baseline":
        return []
    if name.startswith("RungeKuttaMerson@"):
        return ["--integrator", "RungeKuttaMerson", "--accuracy", name.split("@")[1]]
    return ["--integrator", name]


def accuracy(opts):
    scenarios = opts.scenarios.split(",")
    ints = opts.integrators.split(",") + ["RungeKuttaMerson@1e-12"]
    with tempfile.TemporaryDirectory() as d:
        print("| scenario | integrator | t [s] | err at t [mm] | max err [mm] |")
        print("|---|---|---:|---:|---:|")
        for sc in scenarios:
            ref = os.path.join(d, f"{sc}_ref.txt")
            fly(opts.fly, sc, ["--integrator", "RungeKuttaMerson", "--accuracy", "1e-10"], ref)
            rt = read_trace(ref)
            for name in ints:
                tr = os.path.join(d, f"{sc}_{name}.txt")
                fly(opts.fly, sc, integrator_args(name), tr)
                t, e_at, e_max = errors(read_trace(tr), rt)
                print(f"| {sc} | {name} | {t:.3f} | {e_at:.3g} | {e_max:.3g} |", flush=True)


def speed(opts):
    scenarios = opts.scenarios.split(",")
    ints = opts.integrators.split(",") + (["baseline"] if opts.baseline else [])
    print("| scenario | integrator | simulated [s] | median wall [s] (runs) | real-time factor | ratio to first |")
    print("|---|---|---:|---:|---:|---:|")
    for sc in scenarios:
        walls = {n: [] for n in ints}
        sim = {}
        for _ in range(opts.runs):
            for n in ints:
                w, out = fly(opts.baseline if n == "baseline" else opts.fly, sc, integrator_args(n))
                walls[n].append(w)
                dur = float(out.split('"duration": ')[1].split(",")[0])
                sim[n] = dur + SETTLE
        first = statistics.median(walls[ints[0]])
        for n in ints:
            m = statistics.median(walls[n])
            print(f"| {sc} | {n} | {sim[n]:.2f} | {m:.3f} ({opts.runs}) | {sim[n] / m:.1f}x | {first / m:.2f} |",
                  flush=True)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("what", choices=["accuracy", "speed"])
    p.add_argument("--fly", default=os.path.join(ROOT, "build", "examples", "flatrate-fly"))
    p.add_argument("--integrators", default=None)
    p.add_argument("--scenarios", default=None)
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--baseline", default=None, help="speed: another flatrate-fly binary, its default integrator")
    opts = p.parse_args()
    if opts.what == "accuracy":
        opts.integrators = opts.integrators or "Heun,AdamsBashforth2"
        opts.scenarios = opts.scenarios or "hover,fast,gust,rotor-failure,outdoor"
        accuracy(opts)
    else:
        opts.integrators = opts.integrators or "Heun,RungeKuttaMerson"
        opts.scenarios = opts.scenarios or "hover,fast"
        speed(opts)


if __name__ == "__main__":
    main()
