"""Write the seed corpora of fuzz_c_api (tests/fuzz/corpus/c_api/) and fuzz_autopilot
(tests/fuzz/corpus/autopilot/): one input per entry point with typical arguments, in the byte
layouts fuzz_c_api.cpp and fuzz_autopilot.cpp read. Run from this directory:
python3 make_c_api_seeds.py."""
import struct
from pathlib import Path

out = Path(__file__).resolve().parent / "corpus" / "c_api"
out_autopilot = out.parent / "autopilot"
for d in (out, out_autopilot):
    d.mkdir(parents=True, exist_ok=True)


def num(x):  # Bytes::number(): a byte < 200, then int16 / 256
    return bytes([0]) + struct.pack("<h", int(round(x * 256)))


def raw_double(x):
    return bytes([255]) + struct.pack("<d", x)


def plan(dims, pts, cost=4, order=11, vmax=2.0, amax=2.5, times=None):
    b = bytes([0, dims == 4, len(pts)])
    for p in pts:
        b += b"".join(num(c) for c in p)
    b += bytes([0])  # struct_size right
    b += bytes([cost, order - 5, 4, 3 if cost == 4 else 2])
    b += num(vmax) + num(amax) + bytes([0, 0, 0, 0])
    if times:
        b += bytes([1, len(times)]) + b"".join(num(t) for t in times + [0] * (8 - len(times)))
    else:
        b += bytes([0])
    b += bytes([1])  # options given
    b += b"".join(num(t) for t in [0.1, 1.0, 2.0, 50.0])  # sample times
    b += struct.pack("<q", 10) + num(0) + num(0.1) + bytes([1])
    b += bytes([0]) + num(0.5) + bytes([0])
    return b


square = [(0, 0, 1), (1.5, 0, 1), (1.5, 1.5, 1), (0, 1.5, 1), (0, 0, 1)]
seeds = {
    "plan_square": plan(3, square),
    "plan_yaw_fixed_times": plan(4, [(0, 0, 1, 0), (1, 0, 1, 1.5), (2, 1, 1, 3)], cost=3, order=9, times=[1.0, 1.5]),
    "plan_nan_waypoint": plan(3, [(0, 0, 1), (1, 0, 1)]).replace(num(1.0), raw_double(float("nan")), 1),
    "allocate_hover": bytes([1]) + num(0) + num(0) + num(0) + num(9.81 / 40) + bytes([0, 0, 0, 1]),
    "allocate_rotor1_failed": bytes([1]) + num(0.01) + num(0) + num(0.02) + num(9.81 / 40) + bytes([0, 1, 0, 1]),
    "step_hover": bytes([2, 0]) + num(0) * 17 + num(0) * 12 + num(1) + num(0) * 3 + bytes([0, 0]) + num(0.001) + bytes([0, 0]),
    "step_nan_state": bytes([2, 0]) + num(0) * 17 + raw_double(float("nan")) + num(0) * 11 + num(1) + num(0) * 3
    + bytes([0, 0]) + num(0.001) + bytes([0, 0]),
    "step_null_reference": bytes([2, 4]) + num(0) * 17 + num(0) * 12 + num(1) + num(0) * 3 + bytes([0, 0]) + num(0.001),
}


def autopilot_hover(ticks=150, outer=0, extra=b""):
    """Initialize at (0, 0, 1), then per millisecond an IMU sample at hover, a pose every
    20th step, and a tick; `extra` (events) comes after the first 50 steps."""
    zero3 = num(0) * 3
    b = bytes([outer]) + bytes([7, 1]) + zero3 + num(0) * 4
    for i in range(ticks):
        b += bytes([0, 1]) + zero3 + zero3
        if i % 20 == 0:
            b += bytes([1, 0]) + zero3 + num(0) * 4
        b += bytes([8, 0, 0])
        if i == 50:
            b += extra
    return b


autopilot_seeds = {
    "autopilot_hover": autopilot_hover(),
    "autopilot_follow_se3": autopilot_hover(outer=1, extra=bytes([5, 0]) + num(0.1)),
    "autopilot_rotor_failure": autopilot_hover(extra=bytes([6, 0, 0, 1])),
    "autopilot_indi_rotor_failure": autopilot_hover(outer=3, extra=bytes([6, 0, 0, 1])),
    "autopilot_nan_imu": autopilot_hover(extra=bytes([0, 1]) + raw_double(float("nan")) + num(0) * 5),
    "autopilot_time_backwards": autopilot_hover(extra=bytes([8, 255]) + num(-1.0) + bytes([0])),
}
for d, group in ((out, seeds), (out_autopilot, autopilot_seeds)):
    for name, data in group.items():
        (d / name).write_bytes(data)
    print(f"wrote {len(group)} seeds to {d}")
