"""A payload: a point mass at a frame, added to the plant's model (not the controller's).

The mass m sits at the frame's origin (the ``tool`` point by default) and is added to the
inertia of the frame's parent joint with Pinocchio's ``Inertia`` at the frame placement. Its
gravity torque at joint j is ``m g r_j``, r_j the horizontal lever arm from joint j's axis to
the point. The controller keeps its nominal model: to it this is model error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from armlaws.core.errors import ConfigError
from armlaws.core.fields import NONNEGATIVE, Number, Settings, Text, require, setting
from armlaws.sim.plant_effect import PlantEffect, Scenario


def add_payload(robot, mass: float, frame: str = "tool"):
    """A copy of ``robot`` carrying a point mass ``mass`` [kg] at ``frame``'s origin."""
    mass = require("payload", mass, NONNEGATIVE, "kg")
    out = robot.copy()
    f = out.model.frames[out.frame_id(frame)]
    joint = f.parentJoint
    if joint == 0:
        raise ConfigError(f"payload frame {frame!r} is fixed to the base: the mass would not move")
    point = pin.Inertia(float(mass), f.placement.translation.copy(), np.zeros((3, 3)))
    out.model.inertias[joint] = out.model.inertias[joint] + point
    return out


@dataclass(frozen=True)
class PayloadSettings(Settings):
    payload: float = setting(0.0, unit="kg", check=Number(lo=0.0), flag="--payload", metavar="KG",
                             help="plant: point mass at --payload-frame")
    payload_frame: str = setting("tool", check=Text(), flag="--payload-frame", metavar="FRAME",
                                 help="frame carrying the payload (default tool)")


class PayloadEffect(PlantEffect):
    name = "payload"
    settings_class = PayloadSettings
    stage = "model"
    scenarios = (Scenario("payload", "+1 kg point mass at the tool", {"payload": 1.0}),)

    def active(self, s):
        return s.payload > 0

    def model(self, robot, s):
        return add_payload(robot, s.payload, s.payload_frame)


EFFECT = PayloadEffect()
