"""One command at a time per output folder: ``OUT/sweep.lock`` for a sweep, ``OUT/run.lock`` for a
run on a device (``armlaws run``).

Two runs writing one folder would race on its files (a sweep's records and tables, a device run's
log and timing), so ``run_sweep`` and ``armlaws run`` hold ``folder_lock(OUT, owner)`` while they
run. The lock is a POSIX record lock (``fcntl.lockf``) on ``OUT/<owner>.lock``, which holds the
owner's pid, host and start time for the message. The kernel drops such a lock when its process
ends, however it ends (SIGKILL included), and a forked child (a pool worker) does not inherit it:
a lock file left by a killed run is stale by construction, and the next run takes it over, saying
whose it was. The file is removed when the run ends normally. It is created with ``O_CREAT |
O_EXCL | O_NOFOLLOW`` and an existing one is opened without following a link and kept only if it
is a regular file (``LockRefused`` otherwise): a ``sweep.lock`` planted as a link would make the
sweep overwrite its target.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import socket
import stat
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


class LockRefused(ArmlawsError, OSError):
    """``sweep.lock`` is not a lock file this sweep may use (a symbolic link, a folder, a FIFO)."""


def _open_lock(path: Path) -> int:
    """A descriptor of the lock file ``path``: created with ``O_CREAT | O_EXCL | O_NOFOLLOW``, or,
    when it exists, opened without following a link and without blocking, and kept only if it is
    a regular file. A link planted as ``sweep.lock`` would otherwise make the sweep overwrite the
    file it points to with the lock's JSON."""
    flags = os.O_RDWR | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC
    try:
        return os.open(path, flags | os.O_CREAT | os.O_EXCL, 0o644)
    except FileExistsError:
        pass
    except OSError as exc:
        raise LockRefused(f"cannot create the lock {path}: {exc.strerror}") from None
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:  # removed by its owner meanwhile: create it
        return _open_lock(path)
    except OSError as exc:
        what = {errno.ELOOP: "is a symbolic link", errno.EISDIR: "is a folder"}.get(exc.errno, exc.strerror)
        raise LockRefused(f"the lock {path} {what}, not a lock file; remove it, or choose another "
                          "--out") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise LockRefused(f"the lock {path} is not a regular file; remove it, or choose another --out")
    return fd


@contextlib.contextmanager
def folder_lock(folder, notify=None, owner: str = "sweep"):
    """Hold ``folder``'s lock for ``owner`` (``"sweep"``, ``"run"``) for the duration of the block.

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
    LockRefused
        ``sweep.lock`` is a symbolic link, a folder or another file that is not a lock.
    """
    path = Path(folder) / f"{owner}.lock"  # sweep.lock (LOCK_NAME), run.lock
    while True:
        fd = _open_lock(path)
        try:
            fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            text = os.read(fd, 4096).decode(errors="replace")
            os.close(fd)
            raise FolderBusy(f"{folder} is in use by another {owner} ({_owner(text)}; lock {path}); "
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
            notify(f"taking over the lock {path} of a {owner} no longer running ({_owner(previous)})")
        mine = json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "started": time.time()})
        os.lseek(fd, 0, os.SEEK_SET)
        os.ftruncate(fd, 0)
        os.write(fd, (mine + "\n").encode())
        yield path
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)
        os.close(fd)  # releases the lock
