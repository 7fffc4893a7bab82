"""An emulated device's child while it starts: a stop of the parent, and the child's refusal,
leave no process behind (``armlaws.emu.process.DeviceProcess``)."""

from __future__ import annotations

import os
import signal
import threading
import time

import psutil
import pytest

from armlaws.core import stops
from armlaws.core.errors import ConfigError
from armlaws.emu.process import DeviceProcess


def _refuses_after(seconds):
    def make():
        time.sleep(seconds)
        raise ConfigError("no such plant")
    return make


def _children():
    return [c for c in psutil.Process().children() if c.is_running() and c.status() != psutil.STATUS_ZOMBIE]


def _term_in(seconds):
    timer = threading.Timer(seconds, os.kill, (os.getpid(), signal.SIGTERM))
    timer.start()
    return timer


def test_a_refused_start_is_one_error_and_no_child_is_left():
    before = {c.pid for c in _children()}
    with pytest.raises(ConfigError, match="twin: no such plant"):
        DeviceProcess(_refuses_after(0.0), name="twin")
    assert {c.pid for c in _children()} <= before


@pytest.mark.parametrize("term_at, refuse_at", [(0.2, 0.2), (0.1, 0.3), (0.3, 0.1), (0.2, 30.0)])
def test_a_stop_while_the_child_starts_or_refuses_leaves_no_child(term_at, refuse_at):
    # the parent's SIGTERM landing just before, at or after the child's refusal, or while the child
    # is still building its device: the parent stops (Stopped) or reports the refusal; either way the
    # child is ended before the error leaves the constructor
    before = {c.pid for c in _children()}
    timer = _term_in(term_at)
    try:
        with pytest.raises((stops.Stopped, ConfigError)):
            with stops.on_signals():
                DeviceProcess(_refuses_after(refuse_at), name="twin")
                time.sleep(1.0)  # the refusal came first: the stop lands here
    finally:
        timer.cancel()
    assert {c.pid for c in _children()} <= before


class _Fails:
    """An emulated device whose serving raises what no emulation should (a bug, a NaN count)."""

    label = "twin"

    def __init__(self):
        self.port, self.lines = "/dev/null", []

    def banner(self):
        return "a device that fails"

    def log(self, text):
        self.lines.append(text)

    def serve(self, duration=None, stop=None):
        raise ValueError("cannot convert float NaN to integer")

    def close(self):
        self.lines.append("closed")


def test_a_device_that_fails_while_serving_is_one_line_and_its_log_says_why():
    from armlaws.emu.process import serve
    from armlaws.hw.device import DeviceError

    device = _Fails()
    with pytest.raises(DeviceError, match=r"the twin failed while serving \(ValueError: cannot convert float NaN"):
        serve(device)
    assert "failed: ValueError: cannot convert float NaN to integer" in device.lines and device.lines[-1] == "closed"


def test_a_child_that_fails_while_serving_ends_without_a_traceback(capfd):
    child = DeviceProcess(_Fails, name="twin")
    child.process.join(10)
    assert child.stop() == 5  # the device failed (armlaws.core.exits.DEVICE)
    assert "Traceback" not in capfd.readouterr().err
