"""``armlaws.hw.realtime.raise_priority``: the real-time scheduling class and locked memory a run's
loop asks for, and both given back by ``restore``."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from armlaws.hw.realtime import raise_priority


def locked_kib() -> int:
    """[KiB] this process's locked memory (``VmLck`` in /proc/self/status)."""
    return int(re.search(r"^VmLck:\s+(\d+) kB", Path("/proc/self/status").read_text(), re.M).group(1))


def test_priority_0_asks_for_nothing():
    before = os.sched_getscheduler(0)
    granted, restore = raise_priority(0)
    assert granted == "normal" and os.sched_getscheduler(0) == before
    restore()


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="Linux's /proc only")
def test_where_fifo_is_granted_the_memory_is_locked_until_restore():
    policy, unlocked = os.sched_getscheduler(0), locked_kib()
    granted, restore = raise_priority(10)
    if granted.startswith("normal"):
        restore()
        pytest.skip(f"this process may not raise its priority: {granted}")
    try:
        assert os.sched_getscheduler(0) == os.SCHED_FIFO
        if granted.endswith("memory locked"):
            assert locked_kib() > unlocked + 1024  # the pages it has (a test process: hundreds of MiB)
        else:  # refused beyond RLIMIT_MEMLOCK: the run goes on unlocked
            assert granted == "SCHED_FIFO 10"
    finally:
        restore()
    assert os.sched_getscheduler(0) == policy and locked_kib() == unlocked
