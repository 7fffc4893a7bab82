"""Changes to the plant's model: a payload at a frame, scaled link masses.

These act on a copy of the plant's ``Robot``; the controller keeps its own
nominal model, so they are model error as the controller sees it.

- payload: a point mass m at a frame's origin (the ``tool`` point by
  default), added to the inertia of the frame's parent joint with Pinocchio's
  ``Inertia`` at the frame placement. Its gravity torque at joint j is
  ``m g r_j``, r_j the horizontal lever arm from joint j's axis to the point.
- link scaling: the body moved by joint j has its mass and rotational
  inertia multiplied by s_j (centre of mass unchanged), e.g. +-30 % masses.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from armlaws.sim.errors import ConfigError
from armlaws.sim.perturbations.saturation import per_joint


def add_payload(robot, mass: float, frame: str = "tool"):
    """A copy of ``robot`` carrying a point mass ``mass`` [kg] at ``frame``'s origin."""
    if not (np.isfinite(mass) and mass >= 0):
        raise ConfigError(f"payload={mass!r} must be finite and >= 0 [kg]")
    out = robot.copy()
    f = out.model.frames[out.frame_id(frame)]
    joint = f.parentJoint
    if joint == 0:
        raise ConfigError(f"payload frame {frame!r} is fixed to the base: the mass would not move")
    point = pin.Inertia(float(mass), f.placement.translation.copy(), np.zeros((3, 3)))
    out.model.inertias[joint] = out.model.inertias[joint] + point
    return out


def scale_links(robot, factor):
    """A copy of ``robot`` whose moving bodies have mass and inertia scaled by ``factor``.

    Parameters
    ----------
    factor : float or array, shape (nv,)
        [1] s_j for the body moved by each joint (in the order of q), > 0.
    """
    scale = per_joint(factor, robot.nv, "link_mass_scale", "1")
    if not np.all(np.isfinite(scale) & (scale > 0)):
        raise ConfigError(f"link_mass_scale={factor!r} must be finite and positive")
    out = robot.copy()
    model = out.model
    for j in range(1, model.njoints):
        s = float(scale[model.joints[j].idx_v])
        inertia = model.inertias[j]
        model.inertias[j] = pin.Inertia(s * inertia.mass, inertia.lever.copy(),
                                        s * inertia.inertia.copy())
    return out
