"""The firmware's builds, made once per session into a temporary folder (``make -C firmware``);
a test needing a tool that is missing skips with one line."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"


def _make(out: Path, *targets: str) -> Path:
    run = subprocess.run(["make", "-C", str(FIRMWARE), f"BUILD={out}", *targets], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    return out


@pytest.fixture(scope="session")
def native_build(tmp_path_factory):
    """The pure logic built with the host's C compiler: ``frames`` (the conformance driver)."""
    if shutil.which("cc") is None or shutil.which("make") is None:
        pytest.skip("no C compiler or make: the firmware's native build is not tested")
    return _make(tmp_path_factory.mktemp("firmware-native"), "native")


@pytest.fixture(scope="session")
def avr_build(tmp_path_factory):
    """The AVR image and the libsimavr shim: ``bridge.elf``, ``libfwsim.so``."""
    if shutil.which("avr-gcc") is None:
        pytest.skip("avr-gcc missing (Debian: gcc-avr avr-libc): the firmware is not tested in the loop")
    if not Path("/usr/include/simavr/sim_avr.h").exists():
        pytest.skip("simavr missing (Debian: libsimavr-dev libsimavrparts1): the firmware is not tested in the loop")
    return _make(tmp_path_factory.mktemp("firmware-avr"), "avr", "sim")
