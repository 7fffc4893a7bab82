"""Joint references q_ref(t): the paper's step, ramp and sinusoid (Figures 2-5).

A reference is sampled for all control instants at once: ``sample(t)`` takes
times [s] of shape (n,) and returns q_ref [rad] of shape (n, nv). Amplitudes
broadcast: a scalar applies to every joint, an array of shape (nv,) per joint.
The paper's figures are missing from its text, so ramp slope and sine
frequency defaults are ours (stated below).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from armlaws.sim.errors import ConfigError


class Reference(ABC):
    """A joint-space reference trajectory."""

    name = "reference"

    @abstractmethod
    def offsets(self, t: np.ndarray) -> np.ndarray:
        """Displacement from the start configuration [rad], shape (n, nv) or (n, 1)."""

    def sample(self, t, q0) -> np.ndarray:
        """q_ref at times t [s], shape (n, nv), starting from q0 [rad], shape (nv,)."""
        t = np.asarray(t, dtype=float).reshape(-1, 1)
        q0 = np.asarray(q0, dtype=float)
        return np.broadcast_to(q0 + self.offsets(t), (t.shape[0], q0.shape[0])).copy()

    def rates(self, t: np.ndarray):
        """(d/dt, d2/dt2) of ``offsets`` [rad/s, rad/s^2], for feedforward (ctrl.feedforward)."""
        raise ConfigError(f"reference {self.name!r} has no velocity and acceleration for feedforward")

    def sample_derivatives(self, t, q0):
        """(q_ref [rad], q'_ref [rad/s], q''_ref [rad/s^2]) at times t [s], each (n, nv)."""
        t = np.asarray(t, dtype=float).reshape(-1, 1)
        shape = (t.shape[0], np.asarray(q0).shape[0])
        return (self.sample(t[:, 0], q0), *(np.broadcast_to(x, shape).copy() for x in self.rates(t)))


@dataclass(frozen=True)
class Step(Reference):
    """Step of ``amplitude`` [rad] at ``t_step`` [s] (paper Fig. 3, Table III)."""

    amplitude: object = 1.0  # [rad], scalar or shape (nv,)
    t_step: float = 0.0  # [s]
    name = "step"

    def offsets(self, t):
        return np.where(t >= self.t_step, 1.0, 0.0) * np.asarray(self.amplitude, dtype=float)

    def rates(self, t):  # the step's impulse is not fed forward
        return np.zeros_like(t), np.zeros_like(t)


@dataclass(frozen=True)
class Ramp(Reference):
    """Ramp of ``slope`` [rad/s] from ``t_start`` [s] (paper Figs. 2, 4).

    The default slope, 0.2 rad/s, is ours: the figures are missing from the text.
    """

    slope: object = 0.2  # [rad/s], scalar or shape (nv,)
    t_start: float = 0.0  # [s]
    name = "ramp"

    def offsets(self, t):
        return np.maximum(t - self.t_start, 0.0) * np.asarray(self.slope, dtype=float)

    def rates(self, t):
        return np.where(t >= self.t_start, 1.0, 0.0) * np.asarray(self.slope, dtype=float), np.zeros_like(t)


@dataclass(frozen=True)
class Sine(Reference):
    """``amplitude sin(2 pi f t)`` (paper Fig. 5); the default 0.1 Hz is ours."""

    amplitude: object = 1.0  # [rad], scalar or shape (nv,)
    frequency: float = 0.1  # [Hz]
    name = "sine"

    def offsets(self, t):
        return np.sin(2.0 * np.pi * self.frequency * t) * np.asarray(self.amplitude, dtype=float)

    def rates(self, t):
        w, a = 2.0 * np.pi * self.frequency, np.asarray(self.amplitude, dtype=float)
        return w * np.cos(w * t) * a, -w * w * np.sin(w * t) * a


REFERENCES = {"step": Step, "ramp": Ramp, "sine": Sine}
# Task-space paths and the joint quintic need the robot (IK) or a task file:
# built by sim.cartesian.make, which sim.experiment.run calls for these names.
TASK_REFERENCES = ("line", "circle", "waypoints", "quintic")


def make(name: str, amplitude=1.0, slope=0.2, frequency=0.1) -> Reference:
    """Build a reference by name.

    Parameters
    ----------
    name : {"step", "ramp", "sine"}
    amplitude : float or array
        Step height or sine amplitude [rad].
    slope : float or array
        Ramp slope [rad/s].
    frequency : float
        Sine frequency [Hz], positive.
    """
    if name in TASK_REFERENCES:
        raise ConfigError(f"reference={name!r} needs a robot and a task: use sim.cartesian.make")
    if name not in REFERENCES:
        raise ConfigError(f"reference={name!r}; expected one of {', '.join((*REFERENCES, *TASK_REFERENCES))}")
    if not np.all(np.isfinite(np.asarray(amplitude, dtype=float))):
        raise ConfigError(f"amplitude={amplitude!r} must be finite [rad]")
    if name == "step":
        return Step(amplitude=amplitude)
    if name == "ramp":
        return Ramp(slope=slope)
    if not frequency > 0:
        raise ConfigError(f"frequency={frequency!r} must be positive [Hz]")
    return Sine(amplitude=amplitude, frequency=frequency)
