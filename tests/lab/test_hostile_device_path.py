"""Hostile input on the paths added with the devices and identification: identification's logs,
the public API's argument types, the twin as a command, and the device path's options."""

from __future__ import annotations

import errno
import json
import os
import subprocess

import numpy as np
import pytest
from helpers import cli, one_error, run_on_twin_pty, unless_stalled

import armlaws
from armlaws.core.errors import ConfigError


@pytest.mark.parametrize("content, match", [
    ("t,q_waist,q_shoulder,q_elbow,q_wrist_pitch,tau_waist,tau_shoulder,tau_elbow,tau_wrist_pitch\n",
     "a header and no samples"),
    ("", "empty"),
    ("t,q_waist\n0,x\n", "is missing"),
])
def test_an_identification_log_that_cannot_be_one_is_one_line(capsys, tmp_path, content, match):
    log = tmp_path / "log.csv"
    log.write_text(content)
    code, _, err = cli(capsys, "identify", str(log), "--out", str(tmp_path / "out"))
    assert code == 2 and match in one_error(err, "identify")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("path, match", [
    ("x" * 5000 + ".csv", "name too long"),
    ("/dev/zero", "character device"),
    ("bad\0name.csv", "bad\\\\x00name"),
])
def test_an_identification_log_path_that_cannot_be_read_is_one_line(capsys, tmp_path, path, match):
    code, _, err = cli(capsys, "identify", path, "--out", str(tmp_path / "out"))
    line = one_error(err, "identify")
    assert code == 2 and (match in line or match.replace("\\\\", "\\") in line), line
    assert "\0" not in err


def test_a_log_over_the_sample_cap_is_refused_before_it_is_fitted(capsys, tmp_path, monkeypatch):
    log = tmp_path / "log.csv"
    joints = ["waist", "shoulder", "elbow", "wrist_pitch"]
    header = ["t"] + [f"q_{j}" for j in joints] + [f"tau_{j}" for j in joints]
    rows = "\n".join(",".join(["0.001"] * len(header)) for _ in range(50))
    log.write_text(",".join(header) + "\n" + rows + "\n")
    monkeypatch.setenv("ARMLAWS_MAX_SAMPLES", "20")
    code, _, err = cli(capsys, "identify", str(log), "--out", str(tmp_path / "out"))
    assert code == 2 and "more than 20 rows" in one_error(err, "identify") and "ARMLAWS_MAX_SAMPLES" in err


@pytest.mark.parametrize("call, match", [
    (lambda: armlaws.run(3), r"exp=3 \(int\): expected an armlaws.Experiment"),
    (lambda: armlaws.run("mpc"), r"exp='mpc' \(str\): expected an armlaws.Experiment"),
    (lambda: armlaws.run(armlaws.Experiment(duration=0.1), plant="paper"), r"plant='paper' \(str\)"),
    (lambda: armlaws.simulate(None, None, None, 1.0), r"arm=None \(NoneType\)"),
    (lambda: armlaws.simulate(armlaws.Robot.from_urdf(), 3, None, 1.0), r"controller=3 \(int\)"),
])
def test_the_public_entry_points_check_their_argument_types(call, match):
    with pytest.raises(ConfigError, match=match):
        call()


def test_numbers_in_identifications_messages_are_plain(capsys, tmp_path):
    log = tmp_path / "log.csv"
    joints = ["waist", "shoulder", "elbow", "wrist_pitch"]
    header = ["t"] + [f"q_{j}" for j in joints] + [f"tau_{j}" for j in joints]
    t = np.array([0.0, 0.995, 0.995, 1.0])
    rows = [",".join([repr(float(x))] + ["0.1"] * (len(header) - 1)) for x in t]
    log.write_text(",".join(header) + "\n" + "\n".join(rows) + "\n")
    code, _, err = cli(capsys, "identify", str(log), "--out", str(tmp_path / "out"))
    assert code == 2 and "np.float64" not in err, err


