"""Helpers several test modules share (fixtures live in conftest.py)."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from armlaws.lab.cli import main


class CountingExecutor(ThreadPoolExecutor):
    """A thread pool that counts what it is asked to run (sweeps: which points were resubmitted)."""

    def __init__(self, max_workers: int = 2):
        super().__init__(max_workers=max_workers)
        self.submitted = 0

    def submit(self, fn, *args, **kwargs):
        self.submitted += 1
        return super().submit(fn, *args, **kwargs)


def cli(capsys, *argv):
    """``armlaws ARGV`` in this process: (exit status, stdout, stderr); usage errors included."""
    try:
        code = main(list(argv))
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def one_error(err: str, command: str) -> str:
    """The one line ``armlaws COMMAND`` printed on stderr for bad input (asserted: one line, no traceback)."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"armlaws {command}: error: "), err
    assert "Traceback" not in err
    return lines[0]


# -- the package's layers (tests/contracts/test_layers.py checks their imports) ---------------------

ROOT = Path(__file__).resolve().parents[1]
LAYERS = {"core": 0, "urdf": 1, "sim": 2, "ctrl": 3, "viz": 3, "ident": 3, "hw": 4, "emu": 5, "lab": 6,
          "gym": 7, "api": 8}
FRONT = "api"  # the folder that installs as the package armlaws itself


def modules() -> dict:
    """``armlaws.<layer>.<...>`` -> source file, for every module of every layer folder."""
    out = {}
    for layer in LAYERS:
        for path in sorted((ROOT / layer).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            if parts[0] == FRONT:
                parts = parts[1:]
            out[".".join(["armlaws", *parts])] = path
    return out
