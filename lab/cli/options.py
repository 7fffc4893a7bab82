"""Command-line options generated from settings fields, and read back as experiment-file keys.

A field of a settings class (``armlaws.core.fields.setting``) with a ``flag`` becomes an option:
its type, choices, repetition and help come from the field's check and metadata, its unit is
shown in brackets, and its place in an experiment file is recorded (``Option.path``), so that
what the command line sets is merged over ``--config`` key by key (``typed``). The help lists,
the "does not apply" messages and the experiment-file keys thus all come from the same fields.
"""

from __future__ import annotations

import argparse
import math
import re
from dataclasses import dataclass

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Boolean, Integer, Number, OneOf, Optional, PerJoint, Text, field_info
from armlaws.lab.cli import units


def floats(text: str):
    """'1.0' -> 1.0, '1,0.5,0,0' -> [1.0, 0.5, 0.0, 0.0] (per joint)."""
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number or a comma-separated list") from None
    return values[0] if len(values) == 1 else values


def _argument_type(parse):
    """An argparse type from a ``text -> value`` parser that raises ConfigError."""

    def convert(text):
        try:
            return parse(text)
        except ConfigError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    convert.__name__ = getattr(parse, "__name__", "value")
    return convert


@dataclass(frozen=True)
class Option:
    """One generated option: its dest, flag, and the key it sets in an experiment file."""

    dest: str
    flag: str
    path: tuple  # ("plant", "payload"): [plant] payload = ...
    repeat: bool = False


def add_out(p, default: str | None = None, what: str = "output folder") -> None:
    """``--out`` and ``--overwrite`` of a command that writes a folder (``armlaws.lab.outputs
    .claim_folder``: a folder holding another run's files is refused without ``--overwrite``)."""
    if default is None:
        p.add_argument("--out", required=True, help=what)
    else:
        p.add_argument("--out", default=default, help=f"{what} (default ./{default})")
    p.add_argument("--overwrite", action="store_true",
                   help="write into --out although it holds another run's files: those this run does not "
                        "rewrite are removed when it ends (only files armlaws wrote; others stay)")


def unit_text(meta) -> str:
    unit = meta.get("unit", "")
    return f" [{unit}]" if unit and unit != "1" else ""


def add_field(group, name: str, default, meta, path: tuple, *, default_none: bool = False,
              help_prefix: str = "", dest: str | None = None) -> Option:
    """Add the option of one field to ``group`` (its value in ``args.<dest>``, the field's name by
    default); returns where its value goes."""
    check = meta.get("check")
    inner = check.check if isinstance(check, Optional) else check
    kwargs = {"dest": name if dest is None else dest, "default": None if default_none else default,
              "help": help_prefix + meta.get("help", "") + unit_text(meta)}
    if meta.get("metavar"):
        kwargs["metavar"] = meta["metavar"]
    if meta.get("parse") is not None:
        kwargs["type"] = _argument_type(meta["parse"])
    elif isinstance(inner, Boolean):  # on by default: --flag / --no-flag
        kwargs["action"] = argparse.BooleanOptionalAction if default is True else "store_true"
        kwargs.pop("metavar", None)
        kwargs["default"] = None if default_none else bool(default)
    elif isinstance(inner, PerJoint):  # a unit of units.UNITS takes a suffix: 30deg, 5ms
        kwargs["type"] = units.parser_of(meta["unit"], per_joint=True) if meta.get("unit") in units.UNITS else floats
    elif isinstance(inner, Integer):
        kwargs["type"] = int
    elif isinstance(inner, Number):
        kwargs["type"] = units.parser_of(meta["unit"]) if meta.get("unit") in units.UNITS else float
    elif isinstance(inner, OneOf):
        if inner.registry is None:  # a fixed set: argparse refuses others as a usage error
            kwargs["choices"] = inner.choices
        else:  # a registry: the settings refuse an unknown name, listing what exists now
            kwargs["type"] = str
            kwargs["help"] += f" (one of {', '.join(inner.choices)})"
    elif isinstance(inner, Text) or inner is None:
        kwargs["type"] = str
    if meta.get("repeat"):
        kwargs["action"] = "append"
        kwargs["default"] = None
    kwargs["help"] = kwargs["help"].replace("%", "%%")  # argparse formats help: a unit [%] is text
    group.add_argument(meta["flag"], **kwargs)
    return Option(kwargs["dest"], meta["flag"], path, bool(meta.get("repeat")))


