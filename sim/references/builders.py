"""Builders of the registered references: ``build(robot, spec) -> Reference`` (``registry``)."""

from __future__ import annotations

from armlaws.sim.references import tasks
from armlaws.sim.references.joint import Ramp, Sine, Step


def step(robot, spec):
    return Step(amplitude=spec.amplitude)


def ramp(robot, spec):
    return Ramp(slope=spec.slope)


def sine(robot, spec):
    return Sine(amplitude=spec.amplitude, frequency=spec.frequency)


def task(robot, spec):
    return tasks.make(spec.name, robot, spec.task, spec.control_period)
