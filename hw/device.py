"""What a device is to the runtime: a small lifecycle, time-stamped samples, typed commands.

As ros2_control's ``SystemInterface`` (configure, activate, read, write, deactivate), a device
is driven through ``connect`` -> ``enable`` -> (``read`` -> ``write``)* -> ``disable`` ->
``close``. Each device declares the command kinds it takes (``kinds``) and the shortest control
period it sustains (``min_period``); the runtime refuses, in one line, a law it cannot serve
(``check_serves``). The twin (``armlaws.emu.twin``), a microcontroller bridge
(``armlaws.hw.serial_device``) and the ED-MK4 (``armlaws.hw.mk4``) all
implement it, so the runtime and its tests do not know which one they drive.

The command kinds (torque [N m], voltage [V], position set-points [counts]) are the registry
``armlaws.ctrl.commands.registry.COMMAND_KINDS``: each carries its unit, wire code and safe action.

The lifecycle is tracked as ros2_control's is (``state``): ``unconfigured`` until ``connect``,
``inactive`` (connected, outputs off), ``active`` (enabled), ``finalized`` after ``close``, and
``error`` when a lifecycle call raised ``DeviceError``.
"""

from __future__ import annotations

import functools
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from armlaws.core import exits
from armlaws.core.errors import ArmlawsError, ConfigError
from armlaws.ctrl.commands.registry import kind as command_kind

# lifecycle states (ros2_control's), and the state each lifecycle call leaves a device in
UNCONFIGURED, INACTIVE, ACTIVE, FINALIZED, ERROR = "unconfigured", "inactive", "active", "finalized", "error"
_TRANSITIONS = {"connect": INACTIVE, "enable": ACTIVE, "disable": INACTIVE, "close": FINALIZED}


class DeviceError(ArmlawsError, RuntimeError):
    """The device failed: its port closed, it stopped answering, it reported a fault.

    The runtime stops safely on it and exits with ``exit_status``.
    """

    exit_status = exits.DEVICE


@dataclass(frozen=True)
class Sample:
    """One reading of a device.

    Attributes
    ----------
    host_time : float
        [s] ``time.monotonic()`` when the reading arrived.
    device_time : float
        [s] the device's own clock when it sampled (None: the device has none).
    counts : numpy.ndarray
        Encoder counts per joint, shape (nv,), integers.
    status : int
        Status flags (``armlaws.hw.protocol`` bits).
    fresh : bool
        False when no new reading arrived this period (a dropped or corrupted frame): ``counts``
        are then the last good ones.
    opening : float or None
        [m] the gripper's measured opening (protocol version 3); None: the device has no gripper.
    """

    host_time: float
    device_time: float | None
    counts: np.ndarray
    status: int = 0
    fresh: bool = True
    opening: float | None = None


@dataclass(frozen=True)
class Command:
    """One command: ``values`` of the command kind named ``kind`` (``COMMAND_KINDS``) per joint,
    shape (nv,), in that kind's ``wire_unit``."""

    kind: str
    values: np.ndarray


class Device(ABC):
    """A joint-level device (module docstring)."""

    name = "device"
    kinds: tuple = ()  # command kinds it takes
    min_period: float = 0.0  # [s] the shortest control period it sustains
    state = UNCONFIGURED  # the lifecycle state (module docstring)

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        for name, after in _TRANSITIONS.items():
            if name in cls.__dict__:
                setattr(cls, name, _tracked(cls.__dict__[name], after))

    @abstractmethod
    def connect(self) -> None:
        """Open the link (the port); DeviceError if it cannot."""

    @abstractmethod
    def read(self) -> Sample:
        """The latest reading (blocking for at most about half a period)."""

    @abstractmethod
    def write(self, command: Command) -> None:
        """Send one command (not blocking for its effect)."""

    @abstractmethod
    def enable(self, period: float) -> None:
        """Arm the outputs for a run at control period ``period`` [s]."""

    @abstractmethod
    def disable(self) -> None:
        """Outputs off (or hold, per device): what a stop does after its last command."""

    @abstractmethod
    def close(self) -> None:
        """Release the link; safe to call twice."""

    def counters(self) -> dict:
        """Link statistics for the log (frames sent, rejected, timed out, ...)."""
        return {}

    def has_gripper(self) -> bool:
        """Whether the device, once enabled, drives a gripper (``armlaws.hw.protocol``'s GRIP)."""
        return False

    def write_grip(self, opening_um: int) -> None:
        """Send the gripper's opening set-point [um] (checked by the supervisor: ``Supervisor.grip``)."""
        raise DeviceError(f"{self.name} has no gripper channel")

    def check_serves(self, kind: str, period: float) -> None:
        """ConfigError in one line unless this device takes commands of ``kind`` at ``period`` [s]."""
        if kind not in self.kinds:
            raise ConfigError(f"{self.name} takes {' or '.join(self.kinds)} commands, not {kind} "
                              f"({self.refusal(kind)})")
        if period < self.min_period:
            raise ConfigError(f"{self.name}: control_period={period:g} s is shorter than the {self.min_period:.3g} s "
                              "it sustains")

    def refusal(self, kind: str) -> str:
        """Why ``kind`` is refused (a device may say more)."""
        return "run it on a device that takes them"

    def safe_command(self, kind: str, last_counts) -> Command:
        """What is sent on a stop: zero torque or voltage, or the position it is at (the kind's
        ``safe_values``)."""
        return Command(kind, command_kind(kind).safe_values(last_counts))


@dataclass(frozen=True)
class Ending:
    """How what a device's opening started ended: its exit status (``armlaws.core.exits``; None
    when it started nothing) and, when it could not write its own log, the one line saying so
    (the caller prints it, once, with its own)."""

    status: int | None = None
    problem: str | None = None


NOTHING_STARTED = Ending()


@dataclass(frozen=True)
class DeviceKind:
    """One kind of device, as its registry entry holds it (``armlaws.lab.device.registry.DEVICES``).

    ``open(request) -> (device, stop, record)``: the device for ``request`` (its ``port``,
    ``joint_names``, ``bridge_kinds`` and what an emulator needs), unconnected; ``stop()`` ends
    what opening it started (a child process) and returns its ``Ending`` (the exit status: None
    when it started none, 2 when an emulator could not write its log, and that one line), and
    ``record`` is what the run's ``metrics.json`` says of it. ``probe(request)`` is the same
    device before anything is started, for the checks made before a run (its command kinds, its
    shortest period).
    """

    name: str
    open: object
    probe: object
    takes_port: bool = True  # ``--device NAME:PORT``; else ``--device NAME``
    declares_kinds: bool = False  # the command kinds it takes are the user's (``--bridge-commands``)
    homes: bool = False  # it may be a bridge that homes its joints (protocol version 2: ``--home``)
    emulated: bool = False  # an emulation of the experiment's arm (a twin): the plant options describe it


def _tracked(method, after: str):
    """``method`` that leaves its device in state ``after``, or ``error`` when it raises DeviceError."""

    @functools.wraps(method)
    def call(self, *args, **kwargs):
        try:
            out = method(self, *args, **kwargs)
        except DeviceError:
            if self.state != FINALIZED:
                self.state = ERROR
            raise
        self.state = after
        return out

    return call
