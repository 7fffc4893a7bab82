"""What a run that resolves contacts adds to its 3D view: the gripper's jaws, the objects, and
the contact forces as arrows, all read from the log's contact columns
(``armlaws.sim.contact.arm_contact.ArmContact.columns``, ``trajectory.csv``).

- **The jaws.** A log with ``contact_gripper_opening_m`` was run on the arm's mechanism
  (``armlaws.sim.contact.gripper.mechanism``: ``ed7220c_gripper.urdf``); ``drawn`` returns that
  model and the trajectory with each jaw at half the logged opening [m] appended to q (and to
  q_ref: the commanded opening is not logged, so the ghost's jaws are the arm's).
- **The objects.** Each object's logged pose (``contact_<name>_x_m`` ... ``_qw_1``) places its
  shape when the run's objects are given (``Result.objects``), else a sphere of
  ``MARKER_RADIUS`` at its centre: a log alone does not say what shape an object has.
- **The arrows** (``ARROW_RGB``, ``FORCE_SCALE`` metres per newton): the net contact force on
  each object (``contact_<name>_f{x,y,z}_n``, world frame, from every body touching it) from
  its centre, and each jaw's motor force (``contact_jaw_left_force_n``, ``_right_``, along the
  jaw's axis, negative closing) from its finger's centre of mass, so a grip shows as two arrows
  pointing into the block; and the table's force on the arm (``contact_arm_table_f{x,y,z}_n``)
  from its centre of pressure on the top (``contact_arm_table_{x,y,z}_m``).

Scene paths below ``/meshcat``: ``contact/objects/<name>`` and ``contact/forces/<name>``,
``contact/forces/jaw_left``, ``contact/forces/jaw_right``, ``contact/forces/arm_table``. An arrow
is a cylinder along its node's y axis, one unit long, scaled to its length (meshcat's ``scale``
property, which its animations key like a position).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin

from armlaws.sim.contact import gripper
from armlaws.sim.contact.objects import Block, Cylinder
from armlaws.viz.viewer import import_meshcat

FORCE_SCALE = 0.01  # [m/N] an arrow's length per newton: a 50 g block's weight (0.49 N) is 4.9 mm, a 10 N grip 10 cm
ARROW_RADIUS = 0.002  # [m]
ARROW_RGB = 0xFF7F0E  # [-] 0xRRGGBB (orange)
OBJECT_RGB = 0x2CA02C  # [-] 0xRRGGBB (green)
MARKER_RADIUS = 0.01  # [m] an object whose shape the log does not give
OPENING = "contact_gripper_opening_m"  # [m] the jaws' logged opening
JAW_FORCES = ("contact_jaw_left_force_n", "contact_jaw_right_force_n")  # [N] each jaw's motor force
ARM_TABLE = "arm_table"  # the arrow of the table's force on the arm
ROOT = "contact"
LEGEND = f"\ngreen: the objects  |  orange arrows: contact forces, {FORCE_SCALE:g} m per N"  # the replay's caption
_SHORTEST = 1e-6  # [m] an arrow of no force: a scale of 0 would make its transform singular
_POSE = ("x_m", "y_m", "z_m", "qx_1", "qy_1", "qz_1", "qw_1")


def has_jaws(trajectory) -> bool:
    """The log was run with the gripper's jaws (it has their opening)."""
    return OPENING in trajectory.contact


def object_names(trajectory) -> list:
    """The objects of a log, in its column order (each has ``contact_<name>_qw_1``)."""
    return [k[len("contact_"):-len("_qw_1")] for k in trajectory.contact if k.endswith("_qw_1")]


def drawn(robot, trajectory):
    """``(robot, trajectory)`` as the view draws them (module docstring): with the jaws logged,
    the mechanism of ``robot`` and q, q_ref of shape (n, nq + 2) (the jaws [m] last); else both
    unchanged."""
    if not has_jaws(trajectory):
        return robot, trajectory
    arm = gripper.mechanism(robot)
    half = 0.5 * np.asarray(trajectory.contact[OPENING], dtype=float)[:, None]
    jaws = np.hstack([half, half])  # [m] each jaw's inner face from the axis
    return arm, replace(trajectory, joint_names=[*trajectory.joint_names, *gripper.JAWS],
                        q=np.hstack([trajectory.q, jaws]), q_ref=np.hstack([trajectory.q_ref, jaws]))


def _arrow_transform(point, force, scale) -> tuple:
    """(transform (4, 4) without scale, length [m]): a cylinder along y from ``point`` [m] along
    ``force`` [N]."""
    force = np.asarray(force, dtype=float)
    norm = float(np.linalg.norm(force))
    length = max(scale * norm, _SHORTEST)
    y = force / norm if norm > 0.0 else np.array([0.0, 0.0, 1.0])
    R = pin.Quaternion.FromTwoVectors(np.array([0.0, 1.0, 0.0]), y).matrix()
    M = np.eye(4)
    M[:3, :3], M[:3, 3] = R, np.asarray(point, dtype=float) + 0.5 * length * y
    return M, length


