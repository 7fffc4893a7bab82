"""``armlaws twin --firmware`` and ``armlaws run --home``: bad input in one line, exit 2."""

from __future__ import annotations

import shutil

from helpers import cli, one_error, unless_stalled


def test_a_missing_elf_is_refused_in_one_line(capsys, tmp_path):
    code, _, err = cli(capsys, "twin", "--firmware", str(tmp_path / "none.elf"), "--for", "1")
    assert code == 2
    assert "no such file" in one_error(err, "twin")


def test_an_elf_of_another_machine_is_refused_in_one_line(capsys, tmp_path, native_build):
    # the host's own ELF beside the shim's name: simavr would read it into the AVR's flash and crash
    shutil.copy(native_build / "frames", tmp_path / "bridge.elf")
    (tmp_path / "libfwsim.so").write_bytes(b"")
    code, _, err = cli(capsys, "twin", "--firmware", str(tmp_path / "bridge.elf"), "--for", "1")
    assert code == 2
    assert "is not an AVR ELF" in one_error(err, "twin")


def test_home_is_refused_on_a_twin(capsys, tmp_path):
    code, _, err = cli(capsys, "run", "--device", "twin", "--home", "--duration", "1", "--out", str(tmp_path / "o"))
    assert code == 2
    assert "--home is for the bridge firmware on serial:PORT" in one_error(err, "run")


def test_run_home_reads_each_joint_at_the_calibration_files_switch_angle(capsys, tmp_path, avr_build):
    """``armlaws run --device serial:PORT --home --calibration FILE``, on the firmware twin in a
    process of its own (a pty, real time): HOME drives each joint to its switch (the harness's, 0.03
    to 0.06 rad below the start) and zeroes its count there; the file gives each switch's angle, so
    the dry run that follows reads each joint at its switch's angle, less the few counts it coasts
    past its switch (measured: 0.6 to 5 counts), not at the file's zero (0.03 to 0.06 rad off). A run
    the machine stalled into the firmware's watchdog is made once more (``unless_stalled``)."""
    import re

    import numpy as np

    from armlaws.emu.process import DeviceProcess
    from armlaws.emu.twin import TwinSettings
    from armlaws.lab.device.firmware_of import firmware_twin_for
    from armlaws.lab.device.twin_of import twin_for
    from armlaws.lab.experiment_file import experiment_from_dict

    exp = experiment_from_dict({"actuators": "robot", "sensing": {"interface": "voltage"}})
    probe = twin_for(exp, TwinSettings())
    q0, names, counts = probe.q.copy(), probe.calibration.joint_names, probe.calibration.encoder.counts_per_rad
    probe.close()
    switches = q0 - np.array([0.03, 0.05, 0.04, 0.06])  # [rad] short moves: homing goes at 300 counts/s
    path = tmp_path / "calibration.toml"
    path.write_text("".join(f"[joints.{n}]\nswitch = {float(x)!r}\n" for n, x in zip(names, switches, strict=True)))

    def attempt(n):  # a fresh firmware twin and output folder each time (unless_stalled)
        twin = DeviceProcess(lambda: firmware_twin_for(exp, avr_build / "bridge.elf", switches=switches),
                             name="firmware twin")
        try:
            return cli(capsys, "run", "--device", f"serial:{twin.port}", "--home", "--dry-run",
                       "--calibration", str(path), "--command", "voltage", "--actuators", "robot",
                       "--bridge-commands", "voltage,position", "--out", str(tmp_path / f"o{n}"))
        finally:
            twin.stop()

    code, out, err = unless_stalled(attempt)
    assert code == 0, err
    assert "homed every joint to its switch" in out
    found = re.search(r"q = \[(.*?)\] rad", out)
    q = np.array([float(x.split("=")[1]) for x in found.group(1).split(", ")])
    past = (switches - q) * counts  # [counts] beyond the switch, homing's way (the dry run prints 1e-4 rad)
    assert np.all((past >= -1) & (past <= 8)), past


