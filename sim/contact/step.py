"""The contact time step: velocity-level semi-implicit Euler with point contacts, Coulomb friction
and Pinocchio's constraint solvers.

One step of ``dt`` [s] from (q, v) under the joint torques tau [N m] (shape (nv,), zero on the
objects' free-flyer rows):

1. candidates: every point of every ``Body`` whose signed distance phi [m] to the table, less
   its approach over the step (dt times its normal speed when closing), is under ``margin``;
   each becomes a ``pinocchio.PointContactConstraintModel`` between the table (joint 0, a frame on
   the top under the point, z the normal) and the body (the point in its joint's frame), with the
   body's friction coefficient; and every pair of shapes (arm-object, object-object, the arm's own) coal
   finds closer than ``margin`` gives a point contact per point of its contact patch
   (``_pair_contacts``; a bounding-sphere test first leaves out the arm-object and object-object
   pairs that cannot be that close, ``pairs_in_reach``);
2. free motion: v_free = v + dt ABA(q, v, tau);
3. the contact problem (``armlaws.sim.contact.solver``): G = J M^-1 J^T, g = J v_free plus
   phi / dt on the normal rows (all of a gap, so a closing point stops on the top; ``correction``
   times a penetration, pushed out over 1 / correction steps), solved for the impulses lambda
   [N s] in their cones, starting from the last step's impulses when the same points touch;
4. v' = v_free + M^-1 J^T lambda, then q' = integrate(q, dt v') (semi-implicit Euler on the
   configuration manifold).

The contact forces of the step are lambda / dt [N]. This is the scheme of Pinocchio 4's own
simulator examples and of MuJoCo (velocity-level, impulses, one solve per step), with two
differences that ``docs/guide/contact.md`` quantifies: MuJoCo's contacts are soft (solref,
solimp: a block rests with a small penetration) and its friction problem is convex (no De Saxce
correction); here the contacts are hard and the NCP is solved.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import coal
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
        The body each contact pushes.
    points : array, shape (k, 3)
        [m] the contact points (on the table, or on the pushing shape), world frame.
    depths : array, shape (k,)
        [m] signed distance at the step's start (< 0: penetration).
    forces : array, shape (k, 3)
        [N] force on ``bodies[i]``, world frame; its opposite acts on ``sources[i]``.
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
    sources: list = field(default_factory=list)  # what pushes: "table", or the other body's name

    def total(self, body: str | None = None) -> np.ndarray:
        """[N] the sum of the forces on ``body`` (from the table and the other bodies), or with
        None of the table's forces on every body, world frame, shape (3,)."""
        if not self.bodies:
            return np.zeros(3)
        if body is None:
            on = np.array([s == TABLE for s in self.sources], dtype=bool)
            return self.forces[on].sum(axis=0)
        on = np.array([b == body for b in self.bodies], dtype=bool)
        by = np.array([s == body for s in self.sources], dtype=bool)
        return self.forces[on].sum(axis=0) - self.forces[by].sum(axis=0)


TABLE = "table"  # the source of the table's contacts
# [m] added to the margin in the pairs' broad phase: a pair is culled only when its bounding spheres
# are farther apart than margin + this, far above coal's GJK and EPA tolerances (1e-6, their
# defaults, which its distance may be off by), so a culled pair is one coal would find apart too
BROAD_PHASE_SLACK = 1e-4


def _normal_frame(n) -> np.ndarray:
    """A rotation whose z axis is the unit vector n, shape (3,) (its x, y any orthonormal completion:
    x = n cross e normalized, e the world axis least along n, y = n cross x). The cross products are
    written out on Python floats, the same IEEE products and differences as numpy's on its scalars,
    without their per-element cost (a contact step makes two per patch); the norm's square is numpy's
    own sum for a vector, its root and the three quotients Python's, as correctly rounded as numpy's."""
    x, y, z = n.tolist()
    ax, ay, az = abs(x), abs(y), abs(z)
    i = 0 if ax <= ay and ax <= az else (1 if ay <= az else 2)  # np.argmin's: the first of the smallest
    e0, e1, e2 = float(i == 0), float(i == 1), float(i == 2)
    a, b, c = y * e2 - z * e1, z * e0 - x * e2, x * e1 - y * e0
    t1 = np.array([a, b, c])
    norm = math.sqrt(t1.dot(t1))  # np.linalg.norm's own sum for a vector (its x.dot(x))
    a, b, c = a / norm, b / norm, c / norm
    return np.array([[a, y * c - z * b, x], [b, z * a - x * c, y], [c, x * b - y * a, z]])


