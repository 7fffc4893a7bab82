"""Argument types for the benchmark scripts: a bad value is argparse's one-line error, exit 2.

Without them ``--repeats 0`` ran and ended in a ``StatisticsError`` traceback (a median of
nothing), and ``--sizes 1,x`` in a ``ValueError`` one.
"""

from __future__ import annotations

import argparse
import math

from armlaws.core.errors import OutputError
from armlaws.lab.outputs import prepare_file


def count(lo: int, hi: int, unit: str = ""):
    """An integer in [lo, hi] (``hi`` keeps a typo from asking for hours or all the memory)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{text!r} must be an integer from {lo} to {hi:,}{unit and f' [{unit}]'}")
        return value
    return parse


def _listed(one, expected: str):
    """A comma-separated list of values ``one`` reads; a bad one refuses the list: ``expected``."""
    def parse(text: str) -> list:
        try:
            return [one(part) for part in text.split(",")]
        except argparse.ArgumentTypeError:
            raise argparse.ArgumentTypeError(f"{text!r} must be {expected}") from None
    return parse


def counts(lo: int, hi: int, unit: str = ""):
    """A comma-separated list of integers in [lo, hi]."""
    return _listed(count(lo, hi, unit), f"integers from {lo} to {hi:,}, separated by commas{unit and f' [{unit}]'}")


def number(unit: str, positive: bool = False, hi: float = math.inf):
    """A finite float (> 0 if ``positive``; at most ``hi``)."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not math.isfinite(value) or (positive and value <= 0) or value > hi:
            bound = (" > 0" if positive else "") + (f" and at most {hi:g}" if math.isfinite(hi) else "")
            raise argparse.ArgumentTypeError(f"{text!r} must be a finite number{bound} [{unit}]")
        return value
    return parse


def numbers(unit: str, positive: bool = False):
    """A comma-separated list of finite floats."""
    bound = " > 0" if positive else ""
    return _listed(number(unit, positive), f"finite numbers{bound}, separated by commas [{unit}]")


def output_file(option: str):
    """A file the script can write, checked before the run (the run may take minutes)."""
    def parse(text: str):
        try:
            return prepare_file(text, option=option)
        except OutputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return parse


def span(unit: str):
    """``FROM:TO``, two finite floats with FROM <= TO."""
    one = number(unit)

    def parse(text: str) -> tuple[float, float]:
        parts = text.split(":")
        try:
            if len(parts) != 2:
                raise argparse.ArgumentTypeError("")
            lo, hi = one(parts[0]), one(parts[1])
            if lo > hi:
                raise argparse.ArgumentTypeError("")
        except argparse.ArgumentTypeError:
            raise argparse.ArgumentTypeError(f"{text!r} must be FROM:TO, finite numbers, FROM <= TO [{unit}]") from None
        return lo, hi
    return parse