def _homing_device(monkeypatch, period: float = 0.005):
    """A version-2 ``SerialDevice`` with no port, on a virtual clock (100 s at the start; a sleep
    jumps it to its deadline): ``(device, clock, sample)``, ``clock`` a one-item list [s],
    ``sample(status)`` a fresh 4-joint Sample at the clock's time. Each test sets its
    ``_transact``, the exchange with the device."""
    import numpy as np

    from armlaws.hw import serial_device
    from armlaws.hw.device import Sample

    clock = [100.0]

    def sleep_until(deadline, spin=0.0):
        clock[0] = max(clock[0], deadline)

    def sample(status):
        return Sample(host_time=clock[0], device_time=None, counts=np.zeros(4, dtype=np.int64), status=status,
                      fresh=True)

    monkeypatch.setattr(serial_device.time, "monotonic", lambda: clock[0])
    monkeypatch.setattr(serial_device, "sleep_until", sleep_until)
    device = serial_device.SerialDevice("/dev/null", 4)
    device.version, device.period, device.timeout = 2, period, 0.75 * period
    return device, clock, sample


def test_homing_polls_once_a_period_on_the_clock_whatever_an_exchange_takes(monkeypatch):
    """``SerialDevice.home`` sends its REQUESTs (they feed the device's 3-period watchdog) at
    period boundaries: an exchange that takes 0.6 of a period, or a wake 1.5 periods late, does
    not push the next poll later (a sleep of a period after each answer did: 1.6 periods apart)."""
    import numpy as np

    from armlaws.hw import protocol

    device, clock, sample = _homing_device(monkeypatch)
    period, sent = device.period, []

    def transact(kind, payload, timeout, retry=False):
        sent.append(clock[0])
        clock[0] += 0.6 * period  # the exchange
        if len(sent) == 5:
            clock[0] += 1.5 * period  # and once, this process woken late
        homing = protocol.HOMING if len(sent) < 12 else 0
        return sample(protocol.ENABLED | homing)

    device.homed = 0b1111
    monkeypatch.setattr(device, "_transact", transact)
    device.home(0b1111)
    gaps = np.diff(sent[1:]) / period  # [periods] between the polls after HOME's own exchange
    # on the grid; the late wake's poll 2.1 periods after the one before, then the polls the grid
    # had due go at once (0.6: an exchange apart) until it is caught up, and on the grid again
    np.testing.assert_allclose(gaps, [1.0, 1.0, 1.0, 2.1, 0.6, 0.6, 0.8, 1.0, 1.0, 1.0], atol=1e-9)


def test_a_lost_answer_while_homing_polls_again_and_does_not_end_homing(monkeypatch):
    """A REQUEST whose answer is lost (``_transact`` gives None) while the device homes is counted as
    a timeout and the poll repeats: homing goes on to the device's last STATE. The stale sample from
    before HOME (no HOMING bit) once stood in for the lost answer and ended the loop early with
    "joints 0xf not homed" (seen in CI under load)."""
    from armlaws.hw import protocol

    device, clock, sample = _homing_device(monkeypatch)
    sent = []

    def transact(kind, payload, timeout, retry=False):
        sent.append(kind)
        clock[0] += 0.2 * device.period
        if len(sent) == 3:
            return None  # this REQUEST's answer is lost
        done = len(sent) >= 6
        device.homed = 0b1111 if done else 0
        return sample(protocol.ENABLED | (0 if done else protocol.HOMING))

    device._last = sample(protocol.ENABLED)  # ENABLE's answer: not homing
    monkeypatch.setattr(device, "_transact", transact)
    last = device.home(0b1111)
    assert sent == [protocol.HOME] + [protocol.REQUEST] * 5
    assert device.timeouts == 1 and device.homed == 0b1111
    assert not last.status & protocol.HOMING


def test_a_device_that_stops_answering_while_homing_is_an_error_within_a_second(monkeypatch):
    """Every answer lost after HOME's (the device unplugged mid-homing): DeviceError naming the
    silence once 1 s has passed without a STATE, not a wait for the 60 s homing timeout."""
    import pytest

    from armlaws.hw import protocol
    from armlaws.hw.device import DeviceError

    device, clock, sample = _homing_device(monkeypatch)

    def transact(kind, payload, timeout, retry=False):
        clock[0] += 0.2 * device.period if kind == protocol.HOME else timeout
        return sample(protocol.ENABLED | protocol.HOMING) if kind == protocol.HOME else None

    monkeypatch.setattr(device, "_transact", transact)
    with pytest.raises(DeviceError, match="stopped answering while homing"):
        device.home(0b1111)
    assert 1.0 < clock[0] - 100.0 < 1.02 and device.timeouts > 100
