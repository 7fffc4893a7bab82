"""Fixtures of the lab's tests (the suite's own are in tests/conftest.py)."""

from __future__ import annotations

import dataclasses

import pytest

from armlaws.emu.loopback import LoopbackDevice
from armlaws.hw import runtime
from armlaws.hw.device import NOTHING_STARTED
from armlaws.hw.realtime import VirtualClock
from armlaws.lab.device import registry as devices
from armlaws.lab.device.twin_of import TWIN, twin_for


@pytest.fixture
def twin_here(monkeypatch):
    """``--device twin`` as the command builds it (``twin_for``), stepped in this process on a virtual
    clock that the runtime shares."""
    real_kind, real_run = devices.device_kind, runtime.run

    def open_here(request):
        settings = dataclasses.replace(request.twin, priority=0)
        request.out.mkdir(parents=True, exist_ok=True)
        twin = twin_for(request.experiment, settings, request.calibration, log=request.out / "twin.log")
        return LoopbackDevice(twin, VirtualClock()), (lambda: NOTHING_STARTED), {"twin": {"in_process": True}}

    here = dataclasses.replace(TWIN, open=open_here)  # the twin's entry, opened here
    monkeypatch.setattr(devices, "device_kind", lambda name: here if name == "twin" else real_kind(name))
    monkeypatch.setattr(runtime, "run", lambda device, *a, **kw: real_run(device, *a, clock=device.clock, **kw))
