"""Child processes that end when the process that started them ends, however it ends.

A sweep's pool workers, the meshcat server and the H-infinity synthesis child must not outlive
the ``armlaws`` process that started them (SIGKILL, SIGTERM, SIGHUP, a crash): nothing runs
their parent's cleanup then. Two mechanisms, each where it works:

- ``exit_with_parent``: a daemon thread in the child polls ``os.getppid()`` and ends the
  child (``os._exit``) once it differs from the parent's pid, i.e. the parent died and the
  child was re-parented. It does not depend on which thread of the parent started the child,
  nor on the start method (fork, spawn, ``subprocess``); it needs the child to run Python
  bytecode now and then (the GIL): a C call that holds the GIL for long delays it.
- ``die_with_thread``: Linux's ``PR_SET_PDEATHSIG``. The kernel signals the child when the
  *thread* that forked it ends (man 2 prctl: "the parent thread"), not when the process does,
  so it suits a child forked by a thread that waits for it (the synthesis child), not a pool
  worker started by whichever thread submitted first. It works inside C code (the kernel
  delivers SIGKILL). Elsewhere than Linux it does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys
import threading
import time

POLL_INTERVAL = 0.2  # [s] how often an orphan checks its parent: it ends within this time
_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def exit_with_parent(parent_pid: int, interval: float = POLL_INTERVAL, status: int = 1,
                     before_exit=None) -> None:
    """End this process, within ``interval`` [s], once ``parent_pid`` is no longer its parent.

    Parameters
    ----------
    parent_pid : int
        The pid of the process this one must not outlive (read in the parent: ``os.getpid()``).
    interval : float
        [s] between checks.
    status : int
        Exit status of the orphan.
    before_exit : callable, optional
        Called in the watching thread once the parent is gone, before the exit: an emulated device
        lets its main thread reach its safe state and end its log there (``armlaws.emu.process``).
    """
    if os.getppid() != parent_pid:  # already orphaned (the parent died while this one started)
        os._exit(status)

    def watch():
        while True:
            time.sleep(interval)
            if os.getppid() != parent_pid:
                if before_exit is not None:
                    try:
                        before_exit()
                    except BaseException:  # noqa: BLE001 - the exit below must happen whatever it raised
                        pass
                os._exit(status)  # no cleanup: the parent owned every output

    threading.Thread(target=watch, name="armlaws-exit-with-parent", daemon=True).start()


def die_with_thread(sig: int = signal.SIGKILL, parent_pid: int | None = None) -> bool:
    """Ask Linux to send ``sig`` to this process when the thread that forked it ends.

    Call it first thing in a forked child. ``parent_pid`` (the parent's pid, read before the
    fork) closes the race of a parent that died before the call. Returns False where
    ``prctl`` is not available (not Linux).
    """
    if not sys.platform.startswith("linux"):
        return False
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    if libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) != 0:
        return False
    if parent_pid is not None and os.getppid() != parent_pid:
        os.kill(os.getpid(), sig)
    return True
