#!/usr/bin/env python3
"""Figures and metrics for the planned trajectories of `make demo`.

Reads what scripts/demo wrote with flatrate-plan into OUT_DIR:
  square_{acceleration,jerk,snap}.{json,csv}, diagonal_snap.{json,csv}
and draws
  fig1_square_3d.png     3D path with attitude frames (from flatness) and v/a arrows (cf. Fig. 1)
  fig7_square_costs.png  the square with the three costs: path and x-axis v, a, j (cf. Fig. 7)
  fig8_square_speed.png  speed along the square for each cost (cf. Fig. 8)
  fig6_diagonal_plan.png position and velocity of the diagonal flight plan (cf. Fig. 6)
and writes metrics.md with one row per planned trajectory.

The sample CSVs have one header line and the columns
  t, p_x, p_y, p_z, v_x, v_y, v_z, a_x, a_y, a_z, j_x, j_y, j_z, s_x, s_y, s_z [, ...]
(SI units); columns are read by position.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

G = 9.81
COSTS = ("acceleration", "jerk", "snap")
COLORS = {"acceleration": "tab:green", "jerk": "tab:blue", "snap": "tab:red"}


def load_samples(path: Path) -> dict[str, np.ndarray]:
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if data.shape[1] < 16:
        raise SystemExit(f"{path}: expected at least 16 columns (t, p, v, a, j, snap), got {data.shape[1]}")
    return {"t": data[:, 0], "p": data[:, 1:4], "v": data[:, 4:7], "a": data[:, 7:10],
            "j": data[:, 10:13], "s": data[:, 13:16]}


def path_length(p: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def local_extrema(x: np.ndarray) -> int:
    """Number of sign changes of the discrete derivative (strict local extrema)."""
    d = np.diff(x)
    d = d[np.abs(d) > 1e-12 * max(1.0, float(np.max(np.abs(x))))]
    return int(np.sum(np.sign(d[1:]) != np.sign(d[:-1])))


def attitude_from_flatness(a: np.ndarray, yaw: float = 0.0) -> np.ndarray:
    """R_WB columns from the thrust direction z_B = (a + g e_z)/|.| and a yaw (Mellinger & Kumar 2011)."""
    z = a + np.array([0.0, 0.0, G])
    z /= np.linalg.norm(z)
    x_c = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    y = np.cross(z, x_c)
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    return np.column_stack([x, y, z])


def fig1(square: dict, out: Path) -> None:
    s = square["snap"]
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*s["p"].T, color="k", lw=1.2, label="min-snap path")
    idx = np.linspace(0, len(s["t"]) - 1, 24).astype(int)
    for i in idx:
        R = attitude_from_flatness(s["a"][i])
        for k, c in enumerate(("r", "g", "b")):
            ax.quiver(*s["p"][i], *(0.15 * R[:, k]), color=c, lw=0.8)
        ax.quiver(*s["p"][i], *(0.15 * s["v"][i]), color="tab:blue", lw=1.2)
        ax.quiver(*s["p"][i], *(0.08 * s["a"][i]), color="tab:red", lw=1.2)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title("Min-snap square: attitude frames, velocity (blue), acceleration (red)")
    fig.tight_layout()
    fig.savefig(out / "fig1_square_3d.png", dpi=120)
    plt.close(fig)


def fig7(square: dict, waypoints: np.ndarray, out: Path) -> None:
    fig = plt.figure(figsize=(12, 6))
    ax = fig.add_subplot(1, 2, 1)
    for cost, s in square.items():
        ax.plot(s["p"][:, 0], s["p"][:, 1], color=COLORS[cost], label=cost)
    ax.plot(waypoints[:, 0], waypoints[:, 1], "k+", ms=12, mew=2)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend()
    ax.set_title("Square through four waypoints, three costs (cf. Fig. 7)")
    for row, (key, label) in enumerate((("v", "v_x [m/s]"), ("a", "a_x [m/s²]"), ("j", "j_x [m/s³]"))):
        axr = fig.add_subplot(3, 2, 2 * row + 2)
        for cost, s in square.items():
            axr.plot(s["t"], s[key][:, 0], color=COLORS[cost])
        axr.set_ylabel(label)
        if row == 2:
            axr.set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(out / "fig7_square_costs.png", dpi=120)
    plt.close(fig)


def fig8(square: dict, out: Path) -> None:
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6), sharey=True)
    for ax, cost in zip(axes, ("snap", "jerk", "acceleration")):
        s = square[cost]
        ax.plot(s["t"], np.linalg.norm(s["v"], axis=1), color=COLORS[cost])
        ax.set_title(f"cost: {cost}")
        ax.set_xlabel("t [s]")
    axes[0].set_ylabel("speed [m/s]")
    fig.suptitle("Speed along the square (cf. Fig. 8)")
    fig.tight_layout()
    fig.savefig(out / "fig8_square_speed.png", dpi=120)
    plt.close(fig)


def fig6(diag: dict, out: Path) -> None:
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for k, name in enumerate("xyz"):
        axes[0].plot(diag["t"], diag["p"][:, k], label=name)
        axes[1].plot(diag["t"], diag["v"][:, k], label=name)
    axes[0].set_ylabel("position [m]")
    axes[1].set_ylabel("velocity [m/s]")
    axes[1].set_xlabel("t [s]")
    axes[0].legend()
    axes[0].set_title("Diagonal 3 m flight plan, v ≤ 2 m/s, a ≤ 2.5 m/s² (cf. Fig. 6)")
    fig.tight_layout()
    fig.savefig(out / "fig6_diagonal_plan.png", dpi=120)
    plt.close(fig)


def metrics_row(name: str, plan: dict, s: dict) -> str:
    speed = np.linalg.norm(s["v"], axis=1)
    mx = plan.get("max_norm", {})
    return (f"| {name} | {plan['total_time']:.3f} | {path_length(s['p']):.3f} | {speed.max():.3f} | "
            f"{mx.get('acceleration', float('nan')):.3f} | {mx.get('jerk', float('nan')):.3f} | "
            f"{local_extrema(s['j'][:, 0])} | {plan.get('iterations', '-')} | "
            f"{plan.get('kkt_residual', float('nan')):.1e} | {plan.get('solve_time_us', float('nan')):.0f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("out"))
    args = parser.parse_args()
    out: Path = args.out

    square, plans = {}, {}
    for cost in COSTS:
        square[cost] = load_samples(out / f"square_{cost}.csv")
        plans[cost] = json.loads((out / f"square_{cost}.json").read_text())
    diag = load_samples(out / "diagonal_snap.csv")
    diag_plan = json.loads((out / "diagonal_snap.json").read_text())
    waypoints = np.loadtxt(Path(__file__).resolve().parents[1] / "examples/data/square.csv", delimiter=",",
                           comments="#", ndmin=2)

    fig1(square, out)
    fig7(square, waypoints, out)
    fig8(square, out)
    fig6(diag, out)

    lines = [
        "# flatrate demo metrics",
        "",
        "Planned trajectories (flatrate-plan, N = 11 unless stated, limits v ≤ 2 m/s, a ≤ 2.5 m/s²).",
        "Maxima of acceleration and jerk are the certified norms from the planner (roots, not samples);",
        "path length and peak speed come from the 5 ms samples; 'x-jerk extrema' counts local extrema",
        "of the x-jerk along the path (the oscillation the paper describes in Sec. V-B).",
        "",
        "| trajectory | total time [s] | path length [m] | peak speed [m/s] | max ‖a‖ [m/s²] | max ‖j‖ [m/s³] |"
        " x-jerk extrema | time-allocation iterations | KKT residual | solve time [µs] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for cost in COSTS:
        lines.append(metrics_row(f"square, cost {cost}", plans[cost], square[cost]))
    lines.append(metrics_row("diagonal 3 m, cost snap", diag_plan, diag))
    peak = {c: float(np.linalg.norm(square[c]["v"], axis=1).max()) for c in COSTS}
    lines += ["", f"Peak speed ratio snap / acceleration on the square: {peak['snap'] / peak['acceleration']:.2f} "
              "(the paper reports about 2 for its own limits)."]
    (out / "metrics.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