def test_run_reads_the_model_file_on_a_device_as_simulate_does(capsys, tmp_path):
    """``--model`` acts on a device as in simulate: a file simulate refuses, run refuses with the
    same line, before anything starts (it used to be ignored on a device)."""
    bad = tmp_path / "model.toml"
    bad.write_text('robot = "ed7220c"\nsource = "test"\ncoulomb_speed = 0.1\n[joints.waist]\nmass = -5.0\n')
    lines = {}
    for command in ("simulate", "run"):
        argv = [command, *(["--device", "twin"] if command == "run" else []), "--model", str(bad),
                "--duration", "0.1", "--out", str(tmp_path / command)]
        code, _, err = cli(capsys, *argv)
        assert code == 2, (command, err)
        lines[command] = one_error(err, command).split(": error: ", 1)[1]
        assert not (tmp_path / command / "metrics.json").exists()
    assert lines["run"] == lines["simulate"] and "model.toml" in lines["run"]


def _loopback_twin(exp=None, calibration=None):
    from armlaws.emu.loopback import LoopbackDevice
    from armlaws.emu.twin import TwinSettings
    from armlaws.hw.realtime import VirtualClock
    from armlaws.lab.device.twin_of import twin_for

    clock = VirtualClock()
    exp = exp or armlaws.Experiment(duration=1.0)
    return LoopbackDevice(twin_for(exp, TwinSettings(priority=0), calibration), clock), clock


def test_a_finite_command_beyond_what_the_arm_takes_saturates_the_twin_instead_of_killing_it():
    from armlaws.hw.device import Command

    device, clock = _loopback_twin()
    device.connect()
    device.enable(0.005)
    for k in range(1, 40):  # float32's largest torque, held: the twin's input saturates at the effort limits
        device.write(Command("torque", np.full(4, 3.4e38)))
        clock.sleep_until(0.005 * k)
        sample = device.read()
        assert sample.fresh and np.all(np.isfinite(device.twin.q)), k
    assert np.all(np.abs(device.twin.tau) <= device.twin.plant.robot.limits.effort)
    device.close()


def test_a_calibration_zero_at_the_edge_of_int32_is_refused_where_it_enters(capsys, tmp_path):
    cal = tmp_path / "cal.toml"
    cal.write_text("[joints.waist]\nzero = 2147483647\n")  # inside the documented zero range
    code, _, err = cli(capsys, "run", "--device", "twin", "--calibration", str(cal), "--duration", "0.1",
                       "--out", str(tmp_path / "out"))
    assert code == 2 and "outside the int32 a STATE carries" in one_error(err, "run")


def test_counts_a_state_cannot_carry_are_a_fault_with_the_outputs_off():
    from armlaws.hw import protocol
    from armlaws.hw.calibration import Calibration, JointCalibration

    names = ["waist", "shoulder", "elbow", "wrist_pitch"]
    # built by hand, past the entry check: the waist's zero on the edge of int32
    calibration = Calibration(names, {"waist": JointCalibration(zero=2**31 - 1, counts_per_rad=2758.6)})
    exp = armlaws.Experiment(duration=1.0, q0=[0.1, 0.0, 0.0, 0.0])
    device, clock = _loopback_twin(exp, calibration)
    device.connect()
    sample = device.read()
    assert sample.status & protocol.FAULT and not sample.status & protocol.ENABLED
    assert sample.counts[0] == 2**31 - 1  # the counter at its end, reported as a fault
    device.close()


@pytest.mark.parametrize("argv, match", [
    (["--linearize-at", "physics"], "a device is commanded once per control period"),
    (["--collisions", "stop"], "the contact report is simulate's"),
    (["--collisions", "warn"], "the contact report is simulate's"),
    (["--table-height", "0.1"], "the contact report is simulate's"),
])
def test_a_simulate_option_a_device_cannot_honour_is_refused_not_ignored(capsys, tmp_path, argv, match):
    code, _, err = cli(capsys, "run", "--device", "twin", *argv, "--duration", "0.1", "--out", str(tmp_path / "o"))
    assert code == 2 and match in one_error(err, "run")
    assert not (tmp_path / "o").exists()


