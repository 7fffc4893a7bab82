"""Run notebooks (jupytext percent files) top to bottom, cell by cell, in one process.

``python runner.py NOTEBOOK.py ...``: each notebook gets a fresh namespace and the working
directory of a fresh temporary folder; its code cells run in order, as Jupyter runs them, with
every ``print(...)  # -> VALUE`` line also writing a marked copy of what it printed to stderr
(``test_doc_examples.instrument``, the docs' convention). A notebook that raises stops there;
the next one still runs. One process for all of them: the imports (Pinocchio, meshcat,
matplotlib) are paid once.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
import traceback
from pathlib import Path

import jupytext

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "contracts"))
from test_doc_examples import instrument  # noqa: E402  (a test module, beside this folder)

MARK = "@@notebook@@"


def shown_prints(path) -> dict:
    """cell index -> the values its ``# ->`` comments show, for the code cells that have some."""
    out = {}
    for index, cell in enumerate(jupytext.read(path).cells):
        if cell.cell_type == "code":
            shown = instrument(cell.source)[1]
            if shown:
                out[index] = shown
    return out


def run(path: Path) -> None:
    notebook = jupytext.read(path)
    name = path.name
    here = os.getcwd()
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as folder:
        os.chdir(folder)
        namespace = {"__name__": "__main__"}
        try:
            for index, cell in enumerate(notebook.cells):
                if cell.cell_type != "code":
                    continue
                code, _ = instrument(cell.source)
                sys.stderr.write(f"{MARK} {name} cell {index}\n")  # the marked prints that follow are its
                exec(compile(code, f"{name} cell {index}", "exec"), namespace)
        except Exception:
            sys.stderr.write(f"{MARK} {name} error " + traceback.format_exc().replace("\n", "\\n") + "\n")
        finally:
            os.chdir(here)
    sys.stderr.write(f"{MARK} {name} seconds {time.perf_counter() - start:.2f}\n")


if __name__ == "__main__":
    for argument in sys.argv[1:]:
        run(Path(argument).resolve())
