"""Settings fields: a unit, a default with its source, a help line, and the checks a value passes.

Every settings class is a frozen dataclass deriving from ``Settings``; each field is made by
``setting``::

    @dataclass(frozen=True)
    class PDSettings(Settings):
        kp: object = setting(24.0, unit="1/s^2", check=PerJoint(Number(lo=0.0)), flag="--kp",
                             help="PD: proportional gain kp")

The checks run once, when the settings are made, whoever makes them (the Python API, an
experiment file, a sweep point, the command line), and refuse a value of the wrong type
instead of converting it: a string is never a number, nor a boolean (``"no"`` is not false).
A refused value raises ``ConfigError`` naming the field, the value and what was expected:
``kp=-1.0 must be finite and >= 0 [1/s^2]``. Cross-field rules go in ``validate``.

The command line (``armlaws.lab.cli.options``) and the experiment-file reader
(``armlaws.lab.experiment_file``) read the same metadata, so options, keys and messages agree.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import MISSING

import numpy as np

from armlaws.core.errors import ConfigError, did_you_mean


class SettingError(ConfigError):
    """A value a check refused; ``expected`` says what it must be."""

    def __init__(self, expected: str):
        self.expected = expected
        super().__init__(expected)


# -- checks ------------------------------------------------------------------------


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


class Check:
    """A rule a value must follow. ``check(value)`` returns the value, normalized (a float for
    a number, an int for an integer, a tuple for a list), or raises ``SettingError``."""

    expected = "valid"

    def __call__(self, value):
        raise NotImplementedError


class Number(Check):
    """A real number (int or float, never a bool or a string) within bounds.

    Parameters
    ----------
    lo, hi : float, optional
        Bounds; ``lo_open`` / ``hi_open`` exclude them.
    finite : bool
        Refuse inf and NaN (NaN is always refused).
    """

    def __init__(self, lo=None, hi=None, lo_open=False, hi_open=False, finite=True, text=None):
        self.lo, self.hi, self.lo_open, self.hi_open, self.finite = lo, hi, lo_open, hi_open, finite
        if text is not None:
            self.expected = text
        elif lo == 0.0 and lo_open and hi is None:
            self.expected = "positive"
        elif lo is not None and hi is None:
            self.expected = ("finite and " if finite else "") + (">" if lo_open else ">=") + f" {lo:g}"
        elif lo is not None and hi is not None:
            self.expected = f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
        else:
            self.expected = "a finite number" if finite else "a number"

    def __call__(self, value):
        if not _is_number(value):
            raise SettingError("a number" if self.expected.startswith("a ") else f"a number, {self.expected}")
        x = float(value)
        if math.isnan(x) or (self.finite and math.isinf(x)):
            if not self.finite:
                raise SettingError("a number (not NaN)")
            raise SettingError(self.expected if self.expected.startswith(("finite", "a finite")) else
                               f"finite and {self.expected}")
        if self.lo is not None and (x < self.lo or (self.lo_open and x == self.lo)):
            raise SettingError(self.expected)
        if self.hi is not None and (x > self.hi or (self.hi_open and x == self.hi)):
            raise SettingError(self.expected)
        return x


class Integer(Check):
    """An integer (int or numpy integer, never a bool or a float) within [lo, hi]."""

    def __init__(self, lo=None, hi=None):
        self.lo, self.hi = lo, hi
        if lo is not None and hi is None:
            self.expected = f"an integer >= {lo}"
        elif lo is not None:
            self.expected = f"an integer in [{lo}, {hi}]"
        else:
            self.expected = "an integer"

    def __call__(self, value):
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            raise SettingError(self.expected)
        if (self.lo is not None and value < self.lo) or (self.hi is not None and value > self.hi):
            raise SettingError(self.expected)
        return int(value)


class Boolean(Check):
    """``true`` or ``false`` (a TOML boolean), never a string or a number."""

    expected = "true or false (a boolean, not a string or a number)"

    def __call__(self, value):
        if not isinstance(value, (bool, np.bool_)):
            raise SettingError(self.expected)
        return bool(value)


class Text(Check):
    """A non-empty string."""

    expected = "a non-empty string"

    def __call__(self, value):
        if not isinstance(value, str) or not value:
            raise SettingError(self.expected)
        return value


class OneOf(Check):
    """One of a fixed set of strings, or of a registry's names (read when checked)."""

    def __init__(self, choices):
        self._choices = choices

    @property
    def choices(self) -> tuple:
        c = self._choices
        return tuple(c.names()) if hasattr(c, "names") else tuple(c)

    @property
    def expected(self) -> str:
        return "one of " + ", ".join(self.choices)

    @property
    def registry(self):
        """The registry the choices come from, or None for a fixed set."""
        return self._choices if hasattr(self._choices, "names") else None

    def __call__(self, value):
        if not isinstance(value, str) or value not in self.choices:
            raise SettingError(self.expected + did_you_mean(value, self.choices))
        return value


