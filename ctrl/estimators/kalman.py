"""Steady-state Kalman filter on the linearized joint ``q'' + q' + q = u_c``, per joint.

Model (``estimator.JointObserver``): ``x(k+1) = A x(k) + B u(k) + G w(k)``, ``y(k) = q(k) + n(k)``
with ``G = [T^2 / 2, T]`` (a white acceleration w of standard deviation ``process_noise``, held
over the period) and n of standard deviation ``measurement_noise`` (default: the sensor's
quantum over sqrt(12), the variance of a uniform rounding error). The a-priori covariance P
solves the discrete algebraic Riccati equation

    P = A P A^T - A P C^T (C P C^T + R)^-1 C P A^T + Q,      Q = s_w^2 G G^T,  R = s_n^2

(``scipy.linalg.solve_discrete_are(A^T, C^T, Q, R)``), and the gain is
``K = P C^T (C P C^T + R)^-1``: one (k_q, k_v) per joint (the quanta differ).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Number, Settings, setting
from armlaws.ctrl.estimators.estimator import JointObserver


@dataclass(frozen=True)
class KalmanSettings(Settings):
    process_noise: float = setting(5.0, unit="rad/s^2", check=Number(lo=0.0, lo_open=True), flag="--process-noise",
                                   help="std of the white acceleration the Kalman filter's joint model allows "
                                        "(default 5: estimate, the eq. (10) model error of a held torque)")
    measurement_noise: float = setting(0.0, unit="rad", check=Number(lo=0.0), flag="--measurement-noise",
                                       help="std of the position measurement (default 0: the sensor's quantum "
                                            "/ sqrt(12))")


def kalman_gain(A, process_noise: float, measurement_noise: float, control_period: float):
    """``(K (2,), P (2, 2))`` of the steady-state filter of one joint (module docstring)."""
    import scipy.linalg  # scipy (0.25 s) only when a Kalman filter is designed, not at start-up

    T = control_period
    G = np.array([[0.5 * T * T], [T]])
    Q = process_noise**2 * (G @ G.T)
    R = np.array([[measurement_noise**2]])
    C = np.array([[1.0, 0.0]])
    P = scipy.linalg.solve_discrete_are(A.T, C.T, Q, R)
    K = P @ C.T / (C @ P @ C.T + R)[0, 0]
    return K[:, 0], P


class Kalman(JointObserver):
    name = "kalman"
    settings_class = KalmanSettings

    def __init__(self, settings, control_period, q_quantum):
        super().__init__(settings, control_period, q_quantum)
        if settings.measurement_noise > 0:
            noise = np.full(self.q_quantum.shape, settings.measurement_noise)
        else:
            noise = self.q_quantum / np.sqrt(12.0)
        if not np.all(noise > 0):
            raise ConfigError("estimator 'kalman' needs a measurement noise: set measurement_noise > 0 [rad] "
                              "or a counts sensor (counts_per_rad > 0) on every joint")
        self.measurement_noise = noise
        gains = [kalman_gain(self.A, settings.process_noise, s, self.control_period)[0] for s in noise]
        self.gain = np.array(gains).T  # (2, nv)

    def describe(self) -> dict:
        return {**super().describe(), "process_noise_rad_s2": self.settings.process_noise,
                "measurement_noise_rad": self.measurement_noise.tolist()}
