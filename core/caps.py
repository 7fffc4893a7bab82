"""Sizes a run may allocate or read, refused before allocating: named, documented, overridable.

Every cap is a field of ``Limits`` (a settings dataclass, so each has a unit, a range and a
help line), overridden by the environment variable ``ARMLAWS_<FIELD>`` (``ARMLAWS_MAX_SAMPLES``):

- ``max_samples``: logged control samples of one run (and IK samples of one task path). A run
  of n samples keeps 5 arrays of (n, nv) float64 (q_ref, q, v, tau, u_c): the default 2,000,000
  (10,000 s at the paper's 5 ms) is 560 MB for a 7-joint arm; two sweep workers fit this
  machine's 24 GiB with room.
- ``max_sweep_points``: points of one sweep spec (grid combinations x draws), 1,000,000: a
  record per point is a few kB on disk and in the table.
- ``max_physics_steps``: physics steps of one run (duration / physics_dt), 200,000,000: about 20
  minutes of wall time at the loop's few microseconds per step.
- ``max_input_bytes``: size of one input file (experiment file, sweep spec, actuator or
  parameter file, URDF, mesh), 64 MiB: the largest example-robot-data mesh is a few MB.
- ``max_nesting``: depth of arrays and inline tables in a TOML file (and of elements in a
  URDF), 32: an experiment file needs 3; Python's parsers recurse once per level.
- ``max_toml_values``: keys and array items of one TOML file, 1,000,000: a sweep spec's grid
  needs a few hundred; each parsed value costs Python about 50 bytes.
- ``max_urdf_links``: links (and joints) of one URDF, 1,000, and the depth of its kinematic
  tree: Pinocchio and urdfdom recurse once per link of a chain (a 10,000-link chain overflows
  their stack, a crash with no message); the largest example-robot-data model has under 100.

The variables are checked together (``read_environment``) when the command line starts
(``armlaws.core.environment.check``), so a bad value is one line before anything runs; a check
reads them again when it runs, so the Python API honours them too. Whatever they are raised to,
``check_memory`` refuses a run whose log would not fit in the memory available. A disturbance's
noise bandwidth is bounded by physics instead (``armlaws.sim.perturbations.disturbance``): above
the physics step's Nyquist frequency the plant cannot represent it.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Integer, SettingError, Settings, field_info, setting

# Counts are Python ints, but numpy indexes with int64 and float64 holds integers exactly to 2^53:
# a cap above that would only move the overflow elsewhere.
MAX_COUNT = 2 ** 53


@dataclass(frozen=True)
class Limits(Settings):
    """The caps of ``armlaws.core.caps``; each field's variable is ``ARMLAWS_`` + its name in capitals."""

    max_samples: int = setting(2_000_000, unit="samples", check=Integer(lo=1, hi=MAX_COUNT),
                               help="logged control samples of one run, and IK samples of one task path")
    max_sweep_points: int = setting(1_000_000, unit="points", check=Integer(lo=1, hi=MAX_COUNT),
                                    help="points of one sweep (grid combinations x random draws)")
    max_physics_steps: int = setting(200_000_000, unit="steps", check=Integer(lo=1, hi=MAX_COUNT),
                                     help="physics steps of one run (duration / physics_dt)")
    max_input_bytes: int = setting(64 * 2 ** 20, unit="B", check=Integer(lo=1, hi=MAX_COUNT),
                                   help="size of one input file (experiment, spec, actuators, URDF, mesh)")
    max_nesting: int = setting(32, unit="levels", check=Integer(lo=1, hi=200),
                               help="nesting of arrays and inline tables in a TOML file, of elements in a URDF")
    max_toml_values: int = setting(1_000_000, unit="values", check=Integer(lo=1, hi=MAX_COUNT),
                                   help="values (keys and array items) of one TOML file")
    max_urdf_links: int = setting(1_000, unit="links", check=Integer(lo=1, hi=2_000),
                                  help="links, joints and kinematic-tree depth of one URDF")


DEFAULTS = {name: default for name, default, _ in field_info(Limits)}


def variable(name: str) -> str:
    """The environment variable of the limit ``name``: ``max_samples`` -> ``ARMLAWS_MAX_SAMPLES``."""
    return f"ARMLAWS_{name.upper()}"


ENVIRONMENT = {name: variable(name) for name in DEFAULTS}


def parse_count(name: str, text: str, check: Integer, unit: str = "") -> int:
    """An integer environment value (``1000000``, ``1_000_000``), or ConfigError naming ``name``."""
    try:
        value = int(text.strip())
    except ValueError:
        raise ConfigError(f"{name}={text!r} must be {check.expected}") from None
    try:
        return check(value)
    except SettingError as exc:
        raise ConfigError(f"{name}={text!r} must be {exc.expected}") from None


