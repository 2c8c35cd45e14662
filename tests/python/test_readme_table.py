"""The README's headline flight table cannot drift from the code (issue 24 part 5): every row is
flown again here exactly as scripts/demo flies it (FireFly, paper noise, seed 1, each
controller) and compared to two decimals, the ratios and the diagonal's max z too. With the
flights' one-realization integrator (issue 27 part 7) the 44 flights take about 15 s."""
import re
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "python"))

from flatrate import sim  # noqa: E402

# The README's row labels and the scenarios scripts/demo flies for them.
ROWS = {
    "hover 60 s": "hover",
    "diagonal (max z 1.07 cm)": "diagonal",
    "square, acceleration cost": "square-acceleration",
    "square, jerk cost": "square-jerk",
    "square, snap cost": "square-snap",
    "fast (3.5 m/s)": "fast",
    "fast3d (3.5 m/s)": "fast3d",
    "outdoor (4 m/s, wind)": "outdoor",
    "rotor failure (hexacopter, rotor 1)": "rotor-failure",
    "gust (3 m/s step)": "gust",
    "dropout (2 s without pose: brake and hold)": "dropout",
}


def _readme_rows():
    text = (REPO / "README.md").read_text()
    rows = {}
    for label in ROWS:
        m = re.search(r"^\| " + re.escape(label) + r" \| (.*) \|$", text, re.M)
        assert m, f"no row '{label}' in README.md"
        rows[label] = [c.strip() for c in m.group(1).split("|")]
    return rows


@pytest.mark.skipif(not sim.available(), reason="built without the plant (libflatrate_sim)")
@pytest.mark.parametrize("label", list(ROWS))
def test_every_readme_row_is_what_the_flights_give(label):
    cells = _readme_rows()[label]
    controllers = ("inversion", "se3", "cascade", "indi")
    flown = {c: sim.fly(ROWS[label], controller=c, seed=1, noise=True) for c in controllers}
    want = [f"{100 * flown[c]['rms_position_error']:.2f} / {100 * flown[c]['max_position_error']:.2f}"
            for c in controllers]
    for peer in ("se3", "indi"):
        want.append(f"{flown['inversion']['rms_position_error'] / flown[peer]['rms_position_error']:.2f}")
    assert cells == want
    if ROWS[label] == "diagonal":
        max_z = re.search(r"max z ([0-9.]+) cm", label).group(1)
        assert f"{100 * flown['inversion']['max_z_error']:.2f}" == max_z
