#!/usr/bin/env python3
"""Every controller tuned by the same search and compared on held-out seeds (issue 26 part 4;
results and method in docs/comparison.md, recipe in bench/README.md).

  bench/compare_controllers.py [--fly build/examples/flatrate-fly] [--budget 24] [--jobs 2]
                               [--seeds 10] [--out bench/results/comparison.json] [--figure F.png]
  bench/compare_controllers.py --report bench/results/comparison.json [--figure F.png]
  bench/compare_controllers.py --vibration [--report bench/results/comparison.json] [--seeds 3]
  bench/compare_controllers.py --fly-args "--imu-filter 98 --imu-delay 0.001 --rotor-speed-delay 0.005
                               --vibration 1" --onboard-filters --out bench/results/comparison_sensing.json
      (the same with realistic sensing, docs/flight.md: every flight of the search and the table)

1. Tuning. Each controller's gains come from its design (docs/flight.md, controller_gains.hpp):
   two or three bandwidth factors, each scaling the bandwidth of one loop, its gains following by
   the controller's own rule (pole placement: a gain on the k-th derivative of the error scales
   by factor^(order - k)). The search is the same for every controller: the defaults plus
   `budget` candidates with each factor log-uniform in [1/2, 2] (one seeded generator per
   controller, the same draws of the factors), scored on the training flights: the scenarios
   TRAIN_SCENARIOS with paper noise and model error random:0.2, training seeds 101-103
   (disjoint from the held-out 1..N). The score is the mean RMS position error, a crash counting
   as 1 m. The best candidate is kept. (With two training seeds and four scenarios, the first
   run kept an INDI candidate that crashed in the settling hover on 7 of 10 held-out seeds.)
2. Evaluation. Every controller with its tuned gains, and with its defaults, on every scenario
   of make demo (and the circle), paper noise, held-out seeds 1..N, without and with model error
   random:0.2 (the draw depends on the seed). Medians, 95th percentiles (nearest rank) over
   the flights that did not crash, and crash counts, per scenario.
"""
import argparse
import concurrent.futures
import json
import math
import os
import random
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
URDF = os.path.join(ROOT, "examples", "models", "firefly.urdf")
SCENARIOS = ("hover", "diagonal", "square-acceleration", "square-jerk", "square-snap", "fast", "fast3d",
             "outdoor", "rotor-failure", "gust", "dropout", "circle")
TRAIN_SCENARIOS = ("hover", "fast", "gust", "circle", "rotor-failure", "dropout")
TRAIN_SEEDS = (101, 102, 103)
CONTROLLERS = ("inversion", "se3", "cascade", "indi")
CRASH_SCORE = 1.0  # [m]

# The defaults of control/controller_gains.hpp (the one source) that the factors scale.
DEFAULTS = {
    "jerk_omega": 4.0, "accel_omega": 4.0, "rate_kp_xy": 20.0, "rate_kp_z": 10.0,
    "se3_k_x": 16.0, "se3_k_v": 6.4, "se3_k_R": 400.0, "se3_k_W": 32.0,
    "cas_k_p": 2.5, "cas_k_vp": 6.4, "cas_k_vi": 1.0, "cas_k_att": 15.0, "cas_k_wp": 30.0, "cas_k_wi": 2.0,
    "indi_k_p": 16.0, "indi_k_v": 6.4, "indi_k_att": 12.5, "indi_k_att_z": 6.25, "indi_k_rate": 32.0,
    "indi_k_rate_z": 16.0, "indi_filter_hz": 30.0,
}


