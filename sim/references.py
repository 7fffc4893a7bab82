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

from sim.errors import ConfigError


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


@dataclass(frozen=True)
class Step(Reference):
    """Step of ``amplitude`` [rad] at ``t_step`` [s] (paper Fig. 3, Table III)."""

    amplitude: object = 1.0  # [rad], scalar or shape (nv,)
    t_step: float = 0.0  # [s]
    name = "step"

    def offsets(self, t):
        return np.where(t >= self.t_step, 1.0, 0.0) * np.asarray(self.amplitude, dtype=float)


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


@dataclass(frozen=True)
class Sine(Reference):
    """``amplitude sin(2 pi f t)`` (paper Fig. 5); the default 0.1 Hz is ours."""

    amplitude: object = 1.0  # [rad], scalar or shape (nv,)
    frequency: float = 0.1  # [Hz]
    name = "sine"

    def offsets(self, t):
        return np.sin(2.0 * np.pi * self.frequency * t) * np.asarray(self.amplitude, dtype=float)


REFERENCES = {"step": Step, "ramp": Ramp, "sine": Sine}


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
    if name not in REFERENCES:
        raise ConfigError(f"reference={name!r}; expected one of {', '.join(REFERENCES)}")
    if not np.all(np.isfinite(np.asarray(amplitude, dtype=float))):
        raise ConfigError(f"amplitude={amplitude!r} must be finite [rad]")
    if name == "step":
        return Step(amplitude=amplitude)
    if name == "ramp":
        return Ramp(slope=slope)
    if not frequency > 0:
        raise ConfigError(f"frequency={frequency!r} must be positive [Hz]")
    return Sine(amplitude=amplitude, frequency=frequency)
