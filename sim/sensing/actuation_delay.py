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

from dataclasses import dataclass

import numpy as np

from armlaws.core.fields import NONNEGATIVE, Number, Settings, require, setting
from armlaws.sim.compiled import DELAY, delay_state
from armlaws.sim.plant_effect import Perturbation, PlantEffect

TIME_TOLERANCE = 1e-9  # [s] physics-step times closer than this count as equal
KEPT_ROWS = 64  # [commands] first size of the buffers of commands kept (doubled when a delay needs more)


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
        self._in_order = np.array([c not in jittered for c in range(len(delays))])
        # the commands made, in the order made: the rows before _end of two buffers, the time each is
        # due per column (rows, N) [s] and the command per column (rows, N, nv); made on the first one
        self._due = self._commands = None
        self._end = 0
        # per column: the row of the command it receives (row 0, the first command, until one is due)
        self._at = np.zeros(len(delays), dtype=np.int64)
        self._each = np.arange(len(delays))
        self._ahead = self._each + len(delays)  # row 1 of each column, flat (``torque``)
        self._compiled = None  # the compiled twin's state (``compiled_hook``), made on its first call

    def _keep(self, due, tau) -> None:
        """Append the command ``tau`` (N, nv) and its due times ``due`` (N,) [s] as row ``_end``, and
        mark the row after it due never (inf: ``torque`` reads it)."""
        if self._due is None:
            self._due = np.empty((KEPT_ROWS, due.size))
            self._commands = np.empty((KEPT_ROWS, *tau.shape))
        elif self._end + 1 == len(self._due):  # full: the rows a column can still receive to the top
            start = int(self._at.min())  # (older ones are no column's), in buffers twice as large
            live = self._end - start  # when they fill half of these
            rows = len(self._due) if live < len(self._due) // 2 else 2 * len(self._due)
            due_rows, command_rows = np.empty((rows, due.size)), np.empty((rows, *tau.shape))
            due_rows[:live], command_rows[:live] = self._due[start:self._end], self._commands[start:self._end]
            self._due, self._commands = due_rows, command_rows
            self._at -= start
            self._end = live
        self._due[self._end], self._commands[self._end] = due, tau
        self._end += 1
        self._due[self._end] = np.inf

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
        due = t + self._delays
        if self._jitters:
            extra = np.zeros_like(due)
            for c, width, rng in self._jitters:
                extra[c] = width * (self._rng if rng is None else rng).random()
            due = t + self._delays + extra
        tau = np.asarray(tau, dtype=float)
        self._keep(due, tau[None, :] if one else tau.T)  # (N, nv), copied
        now = t + TIME_TOLERANCE
        at, rows, n = self._at, self._end, len(self._at)
        due_flat = self._due.reshape(-1)  # row i, column c at i N + c; row _end is inf, never due
        ahead = at * n + self._ahead  # of the row after the one each column receives
        # the columns without jitter: their commands fall due in the order made, so the newest due
        # is reached by stepping on while the next one is due
        while True:
            step = due_flat.take(ahead) <= now
            if self._jitters:
                step &= self._in_order
            if not np.count_nonzero(step):
                break
            at += step
            ahead += step * n
        for c, _, _ in self._jitters:  # the newest due of all made after the one it receives
            later = np.flatnonzero(self._due[at[c] + 1:rows, c] <= now)
            if later.size:
                at[c] += 1 + int(later[-1])
        out = self._commands.reshape(-1, self._commands.shape[2]).take(at * n + self._each, axis=0)  # (N, nv)
        return out[0] if one else out.T

    def compiled_hook(self) -> tuple | None:
        """This hook in a compiled call (``armlaws.sim.compiled``), or None when a column has jitter
        (those runs step in Python): ``(DELAY, delays (N,) [s], TIME_TOLERANCE [s], KEPT_ROWS,
        state)``. The compiled twin (``delay_column`` in ``sim/_advance.cpp``, written out as the
        RNEA, ABA and stops are) keeps each column's commands and due times as ``_keep`` keeps
        them (the first ``KEPT_ROWS`` rows, moved down or doubled when full), in ``state`` between
        calls, and chooses as ``torque`` does: the same comparisons of the same sums, so the
        command each column receives is this hook's bit for bit. ``state`` is made empty with
        the hook's own (``reset``, ``stack``): ask for it when a run starts, before its first step."""
        if self._jitters:
            return None
        if self._compiled is None:
            self._compiled = delay_state(len(self._delays))
        if self._compiled is None:
            return None
        return (DELAY, np.ascontiguousarray(self._delays, dtype=float), TIME_TOLERANCE, KEPT_ROWS, self._compiled)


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
