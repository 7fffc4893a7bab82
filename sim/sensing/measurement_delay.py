"""Measurement delay: the controller sees the measurement taken ``measurement_delay`` [s] ago.

The hook keeps the measurements it was given, time-stamped, and returns the newest one taken
at or before ``t - measurement_delay`` (so a delay of d control periods shifts the measured
sequence by exactly d samples; a delay between samples acts as the next whole sample). Before
the first such sample exists it returns the first measurement (the arm at rest at its start).
It acts after the other sensor effects (counts, noise), on what they report.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from armlaws.core.fields import NONNEGATIVE, Number, Settings, require, setting
from armlaws.sim.plant_effect import Perturbation, PlantEffect

TIME_TOLERANCE = 1e-9  # [s] sample times closer than this count as equal (t is k * T in floating point)


class MeasurementDelay(Perturbation):
    """The measurement of ``delay`` [s] ago (module docstring)."""

    name = "measurement-delay"
    acts_on = "sensor"  # the measurement, not the torque (armlaws.sim.plant)

    def __init__(self, delay: float):
        self.delay = require("measurement_delay", delay, NONNEGATIVE, "s")
        self._history = deque()

    def reset(self, rng):
        self._history = deque()

    def measure(self, k, t, q, v):
        self._history.append((t, q.copy(), v.copy()))
        due = t - self.delay + TIME_TOLERANCE
        while len(self._history) > 1 and self._history[1][0] <= due:
            self._history.popleft()
        _, q_old, v_old = self._history[0]
        return q_old, v_old


@dataclass(frozen=True)
class MeasurementDelaySettings(Settings):
    measurement_delay: float = setting(0.0, unit="s", check=Number(lo=0.0), flag="--measurement-delay",
                                       help="delay of the measurement the controller sees (default 0)")


class MeasurementDelayEffect(PlantEffect):
    name = "measurement_delay"
    settings_class = MeasurementDelaySettings
    stage = "sensor"

    def active(self, s):
        return s.measurement_delay > 0

    def hooks(self, robot, s):
        return [MeasurementDelay(s.measurement_delay)]


EFFECT = MeasurementDelayEffect()
