"""What an actuator model is: reflected inertia for the plant's model, and a torque hook on the plant.

After eq. (10) the controller commands a joint torque; an ideal torque source delivers it. A
real joint is a motor behind a gearbox: its rotor's inertia, reflected through the gear ratio N,
adds ``N^2 J_m`` to the joint's diagonal of M(q) (Pinocchio's ``model.armature``, which CRBA,
RNEA and ABA all include), and it can only deliver the torque its supply allows at the joint's
speed. An ``Actuator`` gives both: ``armature()`` for the plant's (and, when the controller knows
it, the controller's) model, and ``torque`` as a plant hook (``armlaws.sim.perturbations``) that
limits the commanded torque and records what the motors did.
"""

from __future__ import annotations

import numpy as np

from armlaws.sim.plant_effect import Perturbation


class Actuator(Perturbation):
    """Base of the actuator models: a torque hook with a reflected inertia (module docstring)."""

    name = "actuator"
    #: the model bounds the torque the joints receive (motors behind a supply); it then replaces
    #: the plant's effort-limit saturation (``PlantEffect.motors_replace``)
    limits_torque = True

    def armature(self) -> np.ndarray:
        """Reflected inertia added to each joint's diagonal of M [kg m^2], shape (nv,)."""
        raise NotImplementedError

    def summary(self) -> dict:
        """JSON-ready: the model's figures and what the motors did in the run."""
        return {}

    def first_event_line(self) -> str | None:
        """One line on the first time a motor could not deliver the commanded torque, or None."""
        return None
