"""Actuation delay and jitter: what reaches the joints' drives is the command of some time ago.

A command-stage hook on the physics grid, with a column form (one delay, jitter and stream per
column: sweeps over delays run as batches): every command it is given (once per physics step) is
time-stamped and due at ``t + actuation_delay + U(0, delay_jitter)`` (U uniform, drawn from the
plant's seeded generator), and the joints receive the newest command that is due (so a delay of
d physics steps shifts the torque by exactly d steps; a delay between steps acts from the next
step: 1.5 ms on a 1 ms grid is 2 ms). Until the first command is due the first command acts
(the controller held the arm at its start before the run). With jitter, a command overtaken by a
newer due one is never applied.

It acts in the ``command`` stage (``armlaws.sim.plant_effect.STAGES``): on what the controller
sends, before the joints' motors (``armlaws.sim.actuators``) when the run models them, as a
device takes a command late and holds the one before until then. The motors evaluate the delayed
command at the joints' present speed: a delayed voltage meets today's back-EMF
(``voltage_drive``), a delayed torque today's envelope, a delayed set-point the servo's present
reading. (Acting after the motors, it would delay the torque they made and the back-EMF of the
speed of a delay ago with it, a delayed damping that a device does not have;
``docs/firmware.md`` measures the difference.) Without motors (ideal torque sources) the order
changes nothing: the saturation after it clips the delayed torque, the same values as delaying
the clipped one.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from armlaws.core.fields import NONNEGATIVE, Number, Settings, require, setting
from armlaws.sim.plant_effect import Perturbation, PlantEffect

TIME_TOLERANCE = 1e-9  # [s] physics-step times closer than this count as equal


class ActuationDelay(Perturbation):
    """The newest command that is due (module docstring), per column.

    Parameters
    ----------
    delay : float
        [s] the fixed part of the delay.
    jitter : float
        [s] width of the uniform random part.

    Stacked (``stack``), each column keeps its own delay, jitter and random stream: the commands
    made are kept once, with their due time per column, and each column points at the command it
    receives (the newest one due: without jitter commands fall due in the order they were made,
    so its pointer only steps on to the next due one), so column c receives what a hook of its
    own gives (the same choices; the values are copies).
    """

    name = "actuation-delay"
    columns = True

    def __init__(self, delay: float, jitter: float = 0.0):
        self.delay = require("actuation_delay", delay, NONNEGATIVE, "s")
        self.jitter = require("delay_jitter", jitter, NONNEGATIVE, "s")
        self._rng = None
        self._columns(np.array([self.delay]), [(0, self.jitter, None)] if self.jitter > 0 else [])

    def _columns(self, delays, jitters) -> None:
        self._delays = delays  # [s] (N,)
        self._jitters = jitters  # (column, jitter [s], its generator or None: this hook's own)
        jittered = {c for c, _, _ in jitters}
        self._in_order = [c not in jittered for c in range(len(delays))]
        self._kept = deque()  # (time due per column (N,), command (nv, N)), in the order made
        self._at = [0] * len(delays)  # per column: the index in _kept of the command it receives
        self._current = None  # (nv, N)

    def reset(self, rng):
        self._rng = np.random.default_rng(rng.integers(2**63))
        self._columns(self._delays, self._jitters)

    @classmethod
    def stack(cls, hooks, nv, samples, duration):
        """Each column's delay and jitter (0 where a column has none: the identity), its jitter
        drawn from its own hook's stream, one number per command, as its own hook draws it."""
        out = cls(0.0)
        out._columns(np.array([h.delay if h is not None else 0.0 for h in hooks]),
                     [(c, h.jitter, h._rng) for c, h in enumerate(hooks) if h is not None and h.jitter > 0])
        return out

    def torque(self, t, q, v, tau):
        one = np.ndim(tau) == 1
        tau = np.array(tau, dtype=float).reshape(np.shape(tau)[0], -1)  # (nv, N), a copy kept
        due = t + self._delays
        if self._jitters:
            extra = np.zeros_like(due)
            for c, width, rng in self._jitters:
                extra[c] = width * (self._rng if rng is None else rng).random()
            due = t + self._delays + extra
        kept = self._kept
        kept.append((due, tau))
        if self._current is None:  # until the first command is due, the first acts
            self._current = tau.copy()
        now = t + TIME_TOLERANCE
        for c, at in enumerate(self._at):
            newest = at
            for i in range(at + 1, len(kept)):  # the newest command due after the one it receives
                if kept[i][0][c] <= now:
                    newest = i
                elif self._in_order[c]:  # the later ones fall due later still
                    break
            if newest != at:
                self._current[:, c] = kept[newest][1][:, c]
                self._at[c] = newest
        drop = min(self._at)  # commands older than every column's: none can receive them again
        for _ in range(drop):
            kept.popleft()
        if drop:
            self._at = [at - drop for at in self._at]
        out = self._current.copy()
        return out[:, 0] if one else out


@dataclass(frozen=True)
class ActuationDelaySettings(Settings):
    actuation_delay: float = setting(0.0, unit="s", check=Number(lo=0.0), flag="--actuation-delay",
                                     help="delay of the command reaching the joints' drives (the torque, or "
                                          "the motors' voltage or set-point), on the physics grid (default 0)")
    delay_jitter: float = setting(0.0, unit="s", check=Number(lo=0.0), flag="--delay-jitter",
                                  help="random extra actuation delay, uniform in [0, jitter], seeded by --seed "
                                       "(default 0)")


class ActuationDelayEffect(PlantEffect):
    name = "actuation_delay"
    settings_class = ActuationDelaySettings
    stage = "command"

    def active(self, s):
        return s.actuation_delay > 0 or s.delay_jitter > 0

    def hooks(self, robot, s):
        return [ActuationDelay(s.actuation_delay, s.delay_jitter)]


EFFECT = ActuationDelayEffect()
