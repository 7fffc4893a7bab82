"""The one TOML reader: every experiment file, sweep spec, task file, actuator and parameter file
goes through ``read_toml``, so a missing, unreadable, binary, malformed or oversized file gives the
same kind of one-line ``ConfigError`` naming the file.

The file is opened by ``armlaws.core.io.input_file.read_input`` (a regular file within
``ARMLAWS_MAX_INPUT_BYTES``), then its nesting and its number of values are counted on the text
(``check_shape``) before ``tomllib`` sees it: ``tomllib`` recurses once per nested array or inline
table (50,000 levels end in RecursionError), and dotted keys nest tables without brackets, so the
parsed tables are measured again (``check_depth``) before any other code walks them.
"""

from __future__ import annotations

import math
import numbers
import re

from armlaws.core.caps import ENVIRONMENT, limit
from armlaws.core.errors import ConfigError
from armlaws.core.io.input_file import read_input, shown

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

# What the shape scan stops at: string openers, comments, brackets, and the separators it counts.
_TOKEN = re.compile(r'"""|\'\'\'|["\'#\[\]{},=\n]')
_CLOSE = {'"""': re.compile(r'(?:[^\\]|\\.)*?"""', re.S), "'''": re.compile(r".*?'''", re.S),
          '"': re.compile(r'(?:[^"\\\n]|\\.)*"'), "'": re.compile(r"[^'\n]*'")}


def check_shape(text: str, source: str) -> None:
    """ConfigError when arrays and inline tables nest deeper than ``ARMLAWS_MAX_NESTING`` or the
    text holds more than ``ARMLAWS_MAX_TOML_VALUES`` values (counted as ``=`` and ``,`` outside
    strings and comments). Malformed text is left to the parser's own message."""
    most, cap = limit("max_nesting"), limit("max_toml_values")
    depth = count = 0
    pos = 0
    while (m := _TOKEN.search(text, pos)) is not None:
        token, pos = m.group(), m.end()
        if token in _CLOSE:
            end = _CLOSE[token].match(text, pos)
            if end is None:
                return  # an unterminated string: tomllib says where
            pos = end.end()
        elif token == "#":
            newline = text.find("\n", pos)
            pos = len(text) if newline < 0 else newline
        elif token in "[{":
            depth += 1
            if depth > most:
                line = text.count("\n", 0, m.start()) + 1
                raise ConfigError(f"{source}: arrays and tables nest deeper than {most} levels (line {line}); "
                                  f"the limit is {most} ({ENVIRONMENT['max_nesting']} raises it)")
        elif token in "]}":
            depth = max(depth - 1, 0)
        elif token in ",=":
            count += 1
            if count > cap:
                raise ConfigError(f"{source}: more than {cap:,} values; the limit is {cap:,} "
                                  f"({ENVIRONMENT['max_toml_values']} raises it)")


def check_depth(data, source: str) -> None:
    """ConfigError when the parsed tables and arrays nest deeper than ``ARMLAWS_MAX_NESTING``
    (dotted keys ``a.b.c = 1`` nest without brackets): the file's table is level 0, each table
    or array in it one more. Iterative: no recursion limit."""
    most = limit("max_nesting")
    stack = [(data, 0)]
    while stack:
        value, depth = stack.pop()
        if depth > most:
            raise ConfigError(f"{source}: tables and arrays nest deeper than {most} levels; "
                              f"the limit is {most} ({ENVIRONMENT['max_nesting']} raises it)")
        children = value.values() if isinstance(value, dict) else value if isinstance(value, list) else ()
        stack.extend((v, depth + 1) for v in children if isinstance(v, (dict, list)))  # containers count


def read_toml(path, what: str = "config file") -> dict:
    """The TOML file at ``path`` as a dict.

    Parameters
    ----------
    path : str or Path
    what : str
        What the file is, for messages (``"config file"``, ``"sweep spec"``).
    """
    raw = read_input(path, what)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{what} {shown(path)} is not a text file (not UTF-8)") from None
    check_shape(text, str(path))
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    check_depth(data, str(path))
    return data


def toml_value(x) -> str:
    """``x`` (a string, bool, number or list of them) as a TOML value."""
    if isinstance(x, str):
        return '"' + x.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, (list, tuple)) or hasattr(x, "tolist") and getattr(x, "ndim", 0) > 0:
        return "[" + ", ".join(toml_value(v) for v in x) + "]"
    if isinstance(x, numbers.Integral):
        return str(int(x))
    x = float(x)
    return repr(x) if math.isfinite(x) else ("nan" if math.isnan(x) else ("inf" if x > 0 else "-inf"))
