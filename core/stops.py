"""Signals that stop a command, and where it was when they came.

SIGTERM and SIGHUP become ``Stopped`` in the main thread (SIGINT, Ctrl-C, is Python's
``KeyboardInterrupt``): the exception unwinds through the command, so every file being
written is removed from its temporary name (``armlaws.core.io.atomic``), the files already
complete stay, worker processes end, and the command line says in one line where it stopped
and exits with 128 + the signal's number (143, 129; 130 for Ctrl-C).

Where: each stage of a command runs in ``stage("writing the outputs to out")``; the innermost
stage an interruption passes through is recorded on it (``where(exc)``). No state is kept
outside the exception.
"""

from __future__ import annotations

import contextlib
import signal
import threading

from armlaws.core import exits

# Signals that stop a command cleanly (SIGINT is KeyboardInterrupt: the same path).
STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


class Stopped(BaseException):
    """A stop signal arrived (``signum``).

    A ``BaseException``, as ``KeyboardInterrupt``: code that records or converts ``Exception``
    (a failed sweep point, a viewer that cannot start) must not swallow a stop.
    """

    def __init__(self, signum):
        self.signum = signum
        super().__init__(signal.Signals(signum).name)


@contextlib.contextmanager
def on_signals():
    """Turn STOP_SIGNALS into ``Stopped`` (and Ctrl-C into ``KeyboardInterrupt``, as Python's own
    handler does) in the main thread for the duration of the block; a second signal of any of them
    during the cleanup is ignored (the cleanup must finish). Blocks nest (a
    command, and the device runtime inside it): after a stop the handlers stay ignoring until the
    outermost block ends, so no cleanup on the way out is interrupted. Outside the main thread
    (where Python handles no signals) the block runs as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    fired = []
    # Ctrl-C too, where it raises KeyboardInterrupt (not where a child ignores it): after any of
    # them the others are ignored as well, so a Ctrl-C cannot cut a SIGTERM's cleanup, nor a SIGTERM a Ctrl-C's
    ctrl_c = signal.getsignal(signal.SIGINT)
    handled = (*STOP_SIGNALS, signal.SIGINT) if ctrl_c is signal.default_int_handler or \
        getattr(ctrl_c, "_armlaws_stop", False) else STOP_SIGNALS

    def stop(signum, frame):
        for sig in handled:
            signal.signal(sig, signal.SIG_IGN)
        fired.append(signum)
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise Stopped(signum)

    previous = {sig: signal.signal(sig, stop) for sig in handled}
    outermost = not any(getattr(h, "_armlaws_stop", False) for h in previous.values())
    stop._armlaws_stop = True
    try:
        yield
    finally:
        if outermost or not fired:
            for sig, handler in previous.items():
                signal.signal(sig, handler)


@contextlib.contextmanager
def stage(name: str):
    """Run a block as the stage ``name`` ("running the experiment"): a stop or an interruption
    passing through it is marked with it, unless an inner stage marked it first."""
    try:
        yield
    except (Stopped, KeyboardInterrupt) as exc:
        if getattr(exc, "stage", None) is None:
            exc.stage = name
        raise


def where(exc) -> str:
    """``" while <stage>"`` of a stop or interruption, or ``""`` when it came outside any stage."""
    name = getattr(exc, "stage", None)
    return f" while {name}" if name else ""


def exit_status(exc) -> int:
    """128 + the signal's number: 143 for SIGTERM, 129 for SIGHUP, 130 for Ctrl-C (``armlaws.core.exits``)."""
    return exits.signal_status(exc.signum if isinstance(exc, Stopped) else signal.SIGINT)


@contextlib.contextmanager
def held():
    """Hold the stop signals (and Ctrl-C) for the block, where one would be lost: a fork (raised
    inside the interpreter's fork hooks, it is ignored), a garbage collection (raised inside a
    finalizer, it is ignored), or the import of a library that catches every exception of its own
    imports (trimesh). A signal that comes is recorded, and acted on
    as its own handler would once the block has ended; a child forked inside the block takes the
    signals' default actions again (``release_in_child``). Outside the main thread the block runs
    as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending = []
    previous = {sig: signal.signal(sig, lambda signum, frame: pending.append(signum)) for sig in HELD}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if pending:
        signum = pending[0]
        handler = previous[signum]
        if callable(handler):
            handler(signum, None)  # a stop's Stopped, Ctrl-C's KeyboardInterrupt
        elif handler == signal.SIG_DFL:
            signal.raise_signal(signum)


def release_in_child() -> None:
    """In a child forked inside ``held``: the signals' default actions (the parent's recording
    handlers are copied into the child, and would keep a stop from ending it)."""
    for sig in HELD:
        signal.signal(sig, signal.SIG_DFL)


HELD = (*STOP_SIGNALS, signal.SIGINT)
