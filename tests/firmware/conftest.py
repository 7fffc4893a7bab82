"""The firmware's builds, made once per session into a temporary folder (``make -C firmware``);
a test needing a tool that is missing skips with one line."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from armlaws.emu.loopback import FrameHost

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


@pytest.fixture(scope="session")
def avr_builds(avr_build, tmp_path_factory):
    """``build(quad)``: the AVR image built with ``make QUAD=quad`` (4: ``avr_build``), each once."""
    builds = {4: avr_build}

    def build(quad: int) -> Path:
        if quad not in builds:
            builds[quad] = _make(tmp_path_factory.mktemp(f"firmware-avr-x{quad}"), f"QUAD={quad}", "avr", "sim")
        return builds[quad]

    return build


@pytest.fixture
def firmware_twin(avr_builds):
    """``make(quad=4, **experiment)``: a firmware twin (``armlaws.emu.firmware``) of the default arm
    with its motors, and a ``Host`` on it; ``quad`` the firmware's decoding (its build's ``QUAD``),
    its counts per radian the arm's x4 figures times quad / 4 (the same encoders, decoded coarser)."""
    from armlaws.emu.firmware import FirmwareTwin
    from armlaws.emu.twin import TwinSettings
    from armlaws.hw.calibration import Calibration
    from armlaws.lab.device.twin_of import twin_for
    from armlaws.lab.experiment_file import experiment_from_dict

    made = []

    def make(quad=4, **fields):
        settings = TwinSettings(physics_dt=0.00025)
        exp = experiment_from_dict({"actuators": "robot", **fields, "sensing": {"interface": "voltage"}})
        twin = twin_for(exp, settings)
        calibration = twin.calibration
        if quad != 4:
            counts = calibration.encoder.counts_per_rad * quad / 4
            calibration = Calibration(calibration.joint_names, counts_per_rad=counts)
        build = avr_builds(quad)
        fw = FirmwareTwin(twin.plant, twin.q, calibration, settings, build / "bridge.elf", build / "libfwsim.so",
                          quad=quad)
        twin.close()
        made.append(fw)
        return fw, FrameHost(fw)

    yield make
    for fw in made:
        fw.close()
