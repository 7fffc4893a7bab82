"""The device end of an emulated serial line: a pseudo-terminal, its line timing, its event loop.

The twin (``armlaws.emu.twin``) and the ED-MK4 emulator
(``armlaws.emu.mk4_emulator``) are each a device behind a pseudo-terminal
(``armlaws.emu.pseudo_terminal``) that answers what arrives, in real time on the
monotonic clock. ``EmulatedPort`` is what they share:

- the line out: ``queue(data, at)`` releases bytes once the line is free after ``at`` [s] and
  their characters' time at ``baud`` has passed (10 bits a byte, 8N1), in order; ``flush()``
  writes what is due;
- the loop (``serve``): per turn ``tick(now)`` (the device's own dynamics), ``flush()``, then a
  wait for the earliest of ``next_wake(now)``, the next release and arriving bytes, which go to
  ``receive(data, arrived)`` with the instant they were read. A wait for a release sleeps in
  ``select`` and busy-waits its last ``spin`` seconds, so a reply leaves when it is due, not
  when the scheduler's timer fires; the garbage collector is frozen and disabled while it serves (a
  full collection takes tens of milliseconds, longer than a watchdog's 3 periods), and collects
  what was made since once a second while ``idle()``;
- the log (one line per event, flushed as written) and ``close()``. A log that cannot be written
  (a full disk) is closed and the device goes on without it: its safety (the watchdog, outputs off)
  never waits on a file. One line on stderr says so, ``log_error`` keeps it, and ``serve`` in
  ``armlaws.emu.process`` ends with exit status 2 for it.
"""

from __future__ import annotations

import gc
import os
import select
import sys
import time

from armlaws.core import stops
from armlaws.core.io.atomic import open_log
from armlaws.emu.pseudo_terminal import open_pair
from armlaws.hw.realtime import collector_paused, raise_priority, wire_time

IDLE_COLLECT = 1.0  # [s] between garbage collections while the device is idle


class EmulatedPort:
    """A device on the master end of a new pseudo-terminal pair (module docstring).

    Parameters
    ----------
    baud : float
        [bit/s] the line speed it emulates.
    log : str or Path, optional
        Its log file (default: none).
    spin : float
        [s] busy-wait this long before a release instead of sleeping.
    priority : int
        SCHED_FIFO priority while it serves, if granted (0: the normal scheduler).
    """

    idle_wake = 0.01  # [s] the longest wait when nothing is due
    report_log_error = True  # a log that cannot be written is said on stderr, in one line
    label = "device"  # what its messages call it

    def __init__(self, baud: float, log=None, spin: float = 2e-4, priority: int = 0):
        self.baud, self.spin, self.priority = baud, float(spin), int(priority)
        self._log = open_log(log) if log is not None else None  # lives with the device
        self.log_path = None if log is None else str(log)
        self.log_error = None  # the line saying the log could not be written, once it could not
        self.master, self._slave, self.port = open_pair()
        self.outbox = []  # (release time [s], bytes), in release order
        self.line_out = 0.0  # [s] when the outgoing line is free
        self.t0 = time.monotonic()

    # -- what a device defines -------------------------------------------------------------

    def tick(self, now: float) -> None:
        """The device's own dynamics up to ``now`` [s]."""

    def next_wake(self, now: float) -> float:
        """[s] the next instant the device must act by itself (a move, a watchdog)."""
        return now + self.idle_wake

    def receive(self, data: bytes, arrived: float) -> None:
        """Bytes read from the line at ``arrived`` [s]."""

    def idle(self) -> bool:
        """True while no run is on (the garbage collector may run then)."""
        return True

    def summary(self) -> str:
        """The last line of the log."""
        return ""

    def banner(self) -> str:
        return f"{type(self).__name__} on {self.port} at {self.baud} bit/s"

    # -- the log and the clock -------------------------------------------------------------

    def now(self) -> float:
        """[s] since the device started."""
        return time.monotonic() - self.t0

    def log(self, text: str) -> None:
        if self._log is not None:
            try:
                self._log.write(f"{self.now():10.4f} s  {text}\n")
            except OSError as exc:
                self._drop_log(exc)

    def _drop_log(self, exc: OSError) -> None:
        """Close a log that cannot be written and go on without it (module docstring)."""
        log, self._log = self._log, None
        try:
            log.close()
        except OSError:
            pass
        self.log_error = (f"the {self.label}'s log {self.log_path!r} cannot be written "
                          f"({exc.strerror or exc}): it ends there, the {self.label} goes on without it")
        if self.report_log_error:  # else its owner says it (a device's child: its parent, once)
            print(f"armlaws: {self.log_error}", file=sys.stderr, flush=True)

    # -- the line out ------------------------------------------------------------------------

    def queue(self, data: bytes, at: float) -> float:
        """Send ``data`` once the line is free after ``at`` [s]; returns its release time [s]."""
        release = max(at, self.line_out) + wire_time(len(data), self.baud)
        self.line_out = release
        self.outbox.append((release, data))
        return release

    def flush(self) -> int:
        """Write the bytes that are due; how many writes went out."""
        now, sent = self.now(), 0
        while self.outbox and self.outbox[0][0] <= now:
            try:
                os.write(self.master, self.outbox[0][1])
            except BlockingIOError:  # the pty's buffer is full: the host is not reading
                break
            self.outbox.pop(0)
            sent += 1
        return sent

    # -- the loop ----------------------------------------------------------------------------

    def serve(self, duration: float | None = None, stop=None) -> None:
        """Serve until ``duration`` [s] since start, ``stop()`` is true, or a signal's exception."""
        granted, restore = raise_priority(self.priority)
        self.log(f"scheduler: {granted}")
        collected = self.now()
        try:
            with collector_paused():
                while duration is None or self.now() < duration:
                    if stop is not None and stop():
                        break
                    now = self.now()
                    self.tick(now)
                    self.flush()
                    wake = self.next_wake(now)
                    release = self.outbox[0][0] if self.outbox else wake
                    if self.idle() and now - collected > IDLE_COLLECT:
                        # what was made since the freeze, while no run waits on it; a stop signal
                        # landing in a finalizer the collection runs would be ignored and lost there
                        with stops.held():
                            gc.collect()
                        collected = now
                    self._wait(min(wake, release), self.spin if release <= wake else 0.0)
        finally:
            restore()

    def _wait(self, wake: float, spin: float) -> None:
        """Until ``wake`` [s] or bytes arrive (then ``receive``), the last ``spin`` [s] busy."""
        try:
            ready = select.select([self.master], [], [], max(0.0, wake - spin - self.now()))[0]
        except InterruptedError:
            return
        if not ready:
            while self.now() < wake:  # the last ``spin`` seconds: busy, but bytes still end the wait
                if select.select([self.master], [], [], 0.0)[0]:
                    ready = True
                    break
            if not ready:
                return
        try:
            data = os.read(self.master, 4096)
        except BlockingIOError:
            return
        except OSError:  # EIO: no process has the slave open (cannot happen while the device holds it)
            time.sleep(min(self.idle_wake, 1e-3))
            return
        if data:
            self.receive(data, self.now())

    def close(self) -> None:
        """Log the summary, close both ends of the pair and the log; safe to call twice."""
        if self._log is not None:
            self.log("end: " + self.summary())
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
        self.master = self._slave = -1
        if self._log is not None:
            try:
                self._log.close()
            except OSError as exc:  # its last line's flush
                self._drop_log(exc)
            self._log = None
