"""The ED-MK4 controller of the ED7220C: its ASCII command set over a 9600 bit/s serial line.

Commands (each ended by ``\\r``), as the open-source ED7220C simulator uses them
(mateusns12/ED7220C_SIMULATOR, ``emitter.lua``): ``pd,<motor>,<counts>`` sets a motor's absolute
target, ``pr,<motor>,<counts>`` a relative one, ``mc`` starts a coordinated move of every motor
to its target, ``pa,<motor>`` answers the motor's position in counts, ``ss`` answers the system
status (a decimal number; bit 7, 128, while a motor moves), ``hh`` homes every motor. Motors
B-F: B the wrist roll, C the wrist pitch, D the elbow, E the shoulder, F the base (waist).

The MK4 closes each motor's position loop itself: it takes position set-points only, so this
device declares the ``position`` kind alone and refuses a torque or voltage law in one line.
One period reads every joint (``pa`` and its answer) and sets every target (``pd``), then
``mc``: about 100 ms for four joints at 9600 bit/s (``min_period``), the rate it sustains.
"""

from __future__ import annotations

import time

import numpy as np
import serial

from armlaws.core.errors import ConfigError
from armlaws.hw.device import NOTHING_STARTED, Command, Device, DeviceError, DeviceKind, Sample
from armlaws.hw.realtime import wire_time
from armlaws.hw.serial_device import close_port

BAUD = 9600
MOTORS = {"waist": "F", "shoulder": "E", "elbow": "D", "wrist_pitch": "C", "wrist_roll": "B"}
READ_REPLY = 7  # [bytes] the longest answer to pa: "-12345\r"
SET_COMMAND = 12  # [bytes] the longest pd: "pd,F,-12345\r"
REPLY_TIMEOUT = 0.2  # [s] for one answer (a few characters at 9600 bit/s take about 10 ms)


def motors_of(joint_names) -> list:
    """The MK4 motor letter of each joint; ConfigError for a joint the MK4 has no motor for."""
    missing = [j for j in joint_names if j not in MOTORS]
    if missing:
        raise ConfigError(f"the ED-MK4 drives the ED7220C's joints ({', '.join(MOTORS)}), not {', '.join(missing)}")
    return [MOTORS[j] for j in joint_names]


def period_needed(nv: int, baud: float = BAUD) -> float:
    """[s] the line time of one period: ``pa`` and its answer, ``pd``, per joint, then ``mc``."""
    return wire_time(nv * (len("pa,F\r") + READ_REPLY + SET_COMMAND) + len("mc\r"), baud)


class MK4Device(Device):
    """An ED-MK4 on ``port`` (module docstring).

    Parameters
    ----------
    port : str
    nv : int
        Joints; their motors are ``motors`` (default: the ED7220C's four, F, E, D, C, or five with B).
    motors : list of str, optional
    """

    kinds = ("position",)

    def __init__(self, port: str, nv: int, motors=None, baud: int = BAUD):
        self.port, self.nv, self.baud = str(port), int(nv), int(baud)
        self.name = f"mk4:{port}"
        self.motors = list(motors or ["F", "E", "D", "C", "B"][:nv])
        self.min_period = period_needed(nv, baud)
        self._serial = None
        self._buffer = b""
        self.lines = 0

    def refusal(self, kind: str) -> str:
        return ("the ED-MK4 closes its motors' position loops itself and takes position set-points only, "
                "pd,<motor>,<counts>; a torque or voltage law needs a bridge on serial:PORT or the twin")

    def connect(self) -> None:
        try:
            self._serial = serial.Serial(self.port, self.baud, timeout=REPLY_TIMEOUT, write_timeout=1.0)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise DeviceError(f"{self.name}: cannot open the port: {str(exc).splitlines()[0]}") from None
        self._serial.reset_input_buffer()
        self._ask("ss")

    def _send(self, text: str) -> None:
        try:
            self._serial.write((text + "\r").encode("ascii"))
        except (serial.SerialException, OSError) as exc:
            raise DeviceError(f"{self.name}: the port failed on write: {str(exc).splitlines()[0]}") from None
        self.lines += 1

    def _ask(self, text: str) -> int:
        self._send(text)
        try:
            reply = self._serial.read_until(b"\r")
        except (serial.SerialException, OSError) as exc:
            raise DeviceError(f"{self.name}: the port failed on read: {str(exc).splitlines()[0]}") from None
        if not reply.endswith(b"\r"):
            raise DeviceError(f"{self.name}: no answer to {text!r} within {REPLY_TIMEOUT:g} s")
        try:
            return int(reply[:-1].decode("ascii").strip())
        except (UnicodeDecodeError, ValueError):
            raise DeviceError(f"{self.name}: answer {reply!r} to {text!r} is not a number") from None

    def read(self) -> Sample:
        counts = np.array([self._ask(f"pa,{m}") for m in self.motors], dtype=np.int64)
        return Sample(time.monotonic(), None, counts, 0)

    def status(self) -> int:
        """The MK4's ``ss`` status number (bit 7: a motor is moving)."""
        return self._ask("ss")

    def write(self, command: Command) -> None:
        if command.kind not in self.kinds:
            raise DeviceError(f"{self.name}: {self.refusal(command.kind)}")
        for m, c in zip(self.motors, command.values, strict=True):
            self._send(f"pd,{m},{int(c)}")
        self._send("mc")

    def enable(self, period: float) -> None:
        pass  # the MK4's servos are always on

    def disable(self) -> None:
        pass  # the last set-point holds: the MK4 keeps its motors at their targets

    def close(self) -> None:
        if self._serial is not None:
            close_port(self._serial)
            self._serial = None

    def counters(self) -> dict:
        return {"lines_sent": self.lines}


def _open(request):
    names = request.joint_names
    return MK4Device(request.port, len(names), motors_of(names)), lambda: NOTHING_STARTED, {}


MK4 = DeviceKind("mk4", open=_open, probe=lambda request: _open(request)[0])
