"""The contact time step: velocity-level semi-implicit Euler with point contacts, Coulomb friction
and Pinocchio's constraint solvers.

One step of ``dt`` [s] from (q, v) under the joint torques tau [N m] (shape (nv,), zero on the
objects' free-flyer rows):

1. candidates: every point of every ``Body`` whose signed distance phi [m] to the table, less
   its approach over the step (dt times its normal speed when closing), is under ``margin``;
   each becomes a ``pinocchio.PointContactConstraintModel`` between the table (joint 0, a frame on
   the top under the point, z the normal) and the body (the point in its joint's frame), with the
   body's friction coefficient;
2. free motion: v_free = v + dt ABA(q, v, tau);
3. the contact problem (``armlaws.sim.contact.solver``): G = J M^-1 J^T, g = J v_free plus
   phi / dt on the normal rows (all of a gap, so a closing point stops on the top; ``correction``
   times a penetration, pushed out over 1 / correction steps), solved for the impulses lambda
   [N s] in their cones;
4. v' = v_free + M^-1 J^T lambda, then q' = integrate(q, dt v') (semi-implicit Euler on the
   configuration manifold).

The contact forces of the step are lambda / dt [N]. This is the scheme of Pinocchio 4's own
simulator examples and of MuJoCo (velocity-level, impulses, one solve per step), with two
differences that ``docs/guide/contact.md`` quantifies: MuJoCo's contacts are soft (solref,
solimp: a block rests with a small penetration) and its friction problem is convex (no De Saxce
correction); here the contacts are hard and the NCP is solved.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from armlaws.core.fields import Nested, Number, Settings, setting
from armlaws.sim.contact.solver import ContactSolver, SolverSettings


@dataclass(frozen=True)
class ContactSettings(Settings):
    """How contacts enter a step, and which solver resolves them."""

    label = "contact"
    margin: float = setting(1e-3, unit="m", check=Number(lo=0.0),
                            help="a point this close to the table after its approach over the step enters the "
                                 "contact problem (1 mm)")
    correction: float = setting(1.0, unit="1", check=Number(lo=0.0, hi=1.0),
                                help="share of a penetration removed per step (1: all of it)")
    solver: SolverSettings = field(default_factory=SolverSettings,
                                   metadata={"check": Nested(SolverSettings), "unit": "", "help":
                                             "the constraint solver and its tolerances", "flag": None})


@dataclass
class Contacts:
    """The contacts of one step.

    Attributes
    ----------
    bodies : list of str
        The body of each contact.
    points : array, shape (k, 3)
        [m] the contact points on the table, world frame.
    depths : array, shape (k,)
        [m] signed distance of each body point to the table at the step's start (< 0: penetration).
    forces : array, shape (k, 3)
        [N] force of the table on each body, world frame.
    iterations : int
        The solver's iterations (0: no contact).
    converged : bool
    """

    bodies: list
    points: np.ndarray
    depths: np.ndarray
    forces: np.ndarray
    iterations: int = 0
    converged: bool = True

    def total(self, body: str | None = None) -> np.ndarray:
        """[N] the sum of the forces (on ``body`` only, if named), world frame, shape (3,)."""
        mask = [True] * len(self.bodies) if body is None else [b == body for b in self.bodies]
        return self.forces[np.asarray(mask, dtype=bool)].sum(axis=0) if self.bodies else np.zeros(3)


def _no_contacts() -> Contacts:
    return Contacts([], np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)))


class ContactStep:
    """Steps a ``Scene`` (module docstring).

    Parameters
    ----------
    scene : armlaws.sim.contact.scene.Scene
    settings : ContactSettings
    """

    def __init__(self, scene, settings: ContactSettings | None = None):
        self.scene = scene
        self.settings = ContactSettings() if settings is None else settings
        self.solver = ContactSolver(self.settings.solver)
        self.model, self.data = scene.model, scene.model.createData()
        table = scene.table.placement()
        self.table_rotation = table.rotation.copy()
        self.normal = table.rotation[:, 2].copy()
        self.table_origin = table.translation.copy()
        self.contacts = _no_contacts()

    def _candidates(self, dt: float):
        """Constraint models of the points near the table, their bodies, points and depths."""
        model, data = self.model, self.data
        n, origin, margin = self.normal, self.table_origin, self.settings.margin
        cms, cds, names, points, depths = pin.StdVec_ConstraintModel(), pin.StdVec_ConstraintData(), [], [], []
        for body in self.scene.bodies:
            M = data.oMi[body.joint]
            R = M.rotation
            world = body.points @ R.T + M.translation
            phi = (world - origin) @ n
            twist = data.v[body.joint]  # in the joint's frame
            speed = (twist.linear + np.cross(twist.angular, body.points)) @ R.T @ n
            near = np.flatnonzero(phi + dt * np.minimum(speed, 0.0) < margin)
            for i in near:
                on_top = world[i] - phi[i] * n
                cm = pin.PointContactConstraintModel(model, 0, pin.SE3(self.table_rotation, on_top), body.joint,
                                                     pin.SE3(np.eye(3), body.points[i]))
                cm.setFriction(body.friction)
                cms.append(cm)
                cds.append(cm.createData())
                names.append(body.name)
                points.append(on_top)
                depths.append(phi[i])
        return cms, cds, names, np.array(points).reshape(-1, 3), np.array(depths)

    def step(self, q, v, tau, dt: float):
        """``(q', v')`` after one step of ``dt`` [s] under ``tau`` [N m] (module docstring); q shape
        (nq,), v and tau (nv,). The step's contacts are in ``self.contacts``."""
        model, data = self.model, self.data
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        pin.forwardKinematics(model, data, q, v)
        pin.computeJointJacobians(model, data, q)
        cms, cds, names, points, depths = self._candidates(dt)
        if len(cms):
            for cm, cd in zip(cms, cds, strict=True):
                cm.calc(model, data, cd)
            J = pin.getConstraintsJacobian(model, data, cms, cds)
        v_free = v + dt * pin.aba(model, data, q, v, np.asarray(tau, dtype=float))
        if not len(cms):
            self.contacts = _no_contacts()
            return pin.integrate(model, q, dt * v_free), v_free
        Minv = pin.computeMinverse(model, data, q)
        Minv = np.triu(Minv) + np.triu(Minv, 1).T  # Pinocchio fills the upper triangle
        MinvJt = Minv @ J.T
        g = J @ v_free
        g[2::3] += np.where(depths > 0.0, depths, self.settings.correction * depths) / dt
        impulses = self.solver.solve(J @ MinvJt, g, cms, cds)
        v_next = v_free + MinvJt @ impulses
        forces = impulses.reshape(-1, 3) @ self.table_rotation.T / dt
        self.contacts = Contacts(names, points, depths, forces, self.solver.iterations, self.solver.converged)
        return pin.integrate(model, q, dt * v_next), v_next
