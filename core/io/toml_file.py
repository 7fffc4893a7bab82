"""The one TOML reader: every experiment file, sweep spec, task file and parameter file goes
through ``read_toml``, so a missing, unreadable, binary or malformed file gives the same kind of
one-line ``ConfigError`` naming the file."""

from __future__ import annotations

from pathlib import Path

from armlaws.core.errors import ConfigError

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib


def read_toml(path, what: str = "config file") -> dict:
    """The TOML file at ``path`` as a dict.

    Parameters
    ----------
    path : str or Path
    what : str
        What the file is, for messages (``"config file"``, ``"sweep spec"``).
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ConfigError(f"{what} {str(path)!r} cannot be read: {reason}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{what} {str(path)!r} is not a text file (not UTF-8)") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
