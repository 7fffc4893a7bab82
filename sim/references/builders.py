"""Builders of the registered references: ``build(robot, spec) -> Reference`` (``registry``)."""

from __future__ import annotations

import numpy as np

from armlaws.sim.errors import ConfigError
from armlaws.sim.references import tasks
from armlaws.sim.references.joint import Ramp, Sine, Step


def _finite(value, name, unit):
    try:
        ok = np.all(np.isfinite(np.asarray(value, dtype=float)))
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ConfigError(f"{name}={value!r} must be finite [{unit}]")


def step(robot, spec):
    _finite(spec.amplitude, "amplitude", "rad")
    return Step(amplitude=spec.amplitude)


def ramp(robot, spec):
    _finite(spec.slope, "slope", "rad/s")
    return Ramp(slope=spec.slope)


def sine(robot, spec):
    _finite(spec.amplitude, "amplitude", "rad")
    if not spec.frequency > 0:
        raise ConfigError(f"frequency={spec.frequency!r} must be positive [Hz]")
    return Sine(amplitude=spec.amplitude, frequency=spec.frequency)


def task(robot, spec):
    return tasks.make(spec.name, robot, spec.task, spec.control_period)
