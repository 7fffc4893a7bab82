"""Shared fixtures: robots are loaded once per session (loading parses and checks the URDF)."""

from __future__ import annotations

import numpy as np
import pytest

from armlaws.sim.model.robot import Robot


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
    """The folder ``armlaws reproduce`` wrote (run once per session: about 20 s)."""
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
