#!/usr/bin/env python3
"""The paper's Fig. 5: the online estimate of k_wx (eq 20-21) converging during an identification
flight, with its 1-sigma band (issue 11, docs/identification.md).

    flatrate-fly --urdf examples/models/firefly.urdf --scenario identify --sensor-log id.csv
    flatrate-identify id.csv --urdf examples/models/firefly.urdf --trace trace.csv > k.json
    python/plot_identification.py trace.csv --json k.json --out fig5_identification.png

Draws k_wx (and, below it, k_wy, k_wz and the ML k_T) against time with +-1 sigma, the batch fit's
value and, when the log came from the plant, the truth.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

NAMES = ("k_wx", "k_wy", "k_wz", "k_T")
LABELS = (r"$k_{\omega_x}$", r"$k_{\omega_y}$", r"$k_{\omega_z}$", r"$k_T$ (ML)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trace", type=Path, help="flatrate-identify --trace output")
    ap.add_argument("--json", type=Path, help="flatrate-identify's JSON (truth and batch lines)")
    ap.add_argument("--out", type=Path, default=Path("fig5_identification.png"))
    ap.add_argument("--all", action="store_true", help="all four parameters, not only k_wx")
    a = ap.parse_args()
    d = np.genfromtxt(a.trace, delimiter=",", names=True)
    info = json.loads(a.json.read_text()) if a.json else {}
    truth = info.get("truth")
    batch = info.get("batch", {}).get("k")
    rows = range(4) if a.all else range(1)
    fig, axes = plt.subplots(len(rows), 1, figsize=(7, 2.6 * len(rows)), sharex=True, squeeze=False)
    for ax, i in zip(axes[:, 0], rows):
        sig = ("sigma_wx", "sigma_wy", "sigma_wz", "sigma_T")[i]
        k, s, t = d[NAMES[i]], d[sig], d["t"]
        ax.fill_between(t, k - s, k + s, color="C0", alpha=0.25, label=r"$\pm 1\sigma$")
        ax.plot(t, k, color="C0", label="EKF (eq 20-21)" if i < 3 else "ML [13]")
        if truth is not None:
            ax.axhline(truth[i], color="k", ls="--", lw=1, label="plant truth")
        if batch is not None and batch[i] is not None:
            ax.axhline(batch[i], color="C3", ls=":", lw=1.2, label="batch (Ceres)")
        ax.set_ylabel(LABELS[i])
        ref = truth[i] if truth is not None else np.nanmedian(k)
        ax.set_ylim(0.5 * ref, 1.5 * ref)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time since the start of the excitation [s]")
    axes[0, 0].set_title("Online estimation of the lumped parameters (paper Fig. 5)")
    fig.tight_layout()
    fig.savefig(a.out, dpi=120)
    print(a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
