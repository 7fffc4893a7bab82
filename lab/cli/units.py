"""Unit suffixes on the command line: ``--amplitude 30deg``, ``--control-period 5ms``.

An option whose field has a unit of ``UNITS`` (an angle [rad], a time [s], an angular rate
[rad/s], a frequency [Hz]) takes a number in that unit, or a number with a suffix of the same
quantity, converted to the field's unit; a per-joint option takes a suffix on each value
(``0,30deg,-15deg,0``). A suffix of another quantity is refused naming the unit expected
(``--duration 30deg: expected a time [s], e.g. 8, 8s or 500ms``). Experiment files take numbers
in the field's unit only (their keys say it: docs/reference.md).
"""

from __future__ import annotations

import argparse
import math
import re

# field unit -> (what it measures, {suffix: factor to the field's unit}, an example of each form)
UNITS = {
    "rad": ("an angle", {"rad": 1.0, "deg": math.pi / 180.0, "mrad": 1e-3}, "30deg"),
    "s": ("a time", {"s": 1.0, "ms": 1e-3, "us": 1e-6, "min": 60.0}, "5ms"),
    "rad/s": ("an angular rate", {"rad/s": 1.0, "deg/s": math.pi / 180.0}, "10deg/s"),
    "Hz": ("a frequency", {"Hz": 1.0, "kHz": 1e3}, "0.5Hz"),
}
_NUMBER = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?inf|nan)\s*([A-Za-z/]*)\s*$")


def _suffixes() -> dict:
    return {suffix: unit for unit, (_, table, _) in UNITS.items() for suffix in table}


def value_in(text: str, unit: str) -> float:
    """``text`` (``"30deg"``, ``"5ms"``, ``"0.2"``) as a number in ``unit``; ValueError naming
    the unit expected."""
    what, table, example = UNITS[unit]
    match = _NUMBER.match(text)
    if match is None:
        raise ValueError(f"{text!r} is not a number; expected {what} [{unit}], e.g. 1 or {example}")
    number, suffix = float(match.group(1)), match.group(2)
    if not suffix:
        return number
    if suffix in table:
        return number * table[suffix]
    other = _suffixes().get(suffix)
    got = f"{UNITS[other][0]} [{suffix}]" if other else f"an unknown unit {suffix!r}"
    raise ValueError(f"{text!r} is {got}; expected {what} [{unit}] ({', '.join(table)}), e.g. 1 or {example}")


def parser_of(unit: str, per_joint: bool = False):
    """An argparse type reading numbers in ``unit`` with optional suffixes (comma-separated per
    joint when ``per_joint``: one value, or a list)."""

    def convert(text: str):
        try:
            values = [value_in(x, unit) for x in text.split(",")] if per_joint else [value_in(text, unit)]
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
        return values[0] if len(values) == 1 else values

    convert.__name__ = f"number [{unit}]"
    return convert