def gains_of(controller, f):
    """The gains of `controller` at the bandwidth factors f (a tuple): each loop's bandwidth
    times its factor, every gain on the k-th derivative of that loop's error scaled by the
    factor to the power of the loop's order minus k (pole placement)."""
    d = DEFAULTS
    if controller == "inversion":  # the two channels (gain_design.hpp places them), the rate loop
        return {"accel_omega": d["accel_omega"] * f[0], "jerk_omega": d["jerk_omega"] * f[1],
                "rate_kp_xy": d["rate_kp_xy"] * f[2], "rate_kp_z": d["rate_kp_z"] * f[2]}
    if controller == "se3":  # position (2nd order), attitude (2nd order)
        return {"se3_k_x": d["se3_k_x"] * f[0] ** 2, "se3_k_v": d["se3_k_v"] * f[0],
                "se3_k_R": d["se3_k_R"] * f[1] ** 2, "se3_k_W": d["se3_k_W"] * f[1]}
    if controller == "cascade":  # position -> velocity PI (outer), attitude -> rate PI (inner)
        return {"cas_k_p": d["cas_k_p"] * f[0], "cas_k_vp": d["cas_k_vp"] * f[0], "cas_k_vi": d["cas_k_vi"] * f[0] ** 2,
                "cas_k_att": d["cas_k_att"] * f[1], "cas_k_wp": d["cas_k_wp"] * f[1],
                "cas_k_wi": d["cas_k_wi"] * f[1] ** 2}
    if controller == "indi":  # position (2nd order), attitude (2nd order: k_rate ~ w, k_att k_rate ~ w^2), filter
        return {"indi_k_p": d["indi_k_p"] * f[0] ** 2, "indi_k_v": d["indi_k_v"] * f[0],
                "indi_k_att": d["indi_k_att"] * f[1], "indi_k_att_z": d["indi_k_att_z"] * f[1],
                "indi_k_rate": d["indi_k_rate"] * f[1], "indi_k_rate_z": d["indi_k_rate_z"] * f[1],
                "indi_filter_hz": d["indi_filter_hz"] * f[2]}
    raise ValueError(controller)


FACTORS = {"inversion": 3, "se3": 2, "cascade": 2, "indi": 3}


