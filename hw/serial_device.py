"""A device behind a serial port speaking ``armlaws.hw.protocol``: a microcontroller
bridge to the motor drives, or the twin (``armlaws.emu.twin``) on a pseudo-terminal.

Per period the runtime calls ``read`` (a REQUEST, then waiting for its STATE) and ``write`` (a
COMMAND). A reply that does not come within half of ``timeout`` (0.75 of the period), or comes
with a bad CRC, is asked for once more; if neither answer comes, the period takes the newest
answer to an earlier REQUEST that came after its own period gave up on it (a late reply, counted in
``late_replies``: its stamp says when the device sampled it), else it goes on with the last good
counts (``Sample.fresh`` False), counted in ``timeouts``; a port that closes or fails raises
``DeviceError`` at once.

A late reply is a reading all the same. On a pseudo-terminal in a virtual machine a reply now and
then comes after several milliseconds: a 1-byte round trip on the 2-core machine takes 0.1-0.2 ms
typically, at most 3.5-4.6 ms in 2,000 on the idle machine and 6-8 ms beside three busy
processes, where a 5 ms period waits 3.75 ms. Taking the late reply in the next period turns one
such stall into one period without a reading (two in a row stop a run).
"""

from __future__ import annotations

import select
import time

import numpy as np
import serial

from armlaws.ctrl.commands.registry import kind as command_kind
from armlaws.hw import protocol
from armlaws.hw.device import NOTHING_STARTED, Command, Device, DeviceError, DeviceKind, Sample
from armlaws.hw.realtime import sleep_until


def close_port(port) -> None:
    """Close a pyserial port, whether or not its other end is still there (a pulled cable, a dead
    twin: closing then fails, and the port is closed all the same)."""
    try:
        port.close()
    except (serial.SerialException, OSError):
        pass


class WireGripper:
    """The gripper's channel of a device speaking the wire protocol: GRIP frames, once its ENABLE
    reply said protocol version ``protocol.GRIPPER_VERSION`` or later (its ``version``); sent by
    its ``_send``. Mixed in before ``Device``, whose ``write_grip`` refuses a device without one."""

    def has_gripper(self) -> bool:
        return self.version >= protocol.GRIPPER_VERSION

    def write_grip(self, opening_um: int) -> None:
        if not self.has_gripper():
            super().write_grip(opening_um)
        self._send(protocol.GRIP, protocol.grip_payload(opening_um))


