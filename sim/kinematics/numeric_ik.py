"""Numeric inverse kinematics for any arm: damped least squares on Pinocchio frame Jacobians.

The residual of a configuration q is the pose error of a frame, in the world
frame and weighted::

    e(q) = W [ p* - p(q) ;  log3(R* R(q)^T) ]        shape (6,), [m] and [rad]

and each iteration proposes the Levenberg-Marquardt step (the damping scales
with the squared error, Sugihara 2011, so far from the target the step is
gradient-like and near it Gauss-Newton)::

    A   = W [ J_v ; Jlog3(R* R^T) J_w ]              (J: LOCAL_WORLD_ALIGNED frame Jacobian)
    dq  = (A^T A + (mu |e|^2 + damping) I)^-1 A^T e
    q'  = clip(q + dq, lower, upper)                 (joint limits respected)

accepted if it lowers |e| (then mu halves), else rejected (mu quadruples).
A start that stalls (|e| not halved over ``stall_window`` iterations while
above ``stall_level``) is abandoned for a restart from the best of
``restart_samples`` random configurations within the limits (seeded: the
solver is deterministic). Every proposed step counts as an iteration; the
solver stops at ``|e| <= tolerance`` or after ``max_iterations``. Zero
weights select a task: ``weights=(1, 1, 1, 0, 0, 0)`` reaches a position in
any orientation. On failure ``IKNotConverged`` carries the best
configuration, its residual and the iteration count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from armlaws.core.errors import ConfigError, IKNotConverged
from armlaws.core.fields import POSITIVE, Integer, Number, Sequence, Settings, setting

# Levenberg-Marquardt schedule of mu: halved on an accepted step (not below
# MU_MIN, keeping a trace of damping near singularities), quadrupled on a rejected one.
MU_MIN = 1e-3
MU_DOWN, MU_UP = 0.5, 4.0


@dataclass(frozen=True)
class IKSettings(Settings):
    """Stopping rule and step of the damped least squares."""

    tolerance: float = setting(1e-10, unit="m and rad", check=POSITIVE,
                               help="norm of the weighted residual at which to stop")
    max_iterations: int = setting(50, unit="1", check=Integer(lo=1), help="proposed steps, over all restarts")
    damping: float = setting(1e-10, unit="m^2", check=Number(lo=0.0),
                             help="floor of the Levenberg-Marquardt damping (estimate)")
    mu: float = setting(0.1, unit="1", check=POSITIVE, help="initial factor of |e|^2 in the damping "
                                                          "(tuned on the ED7220C)")
    max_step: float = setting(1.0, unit="rad", check=POSITIVE, help="largest joint change per step (max norm)")
    weights: tuple = setting((1.0, 1.0, 1.0, 1.0, 1.0, 1.0), unit="1", check=Sequence(Number(lo=0.0), length=6),
                             help="on the (x, y, z [m], rx, ry, rz [rad]) residuals")
    stall_window: int = setting(3, unit="iterations", check=Integer(lo=1),
                                help="a start stalls if |e| is not halved over this many")
    stall_level: float = setting(1e-4, unit="m and rad", check=Number(lo=0.0),
                                 help="below this residual a start never counts as stalled")
    restart_samples: int = setting(16, unit="1", check=Integer(lo=1),
                                   help="random configurations a restart picks its start from")
    seed: int = setting(0, unit="1", check=Integer(lo=0), help="seed of the restart generator")

    def validate(self):
        if not any(w > 0 for w in self.weights):
            raise ConfigError(f"weights={self.weights!r} must be 6 finite values >= 0, not all 0")


@dataclass(frozen=True)
class IKResult:
    """A converged solution."""

    q: np.ndarray  # [rad] configuration, shape (nq,)
    residual: float  # [m and rad] weighted residual norm at q
    iterations: int  # [1]


class NumericIK:
    """Damped-least-squares IK of one frame of a robot (module docstring).

    Parameters
    ----------
    robot : armlaws.sim.model.robot.Robot
        Any arm with 1-DoF joints (nq == nv).
    frame : str
        The frame to place (default "tool").
    settings : IKSettings
    """

    def __init__(self, robot, frame: str = "tool", settings: IKSettings = IKSettings()):
        if robot.nq != robot.nv:
            raise ConfigError(f"numeric IK needs nq == nv; {robot.name} has nq={robot.nq}, nv={robot.nv}")
        self.robot = robot
        self.frame = frame
        self.settings = settings
        self._model = robot.model
        self._data = robot.model.createData()
        self._fid = robot.frame_id(frame)
        lim = robot.limits
        self._lower, self._upper = lim.lower.copy(), lim.upper.copy()
        self._w = np.asarray(settings.weights, dtype=float)

    def residual(self, q, target) -> tuple:
        """(e, A): the weighted residual (6,) and its Jacobian (6, nv) at q.

        ``target`` is a pinocchio.SE3 or a pair (rotation (3, 3), translation (3,)).
        """
        R_t, p_t = (target.rotation, target.translation) if isinstance(target, pin.SE3) else target
        J = pin.computeFrameJacobian(self._model, self._data, q, self._fid, pin.LOCAL_WORLD_ALIGNED)
        J = J.reshape(6, self._model.nv)  # eigenpy returns a 6 x 1 matrix as a vector (6,)
        M = self._data.oMf[self._fid]
        R_err = R_t @ M.rotation.T
        J[3:] = pin.Jlog3(R_err) @ J[3:]
        e = np.concatenate((p_t - M.translation, pin.log3(R_err)))
        w = self._w
        return w * e, w[:, None] * J

    @staticmethod
    def _step(A, e, damping):
        """(A^T A + damping I)^-1 A^T e by Cholesky (LAPACK dposv; LU if not positive definite)."""
        from scipy.linalg.lapack import dposv  # scipy (0.25 s) only when IK runs, not at start-up

        H = A.T @ A
        H.flat[:: H.shape[0] + 1] += damping
        g = A.T @ e
        _, x, info = dposv(H, g)
        return x if info == 0 else np.linalg.solve(H, g)

    def solve(self, target, q0=None) -> IKResult:
        """Configuration placing the frame at ``target``.

        Parameters
        ----------
        target : pinocchio.SE3 or array, shape (4, 4)
            Desired placement of the frame in the world [m].
        q0 : array, shape (nq,), optional
            Start (default: the neutral configuration clipped to the limits).

        Raises
        ------
        IKNotConverged
            Residual above ``tolerance`` after ``max_iterations``; carries
            the best q, its residual and the iterations.
        """
        if not isinstance(target, pin.SE3):
            T = np.asarray(target, dtype=float)
            if T.shape != (4, 4) or not np.all(np.isfinite(T)):
                raise ConfigError(f"target must be a finite 4 x 4 placement, got shape {T.shape}")
            target = pin.SE3(T)
        s = self.settings
        q = self.robot.neutral() if q0 is None else np.array(q0, dtype=float)
        if q.shape != (self.robot.nq,) or not np.all(np.isfinite(q)):
            raise ConfigError(f"q0 must be finite with shape ({self.robot.nq},)")
        lo, hi = self._lower, self._upper
        rng = np.random.default_rng(s.seed)
        q = np.clip(q, lo, hi)
        goal = (target.rotation, target.translation)
        e, A = self.residual(q, goal)
        norm = float(np.sqrt(e @ e))
        best_q, best, mu, history, it = q, norm, s.mu, [norm], 0
        while norm > s.tolerance and it < s.max_iterations:
            if (len(history) > s.stall_window and norm > s.stall_level
                    and norm > 0.5 * history[-1 - s.stall_window]):
                q = self._restart(goal, rng)
                e, A = self.residual(q, goal)
                norm = float(np.sqrt(e @ e))
                mu, history = s.mu, [norm]
                continue
            it += 1
            dq = self._step(A, e, mu * norm * norm + s.damping)
            big = np.max(np.abs(dq))
            if big > s.max_step:
                dq *= s.max_step / big
            q_new = np.clip(q + dq, lo, hi)
            e_new, A_new = self.residual(q_new, goal)
            norm_new = float(np.sqrt(e_new @ e_new))
            if norm_new < norm:
                q, e, A, norm, mu = q_new, e_new, A_new, norm_new, max(MU_DOWN * mu, MU_MIN)
            else:
                mu *= MU_UP
            history.append(norm)
            if norm < best:
                best_q, best = q, norm
        if norm <= s.tolerance:
            return IKResult(q, norm, it)
        where = np.round(target.translation, 4).tolist()
        raise IKNotConverged(f"frame {self.frame!r} at {where} m", best_q, best, it, s.tolerance)

    def _restart(self, goal, rng) -> np.ndarray:
        """The best of ``restart_samples`` random configurations (infinite limits: [-pi, pi])."""
        lo = np.where(np.isfinite(self._lower), self._lower, -np.pi)
        hi = np.where(np.isfinite(self._upper), self._upper, np.pi)
        candidates = rng.uniform(lo, hi, (self.settings.restart_samples, lo.shape[0]))
        model, data, fid, w = self._model, self._data, self._fid, self._w
        costs = []
        for q in candidates:
            pin.framesForwardKinematics(model, data, q)
            M = data.oMf[fid]
            r = w * np.concatenate([goal[1] - M.translation, pin.log3(goal[0] @ M.rotation.T)])
            costs.append(r @ r)
        return candidates[int(np.argmin(costs))]

def solve(robot, target, q0=None, frame: str = "tool", settings: IKSettings = IKSettings()) -> IKResult:
    """One-shot ``NumericIK(robot, frame, settings).solve(target, q0)``."""
    return NumericIK(robot, frame, settings).solve(target, q0)
