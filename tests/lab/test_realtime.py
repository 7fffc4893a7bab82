"""``armlaws.hw.realtime.raise_priority``: the real-time scheduling class a run's loop asks for,
given back by ``restore``."""

from __future__ import annotations

import os

from armlaws.hw.realtime import raise_priority


def test_priority_0_asks_for_nothing():
    before = os.sched_getscheduler(0)
    granted, restore = raise_priority(0)
    assert granted == "normal" and os.sched_getscheduler(0) == before
    restore()


def test_fifo_granted_or_refused_in_one_text_and_given_back():
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    granted, restore = raise_priority(10)
    try:
        if granted.startswith("normal"):  # refused (no privilege): the run goes on under the normal scheduler
            assert granted.startswith("normal (SCHED_FIFO refused: ") and os.sched_getscheduler(0) == policy
        else:
            assert granted == "SCHED_FIFO 10" and os.sched_getscheduler(0) == os.SCHED_FIFO
            assert os.sched_getparam(0).sched_priority == 10
    finally:
        restore()
    assert os.sched_getscheduler(0) == policy and os.sched_getparam(0) == param
