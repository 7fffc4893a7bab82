"""Backward difference: ``v_hat(k) = (q(k) - q(k-1)) / (t(k) - t(k-1))``, ``q_hat = q_meas``.

With encoder counts the estimate moves in steps of one quantum per period: 1 / (c T) rad/s for
c counts per radian at period T (e.g. 0.096 rad/s for the ED7220C's shoulder at 5 ms).
The time stamps are the sample times, so a jittered sample is differenced over its own interval.
The first sample after ``reset`` gives v_hat = 0 (the arm starts at rest).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Settings
from armlaws.ctrl.estimators.estimator import Estimator


@dataclass(frozen=True)
class BackwardDifferenceSettings(Settings):
    """No settings: the difference is over the samples' own time stamps."""


class BackwardDifference(Estimator):
    name = "backward-difference"
    settings_class = BackwardDifferenceSettings

    def reset(self, q0) -> None:
        self._q_prev = np.array(q0, dtype=float)
        self._t_prev = None

    def update(self, t, q_meas, u_prev, v_meas=None):
        if self._t_prev is None:
            v = np.zeros_like(self._q_prev)
        else:
            dt = t - self._t_prev
            if not dt > 0.0:
                raise ConfigError(f"backward difference: sample at t={t!r} s is not after the previous one "
                                  f"at {self._t_prev!r} s")
            v = (q_meas - self._q_prev) / dt
        self._q_prev = np.array(q_meas, dtype=float)
        self._t_prev = t
        return q_meas, v
