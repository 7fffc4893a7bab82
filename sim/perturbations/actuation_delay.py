"""Actuation delay and jitter: the torque reaching the joints is the command of some time ago.

A torque-stage hook on the physics grid: every command it is given (once per physics step) is
time-stamped and due at ``t + actuation_delay + U(0, delay_jitter)`` (U uniform, drawn from the
plant's seeded generator), and the joints receive the newest command that is due (so a delay of
d physics steps shifts the torque by exactly d steps; a delay between steps acts from the next
step: 1.5 ms on a 1 ms grid is 2 ms). Until the first command is due the first command acts
(the controller held the arm at its start before the run). With jitter, a command overtaken by a
newer due one is never applied.

It acts in the ``actuator`` stage, after the joints' motors (``armlaws.sim.actuators``) when
there are any: the motors' envelope is evaluated at the speed of the step the command was made
at (an approximation of a few ms).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.core.fields import NONNEGATIVE, Number, Settings, require, setting
from armlaws.sim.perturbations.perturbation import Perturbation, PlantEffect

TIME_TOLERANCE = 1e-9  # [s] physics-step times closer than this count as equal


class ActuationDelay(Perturbation):
    """The newest command that is due (module docstring).

    Parameters
    ----------
    delay : float
        [s] the fixed part of the delay.
    jitter : float
        [s] width of the uniform random part.
    """

    name = "actuation-delay"

    def __init__(self, delay: float, jitter: float = 0.0):
        self.delay = require("actuation_delay", delay, NONNEGATIVE, "s")
        self.jitter = require("delay_jitter", jitter, NONNEGATIVE, "s")
        self._rng = None
        self._pending = []
        self._current = None

    def reset(self, rng):
        self._rng = np.random.default_rng(rng.integers(2**63))
        self._pending = []  # (time made, time due, command)
        self._current = None  # (time made, command)

    def torque(self, t, q, v, tau):
        extra = self.jitter * self._rng.random() if self.jitter > 0 else 0.0
        self._pending.append((t, t + self.delay + extra, np.array(tau, dtype=float)))
        if self._current is None:
            self._current = (t, self._pending[0][2])
        now = t + TIME_TOLERANCE
        due = [p for p in self._pending if p[1] <= now]
        if due:
            newest = max(due, key=lambda p: p[0])
            if newest[0] >= self._current[0]:
                self._current = (newest[0], newest[2])
            self._pending = [p for p in self._pending if p[1] > now and p[0] > self._current[0]]
        return self._current[1]


@dataclass(frozen=True)
class ActuationDelaySettings(Settings):
    actuation_delay: float = setting(0.0, unit="s", check=Number(lo=0.0), flag="--actuation-delay",
                                     help="delay of the torque reaching the joints, on the physics grid "
                                          "(default 0)")
    delay_jitter: float = setting(0.0, unit="s", check=Number(lo=0.0), flag="--delay-jitter",
                                  help="random extra actuation delay, uniform in [0, jitter], seeded by --seed "
                                       "(default 0)")


class ActuationDelayEffect(PlantEffect):
    name = "actuation_delay"
    settings_class = ActuationDelaySettings
    stage = "actuator"

    def active(self, s):
        return s.actuation_delay > 0 or s.delay_jitter > 0

    def hooks(self, robot, s):
        return [ActuationDelay(s.actuation_delay, s.delay_jitter)]


EFFECT = ActuationDelayEffect()
