"""Luenberger observer on the linearized joint ``q'' + q' + q = u_c`` (current-estimate form).

Same predict-correct step as the Kalman filter (``estimator.JointObserver``), with the gain
placed instead of optimized: the estimation error obeys ``e(k+1) = (I - K C) A e(k)``, whose two
eigenvalues are placed at ``exp(-w_o T)`` (a double pole: both continuous poles at
``-observer_bandwidth``). With ``h = C A`` (the correction reads the prediction's output), Ackermann's
formula for the pair ``(A, h)`` gives ``K = p(A) [h; h A]^-1 [0, 1]^T`` with
``p(z) = (z - z_o)^2``, so that ``A - K h = (I - K C) A`` has ``p`` as its characteristic polynomial.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.core.fields import Number, Settings, setting
from armlaws.ctrl.estimators.estimator import JointObserver


@dataclass(frozen=True)
class LuenbergerSettings(Settings):
    observer_bandwidth: float = setting(30.0, unit="rad/s", check=Number(lo=0.0, lo_open=True),
                                        flag="--observer-bandwidth",
                                        help="the Luenberger observer's double pole, -w_o (default 30: estimate, "
                                             "about 10x the MPC step's closed-loop bandwidth)")


def luenberger_gain(A, bandwidth: float, control_period: float) -> np.ndarray:
    """K (2,) placing both eigenvalues of ``(I - K C) A`` at ``exp(-bandwidth T)``."""
    z = np.exp(-bandwidth * control_period)
    h = np.array([[1.0, 0.0]]) @ A
    O = np.vstack([h, h @ A])
    pA = A @ A - 2.0 * z * A + z * z * np.eye(2)
    return (pA @ np.linalg.solve(O, np.array([0.0, 1.0])))


class Luenberger(JointObserver):
    name = "luenberger"
    settings_class = LuenbergerSettings

    def __init__(self, settings, control_period, q_quantum):
        super().__init__(settings, control_period, q_quantum)
        K = luenberger_gain(self.A, settings.observer_bandwidth, self.control_period)
        self.gain = np.repeat(K[:, None], max(self.q_quantum.size, 1), axis=1)