def read_environment(environ=None) -> Limits:
    """The limits, each from its variable in ``environ`` (default ``os.environ``) when set.

    Raises
    ------
    ConfigError
        A variable is not an integer in its range; the message names it.
    """
    environ = os.environ if environ is None else environ
    values = {}
    for name, _, meta in field_info(Limits):
        text = environ.get(variable(name))
        if text is not None:
            values[name] = parse_count(variable(name), text, meta["check"], "")
    return Limits(**values)


def limit(name: str) -> int:
    """The limit ``name`` (``DEFAULTS``), from its environment variable when set."""
    if name not in DEFAULTS:
        raise KeyError(name)
    text = os.environ.get(variable(name))
    if text is None:
        return DEFAULTS[name]
    check = next(meta["check"] for n, _, meta in field_info(Limits) if n == name)
    return parse_count(variable(name), text, check)


def check_physics_steps(duration: float, physics_dt: float) -> None:
    """ConfigError when a run of ``duration`` [s] at ``physics_dt`` [s] has too many physics steps."""
    steps = duration / physics_dt
    cap = limit("max_physics_steps")
    if not steps <= cap:  # also inf: a physics step of 5e-324 s
        raise ConfigError(f"duration={duration:g} s at physics_dt={physics_dt:g} s is {steps:,.0f} physics steps; "
                          f"the limit is {cap:,} ({ENVIRONMENT['max_physics_steps']} raises it)")


def samples(duration: float, control_period: float) -> int:
    """Logged samples of a run of ``duration`` [s] at ``control_period`` [s]: from t = 0 to t = duration.

    Raises ConfigError when the count is not a finite number (a period of 1e-300 s).
    """
    ratio = duration / control_period
    if not math.isfinite(ratio) or ratio >= MAX_COUNT:
        raise ConfigError(f"duration={duration:g} s at control_period={control_period:g} s is {ratio:.3g} "
                          f"samples; the most any run can log is {MAX_COUNT:,}")
    return int(round(ratio)) + 1


# Bytes of one logged sample per joint: t shared, then q_ref, q, v, tau, u_c (float64).
SAMPLE_BYTES_PER_JOINT = 5 * 8
SAMPLE_BYTES = 8


def check_samples(duration: float, control_period: float, what: str = "duration", nv: int = 1,
                  runs: int = 1) -> int:
    """The number of samples, or ConfigError naming the size and the limit, before allocating.

    ``nv`` [joints] and ``runs`` (a batch's N) size the log for ``check_memory``; the defaults
    are the smallest log, so a caller that does not know them still refuses an impossible one.
    """
    n = samples(duration, control_period)
    cap = limit("max_samples")
    if n > cap:
        raise ConfigError(f"{what}={duration:g} s at control_period={control_period:g} s is {n:,} samples; "
                          f"the limit is {cap:,} ({ENVIRONMENT['max_samples']} raises it)")
    check_memory(n * runs * (SAMPLE_BYTES + SAMPLE_BYTES_PER_JOINT * nv),
                 f"{what}={duration:g} s at control_period={control_period:g} s ({n:,} samples"
                 + (f" of {nv} joints" if nv > 1 else "") + (f", {runs} runs" if runs > 1 else "") + ")")
    return n


def available_memory() -> int | None:
    """Bytes this process may still allocate: the kernel's MemAvailable, or less under a cgroup
    limit (``memory.max``); None when neither can be read."""
    found = []
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    found.append(int(line.split()[1]) * 1024)
                    break
    except (OSError, ValueError, IndexError):
        pass
    try:
        with open("/sys/fs/cgroup/memory.max", encoding="ascii") as f:
            text = f.read().strip()
        if text != "max":
            with open("/sys/fs/cgroup/memory.current", encoding="ascii") as f:
                found.append(int(text) - int(f.read().strip()))
    except (OSError, ValueError):
        pass
    return min(found) if found else None


def check_memory(nbytes: int, what: str) -> None:
    """ConfigError when ``nbytes`` would exceed the memory available, whatever the limits are."""
    free = available_memory()
    if free is not None and nbytes > free:
        raise ConfigError(f"{what} needs {_size(nbytes)} of memory; {_size(max(free, 0))} is available")


def _size(nbytes: int) -> str:
    for unit, scale in (("TiB", 2 ** 40), ("GiB", 2 ** 30), ("MiB", 2 ** 20), ("kiB", 2 ** 10)):
        if nbytes >= scale:
            return f"{nbytes / scale:,.1f} {unit}"
    return f"{nbytes} B"
