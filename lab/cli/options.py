"""Command-line options generated from settings fields, and read back as experiment-file keys.

A field of a settings class (``armlaws.core.fields.setting``) with a ``flag`` becomes an option:
its type, choices, repetition and help come from the field's check and metadata, its unit is
shown in brackets, and its place in an experiment file is recorded (``Option.path``), so that
what the command line sets is merged over ``--config`` key by key (``typed``). The help lists,
the "does not apply" messages and the experiment-file keys thus all come from the same fields.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Boolean, Integer, Number, OneOf, Optional, PerJoint, Text, field_info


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


def unit_text(meta) -> str:
    unit = meta.get("unit", "")
    return f" [{unit}]" if unit and unit != "1" else ""


def add_field(group, name: str, default, meta, path: tuple, *, default_none: bool = False,
              help_prefix: str = "") -> Option:
    """Add the option of one field to ``group``; returns where its value goes."""
    check = meta.get("check")
    inner = check.check if isinstance(check, Optional) else check
    kwargs = {"dest": name, "default": None if default_none else default,
              "help": help_prefix + meta.get("help", "") + unit_text(meta)}
    if meta.get("metavar"):
        kwargs["metavar"] = meta["metavar"]
    if meta.get("parse") is not None:
        kwargs["type"] = _argument_type(meta["parse"])
    elif isinstance(inner, Boolean):  # on by default: --flag / --no-flag
        kwargs["action"] = argparse.BooleanOptionalAction if default is True else "store_true"
        kwargs.pop("metavar", None)
        kwargs["default"] = None if default_none else bool(default)
    elif isinstance(inner, PerJoint):
        kwargs["type"] = floats
    elif isinstance(inner, Integer):
        kwargs["type"] = int
    elif isinstance(inner, Number):
        kwargs["type"] = float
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
    group.add_argument(meta["flag"], **kwargs)
    return Option(name, meta["flag"], path, bool(meta.get("repeat")))


def add_settings(group, cls, path: tuple = (), skip=()) -> list:
    """Options for every flagged field of settings class ``cls`` (values go under ``path``)."""
    out = []
    for name, default, meta in field_info(cls):
        if meta.get("flag") and name not in skip:
            out.append(add_field(group, name, default, meta, (*path, name)))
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
