"""``SerialDevice`` against a scripted device on a pseudo-terminal: what a period does with a reply
that comes after its wait (``armlaws.hw.serial_device``'s docstring). The script answers before a
read starts or not at all, so no outcome here depends on the machine's timing: a read sends its
REQUEST and, when the host wakes in time for it, a retry at half its wait (a host that wakes past its
whole wait, as under load, sends none), and the script answers the first REQUEST."""

from __future__ import annotations

import os
import select
import threading
import time

import pytest

from armlaws.emu.pseudo_terminal import open_pair
from armlaws.hw import protocol
from armlaws.hw.serial_device import SerialDevice

PERIOD = 0.005  # [s]: a read waits 0.75 of it


class ScriptedDevice:
    """The master end of a pty: answers the connect's REQUEST and the ENABLE (in a thread), then
    only what the test tells it to."""

    def __init__(self):
        self.master, self.slave, self.port = open_pair()  # the twin's pair: raw, its master non-blocking
        self.reader = protocol.FrameReader()
        self.frames = []

    def _pull(self, timeout) -> bool:
        """Read what the host sends within ``timeout`` [s] into ``frames``; whether anything came."""
        if not select.select([self.master], [], [], max(0.0, timeout))[0]:
            return False
        self.frames += self.reader.feed(os.read(self.master, 4096))
        return True

    def take(self, count, timeout=2.0):
        """Wait up to ``timeout`` [s] for ``count`` more frames from the host; their (kind, seq)."""
        deadline = time.monotonic() + timeout
        while len(self.frames) < count and time.monotonic() < deadline:
            self._pull(deadline - time.monotonic())
        taken, self.frames = self.frames[:count], self.frames[count:]
        assert len(taken) == count, f"the host sent {len(taken)} frames, expected {count}"
        return [(f.kind, f.seq) for f in taken]

    def sent(self):
        """The (kind, seq) of the frames the host has sent since the last ``take`` or ``sent``: after
        a read has returned they are all in the pty (the wait for more ends after 50 ms without one)."""
        taken = self.take(1) if not self.frames else []
        while self._pull(0.05):
            pass
        taken += [(f.kind, f.seq) for f in self.frames]
        self.frames = []
        return taken

    def answer(self, seq, stamp_us, counts=(10, 20)):
        os.write(self.master, protocol.encode(protocol.STATE, seq,
                                              protocol.state_payload(stamp_us, protocol.ENABLED, list(counts))))

    def start(self):
        def serve():
            (_, seq), = self.take(1)  # the connect's REQUEST
            self.answer(seq, 1000)
            (_, seq), = self.take(1)  # ENABLE
            self.answer(seq, 2000)

        thread = threading.Thread(target=serve, daemon=True)
        thread.start()
        return thread

    def close(self):
        os.close(self.master)
        os.close(self.slave)


@pytest.fixture
def scripted():
    device = ScriptedDevice()
    host = SerialDevice(device.port, 2)
    thread = device.start()
    host.connect()
    host.enable(PERIOD)
    thread.join(2.0)
    yield device, host
    host.close()
    device.close()


def arrived(host, count):
    """Wait until ``count`` bytes wait in the host's port (the pty has passed them on)."""
    deadline = time.monotonic() + 2.0
    while host._serial.in_waiting < count and time.monotonic() < deadline:
        time.sleep(0.001)
    assert host._serial.in_waiting >= count


def test_a_reply_after_its_periods_wait_is_the_next_periods_reading(scripted):
    device, host = scripted
    missed = host.read()  # no answer: the REQUEST (and its retry) go unanswered
    assert not missed.fresh and host.timeouts == 1
    (kind, first), *_ = device.sent()
    assert kind == protocol.REQUEST
    device.answer(first, 7000, counts=(11, 21))  # the first REQUEST's answer, after its period gave up
    arrived(host, 1)
    late = host.read()  # its own REQUEST goes unanswered: the late answer is this period's reading
    assert late.fresh and late.device_time == pytest.approx(7000e-6) and list(late.counts) == [11, 21]
    assert (host.late_replies, host.timeouts) == (1, 1) and host.counters()["late_replies"] == 1
    device.sent()


def test_a_late_reply_no_newer_than_the_last_reading_is_not_taken(scripted):
    device, host = scripted
    host.read()
    (_, first), *_ = device.sent()
    device.answer(first, 7000)
    arrived(host, 1)
    assert host.read().fresh  # the late answer, stamped 7000 us
    (_, again), *_ = device.sent()
    device.answer(again, 7000)  # a late answer to that read's REQUEST with the same stamp
    arrived(host, 1)
    stale = host.read()
    assert not stale.fresh and host.late_replies == 1 and host.timeouts == 2


def test_a_reply_in_time_is_taken_before_a_late_one(scripted):
    device, host = scripted
    host.read()
    (_, first), *_ = device.sent()
    device.answer(first, 7000, counts=(1, 1))  # late
    device.answer(host._seq + 1, 9000, counts=(2, 2))  # the answer to the next REQUEST (sequence numbers count up)
    arrived(host, 2 * len(protocol.encode(protocol.STATE, 0, protocol.state_payload(0, 0, [0, 0]))))
    sample = host.read()
    assert sample.fresh and list(sample.counts) == [2, 2] and host.late_replies == 0
