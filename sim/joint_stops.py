"""Joint position limits in the plant: hard stops (``enforce``), a watch (``warn``), or nothing (``off``).

``enforce``: a joint that would pass its URDF limit within a physics step ends the step at the
limit, and its velocity into the stop is removed by an impulse on that joint alone,
``dv = M(q)^-1 e_j lambda`` with lambda such that ``v_j`` becomes ``-e v_j`` (e the restitution,
0 by default: inelastic). The impulse acts through the inertia, so the other joints take the
momentum they must (a stop on the shoulder also changes the elbow's speed), and the kinetic
energy it removes, ``-0.5 (1 - e^2) v_J^T (M^-1)_JJ^-1 v_J``, is recorded. The stop's torque
is a constraint force: it is not the actuator's and is not logged as ``tau``.

``warn``: the trajectory is the ideal plant's; every physics step past a limit is recorded.

Either way, per joint: the first time at or past a limit [s], the worst excess past it [rad]
(0 under ``enforce``, where it never passes), the time spent at or past it [s], the largest
speed into the stop [rad/s] and the energy the stops removed [J].

The stops act on (nv, N) columns (N runs of one model; N = 1 a single run), each column with
its own mode, restitution and records (rows of (N, nv) arrays, the layout of the loop's state).
The impulse is computed from M(q) by CRBA, not from M^-1: the other joints' rows of the impulse
equation give their new velocities by one small solve with their block of M (``_impulse``), the
same impulse as through M^-1 without a full inverse (CRBA costs less than ``computeMinverse``),
which a joint resting on its stop pays at every physics step. The solve is written out (Gaussian
elimination of the symmetric positive definite ``M_FF``, sums in joint order), the same operations
as the compiled physics step (``sim/_advance.cpp``), which applies the stops itself: a run is the
same on either stepper.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from armlaws.core.errors import ConfigError

MODES = ("enforce", "warn", "off")


class JointStops:
    """The limits of a plant's joints as stops or a watch (module docstring).

    Parameters
    ----------
    robot : armlaws.sim.model.robot.Robot
        The plant's model (limits, and M(q) for the impulse).
    mode : {"enforce", "warn"}
    restitution : float
        [1] e in [0, 1): share of the speed into the stop that bounces back (0: inelastic).
    dt : float
        [s] the physics step (time at or past a limit is counted in steps).
    """

    def __init__(self, robot, mode: str = "enforce", restitution: float = 0.0, dt: float = 0.001):
        if mode not in ("enforce", "warn"):
            raise ConfigError(f"joint_limits={mode!r}; expected one of enforce, warn (off: no JointStops)")
        self.robot = robot
        self.mode = mode
        self.dt = float(dt)
        lim = robot.limits
        self.lower, self.upper = np.asarray(lim.lower, float), np.asarray(lim.upper, float)
        self.names = list(robot.joint_names)
        self._model, self._data = robot.model, robot.model.createData()
        self._bounds = list(zip(self.lower.tolist(), self.upper.tolist(), strict=True))
        self.enforced = np.array([mode == "enforce"])  # per column
        self.restitutions = np.array([float(restitution)])  # [1] per column
        self.members = None  # stacked: the stops whose columns these are
        self.reset()

    @property
    def enforce(self) -> bool:
        return self.mode == "enforce"

    @property
    def restitution(self) -> float:
        return float(self.restitutions[0])

    @classmethod
    def stack(cls, stops) -> JointStops:
        """One ``JointStops`` over the columns of ``stops`` (one model), each column keeping its own
        mode, restitution and records; ``scatter`` hands the records back after the run."""
        first = stops[0]
        out = object.__new__(cls)
        out.robot, out.mode, out.dt, out.names = first.robot, first.mode, first.dt, first.names
        out.lower, out.upper, out._bounds = first.lower, first.upper, first._bounds
        out._model, out._data = first._model, first._model.createData()
        out.enforced = np.array([s.mode == "enforce" for s in stops])
        out.restitutions = np.array([s.restitution for s in stops], dtype=float)
        out.members = list(stops)
        out.reset()
        return out

    def reset(self) -> None:
        n, nv = len(self.enforced), len(self.names)
        self.first_time = np.full((n, nv), np.nan)  # [s]
        self.side = np.zeros((n, nv), dtype=np.int64)  # of the first event: -1 lower, +1 upper
        self.worst_excess = np.zeros((n, nv))  # [rad]
        self.steps_at_stop = np.zeros((n, nv), dtype=np.int64)
        self.impact_speed = np.zeros((n, nv))  # [rad/s]
        self.energy_removed = np.zeros(n)  # [J]

    def scatter(self, columns) -> None:
        """After a run of stacked stops: the records of ``columns`` back in their members."""
        for c in columns:
            member = self.members[c]
            for name in ("first_time", "side", "worst_excess", "steps_at_stop", "impact_speed"):
                getattr(member, name)[0] = getattr(self, name)[c]
            member.energy_removed[0] = self.energy_removed[c]

    def check_start(self, q) -> None:
        """Refuse (enforce) or record (warn) a start configuration outside the limits; q [rad],
        shape (nv,) for a single run (or (nv, N): each column)."""
        q = np.asarray(q, float)
        rows = q.T if q.ndim == 2 else q[None]
        for c, row in enumerate(rows):
            outside = np.flatnonzero((row < self.lower) | (row > self.upper))
            if outside.size == 0:
                continue
            j = int(outside[0])
            if self.enforced[c]:
                raise ConfigError(
                    f"the start configuration puts {self.names[j]} at {row[j]:.4g} rad, outside its range "
                    f"[{self.lower[j]:.4g}, {self.upper[j]:.4g}] rad (joint limits enforced; set q0, or "
                    "joint_limits warn or off)")
            self._record(c, 0.0, row.tolist(), outside.tolist())

    def _record(self, c, t, ql, joints) -> None:
        for j in joints:
            lo, hi = self._bounds[j]
            x = ql[j]
            excess = max(x - hi, lo - x, 0.0)
            if np.isnan(self.first_time[c, j]):
                self.first_time[c, j] = t
                self.side[c, j] = 1 if x >= hi else -1
            if excess > self.worst_excess[c, j]:
                self.worst_excess[c, j] = excess
            self.steps_at_stop[c, j] += 1

    def apply(self, t: float, q: np.ndarray, v: np.ndarray, active=None) -> None:
        """After a physics step ending at time t [s]: put the joints past a limit at their stop and
        remove their speed into it (enforce), or record them (warn). ``q`` and ``v`` [rad, rad/s],
        shape (nv,) or (nv, N) (then ``active``, (N,) bool, may leave columns out), are changed in
        place."""
        rows_q, rows_v = (q.T, v.T) if q.ndim == 2 else (q[None], v[None])
        past = ((rows_q > self.upper) | (rows_q < self.lower)).any(axis=1)
        if active is not None:
            past &= active
        for c in np.flatnonzero(past):
            self._apply_column(int(c), t, rows_q[c], rows_v[c])

    def _apply_column(self, c, t, q, v) -> None:
        ql = q.tolist()
        joints = [j for j, (x, (lo, hi)) in enumerate(zip(ql, self._bounds, strict=True)) if x > hi or x < lo]
        if not self.enforced[c]:
            self._record(c, t, ql, joints)
            return
        into = []
        for j in joints:
            lo, hi = self._bounds[j]
            above = ql[j] > hi
            ql[j] = q[j] = hi if above else lo
            if (v[j] > 0.0) if above else (v[j] < 0.0):
                into.append(j)
        self._record(c, t, ql, joints)  # at the stop: excess 0
        if into:
            v[:] = self._impulse(c, q, v, into)

    def _impulse(self, c, q, v, J):
        """Velocities after the stops' impulse on joints J (module docstring).

        The impulse M (v' - v) = e_J lambda leaves v'_J = -e v_J, and its rows F (the other
        joints) give M_FF (v'_F - v_F) = (1 + e) M_FJ v_J: v'_F = v_F + (1 + e) X v_J with
        X = M_FF^-1 M_FJ. The energy removed, 0.5 (1 - e^2) v_J^T ((M^-1)_JJ)^-1 v_J, is
        0.5 (1 - e^2) v_J^T S v_J with S = M_JJ - M_JF X, the Schur complement of M_FF in M, which
        equals ((M^-1)_JJ)^-1. M by CRBA (LOCAL), its upper triangle read; X's columns by
        ``_solve``; sums in joint order, written out as in the compiled step.
        """
        full = pin.crba(self._model, self._data, q, pin.Convention.LOCAL).tolist()

        def M(i, j):  # the upper triangle, CRBA's
            return full[i][j] if i <= j else full[j][i]

        e = float(self.restitutions[c])
        F = [i for i in range(len(v)) if i not in J]
        vJ = [float(v[j]) for j in J]
        for j, vj in zip(J, vJ, strict=True):
            self.impact_speed[c, j] = max(self.impact_speed[c, j], abs(vj))
        MFF = [[M(r, k) for k in F] for r in F]
        X = [_solve(MFF, [M(r, j) for r in F]) for j in J]  # X[b]: column J[b] of M_FF^-1 M_FJ
        dot = 0.0  # v_J^T S v_J
        for a, ja in enumerate(J):
            total = 0.0  # (S v_J)_a
            for b, jb in enumerate(J):
                acc = 0.0
                for f, i in enumerate(F):
                    acc = acc + M(ja, i) * X[b][f]
                total = total + (M(ja, jb) - acc) * vJ[b]
            dot = dot + vJ[a] * total
        self.energy_removed[c] += 0.5 * (1.0 - e * e) * dot
        out = v.copy()
        for f, i in enumerate(F):
            acc = 0.0
            for b, vj in enumerate(vJ):
                acc = acc + X[b][f] * vj
            out[i] = v[i] + (1.0 + e) * acc
        for j, vj in zip(J, vJ, strict=True):
            out[j] = 0.0 - e * vj  # (0.0 -: no -0.0 at e = 0)
        return out

    def summary(self, column: int = 0) -> dict:
        """JSON-ready: mode, the first event, and per joint what the stops saw (of one column)."""
        c = column
        joints = {}
        for j, name in enumerate(self.names):
            first = self.first_time[c, j]
            joints[name] = {
                "first_time_s": None if np.isnan(first) else float(first),
                "side": _SIDES[int(self.side[c, j])],
                "worst_excess_rad": float(self.worst_excess[c, j]),
                "time_at_stop_s": float(self.steps_at_stop[c, j] * self.dt),
                "max_speed_into_stop_rad_s": float(self.impact_speed[c, j]),
                "lower_rad": float(self.lower[j]), "upper_rad": float(self.upper[j]),
            }
        event = self.first_event(c)
        first = None
        if event is not None:
            t, j = event
            first = {"time_s": t, "joint": self.names[j], "side": _SIDES[int(self.side[c, j])]}
        return {"mode": "enforce" if self.enforced[c] else "warn", "restitution": float(self.restitutions[c]),
                "first_event": first, "energy_removed_J": float(self.energy_removed[c]), "joints": joints}

    def first_event(self, column: int = 0):
        """``(time [s], joint index)`` of a column's first event (the lowest joint among those
        reaching a limit at that time), or None."""
        times = self.first_time[column]
        if np.all(np.isnan(times)):
            return None
        j = int(np.nanargmin(times))
        return float(times[j]), j

    def first_event_line(self, column: int = 0) -> str | None:
        """One line on a column's first event, for stderr; None if there was none."""
        event = self.first_event(column)
        if event is None:
            return None
        t, j = event
        side = _SIDES[int(self.side[column, j])]
        limit = self.upper[j] if side == "upper" else self.lower[j]
        what = ("stopped there, joint limits enforced" if self.enforced[column] else
                f"passed it by up to {self.worst_excess[column, j]:.3g} rad; joint limits only watched")
        return f"{self.names[j]} reached its {side} limit {limit:.4g} rad at t={t:.3f} s ({what})"


_SIDES = {0: None, 1: "upper", -1: "lower"}


def _solve(A, b) -> list:
    """A^-1 b for a small symmetric positive definite A (lists of floats): Gaussian elimination
    without pivoting, then back substitution, in this order (``sim/_advance.cpp`` does the same)."""
    n = len(b)
    a = [list(row) for row in A]
    b = list(b)
    for p in range(n):
        for r in range(p + 1, n):
            f = a[r][p] / a[p][p]
            for k in range(p, n):
                a[r][k] = a[r][k] - f * a[p][k]
            b[r] = b[r] - f * b[p]
    w = [0.0] * n
    for r in range(n - 1, -1, -1):
        s = b[r]
        for k in range(r + 1, n):
            s = s - a[r][k] * w[k]
        w[r] = s / a[r][r]
    return w
