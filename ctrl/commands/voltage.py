"""``voltage``: the law's torque turned into a motor voltage by the inverse DC motor model.

``V = clip(R tau / (N eta k_t) + k_e N v_hat, -V_max, V_max)`` per joint
(``armlaws.sim.actuators.voltage_drive.voltage_for_torque``): the back-EMF from the estimated
velocity, saturated at the supply. The motors' reflected inertia is compensated when eq. (10)'s
model includes it (the experiment's ``armature_in_controller``, default yes). On the plant side
the motors take that voltage (``VoltageDrive``): the duty cycle of a PWM H-bridge is V / V_max.
"""

from __future__ import annotations

from dataclasses import dataclass

from armlaws.core.fields import Settings
from armlaws.ctrl.commands.command import CommandKind, require_motors
from armlaws.sim.actuators.voltage_drive import VoltageDrive, voltage_for_torque


@dataclass(frozen=True)
class VoltageSettings(Settings):
    """No settings of its own: the motors' figures are the experiment's actuators."""


class Voltage(CommandKind):
    """Parameters: motors, the ``DCMotors`` of the experiment (their figures, as the controller
    knows them)."""

    name = "voltage"
    settings_class = VoltageSettings
    unit = wire_unit = "V"
    wire_code = 2
    sends_torque = False

    def __init__(self, motors):
        self.motors = motors

    @classmethod
    def for_run(cls, motors=None, counts_per_rad=None) -> Voltage:
        require_motors(cls.name, motors is not None)
        return cls(motors)

    @classmethod
    def check(cls, motors_given: bool, physics_dt: float, settings) -> None:
        require_motors(cls.name, motors_given)

    @classmethod
    def command_limit(cls, motors):
        return motors.V  # [V] the motors' supply

    @classmethod
    def plant_input(cls, robot, motors, q0, settings, counts_per_rad):
        return VoltageDrive(motors)

    def command(self, q_hat, v_hat, u_c, tau):
        return voltage_for_torque(self.motors, tau, v_hat)
