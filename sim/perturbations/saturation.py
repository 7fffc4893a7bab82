"""Actuator saturation, and the effort limits it saturates at.

A motor cannot deliver more than its rated torque: the torque reaching joint j
is ``clip(tau_j, -limit_j, limit_j)``. It is on by default (the physical plant's torque limits)
and off on the paper's plant; where the run models the joints' motors (``--actuators``) their
envelope is the limit instead (``PlantEffect.motors_replace``). ``scale_effort`` gives a robot whose
URDF effort limits are scaled (``--effort-scale``), so a weaker actuator is
one number for the plant's saturation, the constrained MPC and the metrics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Boolean, Number, PerJoint, Settings, per_joint, require, setting
from armlaws.sim.compiled import SATURATION
from armlaws.sim.plant_effect import Perturbation, PlantEffect, Scenario


def scale_effort(robot, factor):
    """A copy of ``robot`` with its effort limits multiplied by ``factor``.

    Parameters
    ----------
    robot : armlaws.sim.model.robot.Robot
    factor : float or array, shape (nv,)
        [1] positive scale of the URDF effort limits.
    """
    require("effort_scale", factor, PerJoint(Number(lo=0.0, lo_open=True, text="finite and positive")))
    scale = per_joint(factor, robot.nv, "effort_scale", "1")
    out = robot.copy()
    out.model.effortLimit = np.asarray(out.model.effortLimit, dtype=float) * scale
    return out


class Saturation(Perturbation):
    """Clip the commanded torque at the effort limits, and record where it did.

    The torque reaching joint j is ``clip(tau_j, -limit_j, limit_j)``. Per joint the hook
    counts the calls at which the commanded torque was beyond the limit (one call per physics
    step with the default semi-implicit Euler and the compiled step; a multi-stage integrator,
    e.g. ``rk4``, calls it per stage, and the time at the limit counts each), the worst excess
    ``|tau_j| - limit_j`` [N m] and the first time [s] a joint was clipped.

    Parameters
    ----------
    limit : array, shape (nv,)
        [N m] largest |tau| each actuator delivers.
    """

    name = "saturation"
    columns = True

    def __init__(self, limit):
        self.limit = np.asarray(limit, dtype=float)
        if not np.all(self.limit > 0):
            raise ConfigError(f"saturation limits {self.limit.tolist()} N m must be positive")
        self._low = -self.limit
        self.members = None  # stacked: the hooks whose columns these are
        self.reset(None)

    @classmethod
    def stack(cls, hooks, nv, samples, duration):
        """Each column's limits, (nv, N); infinite where a column has no saturation. The records
        are (N, nv) rows seen as (nv, N) columns, the layout the compiled step writes."""
        limit = np.full((len(hooks), nv), np.inf)
        for c, h in enumerate(hooks):
            if h is not None:
                limit[c] = h.limit
        out = object.__new__(cls)
        out.limit_rows = np.ascontiguousarray(limit)
        out.limit, out._low = out.limit_rows.T, -out.limit_rows.T
        out.members = list(hooks)
        out.reset(None)
        return out

    def reset(self, rng) -> None:
        rows = self.limit.T.shape  # (nv,) for one run, (N, nv) stacked
        self.steps_rows = np.zeros(rows, dtype=np.int64)
        self.worst_rows = np.zeros(rows)  # [N m] the worst |tau| - limit
        n = rows[0] if len(rows) == 2 else 1
        self.first_time = np.full(n, np.nan)  # [s] per column
        self.first_joint = np.zeros(n, dtype=np.int64)
        self.steps_at_limit, self.worst_excess = self.steps_rows.T, self.worst_rows.T

    def limited(self, t, q, v, tau) -> np.ndarray:
        """The torque [N m] the actuators deliver for the commanded ``tau``, without recording
        (what the loop logs, ``PlantColumns.delivered``)."""
        return np.clip(tau, self._low, self.limit)

    def torque(self, t, q, v, tau):
        out = self.limited(t, q, v, tau)
        clipped = out != tau
        if clipped.any():
            self.steps_at_limit += clipped
            excess = np.where(clipped, np.abs(tau) - self.limit, 0.0)  # the clipped joints only, as compiled
            np.maximum(self.worst_excess, excess, out=self.worst_excess)
            hit = clipped.any(axis=0) if clipped.ndim == 2 else np.array([True])
            new = np.flatnonzero(hit & np.isnan(self.first_time))
            if new.size:
                self.first_time[new] = t
                self.first_joint[new] = np.argmax(clipped.reshape(clipped.shape[0], -1)[:, new], axis=0)
        return out

    def compiled_hook(self) -> tuple:
        """This hook in a compiled call (``armlaws.sim.compiled``): its code, then what the compiled
        step clips at and records into: the limits, the steps at the limit, the worst excess (N,
        nv), the first time and joint (N,)."""
        return (SATURATION, self.limit_rows, self.steps_rows, self.worst_rows, self.first_time, self.first_joint)

    def scatter(self, columns) -> None:
        for c in columns:
            member = self.members[c]
            if member is None:
                continue
            member.steps_rows[:] = self.steps_rows[c]
            member.worst_rows[:] = self.worst_rows[c]
            member.first_time[0], member.first_joint[0] = self.first_time[c], self.first_joint[c]

    def summary(self, joint_names, dt: float) -> dict:
        """JSON-ready, per joint: the limit [N m], the time at it [s] (``dt``: [s] per call, the
        physics step), how far beyond it the commanded torque went [N m] and the largest |tau|
        commanded [N m] (None where it never reached the limit); and the first event."""
        joints = {}
        for j, name in enumerate(joint_names):
            hit = bool(self.steps_at_limit[j])
            worst = float(self.worst_excess[j]) if hit else 0.0
            joints[name] = {"limit_Nm": float(self.limit[j]), "time_at_limit_s": float(self.steps_at_limit[j] * dt),
                            "worst_excess_Nm": worst,
                            "peak_commanded_Nm": float(self.limit[j]) + worst if hit else None}
        first = None
        if not np.isnan(self.first_time[0]):
            first = {"time_s": float(self.first_time[0]), "joint": joint_names[int(self.first_joint[0])]}
        return {"source": "URDF effort limits x effort_scale", "first_event": first, "joints": joints}

    def first_event_line(self, joint_names, dt: float) -> str | None:
        """One line on the first joint whose commanded torque was beyond its limit, or None."""
        s = self.summary(joint_names, dt)
        if s["first_event"] is None:
            return None
        name = s["first_event"]["joint"]
        j = s["joints"][name]
        return (f"{name}'s torque reached its {j['limit_Nm']:g} N m limit at t={s['first_event']['time_s']:.3f} s "
                f"(at its limit for {j['time_at_limit_s']:.3g} s; commanded up to {j['peak_commanded_Nm']:.4g} N m)")


@dataclass(frozen=True)
class SaturationSettings(Settings):
    # On by default: the physical arm's joints cannot exceed their effort limits; the paper's
    # plant (armlaws.sim.plant_choice, preset "paper") has ideal torque sources.
    saturation: bool = setting(True, check=Boolean(), flag="--saturate",
                               help="plant: clip torque at the (scaled) effort limits (default on for the "
                                    "physical plant, off for --plant paper; joint motors, --actuators, "
                                    "replace it by their own envelope)")


class SaturationEffect(PlantEffect):
    name = "saturation"
    settings_class = SaturationSettings
    stage = "actuator"
    motors_replace = True  # modelled motors limit the torque by their own envelope
    # effort limits x 0.3: the shoulder's 9 N m just above its 8.6 N m gravity torque at q = 0
    scenarios = (Scenario("tight", "effort limits x 0.3, actuator saturation", {"saturation": True},
                          effort_scale=0.3),)

    def active(self, s):
        return s.saturation

    def hooks(self, robot, s):
        # a URDF joint without an effort limit (0) is not clipped: the default plant runs any URDF
        effort = np.asarray(robot.limits.effort, dtype=float)
        return [Saturation(np.where(effort > 0, effort, np.inf))]


EFFECT = SaturationEffect()
