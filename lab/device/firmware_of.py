"""The firmware twin of an experiment (``armlaws.emu.firmware.FirmwareTwin``): the twin's arm,
plant and encoders, built as ``twin_for`` builds them, with the bridge firmware's ELF on an
emulated ATmega2560 in place of the twin's protocol code."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from armlaws.core.errors import ConfigError
from armlaws.emu.firmware import PHYSICS_DT, SHIM, FirmwareTwin
from armlaws.emu.twin import TwinSettings
from armlaws.lab.device.twin_of import twin_for


def firmware_twin_for(exp, elf, settings: TwinSettings | None = None, calibration=None, log=None,
                      switches=None) -> FirmwareTwin:
    """The firmware twin of ``exp`` running ``elf`` (the shim ``libfwsim.so`` beside it, as ``make
    -C firmware`` leaves them). The plant takes motor voltages whatever ``exp`` says (the arm's
    motors, ``--actuators robot``, unless ``exp`` names others): the firmware drives them; its
    physics step is ``PHYSICS_DT``."""
    elf = Path(elf)
    if not elf.is_file():
        raise ConfigError(f"--firmware {str(elf)!r}: no such file (make -C firmware builds firmware/build/bridge.elf)")
    shim = elf.with_name(SHIM)
    if not shim.is_file():
        raise ConfigError(f"--firmware {str(elf)!r}: no {SHIM} beside it (make -C firmware sim builds it; it needs "
                          f"Debian's libsimavr-dev)")
    settings = dataclasses.replace(settings or TwinSettings(), physics_dt=PHYSICS_DT)
    exp = dataclasses.replace(exp, actuators=exp.actuators or "robot",
                              sensing=dataclasses.replace(exp.sensing, interface="voltage"))
    twin = twin_for(exp, settings, calibration)  # one construction of the arm: the twin's
    try:
        return FirmwareTwin(twin.plant, twin.q, twin.calibration, settings, elf, shim, log, switches)
    finally:
        twin.close()
