"""Joint velocities from encoder counts: a backward difference.

A stand-in, to be replaced by ``armlaws.ctrl.estimators`` when the sensing issue (22) lands;
it has that family's interface (``reset(q0)``, ``update(t, q_meas, u_prev) -> (q_hat, v_hat)``)
so the runtime does not change then.
"""

from __future__ import annotations

import numpy as np


class BackwardDifference:
    """``v_hat = (q_k - q_{k-1}) / (t_k - t_{k-1})``, ``q_hat = q_k`` (the measurement itself).

    ``t`` is the time stamp of each sample [s] (the device's clock where it has one: the
    difference then follows the samples actually taken, not the nominal period). Works on
    arrays of shape (nv,) or (nv, N).
    """

    name = "backward-difference"

    def reset(self, q0) -> None:
        self._q = np.array(q0, dtype=float)
        self._t = None

    def update(self, t: float, q_meas, u_prev=None) -> tuple:
        """(q_hat [rad], v_hat [rad/s]) after the sample ``q_meas`` [rad] taken at ``t`` [s]."""
        q = np.array(q_meas, dtype=float)
        if self._t is None or t <= self._t:
            v = np.zeros_like(q)  # the first sample (at rest), or a repeated time stamp
        else:
            v = (q - self._q) / (t - self._t)
        self._q, self._t = q, t
        return q, v
