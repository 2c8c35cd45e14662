"""The console scripts flatrate-fly, -sim, -autopilot, -plan, -vehicle and -identify: each runs
the C++ program of that name that the package carries in its bin/ folder (or the one of the
build tree FLATRATE_BUILD_DIR names), with the same arguments and exit code. One convenience:
`--urdf NAME`, where NAME is not a file but one of flatrate.MODELS, names the bundled model."""
from __future__ import annotations

import os
import sys
from pathlib import Path

from . import _HERE, MODELS, _build_dirs, model

PROGRAMS = ("fly", "sim", "autopilot", "plan", "vehicle", "identify")


def program(name: str) -> str:
    """The path of the C++ program flatrate-<name> (one of PROGRAMS). OSError when not found."""
    if name not in PROGRAMS:
        raise ValueError(f"unknown program {name!r} (valid: {', '.join(PROGRAMS)})")
    places = [b / "examples" / f"flatrate-{name}" for b in _build_dirs()] + [_HERE / "bin" / f"flatrate-{name}"]
    for p in places:
        if p.is_file() and os.access(p, os.X_OK):
            return str(p)
    raise OSError(f"flatrate-{name} not found (looked at {', '.join(map(str, places))}): install the package "
                  f"with `pip install .` from a checkout, or set FLATRATE_BUILD_DIR to a build tree")


def _arguments(argv: list) -> list:
    out = list(argv)
    for i in range(len(out) - 1):
        if out[i] == "--urdf" and out[i + 1] in MODELS and not Path(out[i + 1]).exists():
            out[i + 1] = model(out[i + 1])
    return out


def _run(name: str) -> int:
    try:
        exe = program(name)
    except OSError as e:
        print(f"flatrate-{name}: {e}", file=sys.stderr)
        return 2
    os.execv(exe, [exe] + _arguments(sys.argv[1:]))
    return 2  # not reached


def fly() -> int:
    return _run("fly")


def sim() -> int:
    return _run("sim")


def autopilot() -> int:
    return _run("autopilot")


def plan() -> int:
    return _run("plan")


def vehicle() -> int:
    return _run("vehicle")


def identify() -> int:
    return _run("identify")
