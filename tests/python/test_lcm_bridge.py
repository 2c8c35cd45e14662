"""The LCM bridge from Python (issue 10, docs/lcm.md): this script plays a trivial plant for
flatrate-autopilot through the generated Python messages and the PyPI `lcm` package.

The plant is a point mass that moves along z only: thrust sum(k_n n_i^2) against gravity, the
IMU reads the specific force, the pose comes at 20 Hz. The autopilot must hold it at the
scenario's hover point with every rotor near the hover speed sqrt(m g / sum k_n) (eq 15-17),
say so in its status, and count the malformed message the script sends.

Run as `make pytest` does (FLATRATE_BUILD_DIR set); skipped when the build has no
flatrate-autopilot."""
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "python"))

import flatrate  # noqa: E402

lcm = pytest.importorskip("lcm")
BUILD = Path(os.environ.get("FLATRATE_BUILD_DIR", REPO / "build"))
AUTOPILOT = BUILD / "examples" / "flatrate-autopilot"
FIREFLY = REPO / "examples" / "models" / "firefly.urdf"
G = 9.81

needs_bridge = pytest.mark.skipif(not AUTOPILOT.exists() or not (BUILD / "python" / "flatrate" / "imu_t.py").exists(),
                                  reason="built without the plant and the LCM bridge")


@needs_bridge
def test_a_python_plant_hovers_with_flatrate_autopilot():
    from flatrate.autopilot_status_t import autopilot_status_t
    from flatrate.imu_t import imu_t
    from flatrate.pose_t import pose_t
    from flatrate.rotor_command_t import rotor_command_t

    vehicle = flatrate.Vehicle.from_urdf(FIREFLY)
    mass = vehicle.mass
    k_n = [r["k_n"] for r in vehicle.rotors]
    n_hover = math.sqrt(mass * G / sum(k_n))

    # The process id in the prefix: two runs of the suite at once on one host do not hear each other.
    url, prefix = "udpm://239.255.76.67:7720?ttl=0", "PYTEST_%d_" % os.getpid()
    bus = lcm.LCM(url)
    commands, statuses = [], []
    bus.subscribe(prefix + "FLATRATE_ROTOR_COMMAND", lambda ch, data: commands.append(rotor_command_t.decode(data)))
    bus.subscribe(prefix + "FLATRATE_STATUS", lambda ch, data: statuses.append(autopilot_status_t.decode(data)))
    ap = subprocess.Popen([str(AUTOPILOT), "--urdf", str(FIREFLY), "--scenario", "hover", "--settle", "0",
                           "--url", url, "--prefix", prefix, "--exit-after-silence", "1"],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        z, vz = 1.0, 0.0                   # the scenario's hover point, at rest
        n = [n_hover * 0.97] * len(k_n)    # a little short of hover: the controller must correct it
        dt = 0.001
        for k in range(1, 1501):          # 1.5 s in lockstep with the autopilot
            thrust = sum(kn * ni * ni for kn, ni in zip(k_n, n))
            az = thrust / mass - G
            vz += az * dt
            z += vz * dt
            utime = k * 1000
            if k == 100:                   # the autopilot listens by now: rejected, counted, nothing else
                bus.publish(prefix + "FLATRATE_IMU", b"\x00garbage")
            if k % 50 == 0:                # pose at 20 Hz, before the IMU sample it comes with
                p = pose_t()
                p.utime = p.sample_utime = utime
                p.seq = k
                p.position = [0.0, 0.0, z]
                p.orientation = [1.0, 0.0, 0.0, 0.0]
                bus.publish(prefix + "FLATRATE_POSE", p.encode())
            m = imu_t()
            m.utime, m.seq = utime, k
            m.gyro = [0.0, 0.0, 0.0]
            m.accel = [0.0, 0.0, thrust / mass]  # specific force, body z (level)
            deadline = time.monotonic() + 5.0
            answered = False
            while not answered:
                bus.publish(prefix + "FLATRATE_IMU", m.encode())  # sent again if the answer is slow
                t_resend = time.monotonic() + 0.1
                while not answered and time.monotonic() < t_resend:
                    bus.handle_timeout(10)
                    answered = any(c.answers_utime == utime for c in commands[-3:])
                assert time.monotonic() < deadline, f"no command answering t = {utime} us"
            n = list(next(c for c in reversed(commands) if c.answers_utime == utime).speed)
        assert abs(z - 1.0) < 0.02, z
        assert abs(vz) < 0.05, vz
        for ni in n:
            assert abs(ni - n_hover) / n_hover < 0.02, (ni, n_hover)
        bus.handle_timeout(50)
        last = statuses[-1]
        assert last.mode == autopilot_status_t.MODE_HOLDING, last.text
        assert last.rejected_messages == 1, last.rejected_messages
    finally:
        out, err = ap.communicate(timeout=10)
    assert ap.returncode == 0, err
    assert '"rejected_messages": 1' in out, out


@needs_bridge
def test_lcmlog_to_csv_writes_the_runners_columns_from_a_log(tmp_path):
    sys.path.insert(0, str(REPO / "python"))
    import lcmlog_to_csv
    from flatrate.reference_t import reference_t
    from flatrate.rotor_command_t import rotor_command_t
    from flatrate.state_t import state_t

    log = tmp_path / "f.lcmlog"
    ev = lcm.EventLog(str(log), "w", overwrite=True)
    for k in range(1, 31):
        s = state_t()
        s.utime, s.seq = k * 1000, k
        s.position = [0.01 * k, 0.0, 1.0]
        s.orientation = [1.0, 0.0, 0.0, 0.0]
        ev.write_event(k * 1000, "FLATRATE_STATE", s.encode())
        r = reference_t()  # published after the state of its tick, stamped with the tick's time
        r.utime = k * 1000
        r.position = [0.02 * k, 0.0, 1.0]
        ev.write_event(k * 1000 + 1, "FLATRATE_REFERENCE", r.encode())
        c = rotor_command_t()
        c.utime = c.answers_utime = k * 1000
        c.num_rotors, c.speed = 6, [400.0 + k] * 6
        ev.write_event(k * 1000 + 2, "FLATRATE_ROTOR_COMMAND", c.encode())
        ev.write_event(k * 1000 + 3, "FLATRATE_ROTOR_COMMAND", b"not a command")  # skipped
    ev.close()
    out = tmp_path / "hover_inversion.csv"
    assert lcmlog_to_csv.convert(log, out, settle=0.015, decimation=10) == 3
    lines = out.read_text().splitlines()
    names = lines[0].split(",")
    assert names[:4] == ["t", "measured", "pose_used", "px"] and names[-1] == "n6" and "n_cmd1" in names
    rows = [dict(zip(names, line.split(","))) for line in lines[1:]]
    assert [float(r["t"]) for r in rows] == [0.001, 0.011, 0.021]
    assert [r["measured"] for r in rows] == ["0", "0", "1"]
    for k, r in zip((1, 11, 21), rows):  # the reference and command of the same tick
        assert float(r["px"]) == pytest.approx(0.01 * k)
        assert float(r["px_ref"]) == pytest.approx(0.02 * k)
        assert float(r["n_cmd1"]) == 400.0 + k
        assert r["px_est"] == "nan" and r["n1"] == "nan"
