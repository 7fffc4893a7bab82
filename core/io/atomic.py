"""Writing a file so that its final name only ever holds a complete file.

The data go to a temporary file in the same folder, which is renamed over the final name
(``os.replace`` is atomic on one file system): a full disk, a crash or a kill leaves the
previous file or none, never a truncated one under the final name. The temporary file is
created with ``O_EXCL | O_NOFOLLOW``, and the rename replaces a symbolic link at the final name
instead of writing through it: no write lands outside the folder named.
"""

from __future__ import annotations

import os
from pathlib import Path

from armlaws.core.errors import OutputError

# Created, never opened: a name planted in its place (a symbolic link to another file) is not
# followed; it is removed (unlinking a link leaves its target alone) and the file created again.
_CREATE = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC


def _create(tmp: Path) -> int:
    try:
        return os.open(tmp, _CREATE, 0o666)
    except FileExistsError:
        os.unlink(tmp)
        return os.open(tmp, _CREATE, 0o666)


def write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path.

    The folder is created if needed. Raises ``OutputError`` when the file cannot be written
    (full disk, read-only folder, ...): one line naming it. The temporary file is removed and
    a previous file of that name is untouched.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)  # the output folder, made when first written
        with os.fdopen(_create(tmp), "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError):
            raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None
        raise
    return path


def make_folder(path) -> Path:
    """Create the folder ``path`` (and its parents) if missing; OutputError naming it when it
    cannot be (a full disk, a read-only file system, a file in the way)."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the folder {path}: {exc.strerror or exc}") from None
    return path


def write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    return write_bytes(path, text.encode("utf-8"))


def open_log(path):
    """A log written as it goes (line-buffered text), which cannot be renamed into place when it is
    complete: its name is created afresh (``O_NOFOLLOW``: a symbolic link planted at the name is
    removed, never written through) and an error is one line (``OutputError``) naming the file."""
    path = Path(path)
    try:
        if path.is_symlink():
            os.unlink(path)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666)
    except OSError as exc:
        raise OutputError(f"log {str(path)!r}: cannot be written: {exc.strerror or exc}") from None
    return os.fdopen(fd, "w", buffering=1, encoding="utf-8")
