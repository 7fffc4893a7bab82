"""A robot model: a fixed Pinocchio ``Model`` and its scratch ``Data``.

``Robot.from_urdf()`` loads the default bundled robot (``catalogue.DEFAULT_ROBOT``, the
ED7220C) with its default locks (the wrist roll), which leaves the paper's 4 x 4 dynamics
(eq. 6). Shapes follow Pinocchio:
``q`` joint positions [rad] and ``v`` joint velocities [rad/s], shape (nq,)
and (nv,); a torque ``tau`` [N m] has shape (nv,).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from armlaws.core.errors import ConfigError, JointNotFound
from armlaws.sim.model.catalogue import DEFAULT_ROBOT, bundled_at, bundled_entry
from armlaws.sim.model.kinematic_tree import plan_locks, read_joints
from armlaws.sim.model.start import default_start, find_srdf
from armlaws.sim.model.urdf_check import build_model, check_urdf


@dataclass(frozen=True)
class Limits:
    """Joint limits read from the URDF, shape (nv,) each."""

    lower: np.ndarray  # [rad]
    upper: np.ndarray  # [rad]
    velocity: np.ndarray  # [rad/s]
    effort: np.ndarray  # [N m]


class Robot:
    """Pinocchio model of an arm, with some joints optionally locked.

    Parameters
    ----------
    model : pinocchio.Model
        The (possibly reduced) kinematic and dynamic model.
    urdf_path : Path
        Where the model was read from.
    locked : tuple of str
        Joints locked at ``q_locked`` and removed from the model.
    q_full : numpy.ndarray
        Configuration of the full model at which locked joints are held,
        shape (nq_full,).
    package_dirs : tuple of str
        Folders where ``package://`` mesh paths are looked up.
    xml : str, optional
        The URDF text the full model was built from (default: the file's); the collision
        geometry is built from the same text (``armlaws.sim.model.collision``).
    locked_ids : tuple of int
        Joint ids of the locked joints in the full model built from ``xml``.
    srdf : Path, optional
        The robot's SRDF (reference configurations, disabled collision pairs).
    start : tuple, optional
        ``(q0 [rad] shape (nq,), source)``: where a run starts by default and why
        (``armlaws.sim.model.start``); default: the nearest point of the ranges to q = 0.
    """

    def __init__(self, model, urdf_path, locked=(), q_full=None, package_dirs=(), xml=None, locked_ids=(),
                 srdf=None, start=None):
        self.model = model
        self.data = model.createData()
        self.urdf_path = Path(urdf_path)
        self.locked = tuple(locked)
        self.q_full = q_full
        self.package_dirs = tuple(package_dirs)
        self.xml = xml
        self.locked_ids = tuple(locked_ids)
        self.srdf = None if srdf is None else Path(srdf)
        self.name = model.name
        self._frame_ids = {}
        self._no_gravity = None  # (model, data) without gravity, for V (coriolis)
        if start is None:
            lim = self.limits
            start = default_start(self.joint_names, lim.lower, lim.upper, self.srdf)
        self.start = (np.asarray(start[0], float).copy(), start[1])

    @classmethod
    def from_urdf(cls, path=None, locked=None, q_locked=None, package_dirs=()):
        """Load a URDF, check it, and lock joints.

        Parameters
        ----------
        path : str or Path or None
            URDF file; None loads the default bundled robot (the ED7220C).
        locked : iterable of str, optional
            Names of joints to lock; None: a bundled robot's own (``catalogue.BUNDLED``: the
            ED7220C's wrist roll, as the paper), nothing for another file. Use ``()`` for all joints.
        q_locked : dict of str to float, optional
            Angles [rad] at which locked joints are held (default 0).
        package_dirs : iterable of str
            Folders for ``package://`` URIs.
        """
        path = Path(path) if path is not None else bundled_entry(DEFAULT_ROBOT).path
        bundled = bundled_at(path) if path.is_file() else None  # a bundled robot's file: its locks and start
        if locked is None:
            locked = bundled.lock if bundled is not None else ()
        check_urdf(path)
        plan_locks(path, read_joints(path), lock=tuple(locked))  # refuses a kept mimic joint
        full = build_model(path)
        robot = cls._reduce(full, path, tuple(locked), q_locked or {}, tuple(package_dirs))
        if bundled is not None and bundled.start_reason is not None:
            robot.start = (np.zeros(robot.nq), bundled.start_reason)
        return robot

    @classmethod
    def _reduce(cls, full, path, locked, q_locked, package_dirs):
        names = [full.names[i] for i in range(1, full.njoints)]
        ids = []
        for name in locked:
            if not full.existJointName(name):
                raise JointNotFound(name, names)
            ids.append(full.getJointId(name))
            _rename_if_shared(full, name)
        q_full = pin.neutral(full)
        for name, angle in q_locked.items():
            if name not in locked:
                raise ConfigError(f"q_locked names {name!r}, which is not a locked joint ({locked})")
            q_full[full.joints[full.getJointId(name)].idx_q] = float(angle)
        model = pin.buildReducedModel(full, ids, q_full) if ids else full
        model.name = full.name
        if model.nv == 0:
            raise ConfigError(f"locking {', '.join(locked)} leaves no movable joint")
        return cls(model, path, locked, q_full, package_dirs, locked_ids=tuple(ids), srdf=find_srdf(path))

    # -- description -----------------------------------------------------

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def joint_names(self) -> list:
        """Names of the movable joints, in the order of ``q``."""
        return [self.model.names[i] for i in range(1, self.model.njoints)]

    @property
    def limits(self) -> Limits:
        """Position, velocity and effort limits from the URDF."""
        m = self.model
        return Limits(
            lower=np.array(m.lowerPositionLimit),
            upper=np.array(m.upperPositionLimit),
            velocity=np.array(m.velocityLimit),
            effort=np.array(m.effortLimit),
        )

    def neutral(self) -> np.ndarray:
        """The zero configuration, shape (nq,)."""
        return pin.neutral(self.model)

    def frame_id(self, frame: str) -> int:
        """Index of the frame named ``frame``; a name a joint and a link share (so100's
        "gripper") means the link's frame."""
        if frame not in self._frame_ids:
            if not self.model.existFrame(frame):
                raise JointNotFound(frame, [f.name for f in self.model.frames], what="frame")
            matches = [i for i, f in enumerate(self.model.frames) if f.name == frame]
            bodies = [i for i in matches if self.model.frames[i].type == pin.FrameType.BODY]
            self._frame_ids[frame] = (bodies or matches)[0]
        return self._frame_ids[frame]

    # -- dynamics, eq. (6): tau = M(q) qdd + V(q, qd) + g(q) ------------
    # One Pinocchio call each, handed the arrays as they are: the Python binding copies its result
    # out of Data (a new array, nothing to copy again), and a list or an integer array is converted
    # only when Pinocchio refuses it (Boost.Python's ArgumentError is a TypeError).

    def mass_matrix(self, q) -> np.ndarray:
        """Joint-space inertia M(q) by CRBA, full symmetric, shape (nv, nv).

        Pinocchio's CRBA fills the upper triangle; its Python binding mirrors it and returns a copy
        of the full matrix (about 0.1 us of the call for nv = 4: benchmarks/bench_peers.py)."""
        return _call(pin.crba, self.model, self.data, q)

    def coriolis(self, q, v) -> np.ndarray:
        """The paper's V(q, qd): Coriolis and centrifugal torques [N m], no gravity, shape (nv,).

        One call: the non-linear effects of a copy of the model without gravity (made at the first
        call; change a robot's model before its first dynamics call, as ``copy()`` users do)."""
        if self._no_gravity is None:
            model = self.model.copy()
            model.gravity = pin.Motion.Zero()
            self._no_gravity = (model, model.createData())
        return _call(pin.nonLinearEffects, *self._no_gravity, q, v)

    def gravity(self, q) -> np.ndarray:
        """Gravity torques g(q) [N m], shape (nv,)."""
        return _call(pin.computeGeneralizedGravity, self.model, self.data, q)

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        """RNEA: M a + V + g [N m], shape (nv,)."""
        return _call(pin.rnea, self.model, self.data, q, v, a)

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """ABA: joint accelerations [rad/s^2] under torques tau, shape (nv,)."""
        return _call(pin.aba, self.model, self.data, q, v, tau)

    def kinetic_energy(self, q, v) -> float:
        """0.5 v^T M v [J]."""
        return float(pin.computeKineticEnergy(self.model, self.data, np.asarray(q, float),
                                              np.asarray(v, float)))

    def potential_energy(self, q) -> float:
        """Gravitational potential energy [J] (zero at the base's height)."""
        return float(pin.computePotentialEnergy(self.model, self.data, np.asarray(q, float)))

    def frame_placement(self, q, frame: str = "tool") -> np.ndarray:
        """Homogeneous transform of a frame in the world (DH frame 0), shape (4, 4)."""
        fid = self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return self.data.oMf[fid].homogeneous.copy()

    def copy(self) -> Robot:
        """An independent robot with a copy of the model and fresh data."""
        return Robot(self.model.copy(), self.urdf_path, self.locked, self.q_full, self.package_dirs, self.xml,
                     self.locked_ids, self.srdf, self.start)

    def source_xml(self) -> str:
        """The URDF text the full model was built from."""
        return self.xml if self.xml is not None else self.urdf_path.read_text()


def _rename_if_shared(model, joint: str) -> None:
    """Rename a joint to lock (and its frame) ``JOINT__locked`` when a link has its name:
    Pinocchio's ``buildReducedModel`` finds the joint's frame by name and fails on two
    frames of one name (``armlaws.sim.model.resolve`` renames such joints in the URDF)."""
    jid = model.getJointId(joint)
    frames = [i for i, f in enumerate(model.frames) if f.name == joint]
    if len(frames) < 2:
        return
    new = f"{joint}__locked"
    model.names[jid] = new
    for i in frames:
        f = model.frames[i]
        if f.type == pin.FrameType.JOINT and f.parentJoint == jid:
            f.name = new
            model.frames[i] = f


def _call(algorithm, model, data, *vectors):
    """``algorithm(model, data, *vectors)``; vectors Pinocchio refuses (lists, integers) are
    converted to float arrays and passed again."""
    try:
        return algorithm(model, data, *vectors)
    except TypeError:  # Boost.Python.ArgumentError
        return algorithm(model, data, *(np.asarray(x, dtype=float) for x in vectors))