def add_settings(group, cls, path: tuple = (), skip=(), dest_prefix: str = "") -> list:
    """Options for every flagged field of settings class ``cls`` (values go under ``path``; in
    ``args``, under the field's name led by ``dest_prefix``: a device's ``seed`` is not the plant's)."""
    out = []
    for name, default, meta in field_info(cls):
        if meta.get("flag") and name not in skip:
            out.append(add_field(group, name, default, meta, (*path, name), dest=dest_prefix + name))
    return out


def given(args, option: Option) -> bool:
    """Whether ``option`` was typed on the command line (even at its default value)."""
    argv = getattr(args, "argv", None)
    if argv is None:  # parsed elsewhere: fall back to "set away from None"
        return getattr(args, option.dest, None) is not None
    flags = (option.flag, "--no-" + option.flag[2:])  # --no-saturate sets --saturate's field too
    return any(tok in flags or tok.startswith(option.flag + "=") for tok in argv)


def typed(args, options) -> dict:
    """The experiment-file keys the command line sets, as a nested dict (``[plant] payload``...)."""
    out: dict = {}
    for option in options:
        if not given(args, option):
            continue
        value = getattr(args, option.dest)
        if option.repeat:
            value = tuple(value or ())
        table = out
        for key in option.path[:-1]:
            table = table.setdefault(key, {})
        table[option.path[-1]] = value
    return out


# ``kp=-1.0 must be ...``, ``physics_dt=0.003 s must divide ...``, ``solver='x' is not ...``
# ``field=value must ...``, ``field=value [unit] is ...`` or ``field=value: ...``
_FIELD_ERROR = re.compile(r"^([A-Za-z_]\w*)=(\S+?)(?:(?: [^\s=]+)? ((?:must|is)\b.*)|: (.*))$", re.DOTALL)


def typed_text(argv, flag: str) -> str | None:
    """What the user typed after ``flag`` (``--kp -5`` or ``--kp=-5``), the last time; None if not typed."""
    found = None
    for i, token in enumerate(argv):
        if token == flag and i + 1 < len(argv):
            found = argv[i + 1]
        elif token.startswith(flag + "="):
            found = token[len(flag) + 1:]
    return found


def _same(shown: str, typed: str) -> bool:
    try:
        a, b = float(shown), float(typed)
        return a == b or (math.isnan(a) and math.isnan(b))  # nan, as typed, is nan as the check shows it
    except ValueError:
        return shown.strip("'\"") == typed


def name_the_flag(args, message: str) -> str:
    """A settings check's ``field=value ...`` message (``q_pos=-5.0 must be finite and >= 0``)
    led by the option the user typed (``--lqr-q -5: q_pos=-5.0 must be finite and >= 0``: the
    flag, then the key an experiment file would use), when exactly one option of that field was
    typed with that value; else ``message`` unchanged."""
    match = _FIELD_ERROR.match(message)
    argv = getattr(args, "argv", None)
    if match is None or argv is None:
        return message
    name, shown = match.group(1), match.group(2)
    # the experiment's options by their dest, a device's (``--twin-jitter``: ``jitter`` of
    # ``[twin]``) by the last key of their path
    candidates = [*(getattr(args, "options", None) or ()), *(getattr(args, "device_options", None) or ())]
    typed = [(o.flag, typed_text(argv, o.flag)) for o in candidates
             if name in (o.dest, o.path[-1]) and given(args, o)]
    typed = [(flag, text) for flag, text in typed if text is not None and _same(shown, text)]
    if len(typed) != 1:
        return message
    flag, text = typed[0]
    return f"{flag} {text}: {message}"  # the check's own words keep the experiment-file key
