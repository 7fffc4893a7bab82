"""What a command interface is, and ``torque``: the law's torque of eq. (10) as it is (today)."""

from __future__ import annotations

from dataclasses import dataclass

from armlaws.core.fields import Settings


@dataclass(frozen=True)
class TorqueSettings(Settings):
    """No settings: the torque is the command."""


class Command:
    """The controller's half of a command interface.

    ``command(q_hat, v_hat, u_c, tau) -> command``: from the state estimate (q [rad], v [rad/s]),
    the law's u_c [rad] and eq. (10)'s torque [N m], all (nv,), the command sent to the arm.
    """

    name = "command"
    settings_class = None
    unit = "N m"

    def command(self, q_hat, v_hat, u_c, tau):
        raise NotImplementedError


class Torque(Command):
    name = "torque"
    settings_class = TorqueSettings

    def command(self, q_hat, v_hat, u_c, tau):
        return tau
