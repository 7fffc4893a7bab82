"""A contact scene as MuJoCo's MJCF, for the cross-checks against MuJoCo (the ``peers`` extra).

``to_mjcf(scene, dt)`` writes the table as a plane (tilted as the scene's), every object as a
free body with a box or cylinder geom of the same mass, size, start pose and sliding friction,
and the scene's arm (if any) from the scene's own Pinocchio model: one body per joint at the
joint's placement in its parent's frame, its inertia (mass, centre of mass, rotational
inertia about it, in the joint's frame), a hinge or slide along the joint's axis with the
model's armature (unlimited: ``ContactStep`` has no joint stops; the plant's are its own), and
the arm's collision boxes (``Scene.shapes``) at their placements. It is
stepped by MuJoCo's semi-implicit Euler at ``dt`` with elliptic friction cones (the exact
Coulomb cone, as here; MuJoCo's default is pyramidal). MuJoCo's contacts stay soft: ``solref``
[s, 1] is its time constant and damping ratio (MuJoCo's default (0.02, 1)). Pinocchio's
quaternion is (x, y, z, w), MuJoCo's (w, x, y, z).

Which pairs touch is the scene's: the arm's boxes touch the table and the objects (their
friction is the table's ``friction``; MuJoCo takes the larger of a pair's two coefficients, as
the scene does, so the plane's is 0), objects touch each other and the table, and the arm
touches itself only in the scene's own pairs (``Scene.self_pairs``, written as explicit
``<pair>`` elements; the ``contype``/``conaffinity`` bits exclude every other pair of the arm's
boxes). The joint order of MuJoCo's ``qpos``/``qvel`` is the scene's: the arm's joints first,
then each object's free joint (position, quaternion (w, x, y, z); MuJoCo's free joint's linear
velocity is in the world frame, Pinocchio's in the body's).
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from armlaws.core.errors import ConfigError
from armlaws.sim.contact.objects import Block, Cylinder

# contype / conaffinity bits: two geoms touch when either one's contype meets the other's
# conaffinity. Objects and the table are (1, 1), the arm's boxes (2, 1): an arm box touches an
# object and the table (its conaffinity 1 meets their contype 1) but no other arm box (2 & 1 = 0).
_FREE_BITS = 'contype="1" conaffinity="1"'
_ARM_BITS = 'contype="2" conaffinity="1"'


def _numbers(*values) -> str:
    """Space-separated, each with the digits that round-trip it (``repr`` of a float)."""
    return " ".join(repr(float(x)) for x in values)


def _pose(M: pin.SE3) -> str:
    """``pos`` and ``quat`` (w, x, y, z) attributes of a placement."""
    q = pin.SE3ToXYZQUAT(M)
    return f'pos="{_numbers(*q[:3])}" quat="{_numbers(q[6], *q[3:6])}"'


def _geom(obj) -> str:
    if isinstance(obj, Block):
        return f'type="box" size="{_numbers(*(0.5 * np.array(obj.size)))}"'
    if isinstance(obj, Cylinder):
        return f'type="cylinder" size="{_numbers(obj.radius, 0.5 * obj.height)}"'
    raise ConfigError(f"object {obj.name!r} of type {type(obj).__name__} has no MJCF geometry")


def _shape_geom(shape) -> str:
    """The type and size of an arm's collision shape (coal)."""
    g = shape.geometry
    if isinstance(g, coal.Box):
        return f'type="box" size="{_numbers(*np.asarray(g.halfSide))}"'
    if isinstance(g, coal.Cylinder):
        return f'type="cylinder" size="{_numbers(g.radius, g.halfLength)}"'
    if isinstance(g, coal.Sphere):
        return f'type="sphere" size="{_numbers(g.radius)}"'
    raise ConfigError(f"the arm's collision shape {shape.name!r} is a {type(g).__name__}; to_mjcf writes boxes, "
                      "cylinders and spheres")


def _axes(model, joints) -> dict:
    """Each of ``joints``' (kind, axis in its frame): ``hinge`` or ``slide`` (1-dof joints only)."""
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    out = {}
    for j in joints:
        if model.joints[j].nv != 1:
            raise ConfigError(f"joint {model.names[j]!r} has {model.joints[j].nv} degrees of freedom; to_mjcf writes "
                              "an arm of 1-dof joints")
        column = pin.getJointJacobian(model, data, j, pin.LOCAL)[:, model.joints[j].idx_v]
        linear, angular = column[:3], column[3:]
        out[j] = ("slide", linear) if np.linalg.norm(angular) < 1e-12 else ("hinge", angular)
    return out


