"""``position``: u_c sent as a position set-point to the arm's own servo, in whole counts.

After eq. (10) a joint at rest settles where ``q = u_c`` (``q'' + q' + q = u_c``), so the outer
law's u_c is the position it asks for: the set-point is u_c rounded to the servo's counts,
``round(c u_c) / c``, sent once per control period (the outer law's rate: the ED-MK4's serial
link polls five joints in about 55 ms at 9600 bit/s). The inner servo
(``armlaws.sim.actuators.position_servo``) tracks it at its own period.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.core.fields import Number, Settings, setting
from armlaws.ctrl.commands.command import Command


@dataclass(frozen=True)
class PositionSettings(Settings):
    servo_bandwidth: float = setting(20.0, unit="rad/s", check=Number(lo=0.0, lo_open=True),
                                     flag="--servo-bandwidth",
                                     help="--command position: the inner servo's bandwidth w_s (default 20: estimate)")
    servo_damping: float = setting(1.0, unit="1", check=Number(lo=0.0, lo_open=True), flag="--servo-damping",
                                   help="--command position: the inner servo's damping (default 1)")
    servo_integral: float = setting(2.0, unit="1/s", check=Number(lo=0.0), flag="--servo-integral",
                                    help="--command position: the inner servo's integral rate w_i (default 2)")
    servo_period: float = setting(0.001, unit="s", check=Number(lo=0.0, lo_open=True), flag="--servo-period",
                                  help="--command position: the inner servo's sample period, a multiple of the "
                                       "physics step (default 0.001)")


def quantize(setpoint, counts_per_rad) -> np.ndarray:
    """``setpoint`` [rad] rounded to whole counts (``counts_per_rad`` 0: unchanged), (nv,)."""
    c = np.asarray(counts_per_rad, dtype=float)
    safe = np.where(c > 0, c, 1.0)
    return np.where(c > 0, np.round(setpoint * safe) / safe, setpoint)


class Position(Command):
    """Parameters: counts_per_rad (nv,) [counts/rad] of the set-point (0: not quantized)."""

    name = "position"
    settings_class = PositionSettings
    unit = "rad"

    def __init__(self, counts_per_rad):
        self.counts_per_rad = np.asarray(counts_per_rad, dtype=float)

    def command(self, q_hat, v_hat, u_c, tau):
        return quantize(u_c, self.counts_per_rad)
