"""The interface every reference shares: q_ref(t) [rad], and its rates for feedforward.

A reference is sampled for all control instants at once: ``sample(t, q0)`` takes times [s] of
shape (n,) and returns q_ref [rad] of shape (n, nv). Joint references (``joint``) are offsets
from the start configuration; task references (``cartesian``) are absolute.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from armlaws.core.errors import ConfigError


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
        """(d/dt, d2/dt2) of ``offsets`` [rad/s, rad/s^2], for feedforward (armlaws.ctrl.feedforward)."""
        raise ConfigError(f"reference {self.name!r} has no velocity and acceleration for feedforward")

    def sample_derivatives(self, t, q0):
        """(q_ref [rad], q'_ref [rad/s], q''_ref [rad/s^2]) at times t [s], each (n, nv)."""
        t = np.asarray(t, dtype=float).reshape(-1, 1)
        shape = (t.shape[0], np.asarray(q0).shape[0])
        return (self.sample(t[:, 0], q0), *(np.broadcast_to(x, shape).copy() for x in self.rates(t)))
