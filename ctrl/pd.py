"""PD auxiliary law, the first baseline.

    u_c = q_ref + kp (q_ref - q) - kd q'

On the linearized joint ``q'' + q' + q = u_c`` this gives
``q'' + (1 + kd) q' + (1 + kp) q = (1 + kp) q_ref``: a second-order system
with unit DC gain, ``wn = sqrt(1 + kp)`` and ``zeta = (1 + kd) / (2 wn)``.
The defaults (kp = 24 1/s^2, kd = 7 1/s) give wn = 5 rad/s and zeta = 0.8
(overshoot 1.5 %, 0-100 % rise time 0.78 s), chosen as a calm baseline of the
same speed as the paper's MPC.

Through the arm's own position servo (``--command position``) the plant from u_c
to q is the servo's closed loop (about 20 rad/s), not the joint above: there
kp = 24, kd = 7 are unstable (the joints swing at their torque limits; ideal torque
diverges within 0.03 s). The defaults there are kp = kd = 0 (u_c is
the reference: the servo's own step); gains given are used as given (kp of order
1 with kd = 0 stays stable; kd > 0 on the servo's counts does not, docs/hardware.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from armlaws.core.fields import Number, PerJoint, Settings, setting
from armlaws.ctrl.linear_law import LinearLaw, Realization


@dataclass(frozen=True)
class PDSettings(Settings):
    """Gains of the PD law; defaults give wn = 5 rad/s, zeta = 0.8 (module docstring)."""

    kp: object = setting(24.0, unit="1/s^2", check=PerJoint(Number(lo=0.0)), flag="--kp",
                         help="proportional gain (u_c per rad of error), one or per joint (default 24; "
                              "0 with --command position)")
    kd: object = setting(7.0, unit="s", check=PerJoint(Number(lo=0.0)), flag="--kd",
                         help="derivative gain (u_c per rad/s), one or per joint (default 7; "
                              "0 with --command position)")

    def natural_frequency(self):
        """wn [rad/s] of the closed loop."""
        return np.sqrt(1.0 + np.asarray(self.kp, dtype=float))

    def damping(self):
        """zeta of the closed loop."""
        return (1.0 + np.asarray(self.kd, dtype=float)) / (2.0 * self.natural_frequency())


class PD(LinearLaw):
    """PD on the linearized joints (see module docstring), as a linear law without state:
    ``u_c = (1 + kp) q_ref - kp q - kd v`` (``armlaws.ctrl.linear_law``); steps (nv, N) columns,
    each with its own gains once stacked."""

    name = "pd"
    settings_class = PDSettings
    servo_defaults = MappingProxyType({"kp": 0.0, "kd": 0.0})  # through the arm's servo (module docstring)

    def __init__(self, settings: PDSettings = PDSettings()):
        self.settings = settings
        kp, kd = np.asarray(settings.kp, dtype=float), np.asarray(settings.kd, dtype=float)
        joints = max(kp.size, kd.size)
        kp, kd = np.broadcast_to(kp, (joints,)), np.broadcast_to(kd, (joints,))
        self._compile(Realization.of(D=np.stack([1.0 + kp, -kp, -kd])))

    def describe(self) -> dict:
        return {
            "kp": np.asarray(self.settings.kp).tolist(),
            "kd": np.asarray(self.settings.kd).tolist(),
            "natural_frequency_rad_s": np.asarray(self.settings.natural_frequency()).tolist(),
            "damping": np.asarray(self.settings.damping()).tolist(),
        }
