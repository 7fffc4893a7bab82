"""The voltage action: the joints' DC motors driven by a voltage, on (nv, N) columns.

``VoltageInput`` is the plant's torque hook when the action is a voltage: at every physics step
the motors' forward model ``torque_for_voltage`` (``armlaws.sim.actuators.voltage_drive``: the
current from the voltage less the back-EMF at the true speed, limited, times N eta k_t) turns the
held voltage [V] into joint torque [N m]. It is that function on the parameters of the robot
parameter file's motors (``[actuators]``, ``DCMotors``), stacked per column by ``DCMotors.stack``,
with nothing recorded: its torque depends on the voltage and the speed alone, so a column
restarts without resetting it. The motors' reflected inertia N^2 J_m is in the plant's model.
"""

from __future__ import annotations

from armlaws.sim.actuators.actuator import Actuator
from armlaws.sim.actuators.dc_motor import DCMotors
from armlaws.sim.actuators.voltage_drive import torque_for_voltage


class VoltageInput(Actuator):
    """The motors ``motors`` (``DCMotors``) taking a voltage [V] (module docstring)."""

    name = "voltage-input"
    columns = True

    def __init__(self, motors: DCMotors):
        self.motors = motors

    @classmethod
    def stack(cls, hooks, nv, samples, duration):
        return cls(DCMotors.stack([h.motors for h in hooks], nv, samples, duration))

    def reset(self, rng) -> None:
        pass  # records nothing

    def armature(self):
        return self.motors.armature()

    def torque(self, t, q, v, voltage):
        return torque_for_voltage(self.motors, voltage, v)

    def scatter(self, columns) -> None:
        pass
