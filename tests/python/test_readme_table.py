"""The README's headline flight table cannot drift from the code (issue 24 part 5): its hover
row is flown again here exactly as scripts/demo flies it (FireFly, paper noise, seed 1, each
controller) and compared to two decimals, the ratio too."""
import re
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "python"))

from flatrate import sim  # noqa: E402


@pytest.mark.skipif(not sim.available(), reason="built without the plant (libflatrate_sim)")
def test_the_readme_hover_row_is_what_the_flights_give():
    row = re.search(r"^\| hover 60 s \| (.*) \|$", (REPO / "README.md").read_text(), re.M)
    assert row, "no hover row in README.md"
    cells = [c.strip() for c in row.group(1).split("|")]
    flown = {}
    for c in ("inversion", "se3", "cascade"):
        m = sim.fly("hover", controller=c, seed=1, noise=True)
        flown[c] = m
    want = [f"{100 * flown[c]['rms_position_error']:.2f} / {100 * flown[c]['max_position_error']:.2f}"
            for c in ("inversion", "se3", "cascade")]
    want.append(f"{flown['inversion']['rms_position_error'] / flown['se3']['rms_position_error']:.2f}")
    assert cells == want
