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
        self.enforce = mode == "enforce"
        self.restitution = float(restitution)
        self.dt = float(dt)
        lim = robot.limits
        self.lower, self.upper = np.asarray(lim.lower, float), np.asarray(lim.upper, float)
        self.names = list(robot.joint_names)
        self._model, self._data = robot.model, robot.model.createData()
        # plain lists: on arrays of a few joints a Python comparison is 3x cheaper than numpy's
        self._bounds = list(zip(self.lower.tolist(), self.upper.tolist(), strict=True))
        self.reset()

    def reset(self) -> None:
        nv = len(self.names)
        self.first_time = [None] * nv  # [s]
        self.side = [None] * nv  # "lower" / "upper" of the first event
        self.worst_excess = np.zeros(nv)  # [rad]
        self.steps_at_stop = np.zeros(nv, dtype=int)
        self.impact_speed = np.zeros(nv)  # [rad/s]
        self.energy_removed = 0.0  # [J]
        self.first_event = None  # (time, joint index)

    def check_start(self, q) -> None:
        """Refuse (enforce) or record (warn) a start configuration outside the limits."""
        q = np.asarray(q, float)
        outside = np.flatnonzero((q < self.lower) | (q > self.upper))
        if outside.size == 0:
            return
        j = int(outside[0])
        if self.enforce:
            raise ConfigError(
                f"the start configuration puts {self.names[j]} at {q[j]:.4g} rad, outside its range "
                f"[{self.lower[j]:.4g}, {self.upper[j]:.4g}] rad (joint limits enforced; set q0, or "
                "joint_limits warn or off)")
        self._record(0.0, q, outside)

    def _record(self, t, q, joints):
        for j in joints:
            lo, hi = self._bounds[j]
            x = float(q[j])
            excess = max(x - hi, lo - x, 0.0)
            if self.first_time[j] is None:
                self.first_time[j] = float(t)
                self.side[j] = "upper" if x >= hi else "lower"
                if self.first_event is None:
                    self.first_event = (float(t), int(j))
            if excess > self.worst_excess[j]:
                self.worst_excess[j] = excess
            self.steps_at_stop[j] += 1

    def apply(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """After a physics step ending at time t [s]: put the joints past a limit at their stop and
        remove their speed into it (enforce), or record them (warn). ``q`` and ``v`` [rad, rad/s],
        shape (nv,), are changed in place."""
        # one pass over plain floats: on a few joints 3x cheaper than numpy's comparisons
        ql = q.tolist()
        joints = [j for j, (x, (lo, hi)) in enumerate(zip(ql, self._bounds, strict=True)) if x > hi or x < lo]
        if not joints:
            return
        if not self.enforce:
            self._record(t, q, joints)
            return
        into = []
        for j in joints:
            lo, hi = self._bounds[j]
            above = ql[j] > hi
            q[j] = hi if above else lo
            if (v[j] > 0.0) if above else (v[j] < 0.0):
                into.append(j)
        self._record(t, q, joints)  # at the stop: excess 0
        if into:
            v[:] = self._impulse(q, v, into)

    def _impulse(self, q, v, J):
        """Velocities after the stops' impulse on joints J (module docstring).

        With A = (M^-1)_JJ the impulse is lambda = -(1 + e) A^-1 v_J, the new velocities
        v + (M^-1)_:J lambda, and the kinetic energy removed 0.5 (1 - e^2) v_J^T A^-1 v_J.
        """
        Minv = pin.computeMinverse(self._model, self._data, q)  # full and symmetric
        e = self.restitution
        if len(J) == 1:  # the usual case: one joint at its stop, no linear solve
            j = J[0]
            vj = float(v[j])
            self.impact_speed[j] = max(self.impact_speed[j], abs(vj))
            w = vj / Minv[j, j]
            self.energy_removed += 0.5 * (1.0 - e * e) * vj * w
            return v - (1.0 + e) * w * Minv[:, j]
        J = np.asarray(J)
        vJ = v[J]
        self.impact_speed[J] = np.maximum(self.impact_speed[J], np.abs(vJ))
        w = np.linalg.solve(Minv[np.ix_(J, J)], vJ)  # A^-1 v_J
        self.energy_removed += 0.5 * (1.0 - e * e) * float(vJ @ w)
        return v - (1.0 + e) * (Minv[:, J] @ w)

    def summary(self) -> dict:
        """JSON-ready: mode, the first event, and per joint what the stops saw."""
        joints = {}
        for j, name in enumerate(self.names):
            joints[name] = {
                "first_time_s": self.first_time[j],
                "side": self.side[j],
                "worst_excess_rad": float(self.worst_excess[j]),
                "time_at_stop_s": float(self.steps_at_stop[j] * self.dt),
                "max_speed_into_stop_rad_s": float(self.impact_speed[j]),
                "lower_rad": float(self.lower[j]), "upper_rad": float(self.upper[j]),
            }
        first = None
        if self.first_event is not None:
            t, j = self.first_event
            first = {"time_s": t, "joint": self.names[j], "side": self.side[j]}
        return {"mode": self.mode, "restitution": self.restitution, "first_event": first,
                "energy_removed_J": self.energy_removed, "joints": joints}

    def first_event_line(self) -> str | None:
        """One line on the first event, for stderr; None if there was none."""
        if self.first_event is None:
            return None
        t, j = self.first_event
        limit = self.upper[j] if self.side[j] == "upper" else self.lower[j]
        what = ("stopped there, joint limits enforced" if self.enforce else
                f"passed it by up to {self.worst_excess[j]:.3g} rad; joint limits only watched")
        return f"{self.names[j]} reached its {self.side[j]} limit {limit:.4g} rad at t={t:.3f} s ({what})"
