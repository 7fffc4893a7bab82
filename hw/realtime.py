"""Real-time helpers: a line's byte times, sleep-then-spin to a deadline, and a real-time
scheduling class for the loop's process when the system grants it.

``SCHED_FIFO`` (Linux, man 7 sched) lets a ready process run before every normal one, so on a
loaded machine the runtime and the twin are not left waiting behind other work for tens of
milliseconds (longer than the device watchdog's 3 periods). Both sleep most of each period, so
they take little from the others. Refused (no privilege, not Linux): the run goes on under the
normal scheduler, and the log says so.
"""

from __future__ import annotations

import contextlib
import gc
import os
import time


def raise_priority(priority: int) -> tuple:
    """Ask for ``SCHED_FIFO`` at ``priority`` (1-99; 0 asks nothing).

    Returns ``(what was granted, as text; restore())``.
    """
    if priority <= 0 or not hasattr(os, "sched_setscheduler"):
        return "normal", lambda: None
    try:
        policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, PermissionError) as exc:
        return f"normal (SCHED_FIFO refused: {exc.strerror or exc})", lambda: None

    def restore():
        try:
            os.sched_setscheduler(0, policy, param)
        except OSError:
            pass

    return f"SCHED_FIFO {priority}", restore


def wire_time(n_bytes: int, baud: float) -> float:
    """[s] ``n_bytes`` take on a serial line at ``baud`` bit/s (8N1: 10 bits a byte)."""
    return 10.0 * n_bytes / baud


def sleep_until(deadline: float, spin: float = 0.0) -> None:
    """Sleep until ``time.monotonic()`` reaches ``deadline`` [s]; the last ``spin`` [s] busy-wait."""
    now = time.monotonic()
    if deadline - now > spin:
        time.sleep(deadline - now - spin)
    while time.monotonic() < deadline:
        pass


class WallClock:
    """The monotonic clock and sleep-then-spin: what a run on a device keeps time with."""

    @staticmethod
    def now() -> float:
        return time.monotonic()

    @staticmethod
    def sleep_until(deadline: float, spin: float = 0.0) -> None:
        sleep_until(deadline, spin)


class VirtualClock:
    """A clock that moves only when waited on: ``sleep_until`` jumps to the deadline at once. With an
    in-process device (``armlaws.emu.loopback``) a run is then deterministic and takes no wall time."""

    def __init__(self, start: float = 0.0):
        self.t = float(start)

    def now(self) -> float:
        return self.t

    def sleep_until(self, deadline: float, spin: float = 0.0) -> None:
        self.t = max(self.t, float(deadline))


@contextlib.contextmanager
def collector_paused():
    """No garbage collection inside the block: what exists is frozen (never scanned again) and the
    collector is off, so no collection (tens of milliseconds in a large process) lands in a control
    period. No collection first: in a process forked from a large one (a test session) a full one
    scans, and copies, the whole inherited heap, which can take longer than a period's budget."""
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        gc.enable()
        gc.unfreeze()
