"""Joint friction: viscous and Coulomb, acting against the joint velocity.

    tau_joint = tau - b v - f_c sat(v / v_s)

``b`` [N m s/rad] is viscous, ``f_c`` [N m] Coulomb friction. The sign function
of Coulomb friction is smoothed by the linear ramp ``sat`` over
``|v| < v_s``: an exact sign chatters under a fixed-step integrator, and the
ramp's slope ``f_c / v_s`` must stay below ``2 I / dt`` for a joint of
inertia I to integrate stably (with the defaults and the ED7220C's lightest
joint, I ~ 5e-3 kg m^2, f_c = 0.1 N m and dt = 1 ms the product is 0.4).
Friction only removes energy: its power ``-v . (b v + f_c sat(v / v_s))`` is
never positive.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.core.fields import NONNEGATIVE, POSITIVE, Number, PerJoint, Settings, per_joint, require, setting
from armlaws.sim.plant_effect import Perturbation, PlantEffect, Scenario

DEFAULT_SMOOTHING_SPEED = 0.05  # [rad/s] v_s, estimate: 1 % of the 3 rad/s joint speed limit


class Friction(Perturbation):
    """Viscous and Coulomb joint friction.

    Parameters
    ----------
    viscous : array, shape (nv,)
        [N m s/rad] b, >= 0.
    coulomb : array, shape (nv,)
        [N m] f_c, >= 0.
    smoothing_speed : float
        [rad/s] v_s, > 0.
    """

    name = "friction"
    columns = True

    def __init__(self, viscous, coulomb, smoothing_speed: float = DEFAULT_SMOOTHING_SPEED):
        self.viscous = np.asarray(require("viscous", viscous, PerJoint(NONNEGATIVE), "N m s/rad"), dtype=float)
        self.coulomb = np.asarray(require("coulomb", coulomb, PerJoint(NONNEGATIVE), "N m"), dtype=float)
        self.smoothing_speed = require("coulomb_speed", smoothing_speed, POSITIVE, "rad/s")

    @classmethod
    def stack(cls, hooks, nv, samples, duration):
        """Each column's b and f_c, (nv, N), and v_s, (1, N); zero friction where a column has none."""
        out = object.__new__(cls)
        n = len(hooks)
        viscous, coulomb, speed = np.zeros((n, nv)), np.zeros((n, nv)), np.ones((1, n))
        for c, h in enumerate(hooks):
            if h is not None:
                viscous[c], coulomb[c], speed[0, c] = h.viscous, h.coulomb, h.smoothing_speed
        out.viscous, out.coulomb, out.smoothing_speed = viscous.T, coulomb.T, speed
        return out

    def friction_torque(self, v) -> np.ndarray:
        """The friction torque [N m], shape (nv,), opposing v [rad/s]."""
        return -self.viscous * v - self.coulomb * np.clip(v / self.smoothing_speed, -1.0, 1.0)

    def torque(self, t, q, v, tau):
        return tau + self.friction_torque(v)


@dataclass(frozen=True)
class FrictionSettings(Settings):
    viscous: object = setting(0.0, unit="N m s/rad", check=PerJoint(Number(lo=0.0)), flag="--viscous",
                              metavar="B[,B...]", help="plant: viscous friction b, one or per joint")
    coulomb: object = setting(0.0, unit="N m", check=PerJoint(Number(lo=0.0)), flag="--coulomb",
                              metavar="F[,F...]", help="plant: Coulomb friction f_c, one or per joint")
    coulomb_speed: float = setting(DEFAULT_SMOOTHING_SPEED, unit="rad/s", check=Number(lo=0.0, lo_open=True),
                                   help="v_s, smoothing of sign(v) (module docstring)")


class FrictionEffect(PlantEffect):
    name = "friction"
    settings_class = FrictionSettings
    stage = "joint"
    # estimate: a geared educational arm; b = 0.05 N m s/rad, f_c = 0.1 N m on every joint
    scenarios = (Scenario("friction", "viscous 0.05 N m s/rad + Coulomb 0.1 N m per joint",
                          {"viscous": 0.05, "coulomb": 0.1}),)

    def active(self, s):
        return bool(np.any(np.asarray(s.viscous, float) != 0) or np.any(np.asarray(s.coulomb, float) != 0))

    def hooks(self, robot, s):
        nv = robot.nv
        return [Friction(per_joint(s.viscous, nv, "viscous", "N m s/rad"),
                         per_joint(s.coulomb, nv, "coulomb", "N m"), s.coulomb_speed)]


EFFECT = FrictionEffect()