def test_the_physics_step_of_simulate_is_the_twins(capsys, tmp_path):
    """``--physics-dt`` acts on the twin as in simulate: its plant steps at most that long."""
    out = tmp_path / "o"
    code, _, err = run_on_twin_pty(capsys, out, "--physics-dt", "0.0005", "--law", "pd", "--amplitude", "0.1",
                                   "--duration", "0.1")
    assert code == 0, err
    assert "physics step 0.5 ms" in (out / "twin.log").read_text()


class _FillsUp:
    """A log whose disk is full after its first ``lines`` lines (ENOSPC on the next write)."""

    def __init__(self, file, lines: int):
        self.file, self.left = file, lines

    def write(self, text):
        if self.left == 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.left -= 1
        return self.file.write(text)

    def close(self):
        self.file.close()


@pytest.mark.xdist_group("wall-clock")  # a twin keeping time on a pty
def test_a_full_disk_under_the_twin_log_keeps_the_run_and_its_files_and_exits_2(capfd, tmp_path, monkeypatch):
    # the twin's child is forked from this process: it opens its log through the patched opener
    from armlaws.emu import emulated_port

    real = emulated_port.open_log
    monkeypatch.setattr(emulated_port, "open_log", lambda path: _FillsUp(real(path), 1))
    out = tmp_path / "out"
    code, stdout, err = run_on_twin_pty(capfd, out, "--law", "pd", "--amplitude", "0.3", "--duration", "0.5")
    assert code == 2, err
    assert "Traceback" not in err
    lines = [line for line in err.strip().splitlines() if "log" in line]
    assert len(lines) == 1 and "twin's log" in lines[0] and "No space left on device" in lines[0], err
    assert "goes on without it" in lines[0]
    # the run itself completed, and its files are whole
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["stop"]["status"] == 0
    assert (out / "trajectory.csv").read_text().count("\n") == 1 + 101  # its header, t = 0 .. 0.5 s at 5 ms
    assert len((out / "twin.log").read_text().splitlines()) == 1  # the banner, then the disk was full


@pytest.mark.xdist_group("wall-clock")  # a twin keeping time on a pty
def test_a_really_full_disk_under_a_twin_run_is_one_line(capfd, tmp_path):
    """On a 4 kB tmpfs neither the twin's log nor the run's trajectory fits: one line names both (the
    twin's child tells its parent instead of printing), exit status 2, no traceback."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4k", "tmpfs", str(disk)],
                                           capture_output=True).returncode != 0:
        pytest.skip("mounting a tmpfs needs root")
    try:
        out = disk / "o"
        code, _, err = run_on_twin_pty(capfd, out, "--law", "pd", "--amplitude", "0.1", "--duration", "0.3")
    finally:
        subprocess.run(["umount", str(disk)], check=True)
    assert code == 2 and "Traceback" not in err
    assert err.strip().splitlines() == [
        f"armlaws run: error: cannot write {out / 'trajectory.csv'}: No space left on device; and the twin's log "
        f"'{out / 'twin.log'}' cannot be written (No space left on device): it ends there, the twin goes on "
        "without it"]


def test_a_pty_run_the_machine_stalled_is_made_once_more_and_no_other_failure_is():
    """``unless_stalled``: the twin's watchdog, the firmware twin's during homing or the supervisor's
    missing readings (exit status 5) make the run once more, at most; any other outcome stands as it
    came."""
    outcomes = iter([(5, "", "armlaws run: stopped: the device reports watchdog at t=0.015 s"), (2, "", "full")])
    assert unless_stalled(lambda n: next(outcomes)) == (2, "", "full")
    stalled, calls = (5, "", "stopped: no reading from the device for 2 periods in a row at t=0.205 s"), []
    assert unless_stalled(lambda n: calls.append(n) or stalled) == stalled and calls == [1, 2]
    homing = (5, "", "armlaws run: error: serial:/dev/pts/1: homing failed: status watchdog")
    calls = []
    assert unless_stalled(lambda n: calls.append(n) or homing) == homing and calls == [1, 2]
    fault, calls = (5, "", "armlaws run: stopped: the device reports fault at t=0.1 s"), []
    assert unless_stalled(lambda n: calls.append(n) or fault) == fault and calls == [1]
