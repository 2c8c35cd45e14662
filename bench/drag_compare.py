#!/usr/bin/env python3
"""Every outer loop with and without the rotor drag fed forward, in our plant (issue 26 part 2).

For each vehicle, the drag D is identified first from one `fast` flight's sensor log
(flatrate-fly --sensor-log, then flatrate-identify: its batch drag fit), then each scenario is
flown by each controller on seeds 1-3 without and with `--drag-compensation ID.json`. Prints a
Markdown table of the median RMS position error [cm], without -> with (ratio). The figures are in
bench/README.md ("Rotor drag fed forward").

Usage: bench/drag_compare.py [--build build] [--scenarios fast,fast3d,circle,outdoor]
       [--vehicles firefly.urdf,quadrotor_x.urdf] [--seeds 1,2,3]
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CONTROLLERS = ("inversion", "se3", "cascade", "indi")


def rms_cm(fly: str, args: list[str]) -> float:
    out = subprocess.run([fly, *args], capture_output=True, text=True)
    if out.returncode not in (0, 1):
        raise SystemExit(f"flatrate-fly {' '.join(args)} failed: {out.stderr.strip()}")
    return 100 * float(json.loads(out.stdout)["rms_position_error"])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build", default=str(REPO / "build"))
    ap.add_argument("--scenarios", default="fast,fast3d,circle,outdoor")
    ap.add_argument("--vehicles", default="firefly.urdf,quadrotor_x.urdf")
    ap.add_argument("--seeds", default="1,2,3")
    a = ap.parse_args()
    fly = str(Path(a.build) / "examples" / "flatrate-fly")
    identify = str(Path(a.build) / "examples" / "flatrate-identify")
    seeds = [s for s in a.seeds.split(",") if s]
    tmp = Path(tempfile.mkdtemp(prefix="flatrate-drag-"))
    print("| vehicle | scenario | " + " | ".join(CONTROLLERS) + " |")
    print("|---|---|" + "---|" * len(CONTROLLERS))
    for v in a.vehicles.split(","):
        urdf = str(REPO / "examples" / "models" / v)
        log, ident = tmp / f"{v}.csv", tmp / f"{v}.json"
        rms_cm(fly, ["--urdf", urdf, "--scenario", "fast", "--sensor-log", str(log)])
        r = subprocess.run([identify, str(log), "--urdf", urdf], capture_output=True, text=True)
        ident.write_text(r.stdout)
        d = json.loads(r.stdout).get("drag", {})
        if d.get("status") != "ok" or None in d.get("d", [None]):
            raise SystemExit(f"{v}: the drag was not identified: {d}")
        print(f"<!-- {v}: d = {d['d']} 1/s -->", file=sys.stderr)
        for sc in a.scenarios.split(","):
            cells = []
            for c in CONTROLLERS:
                base = ["--urdf", urdf, "--scenario", sc, "--controller", c]
                med = [statistics.median(rms_cm(fly, base + ["--seed", s] + extra) for s in seeds)
                       for extra in ([], ["--drag-compensation", str(ident)])]
                cells.append(f"{med[0]:.2f} -> {med[1]:.2f} ({med[1] / med[0]:.2f})")
            print(f"| {v} | {sc} | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
