"""How many threads Pinocchio's parallel algorithms may use in this process.

OpenMP (libgomp, under ``rneaInParallel``, ``abaInParallel`` and ``computeCollisionsInParallel``)
is not fork-safe: a process forked after its parent ran a parallel region on several threads
hangs in its own first parallel region on several threads. A process-pool worker is such a
process when the parent ran a batch before starting the pool (a test session, a notebook).
``usable`` records when a batch starts threads; a process forked after that runs its batches
on one thread, which needs no thread of the runtime.
"""

from __future__ import annotations

import os

from armlaws.core.fields import Integer, require

# [threads] a batch may ask for: OpenMP runs a thousand, but a ModelPool of 100,000 crashes the
# process (a segmentation fault), and the bound keeps a typo from doing that.
MAX_THREADS = 256

_threads_started = False  # this process ran a parallel region on several threads
_forked_after = False  # this process was forked after its parent did


def _after_fork_in_child() -> None:
    global _forked_after
    _forked_after = _forked_after or _threads_started


os.register_at_fork(after_in_child=_after_fork_in_child)


def check_threads(threads) -> int:
    """``threads`` as an integer in [1, MAX_THREADS], or one line naming it (``ConfigError``)."""
    return require("threads", threads, Integer(lo=1, hi=MAX_THREADS))


def usable(threads: int) -> int:
    """The number of threads a batch may use here: ``threads`` (checked), or 1 in a process forked
    after its parent ran threads (module docstring)."""
    global _threads_started
    threads = check_threads(threads)
    if _forked_after:
        return 1
    if threads > 1:
        _threads_started = True
    return threads