class Optional(Check):
    """None, or what ``check`` accepts."""

    def __init__(self, check: Check):
        self.check = check
        self.expected = f"{check.expected}, or none"

    def __call__(self, value):
        return None if value is None else self.check(value)


class PerJoint(Check):
    """One value for every joint, or a list of one value per joint (length checked by ``per_joint``
    once the robot is known)."""

    def __init__(self, check: Check):
        self.check = check
        self.expected = f"{check.expected} (one value, or a list of one per joint)"

    def __call__(self, value):
        if isinstance(value, (list, tuple, np.ndarray)):
            values = list(np.asarray(value, dtype=object).ravel()) if isinstance(value, np.ndarray) else value
            if isinstance(value, np.ndarray) and value.ndim != 1 or not values:
                raise SettingError(self.expected)
            try:
                return tuple(self.check(v) for v in values)
            except SettingError as exc:
                raise self._per_joint(exc) from None
        if _is_number(value):
            return self.check(value)  # a single number out of range: the range says it all
        try:
            return self.check(value)
        except SettingError as exc:
            raise self._per_joint(exc) from None

    @staticmethod
    def _per_joint(exc):
        return SettingError(f"{exc.expected} (one value, or a list of one per joint)")


class Sequence(Check):
    """A list of values each passing ``check``, of ``length`` (or at least ``min_length``)."""

    def __init__(self, check: Check, length=None, min_length=1):
        self.check, self.length, self.min_length = check, length, min_length
        size = f"{length} values" if length is not None else f"a list of at least {min_length}"
        self.expected = f"{size}, each {check.expected}"

    def __call__(self, value):
        if isinstance(value, np.ndarray):
            value = value.tolist()
        if not isinstance(value, (list, tuple)):
            raise SettingError(self.expected)
        if (self.length is not None and len(value) != self.length) or len(value) < self.min_length:
            raise SettingError(self.expected)
        try:
            return tuple(self.check(v) for v in value)
        except SettingError:
            raise SettingError(self.expected) from None


class Table(Check):
    """A table (dict) of settings whose keys are strings; the table's own fields are checked
    where it is used (e.g. a law's parameters by the law's settings class)."""

    expected = "a table of settings"

    def __call__(self, value):
        if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
            raise SettingError(self.expected)
        return dict(value)


class Nested(Check):
    """Settings of class ``cls``: an instance, or a table of its fields (built, and checked, by ``cls``)."""

    def __init__(self, cls):
        self.cls = cls
        self.expected = f"a table of {cls.__name__} fields"

    def __call__(self, value):
        if isinstance(value, self.cls):
            return value
        if not isinstance(value, dict):
            raise SettingError(self.expected)
        check_keys(value, field_names(self.cls), "", self.cls.__name__)
        return self.cls(**value)


class Names(Check):
    """A list of names (strings), e.g. joints; a single string is a list of one."""

    expected = "a list of names"

    def __call__(self, value):
        if isinstance(value, str):
            value = (value,)
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            raise SettingError(self.expected)
        return tuple(value)


def check_lengths(settings, joint_names, prefix: str = "") -> None:
    """ConfigError unless every per-joint field of ``settings`` (a ``PerJoint`` check) holds one value or one
    per joint of ``joint_names``: the check that needs the robot, made before anything runs."""
    nv = len(joint_names)
    for f in dataclasses.fields(settings):
        check = f.metadata.get("check")
        inner = check.check if isinstance(check, Optional) else check
        value = getattr(settings, f.name)
        if isinstance(inner, PerJoint) and isinstance(value, tuple) and len(value) != nv:
            unit = f.metadata.get("unit", "")
            raise ConfigError(f"{prefix}{f.name} has {len(value)} values; expected 1 or {nv} "
                              f"({', '.join(joint_names)})" + (f" [{unit}]" if unit and unit != "1" else ""))


