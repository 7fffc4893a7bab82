"""The DC motors of ``dc_motor.py`` driven by a voltage: the forward model, its inverse, and the
plant hook that takes a voltage command.

Per joint (``DCMotors``' figures: gear N, efficiency eta, k_t, k_e, R, supply V_max, current
limit I_max), at joint speed q' (motor speed ``w = N q'``)::

    forward:  i = clip((V - k_e w) / R, -I_max, I_max),   tau = N eta k_t i
    inverse:  i = clip(tau / (N eta k_t), -I_max, I_max), V = clip(R i + k_e w, -V_max, V_max)

Inside the envelope (``|R tau / (N eta k_t) + k_e w| <= V_max`` and the current within I_max) the
two invert each other (to rounding); outside it the inverse saturates at the supply, and the
forward model gives the torque of the saturated voltage: the envelope of ``DCMotors``.
"""

from __future__ import annotations

import numpy as np

from armlaws.sim.actuators.actuator import Actuator


def torque_for_voltage(motors, voltage, v) -> np.ndarray:
    """Joint torque [N m] of terminal voltage ``voltage`` [V] at joint speed ``v`` [rad/s], (nv,)."""
    current = (np.clip(voltage, -motors.V, motors.V) - motors.ke * motors.N * v) / motors.R
    return motors._gain * np.clip(current, -motors.I_max, motors.I_max)


def voltage_for_torque(motors, tau, v) -> np.ndarray:
    """Terminal voltage [V] that gives joint torque ``tau`` [N m] at joint speed ``v`` [rad/s],
    saturated at the supply; shape (nv,)."""
    current = np.clip(tau / motors._gain, -motors.I_max, motors.I_max)
    return np.clip(motors.R * current + motors.ke * motors.N * v, -motors.V, motors.V)


class VoltageDrive(Actuator):
    """The joints' motors taking a voltage command [V] instead of a torque (a PWM H-bridge with no
    current loop): ``torque(t, q, v, voltage)`` is the forward model at the true speed.

    Parameters
    ----------
    motors : armlaws.sim.actuators.dc_motor.DCMotors
        Their figures, their armature, and the summary of what they did.
    """

    name = "voltage-drive"

    def __init__(self, motors):
        self.motors = motors

    def reset(self, rng) -> None:
        self.motors.reset(rng)

    def armature(self) -> np.ndarray:
        return self.motors.armature()

    def torque(self, t, q, v, voltage):
        m = self.motors
        out = torque_for_voltage(m, voltage, v)
        m.peak_voltage = np.maximum(m.peak_voltage, np.abs(voltage))
        m.peak_delivered = np.maximum(m.peak_delivered, np.abs(out))
        return out

    def summary(self) -> dict:
        return {**self.motors.summary(), "command": "voltage"}

    def first_event_line(self):
        return None
