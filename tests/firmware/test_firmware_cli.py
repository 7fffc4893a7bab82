"""``armlaws twin --firmware`` and ``armlaws run --home``: bad input in one line, exit 2."""

from __future__ import annotations

import shutil

from helpers import cli, one_error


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
    past its switch (measured: 0.6 to 5 counts), not at the file's zero (0.03 to 0.06 rad off)."""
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
    twin = DeviceProcess(lambda: firmware_twin_for(exp, avr_build / "bridge.elf", switches=switches),
                         name="firmware twin")
    try:
        code, out, err = cli(capsys, "run", "--device", f"serial:{twin.port}", "--home", "--dry-run",
                             "--calibration", str(path), "--command", "voltage", "--actuators", "robot",
                             "--bridge-commands", "voltage,position", "--out", str(tmp_path / "o"))
    finally:
        twin.stop()
    assert code == 0, err
    assert "homed every joint to its switch" in out
    found = re.search(r"q = \[(.*?)\] rad", out)
    q = np.array([float(x.split("=")[1]) for x in found.group(1).split(", ")])
    past = (switches - q) * counts  # [counts] beyond the switch, homing's way (the dry run prints 1e-4 rad)
    assert np.all((past >= -1) & (past <= 8)), past
