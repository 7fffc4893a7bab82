"""The simulated arm: a model of its own, and what acts on it besides the controller.

The plant's model may differ from the controller's (model error). Plant-side
effects are ``Perturbation`` hooks (``armlaws.sim.perturbations``) applied in order: each may change the
torque that reaches the joints (saturation, friction, disturbances) and the
state the controller measures (encoder noise). With none, the plant is the
rigid-body model integrated by ABA.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

# ABA's convention for the plant: WORLD, the one pinocchio.abaInParallel uses (armlaws.sim.batch),
# so a batched column steps its plant with the same operations as the single loop.
ABA_CONVENTION = pin.Convention.WORLD


class Plant:
    """The arm being simulated.

    Parameters
    ----------
    robot : armlaws.sim.model.robot.Robot
        The plant's model (copy it before changing masses: ``robot.copy()``).
    perturbations : sequence of Perturbation
        Applied in order to the torque, and to the measurement.
    seed : int
        Seed of the generator handed to random perturbations at ``reset``.
    stops : armlaws.sim.joint_stops.JointStops, optional
        Joint limits as stops (or watched), applied after every physics step; None: the paper's
        idealized plant, whose joints pass their limits.
    monitors : sequence
        Checks of every logged sample (``reset()``, ``sample(k, t, q, v)``), e.g. collisions
        (``armlaws.sim.collision_monitor``); one may end the run by raising ``RunStopped``.
    name : str, optional
        Which plant this is (``armlaws.sim.plant_choice``: ``"physical"``, ``"paper"``, ...), for
        the records; None: built by hand.
    """

    def __init__(self, robot, perturbations=(), seed: int = 0, stops=None, monitors=(), name=None):
        self.robot = robot
        self.name = name
        self.perturbations = tuple(perturbations)
        self.seed = seed
        self.stops = stops
        self.monitors = tuple(monitors)
        self._model = robot.model
        self._data = robot.model.createData()

    @property
    def nv(self) -> int:
        return self._model.nv

    def reset(self) -> None:
        rng = np.random.default_rng(self.seed)
        for p in self.perturbations:
            p.reset(rng)
        if self.stops is not None:
            self.stops.reset()
        for m in self.monitors:
            m.reset()

    def applied_torque(self, t, q, v, tau) -> np.ndarray:
        """Torque [N m] that reaches the joints, shape (nv,)."""
        for p in self.perturbations:
            tau = p.torque(t, q, v, tau)
        return tau

    def acceleration(self, t, q, v, tau) -> np.ndarray:
        """Joint accelerations [rad/s^2] under commanded torque ``tau``, shape (nv,)."""
        if self.perturbations:
            tau = self.applied_torque(t, q, v, tau)
        return pin.aba(self._model, self._data, q, v, tau, ABA_CONVENTION)

    def measure(self, t, q, v):
        """The measured ``(q, v)`` the controller sees."""
        for p in self.perturbations:
            q, v = p.measure(t, q, v)
        return q, v
