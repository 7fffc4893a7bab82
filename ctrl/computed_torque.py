"""Feedback linearization, eq. (10) / (15) of the paper.

    tau = M(q) (u_c - q' - q) + g(q) + V(q, q')

With the controller's model equal to the plant, every joint then obeys
``q'' + q' + q = u_c`` exactly. The right-hand side is one RNEA call,
``rnea(q, v, a)`` with ``a = u_c - v - q``, since RNEA returns
``M a + V + g``. The model inside the controller is its own ``Robot`` and may
differ from the plant's (model error).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from armlaws.core.errors import ConfigError
from armlaws.ctrl.auxiliary import AuxiliaryLaw


class FeedbackLinearization:
    """A controller: an auxiliary law wrapped by eq. (10).

    Parameters
    ----------
    model : armlaws.sim.model.robot.Robot
        The controller's model of the arm (its M, V, g).
    law : AuxiliaryLaw
        Produces u_c once per control period.
    """

    def __init__(self, model, law: AuxiliaryLaw):
        if model.nq != model.nv:
            raise ConfigError(
                f"feedback linearization needs nq == nv (1-DoF joints); {model.name} has "
                f"nq={model.nq}, nv={model.nv}"
            )
        self.model = model
        self.law = law
        self._pin_model = model.model
        self._pin_data = model.model.createData()

    @property
    def name(self) -> str:
        return self.law.name

    def reset(self, q0, v0) -> None:
        """Start a new run from ``(q0, v0)``."""
        self.law.reset(np.asarray(q0, dtype=float), np.asarray(v0, dtype=float))

    def update(self, t, q, v, q_ref) -> np.ndarray:
        """Step the auxiliary law: u_c [rad], shape (nv,), held for one control period."""
        return self.law.update(t, q, v, q_ref)

    def torque_for(self, q, v, u_c) -> np.ndarray:
        """eq. (10): tau = M(q)(u_c - v - q) + g(q) + V(q, v) [N m], shape (nv,)."""
        # rnea returns a new array (Pinocchio copies data.tau out): nothing to copy here
        return pin.rnea(self._pin_model, self._pin_data, q, v, u_c - v - q)

    @property
    def inline_rnea(self):
        """``(model, data)`` of eq. (10)'s one RNEA, for a caller that writes it out.

        The loop's hot path (``armlaws.sim.loop``) evaluates eq. (10) at every physics step as
        ``rnea(model, data, q, v, (u_c - v) - q)`` into its own buffers instead of calling
        ``torque_for``: the same operations in the same order, so the same torque bit for bit
        (tests/sim/test_loop.py). None when a subclass redefines ``torque_for``: then it is called.
        """
        if type(self).torque_for is not FeedbackLinearization.torque_for:
            return None
        return self._pin_model, self._pin_data

    def torque(self, t, q, v, q_ref) -> np.ndarray:
        """One control step: the auxiliary law, then eq. (10)."""
        return self.torque_for(q, v, self.update(t, q, v, q_ref))
