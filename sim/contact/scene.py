"""A contact scene: a table, objects on it and optionally the arm, as one Pinocchio model.

The scene's model is the arm's model (if any) with one free-flyer joint per object appended, so
its configuration is the arm's q (nq_arm values, first) followed by each object's position [m]
and unit quaternion (x, y, z, w), and its velocity the arm's v followed by each object's twist in
its body frame (Pinocchio's free-flyer convention: linear [m/s], then angular [rad/s]).

Every body that may touch the table carries points in its joint's frame (``Body``): an object's
corners or rims (``armlaws.sim.contact.objects``), and for the arm the corners of each moving
collision geometry's local bounding box (exact for the ED7220C, whose collision geometry is boxes;
a conservative hull for a mesh). The table is a plane through (0, 0, ``height``) whose normal is
the world's z tilted by ``tilt`` about the world's x: a half-space below it, as the collision
monitor's table (``armlaws.sim.model.collision``), but it can be tilted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Number, Settings, setting


@dataclass(frozen=True)
class Table(Settings):
    """The table: a plane, and the friction of the arm's links on it."""

    label = "table"
    height: float = setting(0.0, unit="m", check=Number(), help="height of the table's top at the world's origin")
    tilt: float = setting(0.0, unit="rad", check=Number(lo=-np.pi / 2, hi=np.pi / 2, lo_open=True, hi_open=True),
                          help="rotation of the table's top about the world's x axis (0: level)")
    friction: float = setting(0.5, unit="1", check=Number(lo=0.0),
                              help="Coulomb friction of the arm's links on the table (estimate: 0.5)")

    def placement(self) -> pin.SE3:
        """World from table frame: origin on the top, z the top's normal (upwards)."""
        return pin.SE3(pin.utils.rotate("x", self.tilt), np.array([0.0, 0.0, self.height]))


@dataclass(frozen=True)
class Body:
    """A body that may touch the table.

    Attributes
    ----------
    name : str
        The object's or the link's name.
    joint : int
        Its joint in the scene's model.
    points : array, shape (k, 3)
        [m] points in the joint's frame.
    friction : float
        [1] Coulomb friction coefficient of its contacts.
    is_object : bool
        True for an object (a free body), False for a link of the arm.
    """

    name: str
    joint: int
    points: np.ndarray
    friction: float
    is_object: bool


@dataclass(frozen=True)
class Shape:
    """A body's collision shape, for contacts between bodies (arm-object, object-object).

    Attributes
    ----------
    name : str
    joint : int
        Its joint in the scene's model.
    geometry : coal.CollisionGeometry
        A box or cylinder centred on its frame.
    placement : pinocchio.SE3
        Its frame in the joint's frame.
    friction : float
        [1] its Coulomb coefficient (a pair takes the larger of its two, as MuJoCo does).
    radius : float
        [m] of a sphere about its frame's origin holding it (the pairs' broad phase).
    """

    name: str
    joint: int
    geometry: object
    placement: pin.SE3
    friction: float
    radius: float


def _shape(name, joint, geometry, placement, friction) -> Shape:
    geometry.computeLocalAABB()
    box = geometry.aabb_local
    radius = float(np.max(np.linalg.norm(_box_corners(np.asarray(box.min_), np.asarray(box.max_)), axis=1)))
    return Shape(name, int(joint), geometry, placement, float(friction), radius)


def _box_corners(lo, hi) -> np.ndarray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


