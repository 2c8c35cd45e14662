#!/usr/bin/env python3
"""An LCM log of a bridge flight (lcm-logger, docs/lcm.md) -> the flight runner's CSV.

    lcm-logger -c 'FLATRATE_.*' flight.lcmlog          # while flatrate-sim and -autopilot fly
    python/lcmlog_to_csv.py flight.lcmlog out/flights/hover_inversion.csv [--settle 5]
    python/plot_flights.py --out out                    # draws it like a flatrate-fly log

The columns are those of flatrate-fly's log (docs/flight.md), one row per FLATRATE_STATE
message kept (every --decimation-th, 10: 100 Hz at 1 kHz): the truth from state_t, the
reference from reference_t, the commands from rotor_command_t, the measured speeds from
rotor_speeds_t, the mode from autopilot_status_t, each the newest at or before the row's utime.
What the wire does not carry (the autopilot's estimate, its rate/thrust and u_i) is written as
nan. `measured` is 1 from --settle seconds on. Needs the generated Python messages
(FLATRATE_BUILD_DIR/python, or --types DIR) and the PyPI `lcm` package.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

HEAD = ("t,measured,pose_used,"
        "px,py,pz,vx,vy,vz,qw,qx,qy,qz,wx,wy,wz,ax,ay,az,"
        "px_est,py_est,pz_est,vx_est,vy_est,vz_est,qw_est,qx_est,qy_est,qz_est,"
        "wx_est,wy_est,wz_est,ax_est,ay_est,az_est,"
        "px_ref,py_ref,pz_ref,vx_ref,vy_ref,vz_ref,ax_ref,ay_ref,az_ref,jx_ref,jy_ref,jz_ref,yaw_ref,"
        "wx_cmd,wy_cmd,wz_cmd,thrust_cmd,u_wdx,u_wdy,u_wdz,u_T,"
        "wind_x,wind_y,wind_z,saturated,mode")


def _types(types_dir: str | None):
    build = Path(os.environ.get("FLATRATE_BUILD_DIR", REPO / "build"))
    sys.path.insert(0, str(Path(types_dir) if types_dir else build / "python"))
    from flatrate.autopilot_status_t import autopilot_status_t
    from flatrate.pose_t import pose_t
    from flatrate.reference_t import reference_t
    from flatrate.rotor_command_t import rotor_command_t
    from flatrate.rotor_speeds_t import rotor_speeds_t
    from flatrate.state_t import state_t
    return state_t, reference_t, rotor_command_t, rotor_speeds_t, autopilot_status_t, pose_t


def convert(log_path: Path, csv_path: Path, prefix: str = "", settle: float = 5.0, decimation: int = 10,
            types_dir: str | None = None) -> int:
    """Write the CSV; returns the number of rows."""
    import lcm
    state_t, reference_t, rotor_command_t, rotor_speeds_t, autopilot_status_t, pose_t = _types(types_dir)
    decoders = {prefix + "FLATRATE_STATE": state_t, prefix + "FLATRATE_REFERENCE": reference_t,
                prefix + "FLATRATE_ROTOR_COMMAND": rotor_command_t, prefix + "FLATRATE_ROTOR_SPEEDS": rotor_speeds_t,
                prefix + "FLATRATE_STATUS": autopilot_status_t, prefix + "FLATRATE_POSE": pose_t}
    states = []
    pose_utimes = set()
    others: dict[str, list] = {}  # kind -> [(utime, msg)] in log order
    for event in lcm.EventLog(str(log_path), "r"):
        cls = decoders.get(event.channel)
        if cls is None:
            continue
        try:
            msg = cls.decode(event.data)
        except ValueError:  # another type or version on the channel: not ours
            continue
        kind = event.channel[len(prefix):]
        if kind == "FLATRATE_STATE":
            states.append(msg)
        elif kind == "FLATRATE_POSE":
            pose_utimes.add(msg.utime)
        else:
            others.setdefault(kind, []).append((msg.utime, msg))
    for v in others.values():
        v.sort(key=lambda e: e[0])
    cursor = {k: 0 for k in others}

    def newest(kind: str, utime: int):
        """The newest message of a kind at or before utime (the reference and the command of a
        tick carry its IMU sample's utime)."""
        v = others.get(kind, [])
        i = cursor.get(kind, 0)
        while i < len(v) and v[i][0] <= utime:
            i += 1
        cursor[kind] = i
        return v[i - 1][1] if i > 0 else None

    nan = float("nan")
    num = None
    rows = 0
    with csv_path.open("w") as f:
        for i, s in enumerate(states):
            ref, cmd = newest("FLATRATE_REFERENCE", s.utime), newest("FLATRATE_ROTOR_COMMAND", s.utime)
            speeds, status = newest("FLATRATE_ROTOR_SPEEDS", s.utime), newest("FLATRATE_STATUS", s.utime)
            if num is None:
                num = cmd.num_rotors if cmd else (speeds.num_rotors if speeds else 0)
                f.write(HEAD + "".join(f",n_cmd{k + 1}" for k in range(num)) +
                        "".join(f",n{k + 1}" for k in range(num)) + "\n")
            if i % decimation:
                continue
            t = s.utime * 1e-6
            v = [t, 1 if t >= settle else 0, 1 if s.utime in pose_utimes else 0]
            v += list(s.position) + list(s.velocity) + list(s.orientation) + list(s.angular_velocity)
            v += list(s.acceleration)
            v += [nan] * 16
            v += (list(ref.position) + list(ref.velocity) + list(ref.acceleration) + list(ref.jerk) + [ref.yaw]
                  if ref else [nan] * 13)
            v += [nan] * 8
            v += list(s.wind) + [nan, status.mode if status else 0]
            v += list(cmd.speed) if cmd and cmd.num_rotors == num else [nan] * num
            v += list(speeds.speed) if speeds and speeds.num_rotors == num else [nan] * num
            f.write(",".join("nan" if isinstance(x, float) and math.isnan(x) else f"{x:.6g}" for x in v) + "\n")
            rows += 1
    return rows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("log", type=Path)
    p.add_argument("csv", type=Path)
    p.add_argument("--prefix", default="", help="channel prefix of the flight (flatrate-sim --prefix)")
    p.add_argument("--settle", type=float, default=5.0, help="start of the measured part [s]")
    p.add_argument("--decimation", type=int, default=10)
    p.add_argument("--types", help="folder holding the generated flatrate/ Python messages")
    a = p.parse_args()
    rows = convert(a.log, a.csv, a.prefix, a.settle, max(1, a.decimation), a.types)
    print(f"{a.csv}: {rows} rows")


if __name__ == "__main__":
    main()