class SerialDevice(WireGripper, Device):
    """A bridge on ``port`` (module docstring).

    Parameters
    ----------
    port : str
        The serial port (``/dev/ttyUSB0``, a pty's ``/dev/pts/N``).
    nv : int
        Joints the device drives.
    baud : int
        [bit/s] line speed.
    kinds : tuple of str
        Command kinds the bridge's firmware takes (default: torque).
    name : str
        How it is named in messages.
    """

    def __init__(self, port: str, nv: int, baud: int = 1_000_000, kinds=("torque",), name: str | None = None):
        self.port, self.nv, self.baud = str(port), int(nv), int(baud)
        self.kinds = tuple(kinds)
        self.name = name or f"serial:{port}"
        # a REQUEST (7 bytes) and its STATE out and back, a COMMAND out, at the line's speed
        self.min_period = 10.0 * (protocol.OVERHEAD + protocol.OVERHEAD + 7 + 4 * nv
                                  + protocol.OVERHEAD + 2 + 4 * nv) / self.baud
        self.timeout = 0.002  # [s] for a reply; set by enable() from the period
        self._serial = None
        self._reader = protocol.FrameReader()
        self._seq = 0
        self._last = None
        self.sent = self.received = self.timeouts = self.retries = self.late_replies = 0
        self.version = 1  # the protocol version the device answered ENABLE in
        self.period = 0.005  # [s] set by enable()
        self.switches = self.homed = 0  # version 2: the last STATE's limit switches and homed joints

    def refusal(self, kind: str) -> str:
        return ("a twin takes the kind of command it was started for (--command, with --actuators robot for "
                "voltage); a bridge, those its firmware implements")

    # -- lifecycle -----------------------------------------------------------------------

    def connect(self) -> None:
        try:
            self._serial = serial.Serial(self.port, self.baud, timeout=0, write_timeout=1.0)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise DeviceError(f"{self.name}: cannot open the port: {_reason(exc)}") from None
        self._serial.reset_input_buffer()
        self._last = self._transact(protocol.REQUEST, b"", timeout=1.0)
        if self._last is None:
            raise DeviceError(f"{self.name}: no STATE frame within 1 s of a REQUEST (is a device there, "
                              f"at {self.baud} bit/s?)")
        if len(self._last.counts) != self.nv:
            raise DeviceError(f"{self.name}: the device reports {len(self._last.counts)} joints; expected {self.nv}")

    def enable(self, period: float) -> None:
        """ENABLE with this host's protocol version; the device answers in the version both speak
        (``version``: 1 from the twin or a version-1 bridge, 2 from the bridge firmware, 3 from a
        device with a gripper: the twin of a scene with jaws)."""
        self.timeout = 0.75 * period  # the rest of the period: compute (~0.1 ms) and write
        self.period = period
        sample = self._transact(protocol.ENABLE, protocol.enable_payload(period, protocol.PROTOCOL_VERSION),
                                timeout=max(0.1, 10 * period))
        if sample is None or not sample.status & protocol.ENABLED:
            raise DeviceError(f"{self.name}: the device did not confirm ENABLE")
        self._last = sample

    def home(self, mask: int, timeout: float = 60.0) -> Sample:
        """Home the joints of ``mask`` (bit j: joint j) on an enabled version-2 device: HOME, then a
        REQUEST every period (they feed its watchdog) until its HOMING bit clears; the last sample.
        DeviceError if the device speaks version 1, reports a fault or the watchdog, stops answering for
        1 s (a lost answer alone is counted in ``timeouts`` and polled again), or takes longer than
        ``timeout`` [s]."""
        if self.version < 2:
            raise DeviceError(f"{self.name}: the device speaks protocol version {self.version}: it has no homing "
                              f"(HOME needs version 2, the bridge firmware's)")
        sample = self._transact(protocol.HOME, protocol.home_payload(mask), timeout=max(0.1, 10 * self.period))
        if sample is None:
            raise DeviceError(f"{self.name}: the device did not answer HOME")
        self._last = sample
        due = time.monotonic()
        end = due + timeout
        while sample.status & protocol.HOMING:
            if time.monotonic() > end:
                raise DeviceError(f"{self.name}: homing took more than {timeout:g} s")
            # one REQUEST a period on the clock, not a period after the last answer: a sleep after
            # each exchange made the polls (period + exchange) apart, and a late wake of this
            # process then left the device's watchdog (3 periods) silent
            due = max(due + self.period, time.monotonic() - self.period)
            sleep_until(due)
            answer = self._transact(protocol.REQUEST, b"", self.timeout, retry=True)
            if answer is None:
                # no answer this period (a late or lost reply): the device is still homing as far as
                # this host knows, so poll again (the last sample, not a fresh one, says nothing of
                # whether its HOMING bit has cleared since)
                self.timeouts += 1
                if time.monotonic() - sample.host_time > 1.0:
                    raise DeviceError(f"{self.name}: the device stopped answering while homing (no STATE for 1 s)")
                continue
            sample = self._last = answer
        if sample.status & (protocol.FAULT | protocol.WATCHDOG) or not sample.status & protocol.ENABLED:
            raise DeviceError(f"{self.name}: homing failed: status {protocol.status_text(sample.status)}")
        if self.homed & mask != mask:
            raise DeviceError(f"{self.name}: homing ended with joints {mask & ~self.homed:#x} not homed")
        return sample

    def disable(self) -> None:
        if self._serial is None:
            return
        try:
            self._transact(protocol.DISABLE, b"", timeout=0.05)
        except DeviceError:
            pass  # the link is gone: the device's watchdog turns its outputs off

    def close(self) -> None:
        if self._serial is not None:
            close_port(self._serial)
            self._serial = None

    # -- per period ------------------------------------------------------------------------

    def read(self) -> Sample:
        sample = self._transact(protocol.REQUEST, b"", self.timeout, retry=True)
        if sample is None:
            self.timeouts += 1
            last = self._last
            return Sample(time.monotonic(), last.device_time, last.counts, last.status, fresh=False)
        self._last = sample
        return sample

    def write(self, command: Command) -> None:
        code = command_kind(command.kind).wire_code
        self._send(protocol.COMMAND, protocol.command_payload(code, command.values))

    def counters(self) -> dict:
        return {"frames_sent": self.sent, "states_received": self.received, "retries": self.retries,
                "timeouts": self.timeouts, "late_replies": self.late_replies, "frames_rejected": self._reader.rejected}

    # -- the link --------------------------------------------------------------------------

    def _send(self, kind: int, payload: bytes) -> int:
        self._seq = (self._seq + 1) & 0xFFFF
        try:
            self._serial.write(protocol.encode(kind, self._seq, payload))
        except (serial.SerialException, OSError) as exc:
            raise DeviceError(f"{self.name}: the port failed on write: {_reason(exc)}") from None
        self.sent += 1
        return self._seq

    def _transact(self, kind: int, payload: bytes, timeout: float, retry: bool = False):
        """Send a frame and wait up to ``timeout`` [s] for the STATE that answers it; if none came, a
        late answer to an earlier REQUEST (``_late``), or None.

        ``retry``: if no answer came within half the time, or it came corrupted, send the frame once
        more and take the answer to either (a lost or corrupted frame then costs no period).
        """
        seqs = [self._send(kind, payload)]
        port = self._serial
        fd = port.fileno()
        start = time.monotonic()
        deadline = start + timeout
        retry_at = start + 0.5 * timeout if retry else float("inf")
        rejected = self._reader.rejected
        late = None  # the newest STATE answering an earlier REQUEST (module docstring)
        while True:
            now = time.monotonic()
            if now >= deadline:
                return self._late(late)
            if len(seqs) == 1 and now >= retry_at:
                seqs.append(self._send(kind, payload))
                self.retries += 1
            wake = min(retry_at, deadline) if len(seqs) == 1 else deadline
            try:
                ready = select.select([fd], [], [], max(wake - now, 0.0))[0]
                data = port.read(port.in_waiting or 1) if ready else b""
            except (serial.SerialException, OSError, ValueError) as exc:
                raise DeviceError(f"{self.name}: the port failed on read: {_reason(exc)}") from None
            for frame in self._reader.feed(data):
                if frame.kind == protocol.STATE and frame.seq in seqs:
                    state = self._parsed(frame)
                    if state is None:
                        continue
                    if kind == protocol.ENABLE:
                        self.version = state.version
                    return self._take(state)
                if frame.kind == protocol.STATE and kind == protocol.REQUEST:
                    late = frame
            if self._reader.rejected != rejected:
                rejected = self._reader.rejected
                if not retry or len(seqs) > 1:
                    return self._late(late)  # the reply was corrupted: it will not come again this period
                retry_at = time.monotonic()  # ask again at once

    def _late(self, frame):
        """The sample of ``frame``, a STATE that answered an earlier REQUEST after its period's wait,
        if it is newer than the last sample taken; else None."""
        if frame is None or self._last is None:
            return None
        state = self._parsed(frame)
        if state is None:
            return None
        ahead = (state.device_time_us - round(self._last.device_time * 1e6)) & 0xFFFFFFFF
        if not 0 < ahead < 0x80000000:  # an answer the last sample already covers (stamped no later)
            return None
        self.late_replies += 1
        return self._take(state)

    def _parsed(self, frame):
        """The STATE that ``frame`` carries, or None, counted as rejected, when its payload does not parse."""
        try:
            return protocol.parse_state(frame.payload)
        except ValueError:
            self._reader.rejected += 1
            return None

    def _take(self, state) -> Sample:
        """A STATE taken as the period's reading: counted, its switches and homed joints kept."""
        self.received += 1
        self.switches, self.homed = state.switches, state.homed
        return Sample(time.monotonic(), state.device_time_us * 1e-6, np.asarray(state.counts, dtype=np.int64),
                      state.status, opening=None if state.opening_um is None else state.opening_um * 1e-6)


def _reason(exc: Exception) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]


def _open(request):
    device = SerialDevice(request.port, len(request.joint_names), kinds=request.bridge_kinds or ("torque",))
    return device, lambda: NOTHING_STARTED, {}


SERIAL = DeviceKind("serial", open=_open, probe=lambda request: _open(request)[0], declares_kinds=True,
                    homes=True)
