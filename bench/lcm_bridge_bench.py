#!/usr/bin/env python3
"""LCM bridge benchmark (issue 10; bench/README.md): the closed loop in lockstep over udpm
between two processes (flatrate-sim + flatrate-autopilot) against the in-process runner
(flatrate-fly, direct transport, and --transport lcm over memq://), in one run.

    BUILD_DIR=build python3 bench/lcm_bridge_bench.py [--scenario diagonal] [--repetitions 5]

Reports medians over the repetitions: the real-time factor (simulated time / wall time of the
process, start-up included; for the two processes also of the sim's loop alone), the command
latency (publishing a tick's messages to receiving the command answering it: the sim's median
and 99th percentile per run), and the messages per second (both processes, over the loop).
"""
import argparse
import json
import os
import statistics
import subprocess
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BUILD = Path(os.environ.get("BUILD_DIR", REPO / "build"))
EX = BUILD / "examples"
URDF = REPO / "examples" / "models" / "firefly.urdf"


def run(cmd):
    t0 = time.perf_counter()
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=600).stdout
    return time.perf_counter() - t0, out


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="diagonal")
    p.add_argument("--repetitions", type=int, default=5)
    p.add_argument("--port", type=int, default=7790)
    a = p.parse_args()
    flight = ["--urdf", str(URDF), "--scenario", a.scenario, "--seed", "1"]
    rows = {"direct": [], "memq": [], "udpm": [], "udpm_loop": [], "lat50": [], "lat99": [], "msgs": []}
    sim_time = None
    for r in range(a.repetitions):
        w, _ = run([str(EX / "flatrate-fly")] + flight)
        rows["direct"].append(w)
        w, _ = run([str(EX / "flatrate-fly")] + flight + ["--transport", "lcm", "--url", "memq://"])
        rows["memq"].append(w)
        url = f"udpm://239.255.76.67:{a.port}?ttl=0"
        common = flight + ["--url", url, "--prefix", f"BENCH{r}_"]
        t0 = time.perf_counter()
        ap = subprocess.Popen([str(EX / "flatrate-autopilot")] + common + ["--exit-after-silence", "0.2"],
                              stdout=subprocess.PIPE, text=True)
        sim = subprocess.run([str(EX / "flatrate-sim")] + common + ["--lockstep"], check=True, capture_output=True,
                             text=True, timeout=600)
        wall = time.perf_counter() - t0
        ap_out, _ = ap.communicate(timeout=30)
        s, apj = json.loads(sim.stdout), json.loads(ap_out)
        sim_time = s["sim_time"]
        rows["udpm"].append(wall)
        rows["udpm_loop"].append(s["wall_time"])
        rows["lat50"].append(s["latency_median_us"])
        rows["lat99"].append(s["latency_p99_us"])
        rows["msgs"].append((s["messages_sent"] + apj["messages_sent"]) / s["wall_time"])
    med = {k: statistics.median(v) for k, v in rows.items()}
    print(f"scenario {a.scenario}: {sim_time:.3f} s simulated, median of {a.repetitions} runs")
    print("| how the loop is closed | wall [s] | real-time factor | vs in-process direct |")
    print("|---|---:|---:|---:|")
    for name, key in (("in-process, direct transport (flatrate-fly)", "direct"),
                      ("in-process, LCM over memq:// (flatrate-fly --transport lcm)", "memq"),
                      ("two processes, lockstep over udpm (whole run)", "udpm"),
                      ("two processes, lockstep over udpm (the sim's loop)", "udpm_loop")):
        print(f"| {name} | {med[key]:.3f} | {sim_time / med[key]:.2f} | {med['direct'] / med[key]:.3f} |")
    print(f"command latency (lockstep, udpm): median {med['lat50']:.1f} us, p99 {med['lat99']:.1f} us "
          f"(medians over runs; per run {', '.join(f'{x:.0f}/{y:.0f}' for x, y in zip(rows['lat50'], rows['lat99']))})")
    print(f"messages per second (both processes, the sim's loop): {med['msgs']:.0f}")


if __name__ == "__main__":
    main()
