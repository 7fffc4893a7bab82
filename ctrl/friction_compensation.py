"""Eq. (10) with identified joint friction added to V: the torque the friction takes is fed forward.

    tau = M(q) (u_c - q' - q) + g(q) + V(q, q') + f_v q' + f_c sat(q' / v_s)

The paper's V holds the Coriolis and centrifugal torques only; a real arm's joints also lose
torque to friction, and an identified model (``armlaws.ident``) knows it. With the
plant's friction equal to the model's (``armlaws.sim.perturbations.friction``, same ``v_s``)
every joint again obeys ``q'' + q' + q = u_c``.
"""

from __future__ import annotations

import numpy as np

from armlaws.ctrl.computed_torque import FeedbackLinearization


class FrictionCompensation(FeedbackLinearization):
    """Feedback linearization whose model includes joint friction.

    Parameters
    ----------
    model : armlaws.sim.model.robot.Robot
    law : armlaws.ctrl.auxiliary.AuxiliaryLaw
    viscous : array, shape (nv,)
        [N m s/rad] f_v.
    coulomb : array, shape (nv,)
        [N m] f_c.
    coulomb_speed : float
        [rad/s] v_s of sat(q'/v_s); 0: the exact sign.
    """

    columns = False  # its friction term is written for one run's (nv,) vectors

    def __init__(self, model, law, viscous, coulomb, coulomb_speed: float):
        super().__init__(model, law)
        self.viscous = np.asarray(viscous, float)
        self.coulomb = np.asarray(coulomb, float)
        self.coulomb_speed = float(coulomb_speed)

    def friction_torque(self, v) -> np.ndarray:
        """f_v v + f_c sat(v / v_s) [N m], the shape of v [rad/s]."""
        s = np.sign(v) if self.coulomb_speed == 0 else np.clip(v / self.coulomb_speed, -1.0, 1.0)
        return self.viscous * v + self.coulomb * s

    def torque_for(self, q, v, u_c) -> np.ndarray:
        """eq. (10) plus the model's friction [N m], shape (nv,)."""
        return super().torque_for(q, v, u_c) + self.friction_torque(v)