def fly(exe, controller, gains, scenario, seed, model_error, extra=()):
    args = [exe, "--urdf", URDF, "--scenario", scenario, "--controller", controller, "--seed", str(seed)]
    args += list(extra)
    for k, v in gains.items():
        args += ["--gain", f"{k}={v:.10g}"]
    if model_error:
        args += ["--model-error", model_error]
    r = subprocess.run(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        return {"error": r.stderr.strip()[:200], "crashed": True, "rms": None}
    m = json.loads(r.stdout)
    return {"crashed": bool(m["crashed"]), "rms": m["rms_position_error"]}


def score(results):
    return sum(CRASH_SCORE if r["crashed"] or r["rms"] is None else r["rms"] for r in results) / len(results)


def percentile(xs, q):
    """Nearest-rank percentile of a non-empty list."""
    s = sorted(xs)
    return s[min(len(s) - 1, max(0, math.ceil(q / 100 * len(s)) - 1))]


# The onboard filtering each controller uses (--onboard-filters): the inversion's low-pass on the
# acceleration it feeds back (docs/flight.md, "Rotor vibration"); INDI filters by construction,
# SE(3) and the cascade read no filtered accelerometer of their own.
ONBOARD_FILTERS = {"inversion": ("--accel-filter", "50")}


def flight_args(controller, fly_args, onboard_filters):
    return tuple(fly_args) + (ONBOARD_FILTERS.get(controller, ()) if onboard_filters else ())


def tune(exe, controller, budget, pool, extra=()):
    rng = random.Random(26)  # the same draws for every controller
    candidates = [tuple(1.0 for _ in range(FACTORS[controller]))]
    for _ in range(budget):
        candidates.append(tuple(math.exp(rng.uniform(math.log(0.5), math.log(2.0))) for _ in range(FACTORS[controller])))
    jobs = {}
    for ci, f in enumerate(candidates):
        g = gains_of(controller, f)
        for sc in TRAIN_SCENARIOS:
            for seed in TRAIN_SEEDS:
                jobs[pool.submit(fly, exe, controller, g, sc, seed, "random:0.2", extra)] = ci
    per = [[] for _ in candidates]
    for fut in concurrent.futures.as_completed(jobs):
        per[jobs[fut]].append(fut.result())
    scores = [score(p) for p in per]
    best = min(range(len(candidates)), key=lambda i: scores[i])
    return {"factors": candidates[best], "gains": gains_of(controller, candidates[best]), "score": scores[best],
            "default_score": scores[0], "candidates": len(candidates)}


def evaluate(exe, tuned, seeds, pool, fly_args=(), onboard_filters=False):
    jobs = {}
    for c in CONTROLLERS:
        extra = flight_args(c, fly_args, onboard_filters)
        for gains in ("tuned", "default"):
            g = tuned[c]["gains"] if gains == "tuned" else gains_of(c, (1.0,) * FACTORS[c])
            for me in ("", "random:0.2"):
                for sc in SCENARIOS:
                    for seed in range(1, seeds + 1):
                        jobs[pool.submit(fly, exe, c, g, sc, seed, me, extra)] = (c, gains, me or "none", sc, seed)
    rows = []
    for fut in concurrent.futures.as_completed(jobs):
        c, gains, me, sc, seed = jobs[fut]
        r = fut.result()
        rows.append({"controller": c, "gains": gains, "model_error": me, "scenario": sc, "seed": seed, **r})
    return rows


def summarize(rows, gains):
    out = {}
    for r in rows:
        if r.get("gains", "tuned") == gains:
            out.setdefault((r["model_error"], r["scenario"], r["controller"]), []).append(r)
    table = {}
    for key, rs in out.items():
        ok = [r["rms"] for r in rs if not r["crashed"] and r["rms"] is not None]
        table[key] = {"median": percentile(ok, 50) if ok else None, "p95": percentile(ok, 95) if ok else None,
                      "crashed": sum(1 for r in rs if r["crashed"]), "n": len(rs)}
    return table


def report(data, figure=None):
    tuned, rows = data["tuned"], data["rows"]
    print("Tuned gains (bandwidth factors; training score = mean RMS [cm] over the training flights):")
    for c in CONTROLLERS:
        t = tuned[c]
        print(f"  {c}: factors {', '.join(f'{x:.3f}' for x in t['factors'])}, score {100 * t['score']:.3f} "
              f"(defaults {100 * t['default_score']:.3f}), {t['candidates']} candidates; "
              + ", ".join(f"{k}={v:.4g}" for k, v in t["gains"].items()))
    for gains in ("tuned", "default"):
        for me in ("none", "random:0.2"):
            print_table(summarize(rows, gains), gains, me)
    table = summarize(rows, "tuned")
    if figure:
        draw(table, figure)


def print_table(table, gains, me):
    print(f"\nHeld-out seeds, {gains} gains, model error {me}: median / p95 RMS [cm] (crashes of n)")
    print("| scenario | " + " | ".join(CONTROLLERS) + " | inversion / INDI (medians) |")
    print("|---|" + "---|" * (len(CONTROLLERS) + 1))
    for sc in SCENARIOS:
        cells = []
        for c in CONTROLLERS:
            t = table.get((me, sc, c))
            if t is None:
                cells.append("–")
                continue
            if t["median"] is None:
                cells.append(f"{t['crashed']} of {t['n']} crashed")
                continue
            crash = f" ({t['crashed']} of {t['n']} crashed)" if t["crashed"] else ""
            cells.append(f"{100 * t['median']:.2f} / {100 * t['p95']:.2f}{crash}")
        a, b = table.get((me, sc, "inversion")), table.get((me, sc, "indi"))
        ratio = f"{a['median'] / b['median']:.2f}" if a and b and a["median"] and b["median"] else "–"
        print(f"| {sc} | " + " | ".join(cells) + f" | {ratio} |")


def draw(table, figure):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.2), sharey=True)
    colors = {"inversion": "tab:red", "se3": "tab:blue", "cascade": "tab:green", "indi": "tab:purple"}
    for ax, me in zip(axes, ("none", "random:0.2")):
        w = 0.2
        for j, c in enumerate(CONTROLLERS):
            def cm(key, sc):
                v = (table.get((me, sc, c)) or {}).get(key)
                return float("nan") if v is None else 100 * v
            med = [cm("median", sc) for sc in SCENARIOS]
            p95 = [cm("p95", sc) for sc in SCENARIOS]
            xs = [i + (j - 1.5) * w for i in range(len(SCENARIOS))]
            ax.bar(xs, med, w, color=colors[c], label=c)
            ax.errorbar(xs, med, yerr=[[0] * len(med), [p - m for p, m in zip(p95, med)]], fmt="none",
                        ecolor="k", lw=0.8, capsize=1.5)
        ax.set_xticks(range(len(SCENARIOS)))
        ax.set_xticklabels(SCENARIOS, rotation=45, ha="right", fontsize=8)
        ax.set_title(f"tuned, held-out seeds, model error {me}: median to p95", fontsize=9)
        ax.set_yscale("log")
        ax.grid(alpha=0.3, axis="y")
    axes[0].set_ylabel("RMS position error [cm]")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(figure, dpi=110)
    print(f"\nfigure: {figure}")


VIBRATION_LEVELS = (0.0, 1.0, 3.0, 6.0)  # accelerometer RMS per axis [m/s^2] (PX4: < 3 fine, > 6 poor)
VIBRATION_SCENARIOS = ("hover", "fast", "gust", "circle")


