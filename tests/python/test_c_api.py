"""The C ABI through ctypes (python/flatrate)."""
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "python"))

import flatrate  # noqa: E402


def test_version_is_semver():
    assert re.fullmatch(r"\d+\.\d+\.\d+", flatrate.version())


def test_status_names_match_the_c_header():
    assert flatrate.status_name(0) == "ok"
    assert flatrate.status_name(-1) == "invalid argument"
    assert flatrate.status_name(-99) == "internal error"
    assert flatrate.status_name(777) == "unknown status"


def test_check_raises_on_errors_only():
    assert flatrate.check(0) == 0
    assert flatrate.check(1) == 1
    try:
        flatrate.check(-2)
    except flatrate.FlatrateError as e:
        assert e.status == -2
    else:
        raise AssertionError("check(-2) did not raise")