def _arm(scene, friction: str) -> tuple:
    """The arm's bodies (nested MJCF text) and the geoms fixed to the world, and the geoms' names."""
    model = scene.model
    arm_joints = [j for j in range(1, model.njoints) if j not in scene.object_joints]
    axes = _axes(model, arm_joints)
    shapes = {}
    index = {}
    for i, s in enumerate(scene.shapes):
        if s.joint in scene.object_joints:
            continue
        shapes.setdefault(s.joint, []).append((i, s))
        index[i] = f"arm{i}"

    def geoms(joint) -> list:
        return [f'<geom name="arm{i}" {_shape_geom(s)} {_pose(s.placement)} friction="{friction} 0 0" '
                f'mass="0" {_ARM_BITS}/>' for i, s in shapes.get(joint, [])]

    def body(j) -> str:
        inertia = model.inertias[j]
        I = inertia.inertia
        kind, axis = axes[j]
        children = [body(c) for c in arm_joints if model.parents[c] == j]
        inertial = (f'<inertial pos="{_numbers(*inertia.lever)}" mass="{_numbers(inertia.mass)}" '
                    f'fullinertia="{_numbers(I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])}"/>')
        joint = (f'<joint name="{model.names[j]}" type="{kind}" axis="{_numbers(*axis)}" '
                 f'armature="{_numbers(model.armature[model.joints[j].idx_v])}" limited="false"/>')
        return "\n".join([f'<body name="{model.names[j]}" {_pose(model.jointPlacements[j])}>', inertial, joint,
                          *geoms(j), *children, "</body>"])

    roots = [body(j) for j in arm_joints if model.parents[j] == 0]
    return [*geoms(0), *roots], index


def to_mjcf(scene, dt: float = 1e-3, solref=(0.02, 1.0), noslip_iterations: int = 0) -> str:
    """MJCF text of ``scene``'s table, objects and arm (module docstring); ``dt`` [s] the time step,
    ``noslip_iterations`` [1] MuJoCo's noslip post-pass (0, MuJoCo's default: off), which removes
    the slip its soft friction allows under a load inside the cone."""
    table = scene.table.placement()
    ref = f'solref="{_numbers(*solref)}"'
    arm, names = _arm(scene, _numbers(scene.table.friction)) if scene.nq_arm else ([], {})
    bodies = []
    for obj in scene.objects:
        bodies.append(
            f'  <body name="{obj.name}" {_pose(obj.placement())}>'
            f'<freejoint/><geom {_geom(obj)} mass="{_numbers(obj.mass)}" friction="{_numbers(obj.friction)} 0 0" '
            f'{_FREE_BITS}/></body>')
    pairs = [f'<pair geom1="{names[a]}" geom2="{names[b]}" friction="{_numbers(scene.table.friction)} '
             f'{_numbers(scene.table.friction)} 0 0 0" {ref}/>'
             for _, k in scene.self_pairs for a, b in [scene.pairs[k]]]
    # the plane's friction is the objects': MuJoCo takes the larger of a pair's two, so 0 here
    return "\n".join([
        f'<mujoco><option timestep="{_numbers(dt)}" integrator="Euler" cone="elliptic" '
        f'noslip_iterations="{int(noslip_iterations)}" '
        f'gravity="{_numbers(*scene.model.gravity.linear)}"/>',
        f'<default><geom {ref}/></default>',
        "<worldbody>",
        f'  <geom name="table" type="plane" size="2 2 0.01" {_pose(table)} friction="0 0 0" {_FREE_BITS}/>',
        *arm, *bodies, "</worldbody>",
        *(["<contact>", *pairs, "</contact>"] if pairs else []), "</mujoco>"])


def to_qpos(scene, q) -> np.ndarray:
    """MuJoCo's ``qpos`` of the scene's configuration q, shape (nq,): the same values, each
    object's quaternion reordered (x, y, z, w) -> (w, x, y, z)."""
    out = np.array(q, dtype=float)
    for joint in scene.object_joints:
        i = scene.model.joints[joint].idx_q
        out[i + 3], out[i + 4:i + 7] = q[i + 6], q[i + 3:i + 6]
    return out


def from_qpos(scene, qpos) -> np.ndarray:
    """The scene's configuration of MuJoCo's ``qpos`` (``to_qpos``'s inverse), shape (nq,)."""
    out = np.array(qpos, dtype=float)
    for joint in scene.object_joints:
        i = scene.model.joints[joint].idx_q
        out[i + 6], out[i + 3:i + 6] = qpos[i + 3], qpos[i + 4:i + 7]
    return out