class Scene:
    """The table, the objects and the arm in one model (module docstring).

    Parameters
    ----------
    objects : sequence of armlaws.sim.contact.objects.Block or Cylinder
        Free bodies, each with its start pose; names must differ.
    table : Table
        The table (default level, at z = 0).
    robot : armlaws.sim.model.robot.Robot, optional
        The arm; None: objects only.
    collisions : armlaws.sim.model.collision.CollisionModel, optional
        The arm's collision geometry, whose moving geometries touch the table; None: the arm
        does not touch it (its links pass through).

    Attributes
    ----------
    model : pinocchio.Model
    bodies : list of Body
        The bodies that may touch the table, with their points.
    shapes : list of Shape
        The objects' shapes, then the arm's collision geometries (the base's too).
    pairs : list of (int, int)
        Indices into ``shapes`` of the pairs whose contacts are resolved: every two objects, the
        arm's geometries (the base's too) with every object, and the arm's pairs the collision
        monitor checks (its self-contacts).
    geometry : pinocchio.GeometryModel or None
        The collision monitor's geometry model (read, never changed here).
    self_pairs : list of (int, int)
        For the arm's own pairs: the index of the pair in ``geometry.collisionPairs`` and in
        ``pairs``.
    nq_arm, nv_arm : int
        The arm's share of q and v (0 without an arm).
    """

    def __init__(self, objects=(), table: Table | None = None, robot=None, collisions=None):
        self.table = Table() if table is None else table
        self.objects = tuple(objects)
        names = [o.name for o in self.objects]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ConfigError(f"object name {twice[0]!r} is used twice; every object needs its own name")
        self.robot = robot
        self.model = pin.Model(robot.model) if robot is not None else pin.Model()
        self.nq_arm, self.nv_arm = self.model.nq, self.model.nv
        self.bodies, self.shapes = [], []
        self.object_joints = []
        for obj in self.objects:
            joint = self.model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), obj.name)
            self.model.appendBodyToJoint(joint, obj.inertia(), pin.SE3.Identity())
            self.object_joints.append(joint)
            self.bodies.append(Body(obj.name, joint, obj.contact_points(), float(obj.friction), True))
            self.shapes.append(_shape(obj.name, joint, obj.geometry(), pin.SE3.Identity(), obj.friction))
        n = len(self.objects)
        self.pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
        self.geometry, self.self_pairs = None, []
        if collisions is not None:
            self.bodies += self._arm_bodies(collisions)
            index = {}  # the arm's geometries (the base's too, not the monitor's table) -> shapes
            for i, g in collisions.link_objects():
                index[i] = len(self.shapes)
                self.shapes.append(_shape(collisions.model.frames[g.parentFrame].name, g.parentJoint, g.geometry,
                                          g.placement, self.table.friction))
            self.pairs += [(a, o) for a in index.values() for o in range(n)]
            # the arm against itself: the pairs the collision monitor checks (adjacent links, the
            # SRDF's and those touching at the reference are not among them), found by Pinocchio's
            # collision pass over its geometry model
            self.geometry = collisions.geom
            for k, p in enumerate(collisions.geom.collisionPairs):
                if p.first in index and p.second in index:
                    self.self_pairs.append((k, len(self.pairs)))
                    self.pairs.append((index[p.first], index[p.second]))
        self.data = self.model.createData()

    def _arm_bodies(self, collisions) -> list:
        """One Body per moving collision geometry: its bounding box's corners in its joint's frame."""
        out = []
        for _, geom in collisions.link_objects():
            if geom.parentJoint == 0:
                continue  # fixed to the world (the base): it stands on the table
            geom.geometry.computeLocalAABB()
            box = geom.geometry.aabb_local
            corners = _box_corners(np.asarray(box.min_), np.asarray(box.max_))
            in_joint = corners @ geom.placement.rotation.T + geom.placement.translation
            link = collisions.model.frames[geom.parentFrame].name
            out.append(Body(link, int(geom.parentJoint), in_joint, float(self.table.friction), False))
        return out

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    def q0(self, q_arm=None) -> np.ndarray:
        """The scene's start: the arm at ``q_arm`` [rad] (default its neutral), shape (nq_arm,), and
        every object at its start pose; shape (nq,)."""
        q = pin.neutral(self.model)
        if self.nq_arm:
            if q_arm is not None:
                q_arm = np.asarray(q_arm, dtype=float)
                if q_arm.shape != (self.nq_arm,):
                    raise ConfigError(f"q_arm has shape {q_arm.shape}; expected ({self.nq_arm},) [rad]")
                q[:self.nq_arm] = q_arm
        for obj, joint in zip(self.objects, self.object_joints, strict=True):
            i = self.model.joints[joint].idx_q
            q[i:i + 7] = pin.SE3ToXYZQUAT(obj.placement())
        return q

    def object_pose(self, q, index: int) -> np.ndarray:
        """Object ``index``'s pose in q: position [m] and quaternion (x, y, z, w), shape (7,)."""
        i = self.model.joints[self.object_joints[index]].idx_q
        return np.asarray(q[i:i + 7], dtype=float).copy()

    def object_velocity(self, v, index: int) -> np.ndarray:
        """Object ``index``'s twist in v: linear [m/s] then angular [rad/s] in its body frame, shape (6,)."""
        i = self.model.joints[self.object_joints[index]].idx_v
        return np.asarray(v[i:i + 6], dtype=float).copy()
