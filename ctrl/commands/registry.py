"""The command kinds by name: one table (``COMMAND_KINDS``) for settings, options, devices and errors.

Each entry's object is a ``CommandKind`` subclass (``command``): its settings fields become fields
of the experiment's ``[sensing]`` table, and it carries its unit, its wire code, its safe action on
a stop, its plant input and its controller-side factory. Adding a kind is one file and one line
here (docs/extending.md).
"""

from __future__ import annotations

from armlaws.core.registry import Registry

COMMAND_KINDS = Registry("command kind")
COMMAND_KINDS.add("torque", "armlaws.ctrl.commands.command:Torque",
                  help="the joint torque of eq. (10)")
COMMAND_KINDS.add("voltage", "armlaws.ctrl.commands.voltage:Voltage",
                  help="motor voltage from the inverse DC motor model (needs actuators)")
COMMAND_KINDS.add("position", "armlaws.ctrl.commands.position:Position",
                  help="u_c as a position set-point in counts to the arm's own PID servo")


def classes() -> list:
    return [COMMAND_KINDS.load(name) for name in COMMAND_KINDS.names()]


def kind(name: str):
    """The ``CommandKind`` class registered as ``name``; ConfigError naming the kinds otherwise."""
    return COMMAND_KINDS.load(COMMAND_KINDS.entry(name).name)


def by_wire_code(code: int):
    """The kind whose COMMAND-frame code is ``code``, or None."""
    return next((cls for cls in classes() if cls.wire_code == code), None)
