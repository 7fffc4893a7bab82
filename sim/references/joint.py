"""Joint references q_ref(t): the paper's step, ramp and sinusoid (Figures 2-5), and a joint quintic.

Each is an offset from the start configuration q0. Amplitudes broadcast: a scalar applies to
every joint, an array of shape (nv,) per joint. The paper's figures are missing from its text,
so ramp slope and sine frequency defaults are ours (stated below).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.core.fields import POSITIVE, Number, PerJoint, Settings, setting
from armlaws.sim.references import paths
from armlaws.sim.references.base import Reference


@dataclass(frozen=True)
class Step(Reference, Settings):
    """Step of ``amplitude`` [rad] at ``t_step`` [s] (paper Fig. 3, Table III)."""

    amplitude: object = setting(1.0, unit="rad", check=PerJoint(Number()), help="step height, one or per joint")
    t_step: float = setting(0.0, unit="s", check=Number(lo=0.0), help="step instant")
    name = "step"

    def offsets(self, t):
        return np.where(t >= self.t_step, 1.0, 0.0) * np.asarray(self.amplitude, dtype=float)

    def rates(self, t):  # the step's impulse is not fed forward
        return np.zeros_like(t), np.zeros_like(t)


@dataclass(frozen=True)
class Ramp(Reference, Settings):
    """Ramp of ``slope`` [rad/s] from ``t_start`` [s] (paper Figs. 2, 4).

    The default slope, 0.2 rad/s, is ours: the figures are missing from the text.
    """

    slope: object = setting(0.2, unit="rad/s", check=PerJoint(Number()), help="slope, one or per joint")
    t_start: float = setting(0.0, unit="s", check=Number(lo=0.0), help="start of the ramp")
    name = "ramp"

    def offsets(self, t):
        return np.maximum(t - self.t_start, 0.0) * np.asarray(self.slope, dtype=float)

    def rates(self, t):
        return np.where(t >= self.t_start, 1.0, 0.0) * np.asarray(self.slope, dtype=float), np.zeros_like(t)


@dataclass(frozen=True)
class Sine(Reference, Settings):
    """``amplitude sin(2 pi f t)`` (paper Fig. 5); the default 0.1 Hz is ours."""

    amplitude: object = setting(1.0, unit="rad", check=PerJoint(Number()), help="amplitude, one or per joint")
    frequency: float = setting(0.1, unit="Hz", check=POSITIVE, help="frequency")
    name = "sine"

    def offsets(self, t):
        return np.sin(2.0 * np.pi * self.frequency * t) * np.asarray(self.amplitude, dtype=float)

    def rates(self, t):
        w, a = 2.0 * np.pi * self.frequency, np.asarray(self.amplitude, dtype=float)
        return w * np.cos(w * t) * a, -w * w * np.sin(w * t) * a


@dataclass(frozen=True)
class JointQuintic(Reference, Settings):
    """Joint-space point-to-point move: ``q0 + displacement s(t - t_start)``, s quintic (``paths.Timing``).

    Rest to rest in ``move_time`` [s]; ``sample_derivatives`` gives the exact
    velocity and acceleration.
    """

    displacement: object = setting(0.5, unit="rad", check=PerJoint(Number()), help="move, one or per joint")
    move_time: float = setting(2.0, unit="s", check=POSITIVE, help="duration of the move")
    t_start: float = setting(0.0, unit="s", check=Number(lo=0.0), help="start of the move")
    name = "quintic"

    def offsets(self, t):
        return self._profile(t)[0]

    def _profile(self, t):
        t = np.asarray(t, dtype=float).reshape(-1, 1)
        s, sd, sdd = paths.Timing("quintic").profile(t[:, 0] - self.t_start, self.move_time)
        d = np.asarray(self.displacement, dtype=float)
        return s[:, None] * d, sd[:, None] * d, sdd[:, None] * d

    def sample_derivatives(self, t, q0):
        q0 = np.asarray(q0, dtype=float)
        n = np.asarray(t).size
        q, qd, qdd = (np.broadcast_to(x, (n, q0.shape[0])) for x in self._profile(t))
        return q0 + q, qd.copy(), qdd.copy()
