"""``armlaws run`` and ``armlaws twin`` on the command line: bad input, a dry run, a short run's files."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys

import pytest
from helpers import PTY_MISSING, run_on_twin_pty

from armlaws.lab.cli.app import main
from armlaws.sim.trajectory import Trajectory


def one_line_error(capsys, argv, match) -> None:
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse's usage errors
        status = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and re.search(match, err[0]), err


@pytest.mark.parametrize("argv, match", [
    (["--device", "foo"], r"--device 'foo': expected one of twin, serial:PORT, mk4:PORT"),
    (["--device", "serial:"], r"expected one of twin"),
    (["--device", "serial:/dev/nonexistent-port"], r"serial:/dev/nonexistent-port: no such port"),
    (["--device", "mk4:/dev/nonexistent-port"], r"no such port"),
    (["--device", "mk4:/dev/null", "--command", "torque", "--control-period", "0.2"],
     r"takes position commands, not torque .*ED-MK4 closes its motors' position loops"),
    (["--device", "mk4:/dev/null"], r"control_period=0.005 s is shorter than the 0.103 s it sustains"),
    (["--device", "twin", "--command", "voltage"], r"command 'voltage' needs the joints' motors"),
    (["--device", "serial:/dev/null", "--command", "voltage", "--actuators", "robot"],
     r"serial:/dev/null takes torque commands, not voltage \(a twin takes the kind .* a bridge, those its firmware"),
    (["--device", "serial:/dev/null", "--bridge-commands", "torque,pwm"], r"--bridge-commands 'torque,pwm': expected"),
    (["--device", "twin", "--bridge-commands", "voltage"], r"--bridge-commands is for a bridge on serial:PORT, not "
                                                           r"--device twin"),
    (["--device", "twin", "--estimator", "true"], r"--estimator true reads a measured velocity, .* counts only"),
    (["--device", "twin", "--computation-delay", "0.01"], r"on a device the delay is the real one"),
    (["--device", "twin", "--calibration", "/dev/zero"], r"not a regular file"),
    (["--device", "twin", "--twin-drop", "2"], r"drop=2.0"),
    (["--device", "twin", "--limit-margin", "nan"], r"limit_margin=nan"),
    (["--device", "twin", "--max-missing", "0"], r"--max-missing 0: max_missing=0 must be an integer in \[1, 1000\] "
                                                 r"\[periods\]"),
    (["--device", "twin", "--max-late", "-1"], r"--max-late -1: max_late=-1 must be an integer"),
])
def test_bad_input_one_line_exit_2(capsys, tmp_path, argv, match):
    one_line_error(capsys, ["run", *argv, "--out", str(tmp_path / "out")], match)
    assert not (tmp_path / "out").exists()  # refused before anything was started or written


@pytest.mark.slow
def test_twin_command_prints_its_port_and_dry_run_commands_nothing(tmp_path, capsys):
    log = tmp_path / "twin.log"
    twin = subprocess.Popen([sys.executable, "-m", "armlaws.lab.cli", "twin", "--for", "20", "--log", str(log)],
                            stdout=subprocess.PIPE, text=True)
    try:
        line = twin.stdout.readline()
        port = re.match(r"twin: (/dev/\S+) \(1000000 bit/s, 4 joints, torque commands\)", line).group(1)
        assert main(["run", "--device", f"serial:{port}", "--dry-run"]) == 0
    finally:
        twin.terminate()
        twin.wait(10)
    out = capsys.readouterr().out
    assert re.search(r"q = \[waist=0\.0000, shoulder=0\.0000, elbow=0\.0000, wrist_pitch=0\.0000\] rad", out), out
    reads = int(re.search(r"(\d+) reads at", out).group(1))
    assert 150 <= reads <= 201  # every 5 ms for 1 s
    text = log.read_text()
    assert "ENABLE" not in text and re.search(r"commands=0\b", text)  # nothing was commanded


def start_twin_command(log, *argv):
    """``armlaws twin`` in a child process: (the process, its port)."""
    twin = subprocess.Popen([sys.executable, "-m", "armlaws.lab.cli", "twin", "--for", "30", "--log", str(log), *argv],
                            stdout=subprocess.PIPE, text=True)
    return twin, re.match(r"twin: (/dev/\S+) ", twin.stdout.readline()).group(1)


@pytest.mark.slow
def test_a_bridge_taking_voltages_and_a_device_refusing_them(tmp_path, capsys):
    volts = ["--command", "voltage", "--actuators", "robot", "--law", "pd", "--amplitude", "0.1", "--duration", "0.5",
             "--bridge-commands", "voltage"]
    twin, port = start_twin_command(tmp_path / "volts.log", "--command", "voltage", "--actuators", "robot")
    try:  # a voltage bridge (the twin started for voltages) takes them
        assert main(["run", "--device", f"serial:{port}", *volts, *PTY_MISSING, "--out", str(tmp_path / "ok")]) == 0
    finally:
        twin.terminate()
        twin.wait(10)
    assert re.search(r"\brefused=0\b", (tmp_path / "volts.log").read_text())
    twin, port = start_twin_command(tmp_path / "torque.log")
    try:  # a torque bridge refuses the first voltage COMMAND and says so: the run stops at the next reading
        status = main(["run", "--device", f"serial:{port}", *volts, "--out", str(tmp_path / "refused")])
    finally:
        twin.terminate()
        twin.wait(10)
    assert status == 5 and "kind_refused" in capsys.readouterr().err
    metrics = json.loads((tmp_path / "refused" / "metrics.json").read_text())
    assert metrics["stop"]["status"] == 5 and len(json.loads((tmp_path / "refused" / "timing.json").read_text())[
        "per_period"]["missed"]) <= 2  # the first COMMAND refused, the next reading stopped the run
    assert "refused a COMMAND of kind 2" in (tmp_path / "torque.log").read_text()


@pytest.mark.slow
def test_a_short_run_writes_simulates_files(tmp_path, capsys):
    out = tmp_path / "out"
    code, stdout, err = run_on_twin_pty(capsys, out, "--law", "pd", "--amplitude", "0.2", "--duration", "0.5")
    assert code == 0, err
    assert re.search(r"101 periods at 20\d\.\d Hz", stdout)
    trajectory = Trajectory.from_csv(out / "trajectory.csv")  # the format simulate writes and views replay
    assert len(trajectory) == 101 and trajectory.joint_names == ["waist", "shoulder", "elbow", "wrist_pitch"]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["stop"]["status"] == 0 and metrics["law"] == "pd" and set(metrics["joints"]) == set(
        trajectory.joint_names)
    assert (metrics["supervisor"]["max_missing_periods"], metrics["supervisor"]["max_late_periods"]) == (4, 10)
    timing = json.loads((out / "timing.json").read_text())
    assert len(timing["per_period"]["lateness_s"]) == 101
    assert (out / "response.png").is_file() and "ENABLE" in (out / "twin.log").read_text()
    assert main(["view", "--replay", str(out / "trajectory.csv"), "--html", str(tmp_path / "replay.html")]) == 0
    assert (tmp_path / "replay.html").stat().st_size > 10_000


@pytest.mark.parametrize("path, match", [("/dev/zero", "is not a regular file"), (".", "is a folder"),
                                         ("/nonexistent.csv", "no such file"), (__file__, "not a trajectory.csv")])
def test_view_replay_refuses_what_is_no_log(capsys, tmp_path, path, match):
    one_line_error(capsys, ["view", "--replay", path, "--html", str(tmp_path / "r.html")], match)


@pytest.mark.slow
@pytest.mark.parametrize("sig, status", [(signal.SIGTERM, 143), (signal.SIGINT, 130), (signal.SIGHUP, 129)])
def test_armlaws_twin_stopped_by_a_signal_gives_its_status_and_one_line(tmp_path, sig, status):
    log = tmp_path / "twin.log"
    twin = subprocess.Popen([sys.executable, "-m", "armlaws.lab.cli", "twin", "--for", "30", "--log", str(log)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert twin.stdout.readline().startswith("twin: /dev/")
    twin.send_signal(sig)
    _, err = twin.communicate(timeout=20)
    assert twin.returncode == status, err
    assert len(err.strip().splitlines()) == 1 and "armlaws twin: stopped by" in err, err
    assert "stopped by" in log.read_text() and " end: " in log.read_text()  # the log ended, outputs off