def per_joint(value, nv: int, name: str, unit: str) -> np.ndarray:
    """A scalar or an (nv,) sequence as an array of shape (nv,); ConfigError otherwise."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}={value!r} must be a number or {nv} numbers [{unit}]") from None
    if arr.ndim == 0:
        return np.full(nv, float(arr))
    if arr.shape != (nv,):
        raise ConfigError(f"{name}={_show(value)} must be one number or {nv} numbers (one per joint) [{unit}]")
    return arr.copy()


# -- fields and settings -------------------------------------------------------------


def setting(default=MISSING, *, unit: str = "", help: str = "", check: Check | None = None,
            flag: str | None = None, metavar: str | None = None, why: str = "",
            parse=None, repeat: bool = False, default_factory=MISSING):
    """A dataclass field carrying what users need to know about it.

    Parameters
    ----------
    default, default_factory
        As for ``dataclasses.field``; the default's source goes in ``help``.
    unit : str
        Unit in brackets in messages and help (``"s"``, ``"rad/s"``; ``"1"`` for a pure number).
    help : str
        One line for ``--help``.
    check : Check, optional
        What a value must be; None accepts anything.
    flag : str, optional
        The command-line option (``"--np"``); None: not on the command line.
    metavar : str, optional
        Placeholder in ``--help``.
    why : str
        Appended to a refusal, in parentheses (``"W_u = 0 leaves K unbounded"``).
    parse : callable, optional
        ``text -> value`` for the command line, when the value is not a number or a list of them.
    repeat : bool
        The option may be given several times; the values form a list.
    """
    metadata = {"unit": unit, "help": help, "check": check, "flag": flag, "metavar": metavar, "why": why,
                "parse": parse, "repeat": repeat}
    return dataclasses.field(default=default, default_factory=default_factory, metadata=metadata)


def _show(value) -> str:
    if isinstance(value, np.ndarray):
        value = value.tolist()
    return repr(value)


def refusal(name: str, value, expected: str, unit: str = "", why: str = "") -> str:
    """``name=value must be expected [unit] (why)``, or ``name=value; expected one of ...`` for a
    choice: the two shapes of a refused setting."""
    if expected.startswith("one of "):
        return f"{name}={_show(value)}; expected {expected}"
    text = f"{name}={_show(value)} must be {expected}"
    if unit and unit != "1":
        text += f" [{unit}]"
    if why:
        text += f" ({why})"
    return text


def require(name: str, value, check: Check, unit: str = "", why: str = ""):
    """``check(value)``, or ConfigError in the one shape of a refused setting: the same checks and
    messages for a function's argument (``control_period``, ``fps``) as for a settings field."""
    try:
        return check(value)
    except SettingError as exc:
        raise ConfigError(refusal(name, value, exc.expected, unit, why)) from None


POSITIVE = Number(lo=0.0, lo_open=True)
NONNEGATIVE = Number(lo=0.0)


class Settings:
    """Base of the frozen settings dataclasses: fields checked at construction, then ``validate``.

    A class attribute ``label`` (e.g. ``"disturbance"``) starts its refusals.
    """

    label = ""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            check = f.metadata.get("check")
            if check is None:
                continue
            value = getattr(self, f.name)
            try:
                normalized = check(value)
            except SettingError as exc:
                text = refusal(f.name, value, exc.expected, f.metadata.get("unit", ""), f.metadata.get("why", ""))
                raise ConfigError(f"{self.label} {text}" if self.label else text) from None
            object.__setattr__(self, f.name, normalized)
        self.validate()

    def validate(self) -> None:
        """Rules across fields (``Nc <= Np``); raise ConfigError."""


def field_info(cls) -> list:
    """``(name, default, metadata)`` of every field of a settings class, in order."""
    out = []
    for f in dataclasses.fields(cls):
        if f.default is not MISSING:
            default = f.default
        elif f.default_factory is not MISSING:
            default = f.default_factory()
        else:
            default = MISSING
        out.append((f.name, default, f.metadata))
    return out


def field_names(cls) -> list:
    return [f.name for f in dataclasses.fields(cls)]


def check_keys(table: dict, allowed, where: str, source: str, also=(), also_text: str = "") -> None:
    """ConfigError naming the first key of ``table`` that is not in ``allowed``.

    ``where`` is the dotted place of the table (``"plant"``; ``""`` at the top), ``source`` the
    file or point it came from. ``also``: keys the "did you mean" offers besides ``allowed`` (keys
    that name something not loaded yet, a plug-in perturbation's), described by ``also_text``
    after the expected ones.
    """
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: {where or 'the file'} must be a table")
    allowed = list(allowed)
    for key in table:
        if key not in allowed:
            name = f"{where}.{key}" if where else key
            raise ConfigError(f"{source}: unknown key {name!r}{did_you_mean(key, [*allowed, *also])}; expected one "
                              f"of {', '.join(sorted(allowed))}{also_text}")



def build(cls, table: dict, where: str, source: str, **fixed):
    """``cls(**table, **fixed)`` from a table of a file: unknown keys and refused values as one
    ConfigError naming ``source`` and the dotted key."""
    check_keys(table, [n for n in field_names(cls) if n not in fixed], where, source)
    try:
        return cls(**table, **fixed)
    except ConfigError as exc:
        prefix = f"{source}: [{where}] " if where else f"{source}: "
        raise ConfigError(prefix + str(exc)) from None


def expect(name: str, value, kinds, what: str):
    """``value`` if it is one of ``kinds`` (a type or a tuple of them), else a ``ConfigError`` in one
    line naming ``name``, the value as given and ``what`` was expected (a public entry point's
    argument check)."""
    if isinstance(value, kinds):
        return value
    shown = repr(value)
    shown = shown if len(shown) <= 60 else shown[:57] + "..."
    raise ConfigError(f"{name}={shown} ({type(value).__name__}): expected {what}")
