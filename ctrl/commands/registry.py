"""The command interfaces by name: one table (``COMMANDS``) for settings, options and errors.

Each entry's object is a ``Command`` subclass with a ``settings_class`` (its fields become fields
of the experiment's ``[sensing]`` table); ``plant`` names what the plant takes the command with.
"""

from __future__ import annotations

from armlaws.core.registry import Registry

COMMANDS = Registry("command interface")
COMMANDS.add("torque", "armlaws.ctrl.commands.command:Torque", plant="torque",
             help="the joint torque of eq. (10) (today)")
COMMANDS.add("voltage", "armlaws.ctrl.commands.voltage:Voltage", plant="voltage-drive",
             help="motor voltage from the inverse DC motor model (needs actuators)")
COMMANDS.add("position", "armlaws.ctrl.commands.position:Position", plant="position-servo",
             help="u_c as a position set-point in counts to the arm's own PID servo")


def classes() -> list:
    return [COMMANDS.load(name) for name in COMMANDS.names()]