_NEXT, _AFTER = [1, 2, 0], [2, 0, 1]  # a 3-vector's components permuted for its cross products
# a twist (v, w)'s columns as v, w[_NEXT], w[_AFTER] (an index array: a list is converted at every use)
_TWIST = np.array([0, 1, 2, *(3 + i for i in _NEXT), *(3 + i for i in _AFTER)])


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
        # every body's points stacked, (K, 3) in their joints' frames, with their body and joint
        bodies = scene.bodies
        self._points = np.vstack([b.points for b in bodies]) if bodies else np.zeros((0, 3))
        self._body = [b for b in bodies for _ in range(len(b.points))]
        self._names = [b.name for b in self._body]
        self._points_next, self._points_after = self._points[:, _NEXT], self._points[:, _AFTER]
        self._lower = np.tri(self.model.nv, k=-1, dtype=bool)  # the strict lower triangle of (nv, nv)
        self._point_joint = np.array([b.joint for b in self._body], dtype=int)
        self._placements, self._frames = [], None  # the joints' placements of the step being taken
        self._last = (None, None)  # (which contacts, their impulses [N s]) of the last contact problem
        self._vectors = (None, None, None, [])  # (which contacts, models, datas, their copies) (_constraints)
        self._request = coal.CollisionRequest()
        self._request.security_margin = self.settings.margin  # shapes this close become candidates
        self._request.num_max_contacts = 1
        self._patch_request = coal.ContactPatchRequest()
        # the broad phase over the pairs other than the arm's own: the shapes' bounding spheres about
        # their frames' origins, the centres from the joints' frames at each step
        shapes = scene.shapes
        own = {i for _, i in scene.self_pairs}
        self._other_index = np.array([i for i in range(len(scene.pairs)) if i not in own], dtype=int)
        self._shape_joint = np.array([s.joint for s in shapes], dtype=int)
        # each shape's frame origin in its joint's frame, homogeneous, shape (n_shapes, 4)
        self._shape_origins = np.hstack([np.array([s.placement.translation for s in shapes]).reshape(-1, 3),
                                         np.ones((len(shapes), 1))])
        self._pair_a = np.array([scene.pairs[i][0] for i in self._other_index], dtype=int)
        self._pair_b = np.array([scene.pairs[i][1] for i in self._other_index], dtype=int)
        # the broad phase as two products on the joints' frames, flattened (njoints * 16,): row 3 p + r
        # of _pair_offsets gives axis r of pair p's centre of A less centre of B, _pair_sum adds a pair's
        # three squares
        n_pairs = len(self._pair_a)
        self._pair_offsets = np.zeros((3 * n_pairs, 16 * self.model.njoints))
        for p, (a, b) in enumerate(zip(self._pair_a, self._pair_b, strict=True)):
            for shape, sign in ((a, 1.0), (b, -1.0)):
                for r in range(3):
                    start = 16 * self._shape_joint[shape] + 4 * r  # row r of the joint's homogeneous matrix
                    self._pair_offsets[3 * p + r, start:start + 4] += sign * self._shape_origins[shape]
        self._pair_sum = np.kron(np.eye(n_pairs), np.ones(3))  # (pairs, 3 pairs)
        reach = np.array([shapes[a].radius + shapes[b].radius for a, b in zip(self._pair_a, self._pair_b, strict=True)])
        self._pair_reach2 = (reach + self.settings.margin + BROAD_PHASE_SLACK) ** 2  # [m^2] closer: coal decides
        # the arm's own pairs: Pinocchio's collision pass over the collision monitor's geometry model,
        # with geometry data of this step's own asking for contacts within the margin and checking
        # these pairs only (not the monitor's table, whose pairs are the candidates' points here).
        # They are not culled: Pinocchio's per-pair collision keeps state from call to call (a pair
        # skipped while far answered its first contact in other last bits than one asked at every
        # step, tests/sim/contact/test_contact_broad_phase.py's sweep), and the step must stay the
        # one it was. The other pairs (objects with objects and with the arm) go through the broad
        # phase, then coal's collide, which keeps none.
        self._geometry_data = None
        self._self_pairs = list(scene.self_pairs)  # (pair in geometry.collisionPairs, pair in scene.pairs)
        if scene.self_pairs:
            self._geometry_data = pin.GeometryData(scene.geometry)
            for request in self._geometry_data.collisionRequests:
                request.security_margin = self.settings.margin
                request.enable_contact = True
                request.num_max_contacts = 1
            checked = {k for k, _ in scene.self_pairs}
            for k in range(len(scene.geometry.collisionPairs)):
                if k not in checked:
                    self._geometry_data.deactivateCollisionPair(k)
        self._pair_models = {}  # (pair, patch) -> its points' contacts [(model, data), ...] (_patch_models)
        self._on_top = pin.SE3(self.table_rotation, np.zeros(3))  # scratch, set in place (_candidates)
        self._frame = pin.SE3.Identity()  # scratch: a contact's frame in the world, set in place (_pair_contacts)
        # one point contact per point, made once: table (joint 0) against the point on its body
        self._models, self._datas = [], []
        for body, point in zip(self._body, self._points, strict=True):
            cm = pin.PointContactConstraintModel(self.model, 0, pin.SE3.Identity(), body.joint,
                                                 pin.SE3(np.eye(3), point))
            cm.setFriction(body.friction)
            self._models.append(cm)
            self._datas.append(cm.createData())

    def _candidates(self, dt: float):
        """Which points are near the table (indices into the stacked points, shape (k,)), the
        points under them on the top [m] (k, 3) and their depths [m] (k,) (all bodies' points at
        once: the joints' placements and twists gathered, then one product)."""
        data = self.data
        n, margin = self.normal, self.settings.margin
        frames = self._frames[self._point_joint]  # (K, 4, 4)
        rotations, origins = frames[:, :3, :3], frames[:, :3, 3]
        # the joints' twists in their frames (np.concatenate gathers eigenpy's vectors at half np.array's
        # cost), each as v then w permuted twice for w x r, gathered on the joints before the points
        twists = np.concatenate([m.vector for m in data.v.tolist()]).reshape(-1, 6)[:, _TWIST][self._point_joint]
        linear, w_next, w_after = twists[:, :3], twists[:, 3:6], twists[:, 6:]
        world = np.einsum("kij,kj->ki", rotations, self._points) + origins
        phi = (world - self.table_origin) @ n
        # the points' velocities in the world: R (v + w x r)
        # w x r, its columns (w1 r2 - w2 r1, w2 r0 - w0 r2, w0 r1 - w1 r0) at once, r's permuted copies kept
        w_x_r = w_next * self._points_after - w_after * self._points_next
        velocity = np.einsum("kij,kj->ki", rotations, linear + w_x_r)
        near = (phi + dt * np.minimum(velocity @ n, 0.0) < margin).nonzero()[0]  # (np.flatnonzero's, unwrapped)
        return near, world[near] - phi[near, None] * n, phi[near]

    def _constraints(self, key, near, on_top, pair_models, pair_placements):
        """The step's constraint vectors (models, datas): the table's point contacts under the points
        ``on_top`` (``_candidates``), then the pairs' (``pair_models``, their (joint 1, joint 2)
        placements ``pair_placements``), each with its placements set and its calc made.

        The vectors hold copies of the models and datas. When the step's contacts are the last
        step's (``key``: the same table points, the same pairs' patch sizes in the same order), the
        last vectors are kept and their copies set and calc'd in place, without a copy per contact
        per step: a calc sets its data from its placements and the step's kinematics, and nothing
        else writes into the copies (the Jacobian and the solver read them), so they hold what fresh
        copies would; field by field and serialized, at every step of a pick-and-place run and of
        the arm's waist sweep, they did."""
        model, data = self.model, self.data
        if key == self._vectors[0]:
            targets = self._vectors[3]
        else:  # the models themselves, copied into new vectors once set
            targets = [(self._models[i], self._datas[i]) for i in near.tolist()] + pair_models
        top = self._on_top  # the table's frame under a point: its rotation fixed, its translation the point's
        for (cm, cd), point in zip(targets[:len(on_top)], on_top, strict=True):  # (the table's side moves under it)
            top.translation = point
            cm.joint1_placement = top
            cm.calc(model, data, cd)
        for (cm, cd), (M1, M2) in zip(targets[len(on_top):], pair_placements, strict=True):
            cm.joint1_placement, cm.joint2_placement = M1, M2
            cm.calc(model, data, cd)
        if key != self._vectors[0]:
            cms, cds = pin.StdVec_ConstraintModel(), pin.StdVec_ConstraintData()
            for cm, cd in targets:
                cms.append(cm)
                cds.append(cd)
            # the copies themselves (references into the vectors, which are not resized again)
            self._vectors = (key, cms, cds, [(cms[j].extract(), cds[j].extract()) for j in range(len(targets))])
        return self._vectors[1], self._vectors[2]

    def _near_pairs(self) -> np.ndarray:
        """The broad phase, all pairs but the arm's own at once, on this step's joint frames: True
        for the pairs whose shapes' bounding spheres are within margin + ``BROAD_PHASE_SLACK`` of
        each other (coal decides those), False for the others, which cannot touch; shape
        (len(self._other_index),)."""
        if not len(self._pair_a):
            return np.zeros(0, dtype=bool)
        # (a decision with slack: any rounding of the centres will do, so the fewest numpy calls)
        d = self._pair_offsets @ self._frames.reshape(-1)  # centre of A less centre of B, per pair and axis
        return self._pair_sum @ (d * d) <= self._pair_reach2

    def pairs_in_reach(self, q) -> np.ndarray:
        """Which of the scene's pairs a step at q (nq,) tests exactly: bool, shape
        (len(scene.pairs),); the arm's own always, the others when the broad phase passes them (a
        pair it leaves out is farther apart than the margin). Uses the step's kinematics data, which
        the next step computes afresh."""
        pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        self._frames = np.array([M.homogeneous for M in self.data.oMi.tolist()])
        out = np.ones(len(self.scene.pairs), dtype=bool)
        out[self._other_index] = self._near_pairs()
        return out

    def _patch_models(self, index: int, A, B, patch: int, size: int) -> list:
        """The point contacts (model, data) of the first ``size`` points of patch ``patch`` of pair
        ``index`` (shape A pushing shape B), made the first time they are needed (then kept in
        ``_pair_models``, as the table's are: their joints and friction stay, their two placements
        are set at each step)."""
        models = self._pair_models.get((index, patch))
        if models is None:
            models = self._pair_models[index, patch] = []
        while len(models) < size:
            cm = pin.PointContactConstraintModel(self.model, A.joint, pin.SE3.Identity(), B.joint, pin.SE3.Identity())
            cm.setFriction(max(A.friction, B.friction))
            models.append((cm, cm.createData()))
        return models[:size]

    def _transform(self, transforms: list, shape: int):
        """Shape ``shape``'s placement in the world as a coal transform, made once per step."""
        T = transforms[shape]
        if T is None:
            A = self.scene.shapes[shape]
            M = self._placements[A.joint] * A.placement
            T = transforms[shape] = coal.Transform3s(M)  # (Pinocchio's converter: M's rotation and translation)
        return T

    def _pair_contacts(self):
        """Contacts between the scene's pairs of shapes (arm-object, object-object): coal finds
        the pairs closer than ``margin`` and their contact patches (a face's polygon, an edge's
        ends); each patch point is a point contact from shape 1 (the pusher, a frame with z along
        the patch's normal) to shape 2. Returns the record's part (bodies, sources, points,
        depths), the patches' signature, and each point's contact (model, data) and its two joint
        placements, for ``_constraints``."""
        data, model = self.data, self.model
        shapes = self.scene.shapes
        bodies, sources, points, depths, signature = [], [], [], [], []
        models, placements = [], []  # per point: its (model, data), its (joint 1, joint 2) placements
        found = []  # (pair index, shape A, shape B, TA, TB, collision result) of the pairs touching
        near = self._near_pairs()
        if self._geometry_data is not None:
            geometry, gdata = self.scene.geometry, self._geometry_data
            pin.updateGeometryPlacements(model, data, geometry, gdata)
            if pin.computeCollisions(geometry, gdata, False):  # some own pair touches: which
                for k, index in self._self_pairs:
                    result = gdata.collisionResults[k]
                    if result.isCollision():
                        pair = geometry.collisionPairs[k]
                        MA, MB = gdata.oMg[pair.first], gdata.oMg[pair.second]
                        a, b = self.scene.pairs[index]
                        found.append((index, shapes[a], shapes[b], coal.Transform3s(MA), coal.Transform3s(MB), result))
        transforms = [None] * len(shapes)  # each shape's coal transform this step (a shape is in several pairs)
        for index in self._other_index[near].tolist():
            a, b = self.scene.pairs[index]
            A, B = shapes[a], shapes[b]
            TA, TB = self._transform(transforms, a), self._transform(transforms, b)
            result = coal.CollisionResult()
            if coal.collide(A.geometry, TA, B.geometry, TB, self._request, result):
                found.append((index, A, B, TA, TB, result))
        frame = self._frame
        for index, A, B, TA, TB, result in found:
            patches = coal.ContactPatchResult()
            coal.computeContactPatch(A.geometry, TA, B.geometry, TB, result, self._patch_request, patches)
            J1, J2 = self._placements[A.joint], self._placements[B.joint]
            for k in range(patches.numContactPatches()):
                patch = patches.getContactPatch(k)
                n = np.asarray(patch.getNormal(), dtype=float)
                R = _normal_frame(n)
                # each point's frame, (R, p) on a side, is the scratch placement with its rotation set
                # once per patch and its translation per point: the values pin.SE3(R, p) would hold,
                # without its constructor's overload resolution at every point
                frame.rotation = R
                size = patch.size()
                models += self._patch_models(index, A, B, k, size)
                for i in range(size):
                    p1, p2 = np.asarray(patch.getPointShape1(i)), np.asarray(patch.getPointShape2(i))
                    frame.translation = p1
                    M1 = J1.actInv(frame)
                    frame.translation = p2
                    placements.append((M1, J2.actInv(frame)))
                    points.append(p1)
                    # (a vector's dot is @'s product of two vectors, the same BLAS dot, without the ufunc's dispatch)
                    depths.append(float((p2 - p1).dot(n)))
                bodies += [B.name] * size
                sources += [A.name] * size
                self._rotations += [R] * size
                signature.append((index, size))
        return bodies, sources, np.array(points).reshape(-1, 3), np.array(depths), signature, models, placements

    def step(self, q, v, tau, dt: float):
        """``(q', v')`` after one step of ``dt`` [s] under ``tau`` [N m] (module docstring); q shape
        (nq,), v and tau (nv,). The step's contacts are in ``self.contacts``."""
        model, data = self.model, self.data
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        pin.forwardKinematics(model, data, q, v)
        pin.computeJointJacobians(model, data, q)
        # the joints' placements (copies, which eigenpy's tolist makes at a fraction of the cost of
        # indexing the vector) and (njoints, 4, 4) their matrices, for every point and shape
        self._placements = data.oMi.tolist()
        self._frames = np.array([M.homogeneous for M in self._placements])
        near, points, depths = self._candidates(dt)
        self._rotations = []  # the pair contacts' frames (world), in order
        pair_bodies, pair_sources, pair_points, pair_depths, signature, models, placements = self._pair_contacts()
        key = (near.tobytes(), tuple(signature))  # which contacts: the same as the last step's, or not
        cms, cds = self._constraints(key, near, points, models, placements)
        bodies = [self._names[i] for i in near.tolist()] + pair_bodies
        sources = [TABLE] * len(near) + pair_sources
        if pair_bodies:
            points, depths = np.concatenate([points, pair_points]), np.concatenate([depths, pair_depths])
        if len(cms):  # (every constraint's calc made in _constraints)
            J = pin.getConstraintsJacobian(model, data, cms, cds)
        tau = np.asarray(tau, dtype=float)
        v_free = v + dt * pin.aba(model, data, q, v, tau)
        if not len(cms):
            self.contacts = _no_contacts()
            self._last = (None, None)
            return pin.integrate(model, q, dt * v_free), v_free
        # G = J M^-1 J^T dense: the sparse Cholesky of Pinocchio's KKT matrix (ConstraintCholeskyDecomposition)
        # is singular for a face's coplanar corners without damping (PGS returned NaN, ADMM lost accuracy)
        Minv = pin.computeMinverse(model, data, q)
        # Pinocchio fills the upper triangle: the lower one mirrors it (as np.triu(Minv) + np.triu(Minv, 1).T,
        # bit for bit, the + 0.0 included: it turns a -0.0 into 0.0)
        np.copyto(Minv, Minv.T, where=self._lower)
        Minv += 0.0
        MinvJt = Minv @ J.T
        g = J @ v_free
        correction = self.settings.correction
        # (with the default correction 1 a gap and a penetration are the same term: 1.0 * x is x, bit for bit)
        g[2::3] += (depths if correction == 1.0 else np.where(depths > 0.0, depths, correction * depths)) / dt
        # the same contacts as the last step: start from its impulses
        impulses = self.solver.solve(pin.DelassusOperatorDense(J @ MinvJt), g, cms, cds,
                                     self._last[1] if key == self._last[0] else None)
        self._last = (key, impulses)
        v_next = v_free + MinvJt @ impulses
        local = impulses.reshape(-1, 3) / dt  # [N] in each contact's frame
        rotations = [self.table_rotation] * len(near) + self._rotations
        forces = np.einsum("kij,kj->ki", np.array(rotations), local)
        self.contacts = Contacts(bodies, points, depths, forces, self.solver.iterations, self.solver.converged,
                                 sources)
        return pin.integrate(model, q, dt * v_next), v_next
