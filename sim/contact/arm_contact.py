"""The plant's contact step (``--collisions resolve``): the arm's state comes from the loop, the
objects' state stays here.

The loop steps the arm's (q, v) (nq_arm = nv_arm values) as it steps every plant; the scene's
configuration also holds the objects' poses and twists (``armlaws.sim.contact.scene``).
``ArmContact.step`` puts the arm's state into the scene's, takes one ``ContactStep`` and hands
the arm's part back; the objects' part is kept from step to step and reset to their start poses
at ``reset``. ``sample`` records, once per control period, every object's pose and the
contact forces on the arm and on each object, so a run can report where the objects went and
how hard they were pushed (``summary``).
"""

from __future__ import annotations

import numpy as np

from armlaws.sim.contact.step import TABLE, ContactStep


class ArmContact:
    """The contact step of one plant (module docstring).

    Parameters
    ----------
    step : armlaws.sim.contact.step.ContactStep
        On a scene with the arm (and possibly objects).
    gripper : armlaws.sim.contact.gripper.Gripper, optional
        The arm's jaws (a scene on ``gripper.mechanism``'s arm): their state is kept here like the
        objects', their force comes from the gripper's law at every step; None: the arm's
        gripper is rigid.
    """

    def __init__(self, step: ContactStep, gripper=None):
        self.contact = step
        self.scene = step.scene
        self.gripper = gripper
        # the loop's arm: the scene's arm less its jaws (which follow the arm's joints in q and v)
        self.na = self.scene.nq_arm - (0 if gripper is None else len(gripper.q_index))
        self._objects = {o.name for o in self.scene.objects}
        self.reset()

    @property
    def contacts(self):
        """The last step's ``Contacts``."""
        return self.contact.contacts

    def reset(self) -> None:
        """Objects back at their start poses, at rest; records emptied."""
        self.q = self.scene.q0()
        self.v = np.zeros(self.scene.nv)
        self.tau = np.zeros(self.scene.nv)
        self.time = 0.0  # [s] since reset, for the gripper's schedule
        self.openings = []  # per sample: [m] the opening between the jaws' inner faces (gripper only)
        self.grip_forces = []  # per sample: (2,) [N] each jaw's motor force (gripper only)
        if self.gripper is not None:
            self.q[self.gripper.q_index] = self.gripper.reference(0.0)
        self.poses = []  # per sample: (n_objects, 7) position [m], quaternion (x, y, z, w)
        self.arm_force = []  # per sample: [N] the table's force on the arm, world frame (3,)
        self.arm_point = []  # per sample: [m] its centre of pressure on the top, world frame (3,); zeros: none
        self.object_forces = []  # per sample: (n_objects, 3) [N] the contact force on each object (all sources)
        self.peak = 0.0  # [N] the largest force of one step on the arm
        self.peak_object_force = 0.0  # [N] the largest force on an object from one body, over the samples
        self.sample()

    def step(self, q_arm, v_arm, tau_arm, dt: float):
        """``(q_arm', v_arm')`` after one contact step of ``dt`` [s]; q_arm, v_arm, tau_arm (nv_arm,)."""
        na = self.na
        self.q[:na], self.v[:na], self.tau[:na] = q_arm, v_arm, tau_arm
        if self.gripper is not None:
            self.tau[self.gripper.v_index] = self.gripper.force(self.time, self.q, self.v)
        self.q, self.v = self.contact.step(self.q, self.v, self.tau, dt)
        self.time += dt
        c, objects = self.contact.contacts, self._objects
        if any(b not in objects and s == TABLE for b, s in zip(c.bodies, c.sources, strict=True)):
            # (without the table's contacts on the arm the force is zero, which leaves the peak as it is)
            self.peak = max(self.peak, float(np.linalg.norm(self._arm_total())))
        return self.q[:na].copy(), self.v[:na].copy()

    def _arm_mask(self) -> np.ndarray:
        """Which of the last step's contacts are the table's on the arm, shape (k,)."""
        c = self.contact.contacts
        objects = self._objects
        return np.array([b not in objects and s == TABLE for b, s in zip(c.bodies, c.sources, strict=True)],
                        dtype=bool)

    def _arm_total(self, mask=None) -> np.ndarray:
        """[N] the table's force on the arm, world frame, shape (3,); ``mask`` the step's ``_arm_mask``
        when the caller has it."""
        c = self.contact.contacts
        if not c.bodies:
            return np.zeros(3)
        return c.forces[self._arm_mask() if mask is None else mask].sum(axis=0)

    def _arm_point(self, mask=None) -> np.ndarray:
        """[m] where the table's force on the arm acts: its contact points weighted by their normal
        forces (the centre of pressure on the top), world frame, shape (3,); zeros without one.
        ``mask`` as ``_arm_total``'s."""
        c = self.contact.contacts
        if not c.bodies:
            return np.zeros(3)
        if mask is None:
            mask = self._arm_mask()
        normal = c.forces[mask] @ self.contact.normal
        if not mask.any() or normal.sum() <= 0.0:
            return np.zeros(3)
        return normal @ c.points[mask] / normal.sum()

    def sample(self) -> None:
        """Record the objects' poses and the last step's forces (called once per control period)."""
        c = self.contact.contacts
        self.poses.append(np.array([self.scene.object_pose(self.q, i) for i in range(len(self.scene.objects))])
                          .reshape(-1, 7))
        mask = self._arm_mask() if c.bodies else None  # (made once for both records)
        self.arm_force.append(self._arm_total(mask))
        self.arm_point.append(self._arm_point(mask))
        self.object_forces.append(np.array([c.total(o.name) for o in self.scene.objects]).reshape(-1, 3))
        if self.scene.objects and c.bodies:
            objects = {o.name for o in self.scene.objects}
            pairs = {(b, src) for b, src in zip(c.bodies, c.sources, strict=True) if b in objects}
            for b, src in pairs:
                on = np.array([x == b and y == src for x, y in zip(c.bodies, c.sources, strict=True)])
                self.peak_object_force = max(self.peak_object_force, float(np.linalg.norm(c.forces[on].sum(axis=0))))
        if self.gripper is not None:
            self.openings.append(float(self.q[self.gripper.q_index].sum()))
            self.grip_forces.append(self.tau[self.gripper.v_index].copy())

    def columns(self, n: int) -> dict:
        """The first ``n`` samples' records as the log's per-sample columns (``Trajectory.contact``),
        each named ``contact_<what>_<unit>``: every object's position [m], quaternion [1] and the
        contact force on it (all sources) [N], world frame; the table's force on the arm [N] and its
        centre of pressure [m] (zeros while the arm does not touch the table); the gripper's
        opening [m] and each jaw's motor force [N] (with jaws). Shape (n,) each."""
        out = {}
        poses, forces = np.array(self.poses[:n]), np.array(self.object_forces[:n])
        for i, o in enumerate(self.scene.objects):
            for k, axis in enumerate(("x", "y", "z")):
                out[f"contact_{o.name}_{axis}_m"] = poses[:, i, k]
            for k, part in enumerate(("qx", "qy", "qz", "qw")):
                out[f"contact_{o.name}_{part}_1"] = poses[:, i, 3 + k]
            for k, axis in enumerate(("x", "y", "z")):
                out[f"contact_{o.name}_f{axis}_n"] = forces[:, i, k]
        arm = np.array(self.arm_force[:n]).reshape(-1, 3)
        for k, axis in enumerate(("x", "y", "z")):
            out[f"contact_arm_table_f{axis}_n"] = arm[:, k]
        point = np.array(self.arm_point[:n]).reshape(-1, 3)
        for k, axis in enumerate(("x", "y", "z")):
            out[f"contact_arm_table_{axis}_m"] = point[:, k]
        if self.gripper is not None:
            out["contact_gripper_opening_m"] = np.array(self.openings[:n])
            grip = np.array(self.grip_forces[:n]).reshape(-1, 2)
            out["contact_jaw_left_force_n"], out["contact_jaw_right_force_n"] = grip[:, 0], grip[:, 1]
        return out

    def summary(self) -> dict:
        """JSON-ready: the peak force on the arm [N], and every object's start and last pose."""
        return {
            "peak_arm_force_n": self.peak,
            "objects": [{"name": o.name, "start": self.poses[0][i].tolist(), "last": self.poses[-1][i].tolist(),
                         "moved_m": float(np.linalg.norm(self.poses[-1][i][:3] - self.poses[0][i][:3]))}
                        for i, o in enumerate(self.scene.objects)],
        }
