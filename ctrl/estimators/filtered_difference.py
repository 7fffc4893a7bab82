"""Filtered difference: the backward difference through a Butterworth low-pass filter.

``scipy.signal.butter(order, cutoff, fs=1 / T, output="sos")`` designs the filter at the control
period T; each second-order section runs in transposed direct form II, written out elementwise::

    y  = b0 x + z1
    z1 = b1 x - a1 y + z2
    z2 = b2 x - a2 y

A cutoff at or above the Nyquist frequency 1 / (2 T) is refused. The filter starts at rest
(v_hat = 0, the arm at rest). ``q_hat = q_meas``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Integer, Number, Settings, setting
from armlaws.ctrl.estimators.backward_difference import BackwardDifference


@dataclass(frozen=True)
class FilteredDifferenceSettings(Settings):
    filter_order: int = setting(2, unit="1", check=Integer(lo=1, hi=8), flag="--filter-order",
                                help="order of the Butterworth filter on the backward difference (default 2)")
    cutoff: float = setting(10.0, unit="Hz", check=Number(lo=0.0, lo_open=True), flag="--cutoff",
                            help="cutoff of the velocity filter, below the Nyquist frequency 1 / (2 T) "
                                 "(default 10: estimate, about 6x the MPC step's bandwidth)")


class FilteredDifference(BackwardDifference):
    name = "filtered-difference"
    settings_class = FilteredDifferenceSettings

    def __init__(self, settings, control_period, q_quantum):
        super().__init__(settings, control_period, q_quantum)
        from scipy import signal  # scipy.signal loads in about 0.2 s: only for this estimator

        nyquist = 0.5 / self.control_period
        if not settings.cutoff < nyquist:
            raise ConfigError(f"cutoff={settings.cutoff!r} Hz must be below {nyquist:g} Hz, the Nyquist frequency "
                              f"of control_period={self.control_period:g} s")
        self.sos = signal.butter(settings.filter_order, settings.cutoff, fs=1.0 / self.control_period,
                                 output="sos")
        self._sections = [tuple(float(c) for c in row) for row in self.sos]

    def reset(self, q0) -> None:
        super().reset(q0)
        shape = np.shape(q0)
        self._z = [(np.zeros(shape), np.zeros(shape)) for _ in self._sections]

    def update(self, t, q_meas, u_prev, v_meas=None):
        q_hat, x = super().update(t, q_meas, u_prev)
        state = []
        for (b0, b1, b2, _, a1, a2), (z1, z2) in zip(self._sections, self._z, strict=True):
            y = b0 * x + z1
            state.append((b1 * x - a1 * y + z2, b2 * x - a2 * y))
            x = y
        self._z = state
        return q_hat, x

    def describe(self) -> dict:
        return {"estimator": self.name, "filter_order": self.settings.filter_order, "cutoff_Hz": self.settings.cutoff}
