"""Actuator saturation, and the effort limits it saturates at.

A motor cannot deliver more than its rated torque: the torque reaching joint j
is ``clip(tau_j, -limit_j, limit_j)``. ``scale_effort`` gives a robot whose
URDF effort limits are scaled (``--effort-scale``), so a weaker actuator is
one number for the plant's saturation, the constrained MPC and the metrics.
"""

from __future__ import annotations

import numpy as np
from armlaws.sim.errors import ConfigError
from armlaws.sim.plant import Perturbation


def per_joint(value, nv: int, name: str, unit: str) -> np.ndarray:
    """A scalar or a (nv,) sequence as an array of shape (nv,); ConfigError otherwise."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}={value!r} must be a number or {nv} numbers [{unit}]") from None
    if arr.ndim == 0:
        return np.full(nv, float(arr))
    if arr.shape != (nv,):
        raise ConfigError(f"{name}={value!r} must be one number or {nv} numbers (one per joint) [{unit}]")
    return arr.copy()


def scale_effort(robot, factor):
    """A copy of ``robot`` with its effort limits multiplied by ``factor``.

    Parameters
    ----------
    robot : sim.robot.Robot
    factor : float or array, shape (nv,)
        [1] positive scale of the URDF effort limits.
    """
    scale = per_joint(factor, robot.nv, "effort_scale", "1")
    if not np.all(np.isfinite(scale) & (scale > 0)):
        raise ConfigError(f"effort_scale={factor!r} must be finite and positive")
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

    def __init__(self, limit):
        self.limit = np.asarray(limit, dtype=float)
        if not np.all(self.limit > 0):
            raise ConfigError(f"saturation limits {self.limit.tolist()} N m must be positive")

    def torque(self, t, q, v, tau):
        return np.clip(tau, -self.limit, self.limit)
