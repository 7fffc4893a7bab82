"""An emulated device stepped in-process on a virtual clock: the twin without a pty or a wall clock.

``LoopbackDevice(twin, clock)`` is a ``Device`` that hands each call to the twin (``armlaws.emu.twin``)
as the frames a host would send (``armlaws.hw.protocol``: the same validation, kinds, watchdog,
delays and faults), at the instant ``clock.now()`` says, and reads the STATE it answers. With the
runtime on the same ``armlaws.hw.realtime.VirtualClock`` a run is deterministic (its commands act
the twin's ``delay`` after their sample, the line taking no time) and takes no wall time: what
the runtime tests use to check the loop itself, apart from the pty's and the scheduler's timing.
"""

from __future__ import annotations

import numpy as np

from armlaws.ctrl.commands.registry import kind as command_kind
from armlaws.hw import protocol
from armlaws.hw.device import Command, Device, DeviceError, Sample
from armlaws.hw.serial_device import WireGripper


class FrameHost:
    """A host's side of an emulated device in emulated time (no pty, no wall clock): each frame goes
    into the device's receiver (``receive(bytes, device time)``: its own frame reader, line faults,
    handling) at a device time, the device runs to it, and the STATE that answers is parsed from
    what it queued to send. The in-process device below, and the firmware's tests and benchmark,
    drive an emulated device through it."""

    def __init__(self, device):
        self.device, self.reader, self.seq = device, protocol.FrameReader(), 0
        self.version = 1  # the version of the last STATE

    def send(self, kind: int, payload: bytes = b"", at: float | None = None):
        """The frame at device time ``at`` [s] (default: the device's own time); the STATE that
        answers it (``protocol.State``), or None."""
        self.seq = (self.seq + 1) & 0xFFFF
        self.device.receive(protocol.encode(kind, self.seq, payload), self.device.t if at is None else at)
        sent = b"".join(data for _, data in self.device.outbox)
        self.device.outbox.clear()
        states = [protocol.parse_state(f.payload) for f in self.reader.feed(sent)
                  if f.kind == protocol.STATE and f.seq == self.seq]
        if states:
            self.version = states[-1].version
        return states[-1] if states else None

    def command(self, kind: str, values, at: float | None = None, checked: bool = False):
        """A COMMAND of the command kind ``kind`` (its wire code); ``checked=False`` packs values a
        host would refuse (a receiver's test)."""
        payload = protocol.command_payload(command_kind(kind).wire_code, values, checked=checked)
        return self.send(protocol.COMMAND, payload, at)


class LoopbackDevice(WireGripper, Device):
    """The device on ``twin`` (an ``armlaws.emu.twin.Twin``) at the instants of ``clock``."""

    def __init__(self, twin, clock):
        self.twin, self.clock = twin, clock
        self.kinds = (twin.kind,)
        self.nv = twin.nv
        self.name = "loopback twin"
        self._host = FrameHost(twin)
        self._t0 = None
        self.version = 1  # the protocol version the twin answered ENABLE in

    def _now(self) -> float:
        return self.clock.now() - self._t0

    def _send(self, kind: int, payload: bytes = b"") -> Sample | None:
        """The frame to the twin at the clock's instant; the STATE it answers with, if any."""
        now = self._now()
        self.twin.tick(now)  # its dynamics and its watchdog up to now
        state = self._host.send(kind, payload, now)
        if state is None:
            return None
        return Sample(self.clock.now(), state.device_time_us * 1e-6, np.asarray(state.counts, dtype=np.int64),
                      state.status, opening=None if state.opening_um is None else state.opening_um * 1e-6)

    def connect(self) -> None:
        self._t0 = self.clock.now()  # device time 0: the twin's physics starts there
        sample = self._send(protocol.REQUEST)
        if sample is None:
            raise DeviceError(f"{self.name}: no STATE to a REQUEST")
        self._last = sample

    def read(self) -> Sample:
        sample = self._send(protocol.REQUEST)
        if sample is None:  # a dropped or corrupted frame: the last reading, not fresh
            last = self._last
            return Sample(self.clock.now(), last.device_time, last.counts, last.status, fresh=False)
        self._last = sample
        return sample

    def write(self, command: Command) -> None:
        code = command_kind(command.kind).wire_code
        self._send(protocol.COMMAND, protocol.command_payload(code, command.values))  # checked, as a host packs it

    def enable(self, period: float) -> None:
        sample = self._send(protocol.ENABLE, protocol.enable_payload(period, protocol.PROTOCOL_VERSION))
        if sample is None or not sample.status & protocol.ENABLED:
            raise DeviceError(f"{self.name}: the twin did not confirm ENABLE")
        self.version = self._host.version

    def disable(self) -> None:
        self._send(protocol.DISABLE)

    def close(self) -> None:
        self.twin.close()

    def counters(self) -> dict:
        return dict(self.twin.counters)
