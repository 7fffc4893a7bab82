"""The interface every auxiliary law shares.

After feedback linearization (eq. 10 / 15) each joint obeys
``q'' + q' + q = u_c``; an auxiliary law chooses ``u_c`` [rad] for all joints
at once from the measured state and the reference, once per control period.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np


class AuxiliaryLaw(ABC):
    """A law producing the auxiliary signal u_c, shape (nv,) [rad].

    Subclasses keep their design in frozen settings and their memory
    (integrators, filter states) in attributes that ``reset`` clears.
    """

    name = "auxiliary"

    @abstractmethod
    def reset(self, q0: np.ndarray, v0: np.ndarray) -> None:
        """Start a new run from state ``(q0, v0)``, shapes (nv,)."""

    @abstractmethod
    def update(self, t: float, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
        """u_c [rad], shape (nv,), at time t [s] from q [rad], v [rad/s], q_ref [rad]."""

    def describe(self) -> dict:
        """The law's design figures (gains, gamma, ...), JSON-serialisable."""
        return {}
