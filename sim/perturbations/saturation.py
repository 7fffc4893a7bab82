"""Actuator saturation, and the effort limits it saturates at.

A motor cannot deliver more than its rated torque: the torque reaching joint j
is ``clip(tau_j, -limit_j, limit_j)``. ``scale_effort`` gives a robot whose
URDF effort limits are scaled (``--effort-scale``), so a weaker actuator is
one number for the plant's saturation, the constrained MPC and the metrics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Boolean, Number, PerJoint, Settings, per_joint, require, setting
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
    """Clip the commanded torque at the effort limits.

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

    @classmethod
    def stack(cls, hooks, nv, samples, duration):
        """Each column's limits, (nv, N); infinite where a column has no saturation."""
        limit = np.full((len(hooks), nv), np.inf)
        for c, h in enumerate(hooks):
            if h is not None:
                limit[c] = h.limit
        return cls(limit.T)

    def torque(self, t, q, v, tau):
        return np.clip(tau, self._low, self.limit)


@dataclass(frozen=True)
class SaturationSettings(Settings):
    saturation: bool = setting(False, check=Boolean(), flag="--saturate",
                               help="plant: clip torque at the (scaled) effort limits")


class SaturationEffect(PlantEffect):
    name = "saturation"
    settings_class = SaturationSettings
    stage = "actuator"
    # effort limits x 0.3: the shoulder's 9 N m just above its 8.6 N m gravity torque at q = 0
    scenarios = (Scenario("tight", "effort limits x 0.3, actuator saturation", {"saturation": True},
                          effort_scale=0.3),)

    def active(self, s):
        return s.saturation

    def hooks(self, robot, s):
        return [Saturation(robot.limits.effort)]


EFFECT = SaturationEffect()
