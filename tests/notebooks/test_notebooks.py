"""The notebook course (notebooks/, jupytext percent files) runs top to bottom and prints what
its text says: every ``print(...)  # -> VALUE`` line of a code cell is checked as the docs'
examples are (tests/contracts/test_doc_examples.py: words exactly, numbers to the digits
shown). All notebooks run cell by cell in one child process (``runner.py``), in empty folders.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import jupytext
import pytest

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.py"))
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT / "tests" / "contracts"))
from runner import MARK, shown_prints  # noqa: E402  (beside this file)
from test_doc_examples import MARK as SHOWN  # noqa: E402
from test_doc_examples import agrees  # noqa: E402


@pytest.fixture(scope="module")
def executed(tmp_path_factory) -> dict:
    """notebook name -> {"cells": {cell index: {k: printed}}, "error": str or None, "seconds": float}.
    The notebooks' temporary folders (``tempfile``'s: the device notebook keeps its runs' folder for
    the exercises) go in pytest's, not in the machine's /tmp, where each run of the suite left one."""
    env = {**os.environ, "MPLBACKEND": "Agg", "TMPDIR": str(tmp_path_factory.mktemp("notebook-tmp"))}
    done = subprocess.run([sys.executable, str(HERE / "runner.py"), *map(str, NOTEBOOKS)], capture_output=True,
                          text=True, env=env, timeout=600)
    out, current, cell = {}, None, None
    for line in done.stderr.splitlines():
        if line.startswith(MARK):
            name, kind, rest = line[len(MARK) + 1:].split(" ", 2)
            entry = out.setdefault(name, {"cells": {}, "error": None, "seconds": None})
            current = entry
            if kind == "cell":
                cell = int(rest)
            elif kind == "error":
                entry["error"] = rest.replace("\\n", "\n")
            elif kind == "seconds":
                entry["seconds"] = float(rest)
        elif line.startswith(SHOWN) and current is not None:
            k, _, text = line[len(SHOWN):].partition(" ")
            current["cells"].setdefault(cell, {}).setdefault(int(k), text)
    assert done.returncode == 0, done.stderr[-2000:]
    return out


def test_there_is_a_course():
    assert [p.name[:2] for p in NOTEBOOKS] == ["01", "02", "03", "04", "05", "06", "07"]


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_the_notebook_runs_and_prints_what_its_text_says(executed, path):
    result = executed[path.name]
    assert result["error"] is None, f"{path.name} raised:\n{result['error']}"
    shown = shown_prints(path)
    assert sum(len(v) for v in shown.values()) >= 3, f"{path.name} checks fewer than 3 values"
    for cell, values in shown.items():
        printed = result["cells"].get(cell, {})
        for k, value in enumerate(values):
            assert k in printed, f"{path.name} cell {cell}: the print showing {value!r} did not run"
            assert agrees(printed[k], value), (f"{path.name} cell {cell}: printed {printed[k]!r}, "
                                               f"the comment shows {value!r}")
    assert result["seconds"] < 60, f"{path.name} took {result['seconds']} s"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_the_notebook_has_the_courses_shape(path):
    """It opens with a title and the hosted service's install cell, draws the arm in 3D (meshcat's
    static page inline) and ends with exercises."""
    cells = jupytext.read(path).cells
    assert cells[0].cell_type == "markdown" and cells[0].source.startswith("# ")
    code = [c.source for c in cells if c.cell_type == "code"]
    assert "pip\", \"install\"" in code[0] and "find_spec(\"armlaws\")" in code[0]
    assert any(re.search(r"display\(inline\(", source) for source in code), "no 3D view"
    assert cells[-1].cell_type == "markdown" and "## Exercises\n" in cells[-1].source, "no exercises at the end"
