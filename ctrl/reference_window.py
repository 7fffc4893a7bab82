"""The reference ahead of the current sample, for laws that look forward.

The loop hands an auxiliary law only ``q_ref`` at the current sample. The
reference feedforward (``armlaws.ctrl.feedforward``) also needs ``q'_ref`` and
``q''_ref``, and the MPC preview (``armlaws.ctrl.mpc_preview``) the next Np values.
A ``ReferenceWindow`` asks the reference object for them
(``sample_derivatives(t, q0)``, as ``armlaws.sim.references`` and ``armlaws.sim.references.tasks``
provide) in blocks of control samples, so a run of n steps costs about
n / block calls.
"""

from __future__ import annotations

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.core.fields import POSITIVE, require


class ReferenceWindow:
    """Reference values at ``(k + offset) * control_period`` for sample indices k.

    Parameters
    ----------
    reference : object
        Has ``sample_derivatives(t, q0) -> (q, qd, qdd)``, each (n, nv).
    control_period : float
        [s].
    offset : float
        [periods] where inside a period the values are taken (0: at the
        sample; 0.5: the middle of the period).
    block : int
        [samples] fetched per call to the reference.
    """

    def __init__(self, reference, control_period: float, offset: float = 0.0, block: int = 256):
        if not hasattr(reference, "sample_derivatives"):
            raise ConfigError(f"reference {getattr(reference, 'name', reference)!r} has no "
                              "sample_derivatives(t, q0): it cannot be fed forward or previewed")
        control_period = require("control_period", control_period, POSITIVE, "s")
        self.reference = reference
        self.period = float(control_period)
        self.offset = float(offset)
        self.block = int(block)
        self._q0 = None
        self._start = 0
        self._rows = None

    def reset(self, q0) -> None:
        """Start a run from q0 [rad] (relative references start there)."""
        self._q0 = np.array(q0, dtype=float)
        self._start, self._rows = 0, None

    def index(self, t: float) -> int:
        """The sample index of time t [s]."""
        return int(round(t / self.period))

    def get(self, k: int, n: int = 1):
        """(q, qd, qdd) at samples k .. k + n - 1, each shape (n, nv)."""
        if self._q0 is None:
            raise ConfigError("ReferenceWindow.get before reset(q0)")
        rows = self._rows
        if rows is None or k < self._start or k + n > self._start + len(rows[0]):
            count = max(n, self.block)
            times = (k + np.arange(count) + self.offset) * self.period
            self._rows = rows = tuple(np.asarray(x, dtype=float)
                                      for x in self.reference.sample_derivatives(times, self._q0))
            self._start = k
        i = k - self._start
        return tuple(x[i:i + n] for x in rows)