def vibration_table(exe, tuned, seeds, pool, controllers=CONTROLLERS, fly_args=()):
    """Every controller (its tuned gains, or the defaults without a results file) under rotor
    vibration on the plant's IMU (flatrate-fly --vibration, docs/flight.md), paper noise, no
    model error, held-out seeds 1..N: median RMS [cm] and crashes per level."""
    jobs = {}
    for c in controllers:
        g = tuned[c]["gains"] if tuned else gains_of(c, (1.0,) * FACTORS[c])
        for level in VIBRATION_LEVELS:
            for sc in VIBRATION_SCENARIOS:
                for seed in range(1, seeds + 1):
                    extra = ("--vibration", f"{level:g}") + tuple(fly_args)
                    jobs[pool.submit(fly, exe, c, g, sc, seed, "", extra)] = (c, level, sc)
    cells = {}
    for fut in concurrent.futures.as_completed(jobs):
        cells.setdefault(jobs[fut], []).append(fut.result())
    print(f"\nRotor vibration on the IMU, {'tuned' if tuned else 'default'} gains, seeds 1..{seeds}"
          f"{', flatrate-fly ' + ' '.join(fly_args) if fly_args else ''}: median RMS [cm] (crashes)")
    print("| scenario | controller | " + " | ".join(f"{v:g} m/s^2" for v in VIBRATION_LEVELS) + " |")
    print("|---|---|" + "---|" * len(VIBRATION_LEVELS))
    for sc in VIBRATION_SCENARIOS:
        for c in controllers:
            row = []
            for level in VIBRATION_LEVELS:
                rs = cells[c, level, sc]
                ok = [r["rms"] for r in rs if not r["crashed"] and r["rms"] is not None]
                crashed = len(rs) - len(ok)
                row.append((f"{100 * percentile(ok, 50):.2f}" if ok else "–") + (f" ({crashed} crashed)" if crashed else ""))
            print(f"| {sc} | {c} | " + " | ".join(row) + " |")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fly", default=os.path.join(ROOT, "build", "examples", "flatrate-fly"))
    ap.add_argument("--budget", type=int, default=24, help="random candidates per controller (besides the defaults)")
    ap.add_argument("--seeds", type=int, default=10, help="held-out seeds 1..N")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "results", "comparison.json"))
    ap.add_argument("--report", default=None, help="print the tables of a results file instead of flying")
    ap.add_argument("--figure", default=None)
    ap.add_argument("--vibration", action="store_true",
                    help="fly the vibration table instead (the gains of --report FILE, else the defaults)")
    ap.add_argument("--controllers", default=",".join(CONTROLLERS), help="--vibration: these (comma-separated)")
    ap.add_argument("--fly-args", default="", help="more flatrate-fly arguments for every flight (e.g. the realistic "
                    "sensing of docs/flight.md: --imu-filter 98 --imu-delay 0.001 --rotor-speed-delay 0.005 --vibration 1)")
    ap.add_argument("--onboard-filters", action="store_true",
                    help="each controller with its onboard filtering (ONBOARD_FILTERS: the inversion's --accel-filter 50)")
    args = ap.parse_args()
    if args.vibration:
        tuned = None
        if args.report:
            with open(args.report) as f:
                tuned = json.load(f)["tuned"]
        with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
            controllers = tuple(c for c in args.controllers.split(",") if c)
            if not set(controllers) <= set(CONTROLLERS):
                sys.exit(f"--controllers: each one of {', '.join(CONTROLLERS)}")
            vibration_table(args.fly, tuned, args.seeds, pool, controllers, args.fly_args.split())
        return
    if args.report:
        with open(args.report) as f:
            report(json.load(f), args.figure)
        return
    if not (args.budget >= 0 and args.seeds >= 1 and args.jobs >= 1):
        sys.exit("--budget >= 0, --seeds >= 1 and --jobs >= 1")
    with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
        tuned = {}
        for c in CONTROLLERS:
            tuned[c] = tune(args.fly, c, args.budget, pool, flight_args(c, args.fly_args.split(), args.onboard_filters))
            print(f"tuned {c}: {tuned[c]['factors']} score {tuned[c]['score']:.5f}", file=sys.stderr, flush=True)
        rows = evaluate(args.fly, tuned, args.seeds, pool, args.fly_args.split(), args.onboard_filters)
    data = {"tuned": tuned, "rows": rows, "budget": args.budget, "seeds": args.seeds,
            "fly_args": args.fly_args, "onboard_filters": ONBOARD_FILTERS if args.onboard_filters else {},
            "train": {"scenarios": TRAIN_SCENARIOS, "seeds": TRAIN_SEEDS, "model_error": "random:0.2"}}
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(data, f, indent=1)
    report(data, args.figure)


if __name__ == "__main__":
    main()
