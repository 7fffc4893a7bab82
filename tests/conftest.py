"""Shared fixtures: robots are loaded once per session (loading parses and checks the URDF).

The suite runs on two workers (pytest-xdist, ``--dist loadgroup`` in pyproject.toml): the tests
that read ``armlaws reproduce``'s folder share one worker, so the reproduction runs once, and
the tests that keep wall-clock time against a device (a twin on a pty, the ED-MK4 emulator, a
command's signals) share one, so no two of them compete for the cores' real-time scheduling.
"""

from __future__ import annotations

import inspect
import os
import signal
import sys
from pathlib import Path

import pytest

# One BLAS thread per test process, and for the commands the tests start, as a command has: this
# import runs armlaws.lab.cli.one_blas_thread, before numpy loads OpenBLAS (it imports no numpy; a
# count the caller set stands). The suite runs a worker per core, and OpenBLAS's own threads on
# these tests' small matrices only contend with the other worker's.
import armlaws.lab.cli  # noqa: F401

BLAS_LOADED_EARLY = "numpy" in sys.modules  # a plug-in imported it first: then the limit is threadpoolctl's

import numpy as np  # noqa: E402

from armlaws.sim.model.robot import Robot  # noqa: E402

if BLAS_LOADED_EARLY and os.environ.get("OPENBLAS_NUM_THREADS") == "1":
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")

# A shell starts a background job (``pytest &`` without job control) with SIGINT ignored, and an
# ignored signal stays ignored in every child: the commands these tests start would then never
# see the Ctrl-C the tests send them (Python installs its handler only where SIGINT is not
# ignored). The suite restores Python's own handler, so its children start with the default.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

# the test files whose runs keep time against a device or a child process in wall-clock time
WALL_CLOCK = {"test_device_runtime.py", "test_device_cli.py", "test_device_mk4.py", "test_hostile_signals.py",
              "test_fuzz_device_path.py"}


# module- and session-scoped fixtures cheap enough to build on each worker (a robot loads in 0.1 s,
# the forking interpreter of tests/forked.py starts in 0.5 s)
CHEAP = {"ed7220c", "ed7220c_full", "forked"}
# shared fixtures whose tests join a named group: the notebooks' run includes the device notebook's twin,
# and the firmware's tests run it in emulation against the host in real time (a homing beside the other
# wall-clock tests hit the firmware's watchdog in CI)
GROUP_OF = {"executed": "wall-clock", "avr_build": "wall-clock"}
HERE = Path(__file__).resolve().parent


def _shared_fixture(item):
    """The first module- or session-scoped fixture of the suite's own (not pytest's) that ``item``
    uses and that is not ``CHEAP``: its name and where it is defined, or None."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return None
    for name in info.names_closure:
        defs = info.name2fixturedefs.get(name)
        if not defs or name in CHEAP or defs[-1].scope not in ("module", "package", "session"):
            continue
        where = Path(inspect.getfile(defs[-1].func)).resolve()
        if where.is_relative_to(HERE):
            return name, where
    return None


def pytest_collection_modifyitems(config, items):
    """Tests that share an expensive fixture share a worker, so it is built once, not once per
    worker (the notebooks' run was built on each worker, and once more for the device notebook);
    the tests that keep wall-clock time share one too.

    The tests marked slow go first (the rest keep their order): xdist hands out the groups, largest
    first, then single tests in this order, so a test of tens of seconds (the 20 pick-and-place
    runs) starts while the other workers still have work, not as the last one running alone."""
    for item in items:
        shared = _shared_fixture(item)
        if shared is not None:
            name, where = shared
            group = GROUP_OF.get(name, "reproduced" if name == "reproduced" else f"{where.relative_to(HERE)}:{name}")
            item.add_marker(pytest.mark.xdist_group(group))
        elif item.path.name in WALL_CLOCK:
            item.add_marker(pytest.mark.xdist_group("wall-clock"))
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)  # stable: slow ones first


@pytest.fixture(scope="session")
def forked():
    """The forking interpreter of tests/forked.py, one per worker: a source or a command run in a
    child of it does not pay the heavy libraries' import (about 0.7 s a process)."""
    from forked import Forked

    parent = Forked()
    yield parent
    parent.close()


@pytest.fixture(scope="session")
def ed7220c():
    """The paper's 4-joint ED7220C (wrist roll locked)."""
    return Robot.from_urdf()


@pytest.fixture(scope="session")
def ed7220c_full():
    """The 5-joint ED7220C (nothing locked)."""
    return Robot.from_urdf(locked=())


@pytest.fixture
def rng():
    return np.random.default_rng(0)


@pytest.fixture(scope="session")
def reproduced(tmp_path_factory):
    """The folder ``armlaws reproduce`` wrote (run once per session: about 45 s on 2 shared cores)."""
    from armlaws.lab.studies.reproduce import reproduce

    out = tmp_path_factory.mktemp("reproduce")
    reproduce(out)
    return out


@pytest.fixture
def still_running():
    """``still_running(processes, timeout)``: which of these psutil processes still run after
    waiting up to ``timeout`` [s]; a zombie (ended, not yet reaped by whoever adopted it) has
    ended."""
    import time

    import psutil

    def running(p):
        try:
            return p.status() != psutil.STATUS_ZOMBIE
        except psutil.NoSuchProcess:
            return False

    def wait(processes, timeout):
        deadline = time.monotonic() + timeout
        while any(map(running, processes)) and time.monotonic() < deadline:
            time.sleep(0.05)
        return [p for p in processes if running(p)]

    return wait
