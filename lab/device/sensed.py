"""The runtime's sensing inside ``simulate``: encoder counts and the runtime's velocity estimate.

On a device the law sees the calibration's angles of the encoder counts and the estimator's
velocity (``armlaws.lab.device.velocity``), not the true state. ``Sensed`` wraps a controller
so that ``simulate`` gives it the same: the loop's q is rounded to counts and back, and v is the
estimator's. It is how a run on the twin is compared with ``simulate`` "with the same sensing"
until the sensing issue (22) adds the measurement and estimator stages to the loop itself.
"""

from __future__ import annotations

import numpy as np

from armlaws.lab.device.velocity import BackwardDifference


class Sensed:
    """``controller`` seeing counts and estimated velocities (module docstring).

    Parameters
    ----------
    controller : ctrl.computed_torque.FeedbackLinearization
    calibration : armlaws.lab.device.calibration.Calibration
    estimator : optional
        ``reset(q0)``, ``update(t, q_meas, u_prev) -> (q_hat, v_hat)``; default: a backward difference.
    """

    def __init__(self, controller, calibration, estimator=None):
        self.controller = controller
        self.law = controller.law
        self.calibration = calibration
        self.estimator = estimator or BackwardDifference()

    @property
    def name(self) -> str:
        return self.controller.name

    def reset(self, q0, v0) -> None:
        q = self.calibration.to_q(self.calibration.to_counts(q0))
        self.estimator.reset(q)
        self.controller.reset(q, np.zeros_like(q))
        self._u = np.array(q, dtype=float)
        self._q, self._v = q, np.zeros_like(q)

    def update(self, t, q, v, q_ref):
        q_meas = self.calibration.to_q(self.calibration.to_counts(q))
        self._q, self._v = self.estimator.update(t, q_meas, self._u)
        self._u = self.controller.update(t, self._q, self._v, q_ref)
        return self._u

    def torque_for(self, q, v, u_c):
        """eq. (10) at the sensed state of the last sample (the loop holds it: ``linearize_at="control"``)."""
        return self.controller.torque_for(self._q, self._v, u_c)
