"""What a command kind is, and ``torque``: the law's torque of eq. (10) as it is.

A command kind is what the controller sends to the arm. Each kind is one class here or beside
this file, registered once in ``registry.COMMAND_KINDS``, and carries everything that differs
between kinds, so no code elsewhere switches on a kind's name:

- the controller's half: ``command(q_hat, v_hat, u_c, tau)``, built for a run by ``for_run``;
- the plant's half: ``plant_input`` (what the simulated arm takes the command with:
  ``armlaws.sim.actuators``);
- the device's half: its ``wire_code`` in the COMMAND frame (docs/hardware.md), the unit a
  device is sent (``wire_unit``), what is sent on a stop (``safe_values``), how the supervisor
  bounds a command (``bounds``) and turns it into what a device takes (``to_wire``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Settings


@dataclass(frozen=True)
class TorqueSettings(Settings):
    """No settings: the torque is the command."""


class CommandKind:
    """The controller's half of a command kind, and the kind's data (module docstring).

    ``command(q_hat, v_hat, u_c, tau) -> command``: from the state estimate (q [rad], v [rad/s]),
    the law's u_c [rad] and eq. (10)'s torque [N m], all (nv,), the command sent to the arm, in
    ``unit``.
    """

    name = "command"
    settings_class = None
    unit = "N m"  # of what ``command`` returns
    wire_unit = "N m"  # of what a device is sent (``to_wire``)
    wire_code = 0  # the COMMAND frame's kind byte
    sends_torque = True  # the command is eq. (10)'s torque itself (the log's tau column is what was sent)
    holds_on_stop = False  # a stop sends the position the arm is at (else zero: outputs off)
    servoes = False  # u_c is a set-point to the arm's own servo (the law takes its ``servo_defaults``)

    @classmethod
    def for_run(cls, motors=None, counts_per_rad=None) -> CommandKind:
        """The controller's half for a run: ``motors`` (``sim.actuators.dc_motor.DCMotors`` or None)
        and the sensor's ``counts_per_rad`` (nv,) [counts/rad] (zeros or None: no counts)."""
        return cls()

    @classmethod
    def check(cls, motors_given: bool, physics_dt: float, settings) -> None:
        """ConfigError in one line when a run cannot use this kind (``settings``: the
        experiment's ``[sensing]`` table)."""

    @classmethod
    def plant_input(cls, robot, motors, q0, settings, counts_per_rad):
        """What the simulated arm takes this kind with: ``motors`` (torque: the motors' torque
        envelope, or None for ideal torque sources)."""
        return motors

    @classmethod
    def command_limit(cls, motors):
        """|command| bound a supervisor keeps (nv,), or None: the joints' effort limits [N m]."""
        return None

    @classmethod
    def bounds(cls, lower, upper, limit) -> tuple:
        """(low, high) a command is clipped into, from the joints' position range [rad] and the
        command limit (effort [N m] or supply [V]), each (nv,)."""
        return -np.asarray(limit, float), np.asarray(limit, float)

    @classmethod
    def to_wire(cls, values, calibration) -> np.ndarray:
        """What a device is sent for the checked ``values`` (``calibration``: the encoders)."""
        return np.asarray(values, float)

    @classmethod
    def from_wire(cls, values, calibration) -> np.ndarray:
        """The plant's input for the ``values`` a device received (``to_wire``'s inverse)."""
        return np.asarray(values, float)

    @classmethod
    def safe_values(cls, last_counts) -> np.ndarray:
        """What a device is sent on a stop: zero (outputs off), or the counts it is at."""
        counts = np.asarray(last_counts, dtype=float)
        return counts.copy() if cls.holds_on_stop else np.zeros(counts.size)

    def command(self, q_hat, v_hat, u_c, tau):
        raise NotImplementedError

    def describe(self) -> dict:
        return {"command": self.name, "unit": self.unit}


class Torque(CommandKind):
    name = "torque"
    settings_class = TorqueSettings
    wire_code = 1

    def command(self, q_hat, v_hat, u_c, tau):
        return tau


def require_motors(name: str, motors_given: bool) -> None:
    """ConfigError unless the run has the joints' motors (for a kind made of their model)."""
    if not motors_given:
        raise ConfigError(f"command {name!r} needs the joints' motors: set actuators (--actuators robot)")
