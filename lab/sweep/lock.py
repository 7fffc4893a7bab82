"""One sweep at a time per output folder: ``OUT/sweep.lock``.

Two sweeps writing one folder would race on its records and tables, so ``run_sweep`` holds
``folder_lock(OUT)`` while it runs. The lock is a POSIX record lock (``fcntl.lockf``) on
``OUT/sweep.lock``, which holds the owner's pid, host and start time for the message. The
kernel drops such a lock when its process ends, however it ends (SIGKILL included), and a
forked child (a pool worker) does not inherit it: a lock file left by a killed run is stale by
construction, and the next run takes it over, saying whose it was. The file is removed when the
run ends normally.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import time
from pathlib import Path

from armlaws.core.errors import ArmlawsError

LOCK_NAME = "sweep.lock"


class FolderBusy(ArmlawsError, RuntimeError):
    """Another running sweep holds the folder's lock."""


def _owner(text: str) -> str:
    try:
        info = json.loads(text)
        return (f"pid {int(info['pid'])} on {info['host']}, started "
                f"{time.strftime('%Y-%m-%d %H:%M:%S', time.localtime(float(info['started'])))}")
    except (ValueError, KeyError, TypeError):
        return "owner unknown"


@contextlib.contextmanager
def folder_lock(folder, notify=None):
    """Hold ``folder``'s sweep lock for the duration of the block.

    Parameters
    ----------
    folder : str or Path
        The sweep's output folder (created if missing).
    notify : callable, optional
        ``notify(line)`` is told when a stale lock (its run no longer running) is taken over.

    Raises
    ------
    FolderBusy
        Another process holds the lock; the message names it.
    """
    path = Path(folder) / LOCK_NAME
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            text = os.read(fd, 4096).decode(errors="replace")
            os.close(fd)
            raise FolderBusy(f"{folder} is in use by another sweep ({_owner(text)}; lock {path}); "
                             "wait for it to end, or choose another --out") from None
        # The previous owner may have removed the file between our open and our lock: then we
        # hold a lock on a deleted file, which protects nothing. Start again.
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        previous = os.read(fd, 4096).decode(errors="replace")
        if previous.strip() and notify is not None:
            notify(f"taking over the lock {path} of a sweep no longer running ({_owner(previous)})")
        mine = json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "started": time.time()})
        os.lseek(fd, 0, os.SEEK_SET)
        os.ftruncate(fd, 0)
        os.write(fd, (mine + "\n").encode())
        yield path
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)
        os.close(fd)  # releases the lock
