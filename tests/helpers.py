"""Helpers several test modules share (fixtures live in conftest.py)."""

from __future__ import annotations

import os
import shutil
import textwrap
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from armlaws.lab.cli import main

# [periods] the supervisor's tolerance for runs on the twin's pty whose promise is not that stop
# (``--max-missing``; 2 by default): on this virtual machine, under the suite's load, a reply now and
# then comes 9 ms or more after its request, two periods in a row without a reading at 5 ms
# (docs/hardware.md, the device interface): every run on the twin's pty that is meant to run to its
# end passes it. The tests of that stop keep the default.
PTY_MAX_MISSING = 4
PTY_MISSING = ["--max-missing", str(PTY_MAX_MISSING)]
# what a run on the twin's pty ends with when the machine stalled it past a tolerance: the twin's own
# watchdog (no COMMAND for 3 periods, 15 ms; .ci/run at 9455d78 saw it at t=0.015 s of a 0.5 s run),
# the firmware twin's watchdog during homing (no REQUEST for 3 periods; seen under
# OPENBLAS_CORETYPE=Haswell beside both workers), or the supervisor's missing readings (exit status 5
# each time)
STALLED = ("the device reports watchdog", "homing failed: status watchdog", "no reading from the device for")


def unless_stalled(attempt, tries: int = 2):
    """``attempt(n)`` -> (exit status, stdout, stderr) of a run on the twin's pty whose promise is not
    a timing stop, made once more (up to ``tries`` times in all, n = 1, 2, ...) while the machine
    stopped it so (``STALLED``); the last attempt's outcome. ``attempt`` clears what an earlier one
    wrote, or writes elsewhere by n."""
    for n in range(1, tries + 1):
        code, out, err = attempt(n)
        if not (code == 5 and any(s in err for s in STALLED)):
            break
    return code, out, err


def run_on_twin_pty(capture, out, *argv):
    """``armlaws run --device twin ARGV --out OUT`` in this process (``cli``), the twin on its pty, with
    ``PTY_MISSING`` and made once more, into an emptied ``out``, after a stall (``unless_stalled``):
    (exit status, stdout, stderr)."""
    def attempt(n):
        if n > 1:
            shutil.rmtree(out, ignore_errors=True)
        return cli(capture, "run", "--device", "twin", *argv, *PTY_MISSING, "--out", str(out))

    return unless_stalled(attempt)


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


def fake_distribution(site, module: str, source: str, group: str, entry: str) -> None:
    """Install ``module`` (its ``source``) in ``site`` as pip leaves a distribution of that name:
    the module, its ``METADATA`` and an ``entry_points.txt`` declaring ``entry`` (``name =
    module:attribute``) in the entry-point ``group`` (``armlaws.laws``, ``armlaws.perturbations``);
    a process with ``site`` on its ``PYTHONPATH`` finds it as a plug-in."""
    (site / f"{module}.py").write_text(textwrap.dedent(source))
    info = site / f"{module}-0.1.dist-info"
    info.mkdir(exist_ok=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {module}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[{group}]\n{entry}\n")


def site_env(site) -> dict:
    """The environment of a command that finds the plug-ins ``fake_distribution`` put in ``site``."""
    return {**os.environ, "PYTHONPATH": str(site), "MPLBACKEND": "Agg"}


def armlaws_with(forked, args, site, cwd, timeout: float = 300.0):
    """``python -m armlaws.lab.cli ARGS`` in ``cwd`` with ``site``'s plug-ins, in a process of its
    own forked from the suite's interpreter that has the heavy libraries imported
    (tests/forked.py; the ``forked`` fixture): returncode, stdout, stderr."""
    return forked.run_module("armlaws.lab.cli", args, cwd, timeout, env=site_env(site))


# A plug-in law's module for fake_distribution (format it with the law's ``name`` and its one
# ``flag``): a P law, u_c = q_ref + q_pos (q_ref - q), that leaves ``imported-<name>`` in the
# command's folder when imported (proof of the import).
DEMO_LAW = '''
"""A demo law: u_c = q_ref + q_pos (q_ref - q)."""
import pathlib
pathlib.Path("imported-{name}").write_text("imported")  # in the command's folder: proof of the import
from dataclasses import dataclass
import numpy as np
from armlaws.ctrl.auxiliary import AuxiliaryLaw
from armlaws.core.fields import Number, Settings, setting


@dataclass(frozen=True)
class DemoSettings(Settings):
    q_pos: float = setting(3.0, unit="1/s^2", check=Number(lo=0.0), flag="{flag}", help="position weight")


class Demo(AuxiliaryLaw):
    """P only: u_c = q_ref + q_pos (q_ref - q)."""

    name = "{name}"
    settings_class = DemoSettings

    def __init__(self, settings=DemoSettings()):
        self.settings = settings

    def reset(self, q0, v0):
        pass

    def update(self, t, q, v, q_ref):
        return q_ref + self.settings.q_pos * (q_ref - q)

    def describe(self):
        return {{"q_pos": self.settings.q_pos}}
'''
