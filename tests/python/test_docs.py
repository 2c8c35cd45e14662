"""Docs that cannot drift (issue 24 part 5): every example in docs/c_api.md and docs/python.md
that is followed by an "Output:" block is compiled (C) or run (Python) from the repository root
and its output compared with the block, line for line."""
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("FLATRATE_BUILD_DIR", REPO / "build"))
EXAMPLE = re.compile(r"```(c|python)\n(.*?)```\s*\nOutput:\s*\n\s*```\n(.*?)```", re.S)


def examples(doc):
    text = (REPO / "docs" / doc).read_text()
    found = [(m.group(1), m.group(2), m.group(3)) for m in EXAMPLE.finditer(text)]
    assert found, f"no example with an Output block in docs/{doc}"
    return found


CASES = [(doc, i, ex) for doc in ("c_api.md", "python.md") for i, ex in enumerate(examples(doc))]


@pytest.mark.parametrize("doc, i, ex", CASES, ids=[f"{d}#{i}" for d, i, _ in CASES])
def test_doc_example_prints_what_the_doc_says(doc, i, ex, tmp_path):
    lang, code, expected = ex
    env = dict(os.environ, PYTHONPATH=str(REPO / "python"), FLATRATE_BUILD_DIR=str(BUILD))
    if lang == "c":
        if shutil.which("cc") is None or not (BUILD / "src" / "libflatrate_c.so").exists():
            pytest.skip("no C compiler or no libflatrate_c")
        src, exe = tmp_path / "example.c", tmp_path / "example"
        src.write_text(code)
        subprocess.run(["cc", "-std=c11", "-Wall", "-Wextra", "-Wpedantic", "-Werror", f"-I{REPO / 'include'}",
                        str(src), f"-L{BUILD / 'src'}", "-lflatrate_c", f"-Wl,-rpath,{BUILD / 'src'}", "-o", str(exe)],
                       check=True)
        cmd = [str(exe)]
    else:
        cmd = [sys.executable, "-c", code]
    r = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == expected.splitlines(), f"docs/{doc} example {i} prints:\n{r.stdout}"
