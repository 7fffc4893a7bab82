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
import pinocchio as pin

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Number, Settings, setting
from armlaws.ctrl.commands.command import CommandKind
from armlaws.sim.actuators.position_servo import PositionServo
from armlaws.sim.sensing.encoder_model import quantize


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


class Position(CommandKind):
    """Parameters: counts_per_rad (nv,) [counts/rad] of the set-point (0: not quantized).

    On a device the set-point leaves in counts (``to_wire``: the calibration), is clipped into the
    joints' range first (``bounds``), and a stop holds the position the arm is at.
    """

    name = "position"
    settings_class = PositionSettings
    unit = "rad"
    wire_unit = "counts"
    wire_code = 3
    sends_torque = False
    holds_on_stop = True
    servoes = True

    def __init__(self, counts_per_rad):
        self.counts_per_rad = np.asarray(counts_per_rad, dtype=float)

    @classmethod
    def for_run(cls, motors=None, counts_per_rad=None) -> Position:
        return cls(np.zeros(0) if counts_per_rad is None else counts_per_rad)

    @classmethod
    def check(cls, motors_given: bool, physics_dt: float, settings) -> None:
        ratio = settings.servo_period / physics_dt
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            raise ConfigError(f"servo_period={settings.servo_period!r} s must be a whole number of physics steps "
                              f"(physics_dt={physics_dt!r} s)")

    @classmethod
    def plant_input(cls, robot, motors, q0, settings, counts_per_rad):
        """The arm's own PID servo, tuned on M's diagonal at ``q0`` (the motors' reflected inertia
        included when there are motors)."""
        model = pin.Model(robot.model)
        if motors is not None:
            model.armature = motors.armature()
        inertia = np.diag(pin.crba(model, model.createData(), np.asarray(q0, float))).copy()
        return PositionServo(inertia, settings.servo_bandwidth, settings.servo_damping, settings.servo_integral,
                             settings.servo_period, counts_per_rad, motors)

    @classmethod
    def bounds(cls, lower, upper, limit) -> tuple:
        return np.asarray(lower, float), np.asarray(upper, float)

    @classmethod
    def to_wire(cls, values, calibration) -> np.ndarray:
        return calibration.to_counts(values)

    @classmethod
    def from_wire(cls, values, calibration) -> np.ndarray:
        return calibration.to_q(values)

    def command(self, q_hat, v_hat, u_c, tau):
        if self.counts_per_rad.size == 0:
            return np.array(u_c, dtype=float)
        return quantize(u_c, self.counts_per_rad)