class ContactOverlay:
    """The objects and arrows of one log in one view (module docstring).

    Parameters
    ----------
    view : armlaws.viz.viewer.ArmView
        On ``drawn``'s robot (the mechanism when the log has the jaws).
    trajectory : armlaws.sim.trajectory.Trajectory
        ``drawn``'s trajectory.
    objects : sequence of Block or Cylinder, optional
        The run's objects (their shapes, matched by name); None: markers.
    scale : float
        [m/N] an arrow's length per newton.
    """

    def __init__(self, view, trajectory, objects=None, scale: float = FORCE_SCALE):
        mg = import_meshcat().geometry
        self.view, self.trajectory, self.scale = view, trajectory, float(scale)
        self.viewer = view.viewer
        self.names = object_names(trajectory)
        shapes = {o.name: o for o in (objects or ())}
        c = trajectory.contact
        self.poses = {n: np.column_stack([c[f"contact_{n}_{k}"] for k in _POSE]) for n in self.names}
        self.forces = {n: np.column_stack([c[f"contact_{n}_f{a}_n"] for a in "xyz"]) for n in self.names}
        colour = mg.MeshLambertMaterial(color=OBJECT_RGB)
        arrow = mg.MeshLambertMaterial(color=ARROW_RGB)
        self.viewer[ROOT].delete()
        for n in self.names:
            shape, fixed = self._shape(mg, shapes.get(n))
            node = self.viewer[f"{ROOT}/objects/{n}/shape"]
            node.set_object(shape, colour)
            node.set_transform(fixed)
        self.jaws = []
        if has_jaws(trajectory):
            model = view.robot.model
            for name, column in zip(gripper.JAWS, JAW_FORCES, strict=True):
                j = model.getJointId(name)
                self.jaws.append((name, j, model.joints[j].idx_v, np.asarray(c[column], dtype=float)))
        self.arm = None  # (force [N], point [m]) per sample, shape (n, 3) each, when logged
        if "contact_arm_table_x_m" in c:
            self.arm = (np.column_stack([c[f"contact_arm_table_f{a}_n"] for a in "xyz"]),
                        np.column_stack([c[f"contact_arm_table_{a}_m"] for a in "xyz"]))
        arrows = [*self.names, *(j[0] for j in self.jaws), *([ARM_TABLE] if self.arm is not None else [])]
        for name in arrows:
            self.viewer[f"{ROOT}/forces/{name}"].set_object(mg.Cylinder(1.0, ARROW_RADIUS), arrow)

    @staticmethod
    def _shape(mg, obj):
        """The meshcat geometry of an object and its fixed placement in the object's frame (a
        meshcat cylinder's axis is its y, an object's is its z)."""
        if isinstance(obj, Block):
            return mg.Box(list(obj.size)), np.eye(4)
        if isinstance(obj, Cylinder):
            fixed = np.eye(4)
            fixed[:3, :3] = pin.utils.rotate("x", np.pi / 2)  # y onto z
            return mg.Cylinder(obj.height, obj.radius), fixed
        return mg.Sphere(MARKER_RADIUS), np.eye(4)

    def arrows(self, k: int, q) -> dict:
        """Every arrow at sample ``k`` with the drawn arm at q: name -> (transform (4, 4) without
        scale, length [m])."""
        out = {}
        for n in self.names:
            out[n] = _arrow_transform(self.poses[n][k, :3], self.forces[n][k], self.scale)
        if self.jaws:
            model = self.view.robot.model
            data = model.createData()
            pin.computeJointJacobians(model, data, np.asarray(q, dtype=float))
            for name, j, iv, force in self.jaws:
                axis = pin.getJointJacobian(model, data, j, pin.LOCAL_WORLD_ALIGNED)[:3, iv]  # [1] world
                point = data.oMi[j].act(model.inertias[j].lever)  # the finger's centre of mass [m]
                out[name] = _arrow_transform(point, force[k] * axis, self.scale)
        if self.arm is not None:
            out[ARM_TABLE] = _arrow_transform(self.arm[1][k], self.arm[0][k], self.scale)
        return out

    def object_placements(self, k: int) -> dict:
        """Every object's placement (4, 4) at sample ``k``."""
        return {n: pin.XYZQUATToSE3(self.poses[n][k]).homogeneous for n in self.names}

    def display(self, k: int, q) -> None:
        """Draw sample ``k`` (the drawn arm at q) in the live view."""
        for n, M in self.object_placements(k).items():
            self.viewer[f"{ROOT}/objects/{n}"].set_transform(M)
        for name, (M, length) in self.arrows(k, q).items():
            self.viewer[f"{ROOT}/forces/{name}"].set_transform(M @ np.diag([1.0, length, 1.0, 1.0]))

    def key(self, animation, frame: float, k: int, q) -> None:
        """Key sample ``k`` (the drawn arm at q) at ``frame`` of a meshcat animation."""
        root = self.viewer
        for n, M in self.object_placements(k).items():
            animation.at_frame(root[f"{ROOT}/objects/{n}"], frame).set_transform(M)
        for name, (M, length) in self.arrows(k, q).items():
            at = animation.at_frame(root[f"{ROOT}/forces/{name}"], frame)
            at.set_transform(M)
            at.set_property("scale", "vector3", [1.0, length, 1.0])


def overlay(view, trajectory, objects=None):
    """A ``ContactOverlay`` when the log has contact columns, else None."""
    return ContactOverlay(view, trajectory, objects) if trajectory.contact else None
