"""A rotor lost at a random time (issue 27 part 5; bench/rotor_loss_probe.py): the tilted
hexacopter on a random path in wind, one rotor stopped mid-flight, the Autopilot on the plant's
noisy sensors in a Python loop over flatrate.sim.World. Four of the probe's draws that crashed
before the control chain slowed its inversion loop to the rotors left (main 9d29905: the yaw
spun up until the vehicle was 2 m off its reference, 5-9 s after the loss) now stay within
30 cm. Run as `make pytest` does (FLATRATE_C_LIB, FLATRATE_BUILD_DIR set)."""
import importlib.util
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("rotor_loss_probe", REPO / "bench" / "rotor_loss_probe.py")
probe = importlib.util.module_from_spec(spec)
spec.loader.exec_module(probe)


@pytest.mark.parametrize("draw", [78, 138, 158, 28])
def test_the_tilted_hexacopter_survives_a_rotor_loss(draw):
    d = probe.one(draw, "hexacopter_tilted", "inversion")
    assert d["crashed"] is None, d
    assert d["maxerr"] < 0.30, d
