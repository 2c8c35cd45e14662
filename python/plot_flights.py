#!/usr/bin/env python3
"""Figures and metrics for the closed-loop flights of `make demo` (issue 6, docs/flight.md).

Reads what scripts/demo wrote with flatrate-fly into OUT_DIR/flights:
  <scenario>_<controller>.csv   flight logs (one header line, columns by name, 100 Hz)
  <scenario>_<controller>.json  the metrics flatrate-fly printed
  none/<scenario>_<controller>.json  the same flights without sensor noise
and draws into OUT_DIR
  fig1_flight_3d.png          flown min-snap square: attitude frames, velocity and acceleration arrows
  fig6_diagonal_flight.png    diagonal flight: desired vs actual position and velocity, height error
  fig7_square_flights.png     the square flown with the three costs (path and position error)
  fig8_square_flight_speed.png speed along the flown squares
  fig9_fast_flights.png       the fast planar and 3D loops (path, speed, error)
  rotor_failure_response.png  the hexacopter losing rotor 1 (every controller)
  gust_response.png           3 m/s wind step in hover (every controller)
  outdoor_flight.png          the 15 m outdoor square in wind
and appends the flight table (one row per scenario and controller) to OUT_DIR/metrics.md.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

SCENARIOS = ("hover", "diagonal", "square-acceleration", "square-jerk", "square-snap", "fast", "fast3d",
             "outdoor", "rotor-failure", "gust", "dropout")
CONTROLLERS = ("inversion", "se3", "cascade", "indi")
CTRL_COLOR = {"inversion": "tab:red", "se3": "tab:blue", "cascade": "tab:green", "indi": "tab:purple"}
COST_COLOR = {"acceleration": "tab:green", "jerk": "tab:blue", "snap": "tab:red"}


class Log:
    """A flight log: columns by name, rows of the measured part only unless all=True."""

    def __init__(self, path: Path, all_rows: bool = False):
        with path.open() as f:
            self.names = f.readline().strip().split(",")
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        if not all_rows:
            data = data[data[:, self.names.index("measured")] > 0.5]
        self.data = data
        self.t0 = float(data[0, 0]) if len(data) else 0.0

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[:, self.names.index(name)]

    def vec(self, prefix: str, suffix: str = "") -> np.ndarray:
        return np.column_stack([self[f"{prefix}{a}{suffix}"] for a in "xyz"])

    @property
    def t(self) -> np.ndarray:
        return self["t"] - self.t0

    def error(self) -> np.ndarray:
        return self.vec("p") - self.vec("p", "_ref")


def load(flights: Path, scenario: str, controller: str) -> Log | None:
    p = flights / f"{scenario}_{controller}.csv"
    return Log(p) if p.exists() else None


def rotation(qw, qx, qy, qz) -> np.ndarray:
    return np.array([
        [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)],
        [2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)],
        [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)],
    ])


def fig1(flights: Path, out: Path) -> None:
    log = load(flights, "square-snap", "inversion")
    if log is None:
        return
    p, v, a = log.vec("p"), log.vec("v"), log.vec("a")
    moving = np.linalg.norm(log.vec("v", "_ref"), axis=1) > 1e-6
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*log.vec("p", "_ref").T, color="0.6", lw=1.0, ls="--", label="reference")
    ax.plot(*p.T, color="k", lw=1.2, label="flown (truth)")
    idx = np.flatnonzero(moving)[::max(1, int(moving.sum()) // 24)]
    for i in idx:
        R = rotation(log["qw"][i], log["qx"][i], log["qy"][i], log["qz"][i])
        for k, c in enumerate(("r", "g", "b")):
            ax.quiver(*p[i], *(0.15 * R[:, k]), color=c, lw=0.8)
        ax.quiver(*p[i], *(0.15 * v[i]), color="tab:blue", lw=1.2)
        ax.quiver(*p[i], *(0.08 * a[i]), color="tab:orange", lw=1.2)
    lo, hi = p.min(axis=0) - 0.3, p.max(axis=0) + 0.3
    span = float(np.max(hi - lo))
    mid = 0.5 * (lo + hi)
    ax.set_xlim(mid[0] - span / 2, mid[0] + span / 2)
    ax.set_ylim(mid[1] - span / 2, mid[1] + span / 2)
    ax.set_zlim(mid[2] - span / 4, mid[2] + span / 4)
    ax.set_box_aspect((1, 1, 0.5))  # equal scale on all axes
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="upper left")
    ax.set_title("Flown min-snap square (inversion): body frames,\nvelocity (blue), acceleration (orange)")
    fig.tight_layout()
    fig.savefig(out / "fig1_flight_3d.png", dpi=120)
    plt.close(fig)


def fig6(flights: Path, out: Path) -> None:
    log = load(flights, "diagonal", "inversion")
    if log is None:
        return
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for k, (c, name) in enumerate(zip(("tab:red", "tab:green", "tab:blue"), "xyz")):
        axes[0].plot(log.t, log[f"p{name}_ref"], color=c, ls="--", lw=1)
        axes[0].plot(log.t, log[f"p{name}"], color=c, lw=1.2, label=f"{name}")
        axes[1].plot(log.t, log[f"v{name}_ref"], color=c, ls="--", lw=1)
        axes[1].plot(log.t, log[f"v{name}"], color=c, lw=1.2, label=f"v_{name}")
    for ctrl in CONTROLLERS:
        lg = load(flights, "diagonal", ctrl)
        if lg is not None:
            axes[2].plot(lg.t, 100 * lg.error()[:, 2], color=CTRL_COLOR[ctrl], lw=1, label=f"z error, {ctrl}")
    axes[2].axhline(2, color="k", lw=0.6, ls=":")
    axes[2].axhline(-2, color="k", lw=0.6, ls=":")
    axes[0].set_ylabel("position [m]")
    axes[1].set_ylabel("velocity [m/s]")
    axes[2].set_ylabel("z error [cm]")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.legend(fontsize=8, loc="best")
        ax.grid(alpha=0.3)
    axes[0].set_title("Diagonal 3 m flight, inversion controller: desired (dashed) vs actual (cf. Fig. 6)")
    fig.tight_layout()
    fig.savefig(out / "fig6_diagonal_flight.png", dpi=120)
    plt.close(fig)


def fig7_8(flights: Path, out: Path) -> None:
    logs = {c: load(flights, f"square-{c}", "inversion") for c in COST_COLOR}
    if any(v is None for v in logs.values()):
        return
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    for cost, log in logs.items():
        axes[0].plot(log["px_ref"], log["py_ref"], color=COST_COLOR[cost], ls="--", lw=0.8)
        axes[0].plot(log["px"], log["py"], color=COST_COLOR[cost], lw=1.2, label=cost)
        axes[1].plot(log.t, 100 * np.linalg.norm(log.error(), axis=1), color=COST_COLOR[cost], lw=1, label=cost)
    axes[0].set_aspect("equal")
    axes[0].set_xlabel("x [m]")
    axes[0].set_ylabel("y [m]")
    axes[0].set_title("Square flown with the three costs (dashed: reference)")
    axes[1].set_xlabel("t [s]")
    axes[1].set_ylabel("|position error| [cm]")
    axes[1].set_title("Position error (inversion controller)")
    for ax in axes:
        ax.legend()
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "fig7_square_flights.png", dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 4))
    for cost, log in logs.items():
        ax.plot(log.t, np.linalg.norm(log.vec("v"), axis=1), color=COST_COLOR[cost], lw=1.2, label=f"{cost}")
        ax.plot(log.t, np.linalg.norm(log.vec("v", "_ref"), axis=1), color=COST_COLOR[cost], lw=0.8, ls="--")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("speed [m/s]")
    ax.set_title("Speed along the flown square (solid: actual, dashed: reference; cf. Fig. 8)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "fig8_square_flight_speed.png", dpi=120)
    plt.close(fig)


def fig9(flights: Path, out: Path) -> None:
    fig = plt.figure(figsize=(13, 8))
    for col, scen in enumerate(("fast", "fast3d")):
        inv = load(flights, scen, "inversion")
        if inv is None:
            continue
        ax = fig.add_subplot(2, 2, 1 + col, projection="3d" if scen == "fast3d" else None)
        if scen == "fast3d":
            ax.plot(*inv.vec("p", "_ref").T, color="0.5", ls="--", lw=0.8, label="reference")
            ax.plot(*inv.vec("p").T, color="tab:red", lw=1.2, label="inversion")
            ax.set_zlabel("z [m]")
            ax.set_zlim(0, 3)
        else:
            ax.plot(inv["px_ref"], inv["py_ref"], color="0.5", ls="--", lw=0.8, label="reference")
            ax.plot(inv["px"], inv["py"], color="tab:red", lw=1.2, label="inversion")
            ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        speed = np.linalg.norm(inv.vec("v"), axis=1)
        ax.set_title(f"{scen}: peak speed {speed.max():.2f} m/s (cf. Fig. 9)")
        ax.legend(fontsize=8)
        ax2 = fig.add_subplot(2, 2, 3 + col)
        for ctrl in CONTROLLERS:
            lg = load(flights, scen, ctrl)
            if lg is not None:
                ax2.plot(lg.t, 100 * np.linalg.norm(lg.error(), axis=1), color=CTRL_COLOR[ctrl], lw=1, label=ctrl)
        ax3 = ax2.twinx()
        ax3.plot(inv.t, speed, color="k", lw=0.8, ls=":")
        ax3.set_ylabel("speed [m/s] (dotted)")
        ax2.set_xlabel("t [s]")
        ax2.set_ylabel("|position error| [cm]")
        ax2.legend(fontsize=8, loc="upper left")
        ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "fig9_fast_flights.png", dpi=120)
    plt.close(fig)


def event_response(flights: Path, out: Path, scen: str, title: str, fname: str) -> None:
    logs = {c: load(flights, scen, c) for c in CONTROLLERS}
    if logs["inversion"] is None:
        return
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for ctrl, lg in logs.items():
        if lg is None:
            continue
        e = lg.error()
        c = CTRL_COLOR[ctrl]
        axes[0].plot(lg.t, 100 * np.linalg.norm(e[:, :2], axis=1), color=c, lw=1, label=ctrl)
        axes[1].plot(lg.t, 100 * e[:, 2], color=c, lw=1, label=ctrl)
    inv = logs["inversion"]
    ncols = [n for n in inv.names if n.startswith("n") and n[1:].isdigit()]
    for n in ncols:
        axes[2].plot(inv.t, inv[n], lw=1, label=f"rotor {n[1:]}")
    axes[0].set_ylabel("horizontal error [cm]")
    axes[1].set_ylabel("z error [cm]")
    axes[2].set_ylabel("rotor speed [rad/s]\n(inversion)")
    axes[2].set_xlabel("t [s] (event at 2 s)")
    for ax in axes:
        ax.axvline(2.0, color="k", lw=0.6, ls=":")
        ax.legend(fontsize=7, ncol=3)
        ax.grid(alpha=0.3)
    axes[0].set_title(title)
    fig.tight_layout()
    fig.savefig(out / fname, dpi=120)
    plt.close(fig)


def outdoor(flights: Path, out: Path) -> None:
    logs = {c: load(flights, "outdoor", c) for c in CONTROLLERS}
    if logs["inversion"] is None:
        return
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    inv = logs["inversion"]
    axes[0].plot(inv["px_ref"], inv["py_ref"], color="0.5", ls="--", lw=0.8, label="reference")
    for ctrl, lg in logs.items():
        if lg is None:
            continue
        axes[0].plot(lg["px"], lg["py"], color=CTRL_COLOR[ctrl], lw=1, label=ctrl)
        axes[1].plot(lg.t, 100 * np.linalg.norm(lg.error(), axis=1), color=CTRL_COLOR[ctrl], lw=1, label=ctrl)
    axes[0].set_aspect("equal")
    axes[0].set_xlabel("x [m]")
    axes[0].set_ylabel("y [m]")
    axes[0].set_title("Outdoor 15 m square at 4 m, 3 m/s wind + gusts")
    axes[1].set_xlabel("t [s]")
    axes[1].set_ylabel("|position error| [cm]")
    for ax in axes:
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "outdoor_flight.png", dpi=120)
    plt.close(fig)


def cm(x) -> str:
    return "–" if x is None else f"{100 * x:.2f}"


def metrics_table(flights: Path) -> list[str]:
    runs = {}
    for scen in SCENARIOS:
        for ctrl in CONTROLLERS:
            p = flights / f"{scen}_{ctrl}.json"
            if p.exists():
                runs[scen, ctrl] = json.loads(p.read_text())
    lines = [
        "",
        "## Closed-loop flights (flatrate-fly, FireFly hexacopter, paper noise, seed 1)",
        "",
        "Truth minus reference over the measured part (after a 5 s settling hover); errors in cm,",
        "attitude error in degrees, max speed is the reference's. `crashed` runs show the metrics up to",
        "the crash. Ratios = inversion RMS / SE(3) RMS (issue 6 target: ≤ 0.7) and inversion RMS / INDI",
        "RMS (issue 26: ≤ 1 with model error; docs/comparison.md).",
        "",
        "| scenario | controller | RMS | max | RMS x/y/z | max z | RMS att [°] | max sat | max speed [m/s] |"
        " duration [s] | crashed | ratio inv/SE(3) | ratio inv/INDI |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for scen in SCENARIOS:
        for ctrl in CONTROLLERS:
            m = runs.get((scen, ctrl))
            if m is None:
                continue
            ratios = []
            for peer, label in (("se3", "SE(3)"), ("indi", "INDI")):
                ratio = ""
                if ctrl == "inversion" and (scen, peer) in runs:
                    s = runs[scen, peer]
                    ratio = f"{m['rms_position_error'] / s['rms_position_error']:.2f}"
                    if s["crashed"] and not m["crashed"]:
                        ratio += f" ({label} crashed)"
                ratios.append(ratio)
            xyz = "/".join(f"{100 * v:.2f}" for v in m["rms_position_error_xyz"])
            crashed = ("yes: " + m.get("crash_reason", "")) if m["crashed"] else "no"
            lines.append(
                f"| {scen} | {ctrl} | {cm(m['rms_position_error'])} | {cm(m['max_position_error'])} | {xyz} | "
                f"{cm(m['max_z_error'])} | {np.degrees(m['rms_attitude_error']):.2f} | "
                f"{m['max_rotor_saturation']:.2f} | {m['max_speed']:.2f} | {m['duration']:.1f} | {crashed} | "
                f"{ratios[0]} | {ratios[1]} |")
    ev = [(s, c) for s in ("rotor-failure", "gust") for c in CONTROLLERS if (s, c) in runs]
    if ev:
        lines += ["", "Disturbance responses (event 2 s into the measured part; target for rotor failure:",
                  "altitude loss ≤ 50 cm, lateral deviation ≤ 50 cm, back within 10 cm in ≤ 5 s, no crash).", "",
                  "| scenario | controller | altitude loss [cm] | lateral deviation [cm] | recovery time [s] | crashed |",
                  "|---|---|---|---|---|---|"]
        for s, c in ev:
            m = runs[s, c]
            rt = m.get("recovery_time", -1)
            lines.append(f"| {s} | {c} | {cm(m.get('altitude_loss'))} | {cm(m.get('lateral_deviation'))} | "
                         f"{'never' if rt is None or rt < 0 else f'{rt:.2f}'} | {'yes' if m['crashed'] else 'no'} |")
    none = {}
    for scen in SCENARIOS:
        for ctrl in CONTROLLERS:
            p = flights / "none" / f"{scen}_{ctrl}.json"
            if p.exists():
                none[scen, ctrl] = json.loads(p.read_text())
    if none:
        lines += ["", "### The same flights without sensor noise (`--noise none`)", "",
                  "RMS position error [cm] when the EKF's estimate is (almost) exact: what each controller's",
                  "structure and feed-forward leave. With paper noise the EKF's own position error (RMS est,",
                  "about 0.63 cm for every flight) is a floor no controller can go below: truth = estimate +",
                  "estimation error, and the controller sees only the estimate (docs/flight.md).", "",
                  "| scenario | inversion | se3 | cascade | indi | ratio inv/SE(3) | ratio inv/INDI |"
                  " RMS est with noise [cm] |",
                  "|---|---|---|---|---|---|---|---|"]
        for scen in SCENARIOS:
            row = [none.get((scen, c)) for c in CONTROLLERS]
            if row[0] is None:
                continue

            def fmt(m):
                if m is None:
                    return "–"
                v = 100 * m["rms_position_error"]
                s = f"{v:.3f}" if v >= 1e-3 else f"{v:.1e}"
                return s + (" (crashed)" if m["crashed"] else "")
            ratios = [(f"{row[0]['rms_position_error'] / row[k]['rms_position_error']:.2f}"
                       if row[k] is not None and row[k]["rms_position_error"] > 1e-9 else "–") for k in (1, 3)]
            est = runs.get((scen, "inversion"))
            lines.append(f"| {scen} | {' | '.join(fmt(m) for m in row)} | {' | '.join(ratios)} | "
                         f"{cm(est['rms_estimation_error']) if est else '–'} |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("out"))
    args = parser.parse_args()
    out: Path = args.out
    flights = out / "flights"
    fig1(flights, out)
    fig6(flights, out)
    fig7_8(flights, out)
    fig9(flights, out)
    event_response(flights, out, "rotor-failure", "FireFly loses rotor 1 in hover at 2 m", "rotor_failure_response.png")
    event_response(flights, out, "gust", "3 m/s wind step along +x in hover", "gust_response.png")
    outdoor(flights, out)
    md = out / "metrics.md"
    text = md.read_text() if md.exists() else "# flatrate demo metrics\n"
    marker = "\n## Closed-loop flights"
    if marker in text:
        text = text[:text.index(marker)]
    md.write_text(text.rstrip("\n") + "\n" + "\n".join(metrics_table(flights)) + "\n")


if __name__ == "__main__":
    main()
