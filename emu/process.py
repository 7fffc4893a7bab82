"""An emulated device (the twin, the ED-MK4 emulator) in a process of its own, and its signals.

``serve(device, announce, duration)`` runs an emulated device in the foreground until
``duration``, SIGTERM or Ctrl-C, and closes it (its log's last line). ``DeviceProcess`` forks a
child that builds the device and serves it: the parent learns its port through a pipe and ends
it with ``stop()``, or the interpreter does at its exit (a daemonic child: a parent that left
without ``stop()``, on an exception, does not wait for it forever); the child also ends by
itself if its parent dies (``armlaws.core.orphans.exit_with_parent`` finds it within
``orphans.POLL_INTERVAL``), so no emulator outlives the runtime that started it. Its own safety
comes first: the device serves on until it is idle (its watchdog turns the outputs off
``protocol.WATCHDOG_PERIODS`` periods after the last COMMAND), logs why it ends and closes its log;
only a device that does not get there within ``ORPHAN_GRACE`` is ended where it stands.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading

from armlaws.core import exits, orphans, stops
from armlaws.core.errors import ArmlawsError, ConfigError
from armlaws.hw.device import DeviceError, Ending

START_TIMEOUT = 60.0  # [s] for a child to build its device and open its port
ORPHAN_GRACE = 2.0  # [s] an orphaned child waits this long at most for its device to end by itself


def serve(device, announce=None, duration: float | None = None, stop=None) -> int | None:
    """Serve ``device`` (``banner()``, ``log()``, ``port``, ``serve(duration, stop)``, ``close()``)
    until ``duration`` [s], ``stop()`` is true, SIGTERM, SIGHUP or Ctrl-C; ``announce(port)``
    first. Returns None when the duration or ``stop`` ended it, else the stop's exit status
    (``armlaws.core.exits``), or 2 (``BAD_INPUT``) when its log could not be written
    (``log_error``: the device served on without it); the device is closed (its outputs off, its
    log ended) either way."""
    device.log(device.banner())
    status = None
    try:
        with stops.on_signals():
            if announce is not None:
                announce(device.port)
            device.serve(duration, stop)
    except (stops.Stopped, KeyboardInterrupt) as exc:
        status = stops.exit_status(exc)
        device.log(f"stopped by {exc if isinstance(exc, stops.Stopped) else 'Ctrl-C (SIGINT)'}")
    except Exception as exc:  # noqa: BLE001 - a fault of the emulation itself: one line and its log, no traceback
        what = f"{type(exc).__name__}: {exc}"
        device.log(f"failed: {what}")
        label = getattr(device, "label", "emulated device")
        raise DeviceError(f"the {label} failed while serving ({what}); its outputs are off") from None
    finally:
        device.close()
    if status is None and getattr(device, "log_error", None) is not None:
        return exits.BAD_INPUT
    return status


def _child(make, conn, parent_pid: int, duration) -> None:
    # no emulator outlives the process that started it, and none ends before its own safe state:
    # the watching thread asks the serving one to end once idle, and waits for it (module docstring)
    orphaned, closed = threading.Event(), threading.Event()
    orphans.exit_with_parent(parent_pid, before_exit=lambda: (orphaned.set(), closed.wait(ORPHAN_GRACE)))
    stops.release_in_child()  # the parent held the stop signals while it forked
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's: it stops the child itself
    try:
        try:
            device = make()
            device.report_log_error = False  # the parent says it, with its own outputs (``log_problem``)
        except ArmlawsError as exc:  # bad input: the parent reports it in one line
            conn.send(("error", str(exc)))
            return
        except Exception as exc:  # noqa: BLE001 - reported to the parent in one line
            conn.send(("error", f"{type(exc).__name__}: {exc}"))
            return

        def stop():
            if orphaned.is_set() and device.idle():
                device.log("the process that started it ended, and the outputs are off: serving stops")
                return True
            return False

        try:
            serve(device, lambda port: conn.send(("port", port)), duration, stop)
        except DeviceError:  # its log says why; the parent reports the device's silence in one line
            raise SystemExit(exits.DEVICE) from None
        finally:
            closed.set()
        if getattr(device, "log_error", None) is not None:
            conn.send(("log_error", device.log_error))
            raise SystemExit(exits.BAD_INPUT)  # the child's exit code: its parent learns it from stop()
    except (KeyboardInterrupt, stops.Stopped, BrokenPipeError):
        # a stop that reaches the child before serve() takes the signals, or a parent that left (its
        # pipe closed): the parent reports its own stop; the child ends without a word
        pass


class DeviceProcess:
    """An emulated device in a forked child: ``port``, ``pid``, ``alive()``, ``stop()``.

    Parameters
    ----------
    make : callable
        ``() -> device``, called in the child (the plant is built there).
    duration : float, optional
        [s] the child ends by itself after this long (default: when stopped, or its parent ends).
    name : str
        How it is named in messages.
    """

    def __init__(self, make, duration: float | None = None, name: str = "emulated device"):
        ctx = multiprocessing.get_context("fork")
        here, there = ctx.Pipe(duplex=False)
        self._messages = None  # what the child says after its port: its log's problem, if any
        self.log_problem = None  # one line: the child's log could not be written (read by ``stop``)
        self.process = ctx.Process(target=_child, args=(make, there, os.getpid(), duration),
                                   name="armlaws-device", daemon=True)  # ended at the parent's exit too
        with stops.held():  # a stop arriving mid-fork is raised after it, here
            self.process.start()
        there.close()
        try:
            if not here.poll(START_TIMEOUT):
                raise DeviceError(f"the emulated device did not open its port within {START_TIMEOUT:g} s")
            try:
                what, value = here.recv()
            except EOFError:
                self.process.join(1.0)
                raise DeviceError("the emulated device ended before opening its port "
                                  f"(exit status {self.process.exitcode})") from None
            if what == "error":
                raise ConfigError(f"{name}: {value}")
        except BaseException:  # its refusal, or a stop (SIGTERM, Ctrl-C) while it starts: no child is left
            here.close()
            self.stop()
            raise
        self._messages = here
        self.port = value
        self.pid = self.process.pid

    def alive(self) -> bool:
        return self.process.is_alive()

    def stop(self, timeout: float = 2.0) -> int | None:
        """End the child (SIGTERM, then SIGKILL after ``timeout`` [s]); its exit status (with 2,
        ``log_problem`` is the line saying why its log could not be written)."""
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(timeout)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(timeout)
        messages, self._messages = self._messages, None
        if messages is not None:
            try:
                while messages.poll():
                    what, value = messages.recv()
                    if what == "log_error":
                        self.log_problem = value
            except (EOFError, OSError):  # a child that ended mid-message: its exit status says enough
                pass
            finally:
                messages.close()
        return self.process.exitcode

    def ending(self, timeout: float = 2.0):
        """``stop()`` as a device kind's ``stop`` returns it: an ``armlaws.hw.device.Ending``."""
        status = self.stop(timeout)
        return Ending(status, self.log_problem if status == exits.BAD_INPUT else None)
