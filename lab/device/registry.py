"""The device kinds by name: one table (``DEVICES``) for ``--device``, its help and its errors.

Each entry's object is a ``armlaws.hw.device.DeviceKind``: how to open a device of that kind
for a run, and whether ``--device`` names a port (``NAME:PORT``). Adding a device kind is one file
(its driver and its ``DeviceKind``) and one line here (docs/extending.md).
"""

from __future__ import annotations

from dataclasses import dataclass

from armlaws.core.errors import ConfigError
from armlaws.core.registry import Registry

DEVICES = Registry("device")
DEVICES.add("twin", "armlaws.lab.device.twin_of:TWIN", help="a twin of the experiment's arm started for the run")
DEVICES.add("serial", "armlaws.hw.serial_device:SERIAL",
            help="a bridge speaking the wire protocol on a serial port (PORT)")
DEVICES.add("mk4", "armlaws.hw.mk4:MK4", help="an ED-MK4 controller on a serial port (PORT)")


@dataclass(frozen=True)
class DeviceRequest:
    """What a run asks of a device: its joints, its port (None for a device started for the run),
    the command kinds a bridge's firmware takes (None: its default), and what an emulator of the
    experiment needs (the experiment, the twin's settings, the calibration, the output folder)."""

    joint_names: tuple
    port: str | None = None
    bridge_kinds: tuple | None = None
    experiment: object = None
    twin: object = None
    calibration: object = None
    out: object = None


def usage() -> str:
    """``--device``'s metavar: every kind, with ``:PORT`` where it takes one."""
    return "|".join(f"{n}:PORT" if DEVICES.load(n).takes_port else n for n in DEVICES.names())


def parse(text: str) -> tuple:
    """``--device``: (name, PORT or None); ConfigError naming the forms expected."""
    name, sep, port = str(text).partition(":")
    if name in DEVICES:
        kind = DEVICES.load(name)
        if kind.takes_port and sep and port.strip():
            return name, port
        if not kind.takes_port and not sep:
            return name, None
    raise ConfigError(f"--device {text!r}: expected one of {', '.join(usage().split('|'))}")


def device_kind(name: str):
    """The ``DeviceKind`` registered as ``name``."""
    return DEVICES.load(DEVICES.entry(name).name)
