"""The one way to open an input file: a regular file, of bounded size, with a name the system takes.

Every loader (experiment files, sweep specs, task, actuator and parameter files through
``armlaws.core.io.toml_file``; URDFs and the meshes they name through
``armlaws.sim.model.urdf_check``) reads its file with ``read_input`` or checks it with
``check_input`` before a parser or a C++ library sees it. Refused, in one line naming the file:

- a name too long for the file system (before the system is asked);
- a missing or unreadable file, a loop of symbolic links;
- what is not a regular file: a folder, a FIFO (opened without blocking), a device such as
  ``/dev/zero``, a socket;
- a file larger than ``ARMLAWS_MAX_INPUT_BYTES`` (``armlaws.core.caps``), also one that grows
  past it while read.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from armlaws.core.caps import ENVIRONMENT, limit
from armlaws.core.errors import ConfigError

# POSIX minimums are 14 and 256; Linux file systems take 255 bytes a name, 4096 a path.
NAME_MAX = 255
PATH_MAX = 4096

KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
         (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


class InputFileError(ConfigError):
    """An input file that cannot be read as one: ``path`` and ``reason`` (``"is a folder, not a regular
    file"``); the message is ``what path reason``."""

    def __init__(self, what: str, path, reason: str):
        self.path, self.reason = str(path), reason
        super().__init__(f"{what} {shown(path)} {reason}")


def shown(path) -> str:
    """The path as a message shows it: quoted, and cut to 80 characters when longer."""
    text = str(path)
    return repr(text) if len(text) <= 80 else repr(text[:60] + "...") + f" ({len(text)} characters)"


def check_name(path, what: str = "file") -> Path:
    """``path`` as a Path, or InputFileError for an empty name or one the file system refuses
    (a NUL character, a component over 255 bytes, a path over 4096)."""
    text = str(path)
    if not text.strip():
        raise InputFileError(what, text, "is an empty name; expected a file")
    if "\x00" in text:  # the system cannot take it (Python raises ValueError, not OSError)
        raise InputFileError(what, text, "has a NUL character in its name")
    encoded = os.fsencode(text)
    if len(encoded) >= PATH_MAX or any(len(part) > NAME_MAX for part in encoded.split(b"/")):
        raise InputFileError(what, text, "has a name too long for the file system")
    return Path(text)


def _reason(exc: OSError) -> str:
    if exc.errno == errno.ENAMETOOLONG:
        return "has a name too long for the file system"
    if exc.errno == errno.ELOOP:
        return "cannot be read: a loop of symbolic links"
    return f"cannot be read: {exc.strerror or type(exc).__name__}"


def _refuse_kind(mode: int, what: str, path) -> None:
    for test, kind in KINDS:
        if test(mode):
            raise InputFileError(what, path, f"is {kind}, not a regular file")
    if not stat.S_ISREG(mode):
        raise InputFileError(what, path, "is not a regular file")


def _refuse_size(size: int, what: str, path) -> None:
    cap = limit("max_input_bytes")
    if size > cap:
        raise InputFileError(what, path, f"is larger than {cap:,} bytes, the limit "
                                         f"({ENVIRONMENT['max_input_bytes']} raises it)")


def check_input(path, what: str = "file") -> Path:
    """Check, without reading, that ``path`` is a regular file within the size limit (for files a
    library opens itself, e.g. a mesh); returns it as a Path."""
    path = check_name(path, what)
    try:
        st = os.stat(path)
    except OSError as exc:
        raise InputFileError(what, path, _reason(exc)) from None
    _refuse_kind(st.st_mode, what, path)
    _refuse_size(st.st_size, what, path)
    return path


def read_input(path, what: str = "file") -> bytes:
    """The bytes of the regular file ``path``, at most ``ARMLAWS_MAX_INPUT_BYTES`` of them.

    Parameters
    ----------
    path : str or Path
    what : str
        What the file is, for messages (``"config file"``, ``"URDF"``).

    Raises
    ------
    InputFileError
        (a ConfigError) naming the file and why it cannot be read as one.
    """
    path = check_name(path, what)
    try:
        # O_NONBLOCK: opening a FIFO for reading must not wait for a writer
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as exc:
        raise InputFileError(what, path, _reason(exc)) from None
    try:
        st = os.fstat(fd)
        _refuse_kind(st.st_mode, what, path)
        _refuse_size(st.st_size, what, path)
        cap = limit("max_input_bytes")
        chunks, size = [], 0
        while True:
            chunk = os.read(fd, min(1 << 20, cap + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
            if size > cap:  # it grew while read
                _refuse_size(size, what, path)
        return b"".join(chunks)
    except OSError as exc:
        raise InputFileError(what, path, _reason(exc)) from None
    finally:
        os.close(fd)
