"""Scaled link masses: the body moved by joint j has its mass and rotational inertia times s_j.

The centre of mass is unchanged, e.g. +-30 % masses. This acts on the plant's copy of the model;
the controller keeps its nominal model, so to it this is model error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from armlaws.core.fields import Number, PerJoint, Settings, per_joint, require, setting
from armlaws.sim.plant_effect import PlantEffect, Scenario

SCALE = PerJoint(Number(lo=0.0, lo_open=True, text="finite and positive"))  # [1] per body


def scale_links(robot, factor):
    """A copy of ``robot`` whose moving bodies have mass and inertia scaled by ``factor``.

    Parameters
    ----------
    factor : float or array, shape (nv,)
        [1] s_j for the body moved by each joint (in the order of q), > 0.
    """
    require("link_mass_scale", factor, SCALE)
    scale = per_joint(factor, robot.nv, "link_mass_scale", "1")
    out = robot.copy()
    model = out.model
    for j in range(1, model.njoints):
        s = float(scale[model.joints[j].idx_v])
        inertia = model.inertias[j]
        model.inertias[j] = pin.Inertia(s * inertia.mass, inertia.lever.copy(),
                                        s * inertia.inertia.copy())
    return out


@dataclass(frozen=True)
class LinkMassSettings(Settings):
    link_mass_scale: object = setting(1.0, unit="1",
                                      check=SCALE,
                                      flag="--link-mass-scale", metavar="S[,S...]",
                                      help="plant: factor on link masses and inertias, one or per joint")


class LinkMassEffect(PlantEffect):
    name = "link_mass_scale"
    settings_class = LinkMassSettings
    stage = "model"
    scenarios = (Scenario("links+30", "link masses and inertias x 1.3", {"link_mass_scale": 1.3}),
                 Scenario("links-30", "link masses and inertias x 0.7", {"link_mass_scale": 0.7}))

    def active(self, s):
        return bool(np.any(np.asarray(s.link_mass_scale, float) != 1.0))

    def model(self, robot, s):
        return scale_links(robot, s.link_mass_scale)


EFFECT = LinkMassEffect()
