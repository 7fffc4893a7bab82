"""Writing a file so that its final name only ever holds a complete file.

The data go to a temporary file in the same folder, which is renamed over the final name
(``os.replace`` is atomic on one file system): a full disk, a crash or a kill leaves the
previous file or none, never a truncated one under the final name.
"""

from __future__ import annotations

import os
from pathlib import Path

from armlaws.core.errors import OutputError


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
        with open(tmp, "wb") as f:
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


def write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    return write_bytes(path, text.encode("utf-8"))
