"""What a state estimator is, and the predict-correct step the two joint observers share.

Interface (``simulate``'s controller stack and the device runtime call it alike): ``reset(q0)``, then once per
control period ``update(t, q_meas, u_prev) -> (q_hat, v_hat)``, where ``u_prev`` is the u_c
[rad] held over the last period. Arrays are (nv,) for one run or (nv, N) for N runs at once;
per-joint parameters are (nv,) and broadcast as (nv, 1). Every per-step operation is elementwise
numpy (no BLAS): the 2x2 state update of the observers is written out by hand.

The observers (Kalman, Luenberger) use the feedback-linearized joint of eq. (10)-(12),
``q'' + q' + q = u_c``, discretized with a zero-order hold at the control period (eq. 7-8):
``x(k+1) = A x(k) + B u(k)``, ``y = q``, ``x = [q, q']``.
"""

from __future__ import annotations

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.core.fields import POSITIVE, require
from armlaws.ctrl.linear_joint import discretize


def per_joint_column(values, like: np.ndarray) -> np.ndarray:
    """``values`` (nv,) shaped to broadcast against ``like``: (nv,) or (nv, 1) for (nv, N)."""
    values = np.asarray(values, dtype=float)
    return values.reshape(values.shape + (1,) * (like.ndim - 1))


class Estimator:
    """Base of the estimators: ``reset(q0)`` and ``update(t, q_meas, u_prev)`` (module docstring).

    Parameters
    ----------
    settings : Settings
        The estimator's own settings (its ``settings_class``).
    control_period : float
        [s] the period the estimator is called at.
    q_quantum : array, shape (nv,)
        [rad] the position quantum of the sensor per joint (1 / counts per radian; 0 for none).
    """

    name = "estimator"
    settings_class = None
    passes_state = False  # True: the estimate is the measured state itself, at any instant (``true``)

    def __init__(self, settings, control_period: float, q_quantum):
        self.settings = settings
        self.control_period = require("control_period", control_period, POSITIVE, "s")
        self.q_quantum = np.asarray(q_quantum, dtype=float)

    def reset(self, q0) -> None:
        """Start a run with the arm at rest at ``q0`` [rad], shape (nv,) or (nv, N)."""
        raise NotImplementedError

    def update(self, t, q_meas, u_prev, v_meas=None):
        """``(q_hat [rad], v_hat [rad/s])`` at time t [s] from the measured positions ``q_meas``
        [rad] and the u_c [rad] held over the last period; ``v_meas`` [rad/s], the measured
        velocity when the sensor gives one, is read by ``true`` only."""
        raise NotImplementedError

    def describe(self) -> dict:
        """The estimator's design figures, JSON-serialisable."""
        return {"estimator": self.name}


class JointObserver(Estimator):
    """A current-estimate observer on the linearized joint: predict with the model, correct with
    the gain ``(k_q, k_v)`` per joint. Subclasses set ``self.gain`` (2, nv) in ``__init__``.

    Per joint and period (eq. 7-8 model)::

        q_p = a11 q + a12 v + b1 u_prev          (prediction)
        v_p = a21 q + a22 v + b2 u_prev
        q   = q_p + k_q (q_meas - q_p)           (correction)
        v   = v_p + k_v (q_meas - q_p)
    """

    def __init__(self, settings, control_period, q_quantum):
        super().__init__(settings, control_period, q_quantum)
        A, B, _ = discretize(self.control_period)
        self.A, self.B = A, B
        self._a = (float(A[0, 0]), float(A[0, 1]), float(A[1, 0]), float(A[1, 1]))
        self._b = (float(B[0, 0]), float(B[1, 0]))
        self._q = self._v = None

    def reset(self, q0) -> None:
        q0 = np.array(q0, dtype=float)
        self._q, self._v = q0.copy(), np.zeros_like(q0)
        self._kq = per_joint_column(self.gain[0], q0)
        self._kv = per_joint_column(self.gain[1], q0)

    def update(self, t, q_meas, u_prev, v_meas=None):
        if self._q is None:
            raise ConfigError(f"estimator {self.name} used before reset()")
        a11, a12, a21, a22 = self._a
        b1, b2 = self._b
        q, v = self._q, self._v
        q_p = a11 * q + a12 * v + b1 * u_prev
        v_p = a21 * q + a22 * v + b2 * u_prev
        innovation = q_meas - q_p
        self._q = q_p + self._kq * innovation
        self._v = v_p + self._kv * innovation
        return self._q, self._v

    def describe(self) -> dict:
        return {"estimator": self.name, "gain_q": self.gain[0].tolist(), "gain_v": self.gain[1].tolist(),
                "error_eigenvalues": [np.abs(e).tolist() for e in self.error_eigenvalues()]}

    def error_eigenvalues(self) -> list:
        """Per joint, the eigenvalues of the estimation error's dynamics ``(I - K C) A``."""
        out = []
        for kq, kv in zip(self.gain[0], self.gain[1], strict=True):
            K = np.array([[kq], [kv]])
            out.append(np.linalg.eigvals((np.eye(2) - K @ np.array([[1.0, 0.0]])) @ self.A))
        return out
