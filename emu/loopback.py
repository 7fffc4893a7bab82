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


class LoopbackDevice(Device):
    """The device on ``twin`` (an ``armlaws.emu.twin.Twin``) at the instants of ``clock``."""

    def __init__(self, twin, clock):
        self.twin, self.clock = twin, clock
        self.kinds = (twin.kind,)
        self.nv = twin.nv
        self.name = "loopback twin"
        self._seq = 0
        self._t0 = None
        self._reader = protocol.FrameReader()

    def _now(self) -> float:
        return self.clock.now() - self._t0

    def _send(self, kind: int, payload: bytes = b"") -> Sample | None:
        """The frame to the twin at the clock's instant; the STATE it answers with, if any."""
        now = self._now()
        self.twin.tick(now)  # its dynamics and its watchdog up to now
        self._seq = (self._seq + 1) & 0xFFFF
        for frame in self._reader.feed(protocol.encode(kind, self._seq, payload)):
            self.twin.handle(frame, 0.0, now)
        replies = [data for _, data in self.twin.outbox]
        self.twin.outbox.clear()
        for frame in self._reader.feed(b"".join(replies)):
            if frame.kind == protocol.STATE and frame.seq == self._seq:
                state = protocol.parse_state(frame.payload)
                return Sample(self.clock.now(), state.device_time_us * 1e-6,
                              np.asarray(state.counts, dtype=np.int64), state.status)
        return None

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
        self._send(protocol.COMMAND, protocol.command_payload(code, command.values))

    def enable(self, period: float) -> None:
        sample = self._send(protocol.ENABLE, protocol.enable_payload(period))
        if sample is None or not sample.status & protocol.ENABLED:
            raise DeviceError(f"{self.name}: the twin did not confirm ENABLE")

    def disable(self) -> None:
        self._send(protocol.DISABLE)

    def close(self) -> None:
        self.twin.close()

    def counters(self) -> dict:
        return dict(self.twin.counters)
