#!/usr/bin/env python3
"""Seeds for fuzz_lcm (tests/fuzz/corpus/lcm/): one valid message of each bridge type, and a
few spoiled ones, each prefixed with the target's selector byte (bits 0-2: the type in the
order of fuzz_lcm.cpp, bits 3-6: the vehicle's rotor count). Needs the generated Python
messages: FLATRATE_BUILD_DIR=build python3 tests/fuzz/make_lcm_seeds.py"""
import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(os.environ.get("FLATRATE_BUILD_DIR", REPO / "build")) / "python"))
from flatrate.autopilot_status_t import autopilot_status_t  # noqa: E402
from flatrate.imu_t import imu_t  # noqa: E402
from flatrate.pose_t import pose_t  # noqa: E402
from flatrate.reference_t import reference_t  # noqa: E402
from flatrate.rotor_command_t import rotor_command_t  # noqa: E402
from flatrate.rotor_speeds_t import rotor_speeds_t  # noqa: E402
from flatrate.state_t import state_t  # noqa: E402
from flatrate.waypoints_t import waypoints_t  # noqa: E402

out = REPO / "tests" / "fuzz" / "corpus" / "lcm"
out.mkdir(parents=True, exist_ok=True)


def sel(t, rotors=6):
    return bytes([t | (rotors << 3)])


m0 = imu_t(); m0.utime = 1000; m0.seq = 1; m0.gyro = [0.1, -0.2, 0.3]; m0.accel = [0, 0, 9.81]
m1 = pose_t(); m1.utime = 1000; m1.sample_utime = 990; m1.position = [0, 0, 1]; m1.orientation = [1, 0, 0, 0]
m2 = rotor_speeds_t(); m2.utime = 1000; m2.num_rotors = 6; m2.speed = [400.0] * 6
m3 = rotor_command_t(); m3.utime = 1000; m3.answers_utime = 1000; m3.num_rotors = 6; m3.speed = [410.0] * 6
m4 = state_t(); m4.utime = 1000; m4.orientation = [1, 0, 0, 0]
m5 = reference_t(); m5.utime = 1000; m5.position = [0, 0, 1]; m5.yaw = 0.5
m6 = autopilot_status_t(); m6.utime = 1000; m6.mode = 1; m6.text = "tracking the trajectory"
m7 = waypoints_t(); m7.num = 2; m7.position = [[0, 0, 1], [1, 1, 1]]; m7.max_velocity = 1; m7.max_acceleration = 2
m7.cost = 4
msgs = [m0, m1, m2, m3, m4, m5, m6, m7]
for t, m in enumerate(msgs):
    b = m.encode()
    (out / f"valid_{type(m).__name__}").write_bytes(sel(t) + b)
    (out / f"truncated_{type(m).__name__}").write_bytes(sel(t) + b[:-5])
(out / "any_rotors_command").write_bytes(sel(3, 0) + m3.encode())
(out / "fingerprint_imu_as_pose").write_bytes(sel(1) + m0.encode())
m3.speed[2] = float("nan")
(out / "nan_command").write_bytes(sel(3) + m3.encode())
m2.num_rotors = 4; m2.speed = [400.0] * 4
(out / "four_rotors_speeds").write_bytes(sel(2) + m2.encode())
print(f"{len(list(out.iterdir()))} seeds in {out}")
