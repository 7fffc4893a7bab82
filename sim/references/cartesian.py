"""Task-space references: a tool path turned into joint references by inverse kinematics.

``CartesianReference`` solves the IK of a ``armlaws.sim.references.paths.ToolPath`` at every
control instant (``k * control_period``) and derives the joint velocity and
acceleration references from the task velocity and acceleration through the
task Jacobian, so the three are consistent (``q'`` is the derivative of the
IK solution ``q(t)``, not a finite difference)::

    J(q) q' = x'        J(q) q'' = x'' - J'(q, q') q'

- ED7220C-like arms (``armlaws.sim.kinematics.analytic.RobotKinematics``): closed-form IK;
  the task is ``x = (p, psi[, roll])``, tool position, approach pitch and (if
  the wrist roll moves) roll, held constant along the path; J stacks the
  tool's linear Jacobian, the pitch row (d psi = dq2 + dq3 + dq4) and the
  roll row; J is square (4 x 4 or 5 x 5).
- Any other arm: numeric IK (``armlaws.sim.kinematics.numeric_ik``) warm-started from the previous
  sample; the task is the tool position and either the tool orientation of
  the seed configuration held fixed (``orientation="hold"``) or the position
  alone (``"free"``); ``q'`` and ``q''`` are the least-squares (minimum
  norm) solutions. On a redundant arm the IK's null-space drift is not that
  minimum-norm motion, so consistency is first order only there.

A path that needs a tool velocity the arm cannot produce (a singular
configuration on the way) or a joint faster than its URDF velocity limit
raises an error naming the time. The arm should start at rest at
``reference.q_start`` (``armlaws.lab.experiment.run`` does so). Task files (TOML) are
read by ``load_task`` / ``make``; the README shows the format.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from armlaws.core.caps import check_samples
from armlaws.core.errors import ConfigError, Unreachable
from armlaws.core.fields import POSITIVE, Boolean, Number, OneOf, Optional, Sequence, Settings, Text, require, setting
from armlaws.sim.kinematics.analytic import RobotKinematics
from armlaws.sim.kinematics.numeric_ik import IKSettings, NumericIK
from armlaws.sim.kinematics.tool import tool_frame
from armlaws.sim.references import paths
from armlaws.sim.references.base import Reference

SOLVERS = ("auto", "analytic", "numeric")
ORIENTATIONS = ("hold", "free")
# A task velocity the joints reproduce worse than this (relative) means the
# path crosses a singular configuration.
CONSISTENCY_TOLERANCE = 1e-6
# Iteration limit of each numeric IK solve along a path: warm-started samples
# need a handful; the first solve, from q_seed, may need more (estimate).
PATH_IK_ITERATIONS = 200
# Joints a tool path needs: one joint moves the tool along one fixed curve (a circle about a
# revolute axis, a line along a prismatic one), which a path set in space leaves at once.
MIN_JOINTS = 2


@dataclass(frozen=True)
class TaskSettings(Settings):
    """How a tool path is turned into joint references."""

    pitch: float = setting(0.0, unit="rad", check=Number(),
                           help="approach pitch psi = theta2 + theta3 + theta4 (analytic IK)")
    roll: float | None = setting(None, unit="rad", check=Optional(Number()),
                                 help="tool roll theta5; None = 0, or the locked wrist roll's angle")
    elbow: str = setting("up", check=OneOf(("up", "down")), help="analytic IK branch")
    reach: str = setting("front", check=OneOf(("front", "back")), help="analytic IK waist branch")
    solver: str = setting("auto", check=OneOf(SOLVERS),
                          help='"analytic" (ED7220C-like arms), "numeric" (any arm), or "auto"')
    orientation: str = setting("hold", check=OneOf(ORIENTATIONS),
                               help='numeric IK: "hold" the seed\'s tool orientation, or "free" (position only)')
    q_seed: tuple | None = setting(None, unit="rad", check=Optional(Sequence(Number())),
                                   help="numeric IK: configuration the first solve starts from (default neutral)")
    frame: str | None = setting(None, check=Optional(Text()),
                                help='the frame that follows the path; None: "tool", else the model\'s last frame')
    check_velocity: bool = setting(True, check=Boolean(),
                                   help="refuse a reference faster than the URDF velocity limits")


class _Analytic:
    """Closed-form IK and the (p, psi[, roll]) task Jacobian of an ED7220C-like arm."""

    def __init__(self, robot, settings: TaskSettings):
        self.kin = RobotKinematics(robot, settings.frame)
        self.settings = settings
        self.robot = robot
        nv = robot.nv
        idx = self.kin.index
        self.extra = np.zeros((nv - 3, nv))  # pitch row, then roll row if the roll moves
        self.extra[0, [idx[1], idx[2], idx[3]]] = 1.0
        if not self.kin.roll_locked:
            self.extra[1, idx[4]] = 1.0
        self.orientation_rate = np.zeros(nv - 3)  # pitch and roll are held

    def start(self, p0):
        return self.solve(p0, None)

    def solve(self, p, q_prev):
        s = self.settings
        waist = 0.0 if q_prev is None else float(q_prev[self.kin.index[0]])
        return self.kin.solve(p, s.pitch, s.roll, s.elbow, s.reach, waist)


class _Numeric:
    """Damped-least-squares IK, warm-started, and the 6-D (or 3-D) task Jacobian."""

    def __init__(self, robot, settings: TaskSettings):
        weights = (1.0,) * 6 if settings.orientation == "hold" else (1.0, 1.0, 1.0, 0.0, 0.0, 0.0)
        self.ik = NumericIK(robot, settings.frame, IKSettings(weights=weights, max_iterations=PATH_IK_ITERATIONS))
        self.settings = settings
        self.robot = robot
        self.rows = 6 if settings.orientation == "hold" else 3
        self.extra = None
        self.rotation = None

    def start(self, p0):
        q_seed = self.robot.neutral() if self.settings.q_seed is None else np.asarray(self.settings.q_seed, float)
        if q_seed.shape != (self.robot.nq,):
            raise ConfigError(f"q_seed must have {self.robot.nq} values [rad], got {self.settings.q_seed}")
        self.rotation = self.robot.frame_placement(q_seed, self.settings.frame)[:3, :3]
        return self.solve(p0, q_seed)

    def solve(self, p, q_prev):
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.rotation, p
        return self.ik.solve(T, q_prev).q


class CartesianReference(Reference):
    """Joint references [rad] of a tool path, sampled at the control period (module docstring).

    Parameters
    ----------
    robot : armlaws.sim.model.robot.Robot
        The model the IK is solved on.
    path : armlaws.sim.references.paths.ToolPath
    settings : TaskSettings
    control_period : float
        [s]; the IK is solved at every multiple of it up to the path's end.

    Attributes
    ----------
    q_start : numpy.ndarray
        Where the arm should start, at rest [rad], shape (nv,).
    times : numpy.ndarray
        The grid [s], shape (n,).
    q, qd, qdd : numpy.ndarray
        Joint references on the grid [rad, rad/s, rad/s^2], shape (n, nv).
    """

    def __init__(self, robot, path: paths.ToolPath, settings: TaskSettings = TaskSettings(),
                 control_period: float = 0.005):
        control_period = require("control_period", control_period, POSITIVE, "s")
        if robot.nq != robot.nv:
            raise ConfigError(f"Cartesian references need nq == nv; {robot.name} has nq={robot.nq}")
        if robot.nv < MIN_JOINTS:
            raise ConfigError(
                f"the {path.kind} reference moves the tool through space, which needs at least "
                f"{MIN_JOINTS} joints; {robot.name} has {robot.nv} ({', '.join(robot.joint_names)}), whose "
                "tool can only follow one fixed curve; use a joint reference (step, ramp, sine, quintic)")
        self.robot = robot
        self.path = path
        if settings.frame is None:
            settings = replace(settings, frame=tool_frame(robot))
        self.settings = settings
        self.name = path.kind
        self.frame = settings.frame
        self.control_period = float(control_period)
        self._model, self._data = robot.model, robot.model.createData()
        self._fid = robot.frame_id(settings.frame)
        self.solver = self._make_solver(robot, settings)
        check_samples(path.duration, control_period, f"{path.kind} path duration")
        n = int(np.ceil(path.duration / control_period - 1e-9)) + 1
        self.times = np.arange(n) * self.control_period
        self.q, self.qd, self.qdd = self._solve(self.times, None)
        self.q_start = self.q[0].copy()

    @staticmethod
    def _make_solver(robot, settings):
        if settings.solver == "numeric":
            return _Numeric(robot, settings)
        try:
            return _Analytic(robot, settings)
        except ConfigError:
            if settings.solver == "analytic":
                raise
            return _Numeric(robot, settings)

    # -- the conversion --------------------------------------------------

    def _task_jacobian(self, q, v):
        """(J, drift): task Jacobian (m, nv) and J' v (m,) at (q, v)."""
        model, data, fid = self._model, self._data, self._fid
        # reshape: eigenpy returns a 6 x 1 matrix as a vector of shape (6,)
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED).reshape(6, model.nv)
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        drift = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).vector
        if self.solver.extra is not None:  # (p, psi[, roll]): constant rows, no drift
            return np.vstack([J[:3], self.solver.extra]), np.concatenate([drift[:3], np.zeros(len(self.solver.extra))])
        rows = self.solver.rows
        return J[:rows], drift[:rows]

    def _solve(self, times, q_prev):
        """IK and derivatives at ``times`` (ascending), warm-starting from ``q_prev``."""
        p, pd, pdd = self.path.evaluate(times)
        nv = self.robot.nv
        Q, Qd, Qdd = np.empty((len(times), nv)), np.empty((len(times), nv)), np.empty((len(times), nv))
        m = 3 + (len(self.solver.extra) if self.solver.extra is not None else self.solver.rows - 3)
        xd, xdd = np.zeros(m), np.zeros(m)
        vel_limit = self.robot.limits.velocity
        for k, t in enumerate(times):
            try:
                q = self.solver.start(p[k]) if q_prev is None else self.solver.solve(p[k], q_prev)
            except Unreachable as exc:
                raise Unreachable(f"{self.name} path at t={t:.3f} s: {exc.target}", exc.reasons) from None
            xd[:3], xdd[:3] = pd[k], pdd[k]
            J, _ = self._task_jacobian(q, np.zeros(nv))
            qd = np.linalg.lstsq(J, xd, rcond=None)[0]
            scale = max(1.0, float(np.linalg.norm(xd)))
            if np.linalg.norm(J @ qd - xd) > CONSISTENCY_TOLERANCE * scale:
                raise Unreachable(f"{self.name} path at t={t:.3f} s", {
                    "velocity": f"the tool velocity {np.round(pd[k], 4).tolist()} m/s is not producible "
                                "at q=" + str(np.round(q, 4).tolist()) + " rad (singular configuration)"})
            J, drift = self._task_jacobian(q, qd)
            qdd = np.linalg.lstsq(J, xdd - drift, rcond=None)[0]
            if self.settings.check_velocity:
                over = np.flatnonzero((vel_limit > 0) & (np.abs(qd) > vel_limit))
                if over.size:
                    j = over[0]
                    raise ConfigError(
                        f"{self.name} reference needs {self.robot.joint_names[j]} at {abs(qd[j]):.3g} rad/s "
                        f"at t={t:.3f} s, above its limit {vel_limit[j]:.3g} rad/s; slow the path down")
            Q[k], Qd[k], Qdd[k] = q, qd, qdd
            q_prev = q
        return Q, Qd, Qdd

    # -- the Reference interface -------------------------------------------

    def _lookup(self, t):
        """Grid rows for times t [s] (n,); off-grid times are solved directly."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        k = np.rint(t / self.control_period)
        on_grid = np.abs(t - k * self.control_period) <= 1e-9 * max(1.0, float(np.max(np.abs(t), initial=0)))
        k = np.clip(k.astype(int), 0, len(self.times) - 1)
        Q, Qd, Qdd = self.q[k].copy(), self.qd[k].copy(), self.qdd[k].copy()
        after = t >= self.times[-1]
        Qd[after], Qdd[after] = 0.0, 0.0  # the path has ended at rest
        Q[after] = self.q[-1]
        before = t <= 0.0
        Q[before], Qd[before], Qdd[before] = self.q[0], 0.0, 0.0
        off = np.flatnonzero(~on_grid & ~after & ~before)
        if off.size:
            warm = self.q[np.clip(np.floor(t[off] / self.control_period).astype(int), 0, len(self.times) - 1)]
            for i, w in zip(off, warm, strict=True):
                Q[i], Qd[i], Qdd[i] = (x[0] for x in self._solve(t[i:i + 1], w))
        return Q, Qd, Qdd

    def offsets(self, t):  # the Reference ABC; sample() is overridden
        raise NotImplementedError

    def sample(self, t, q0=None) -> np.ndarray:
        """q_ref [rad] at times t [s], shape (n, nv). ``q0`` is not used: the
        reference is absolute and starts at ``q_start``."""
        return self._lookup(t)[0]

    def sample_derivatives(self, t, q0=None):
        """(q_ref [rad], q'_ref [rad/s], q''_ref [rad/s^2]) at times t [s], each (n, nv)."""
        return self._lookup(t)

    def tool_positions(self, t) -> np.ndarray:
        """The path's tool positions [m] at times t [s], shape (n, 3)."""
        return self.path.evaluate(t)[0]
