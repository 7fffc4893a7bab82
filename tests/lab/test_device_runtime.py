"""The runtime on the twin over a pseudo-terminal: a clean run, and the faults of the issue.

Each run is short (1-2 s of wall clock); the twin is a forked process, so every test here is
marked slow. Timing figures on this shared machine vary with its load: the tests check what the
design guarantees (statuses, logs, bounds in periods), the benchmark measures the rest.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace

import numpy as np
import psutil
import pytest
from helpers import PTY_MAX_MISSING, PTY_MISSING, run_on_twin_pty, unless_stalled

from armlaws.emu.loopback import LoopbackDevice
from armlaws.emu.process import DeviceProcess
from armlaws.emu.twin import TwinSettings, delays_of_log
from armlaws.hw import runtime
from armlaws.hw.calibration import Calibration
from armlaws.hw.realtime import VirtualClock
from armlaws.hw.serial_device import SerialDevice
from armlaws.hw.supervisor import Supervisor, SupervisorSettings
from armlaws.lab.cli.app import main
from armlaws.lab.device.simulated import as_sensed, figures_through
from armlaws.lab.device.twin_of import twin_for
from armlaws.lab.experiment import Experiment, build_reference, controller_stack, joint_metrics, load_robot
from armlaws.lab.experiment import run as simulate_experiment
from armlaws.sim.actuators.build import actuator
from armlaws.sim.loop import LoopSettings
from armlaws.sim.perturbations import PlantSettings
from armlaws.sim.trajectory import Trajectory

pytestmark = pytest.mark.slow
PERIOD = 0.005  # [s]
STEP = 0.3  # [rad] a step the physical arm takes without reaching a stop or its motors' envelope
PLANT = PlantSettings(joint_limits="enforce", collisions="off")


def experiment(duration=1.5, law="mpc"):
    return Experiment(law=law, reference="step", amplitude=STEP, duration=duration, plant=PLANT,
                      loop=LoopSettings(control_period=PERIOD, linearize_at="control"))


def start_twin(tmp_path, exp, **twin):
    log = tmp_path / "twin.log"
    return DeviceProcess(lambda: twin_for(exp, TwinSettings(**twin), log=log)), log


def device_stack(exp, robot, reference, cal, estimator="backward-difference"):
    """The controller stack ``armlaws run`` builds for a device: the calibration's encoders."""
    return controller_stack(exp, robot, reference, None, sensor=(1.0 / cal.resolution(), estimator))


def run_on(port, exp):
    """``exp`` on the device at ``port``, with the pty's tolerance for missing readings (``PTY_MAX_MISSING``)."""
    robot = load_robot()
    reference = build_reference(exp, robot)
    cal = Calibration.of_robot(robot)
    supervisor = Supervisor(robot, "torque", PERIOD, SupervisorSettings(max_missing=PTY_MAX_MISSING))
    return runtime.run(SerialDevice(port, robot.nv), device_stack(exp, robot, reference, cal), reference,
                       exp.duration, PERIOD, supervisor, cal)


def run_on_a_twin(tmp_path, exp, **twin):
    """``exp`` by ``run_on`` on a fresh twin (``start_twin``), made once more, on another fresh twin
    and log, after a stall (``unless_stalled``): (the run, the twin's log)."""
    runs = []

    def attempt(n):
        folder = tmp_path / f"try{n}"
        folder.mkdir()
        device, log = start_twin(folder, exp, **twin)
        try:
            result = run_on(device.port, exp)
        finally:
            device.stop()
        runs.append((result, log))
        return result.status, "", result.reason or ""

    unless_stalled(attempt)
    return runs[-1]


def assert_follows(ours, sim, cal, amplitude: float) -> list:
    """A run on the twin follows simulate: ``ours`` its step figures (joint -> figures), ``sim``
    simulate's run with the same sensing and the delay the twin measured, ``amplitude`` [rad] the
    step. Each 0-100 % rise and settling time within 5 %, each overshoot within 1 pp. A peak time
    is the first sample at the top count, and a top stays within one count for several samples
    (the wrist pitch's, at a 0.3 rad MPC step, for 0.10-0.13 s: its first sample there moves by 35
    ms run to run): it is held to 5 % (or one control period) of the span of simulate's samples
    within one count of its peak. For a joint that overshoots by at most 2.5 counts, the rise and
    the peak time are decided by one count and are not compared (its settling time and overshoot
    are): those joints are returned."""
    same = figures_through(sim, cal)
    seen = cal.to_q(cal.to_counts(sim.trajectory.q))  # simulate's positions as the encoders read them
    count = dict(zip(ours, cal.resolution(), strict=True))  # [rad]
    uncompared = []
    for j, joint in enumerate(ours):
        top = sim.trajectory.t[seen[:, j] >= seen[:, j].max() - count[joint] * 1.001]  # within a count of the peak
        if same[joint]["overshoot_pct"] / 100 * amplitude / count[joint] > 2.5:
            keys = ("rise_time_0_100_s", "peak_time_s")
        else:
            keys = ()
            uncompared.append(joint)
        for key in (*keys, "settling_time_5pct_s"):
            a, b = ours[joint][key], same[joint][key]
            if key == "peak_time_s":
                tol = max(0.05 * b, PERIOD + 1e-9)
                assert top.min() - tol <= a <= top.max() + tol, (joint, key, a, b, top.min(), top.max())
            else:
                assert abs(a - b) <= 0.05 * b, (joint, key, a, b)
        assert abs(ours[joint]["overshoot_pct"] - same[joint]["overshoot_pct"]) < 1.0, joint  # [pp]
    return uncompared


class after_enable(threading.Thread):  # noqa: N801 - used as a function
    """Call ``action()`` 0.3 s after the twin's log shows the run's ENABLE (whatever the start-up took)."""

    def __init__(self, log, action):
        super().__init__(daemon=True)
        self.log, self.action, self.cancelled = log, action, False
        self.start()

    def run(self):
        deadline = time.monotonic() + 60
        while not (self.log.is_file() and "ENABLE" in self.log.read_text()):
            if self.cancelled or time.monotonic() > deadline:
                return
            time.sleep(0.02)
        time.sleep(0.3)
        if not self.cancelled:
            self.action()

    def cancel(self):
        self.cancelled = True


def counters(log) -> dict:
    line = [x for x in log.read_text().splitlines() if " end: " in x][-1]
    return {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", line)}


def test_a_clean_run_follows_simulate(tmp_path):
    exp = experiment()
    result, log = run_on_a_twin(tmp_path, exp)
    assert result.status == runtime.EXIT_DONE, result.reason
    assert len(result.trajectory) == round(exp.duration / PERIOD) + 1
    c = counters(log)
    assert c["commands"] >= len(result.trajectory) and c["watchdog"] == 0
    sim = simulate_experiment(exp).trajectory
    # the same law on the same plant: the twin's counts (3.6e-4 rad) and a fraction of a period
    # of transport keep the responses within a few hundredths of a radian
    assert np.max(np.abs(result.trajectory.q - sim.q)) < 0.03


def stepped_in_process(exp):
    """(q, tau) per control period of ``exp`` on a twin stepped here, with no line and no clock:
    each period advanced to its control instant, the law reading the true state there and its
    torque acting at once."""
    robot = load_robot()
    reference = build_reference(exp, robot)
    twin = twin_for(exp, TwinSettings(physics_dt=exp.loop.physics_dt, priority=0))
    motors = actuator(exp.actuators, robot, exp.loop.physics_dt)
    controller = controller_stack(exp, robot, reference, motors)  # the true state: no estimator
    n = round(exp.duration / PERIOD) + 1
    q_ref = reference.sample(np.arange(n) * PERIOD, twin.q.copy())
    controller.reset(twin.q.copy(), np.zeros(robot.nv))
    twin.enabled = True
    qs, taus = [], []
    try:
        for k in range(n):
            t = k * PERIOD
            twin.advance(t)
            q, v = twin.q.copy(), twin.v.copy()
            tau = controller.torque_for(q, v, controller.update(t, q, v, q_ref[k]))
            twin.pending.append((t, tau, t))
            qs.append(q)
            taus.append(tau)
    finally:
        twin.close()
    return np.array(qs), np.array(taus)


@pytest.mark.parametrize("actuators", [None, "robot"])
def test_the_twins_physics_is_simulates_when_nothing_is_in_between(actuators):
    exp = replace(experiment(duration=1.0), actuators=actuators)  # ideal torques, or the DC motors
    q, tau = stepped_in_process(exp)
    theirs = simulate_experiment(exp).trajectory
    # the same plant and the same semi-implicit Euler, elementwise both (the twin in Python, simulate in its stepper)
    assert np.max(np.abs(q - theirs.q)) < 1e-12
    assert np.max(np.abs(tau - theirs.tau)) < 1e-9


def test_voltage_commands_on_the_twin_follow_simulate_with_voltage_commands(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["--law", "mpc", "--amplitude", str(STEP), "--duration", "1.5", "--linearize-at", "control",
            "--command", "voltage", "--actuators", "robot", "--joint-limits", "enforce", "--collisions", "off"]
    code, _, err = run_on_twin_pty(capsys, out, *argv)
    assert code == 0, err
    log = (out / "twin.log").read_text()
    assert "voltage commands" in log and re.search(r"\brefused=0\b", log)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["device"]["command"] == "voltage"
    # the supervisor bounds volts by the motors' supply (urdf/ed7220c.toml: 12 V)
    assert metrics["supervisor"]["command_limit"] == [12.0] * 4
    robot = load_robot()
    exp = replace(experiment(duration=1.5), actuators="robot")
    exp = replace(exp, sensing=replace(exp.sensing, interface="voltage"))
    delay = delays_of_log(out / "twin.log")["p50"] * 1e-6
    cal = Calibration.of_robot(robot)
    # the same figures as simulate --command voltage
    sim = simulate_experiment(as_sensed(exp, cal, delay=delay, physics_dt=1e-4))
    assert assert_follows(metrics["joints"], sim, cal, STEP) == []


def test_position_set_points_on_the_twin_and_a_servo_too_fast_for_the_supervisor(tmp_path):
    """The outer law u_c = r (PD without gains): the reference itself as the set-point, on the twin
    in-process (the pty's runs of the same command are the tests below)."""
    exp = replace(experiment(duration=3.0, law="pd"), amplitude=0.05, law_params={"kp": 0.0, "kd": 0.0})
    exp = replace(exp, sensing=replace(exp.sensing, interface="position"))
    result, _, cal, _ = loopback_run(exp, 0.00065)
    assert result.status == runtime.EXIT_DONE, result.reason
    # the arm's own servo (its integral: gravity loads the shoulder and elbow) holds every joint at the
    # set-point, to two counts
    q = result.trajectory.q
    assert np.all(np.abs(q[-1] - 0.05) <= 2 * cal.resolution() + 1e-12), q[-1]
    # a 0.3 rad step as set-points: the servo (bandwidth 20 rad/s) drives the waist past its 3 rad/s limit
    result, _, _, _ = loopback_run(replace(exp, amplitude=0.3, duration=1.0), 0.00065, log=tmp_path / "large.log")
    assert result.status == runtime.EXIT_LIMIT and "past its limit 3 rad/s" in result.reason, result.reason
    assert "DISABLE: outputs off" in (tmp_path / "large.log").read_text()  # stopped safely


def loopback_run(exp, delay: float, log=None):
    """``exp`` on its twin in-process on a virtual clock (``armlaws.emu.loopback``): each command acting
    ``delay`` [s] plus its bytes' time on the line after its sample, deterministic, in no wall time;
    the twin's log in the file ``log`` if given. Returns (the run, its figures, the calibration, the
    twin's median delay from a sample to the command after it acting [s])."""
    robot = load_robot()
    cal = Calibration.of_robot(robot)
    reference = build_reference(exp, robot)
    kind = exp.sensing.interface
    motors = actuator(exp.actuators, robot, exp.loop.physics_dt)
    clock = VirtualClock()
    twin = twin_for(exp, TwinSettings(delay=delay, priority=0), cal, log=log)
    device = LoopbackDevice(twin, clock)
    stack = controller_stack(exp, robot, reference, motors, sensor=(1.0 / cal.resolution(), "backward-difference"))
    supervisor = Supervisor(robot, kind, PERIOD, calibration=cal)
    result = runtime.run(device, stack, reference, exp.duration, PERIOD, supervisor, cal, kind=kind, clock=clock)
    measured = float(np.median(np.frombuffer(twin.delays)))
    return result, joint_metrics(result.trajectory, reference, robot.limits.effort), cal, measured


def test_an_outer_law_through_position_set_points_follows_simulate_with_the_same_delay():
    """The controller stack ``simulate --command position`` steps, on a device: the outer PD's u_c,
    in whole counts, to the twin's servo (which reads the same encoders), each set-point acting
    about 0.9 ms after its sample; against simulate with the same sensing and the delay measured."""
    delay = 0.00065  # [s] and the COMMAND's 0.25 ms on the line: about what the pty twin measures at 5 ms
    exp = replace(experiment(duration=3.0, law="pd"), amplitude=0.1, law_params={"kp": 1.0, "kd": 0.0})
    exp = replace(exp, sensing=replace(exp.sensing, interface="position"))
    result, ours, cal, delay = loopback_run(exp, delay)
    assert result.status == runtime.EXIT_DONE, result.reason
    assert result.timing["deadline_misses"] == 0 and len(result.trajectory) == 601
    same = figures_through(simulate_experiment(as_sensed(exp, cal, delay=delay, physics_dt=1e-4)), cal)
    for joint in ours:  # simulate --command position's figures, within 5 %
        for key in ("rise_time_0_100_s", "peak_time_s", "settling_time_5pct_s"):
            assert ours[joint][key] == pytest.approx(same[joint][key], rel=0.05), (joint, key)
        assert abs(ours[joint]["overshoot_pct"] - same[joint]["overshoot_pct"]) < 1.0, joint  # [pp]


@pytest.mark.parametrize("gains, law_params, amplitude", [
    (["--kp", "1", "--kd", "0"], {"kp": 1.0, "kd": 0.0}, 0.12),
    ([], {}, 0.1),  # the PD's defaults through the servo (kp = kd = 0: the servo's own step)
])
def test_an_outer_law_through_position_set_points_on_the_twin_follows_simulate_with_its_delay(
        tmp_path, capsys, gains, law_params, amplitude):
    """``armlaws run --device twin --command position --law pd`` (the twin on a pty, in wall-clock
    time) against ``simulate --command position`` with the same sensing and the delay the twin
    measured (``assert_follows``).

    The 0-100 % rise and the peak time of a joint that overshoots by at most two counts are decided
    by one count: the wrist pitch creeps to its set-point and tops it by 1-2 counts, so its first
    maximum lies anywhere on a flat top (peak times 1.4 or 2.2 s, rise times 0.18 or 1.1 s, run to
    run): for such a joint those two are not compared (its settling time and overshoot are; its
    10-90 % rise, 15 samples, moves by one sample, 6.7 %, run to run). (At 0.15 rad the elbow's
    peak speed, 3.0 rad/s, meets the supervisor's limit.)"""
    out = tmp_path / "out"
    argv = ["--law", "pd", *gains, "--amplitude", str(amplitude), "--duration", "3", "--linearize-at",
            "control", "--command", "position", "--joint-limits", "enforce", "--collisions", "off"]
    code, _, err = run_on_twin_pty(capsys, out, *argv)
    assert code == 0, err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["device"]["command"] == "position" and metrics["law"] == "pd"
    assert metrics["experiment"]["law_params"] == ({"kp": 1.0, "kd": 0.0} if gains else {"kp": 0.0, "kd": 0.0})
    exp = replace(experiment(duration=3.0, law="pd"), amplitude=amplitude, law_params=law_params)
    exp = replace(exp, sensing=replace(exp.sensing, interface="position"))
    robot = load_robot()
    reference = build_reference(exp, robot)
    ours = joint_metrics(Trajectory.from_csv(out / "trajectory.csv"), reference, robot.limits.effort)
    delay = delays_of_log(out / "twin.log")["p50"] * 1e-6  # [s] from a sample to its set-point acting
    cal = Calibration.of_robot(robot)
    sim = simulate_experiment(as_sensed(exp, cal, delay=delay, physics_dt=1e-4))
    assert assert_follows(ours, sim, cal, amplitude) in ([], ["wrist_pitch"])


def test_one_percent_corrupted_frames_are_counted_and_the_run_goes_on(tmp_path):
    exp = experiment()
    result, log = run_on_a_twin(tmp_path, exp, corrupt=0.01, seed=3)
    assert result.status == runtime.EXIT_DONE, result.reason
    c = counters(log)
    assert c["corrupted_out"] + c["corrupted_in"] > 0
    assert c["rejected_in"] == c["corrupted_in"]  # what the twin received corrupted, it rejected
    # what it sent corrupted, the runtime rejected (or, a LEN byte hit, waited for in vain)
    assert result.counters["frames_rejected"] + result.counters["timeouts"] >= c["corrupted_out"]
    robot = load_robot()
    reference = build_reference(exp, robot)
    ours = joint_metrics(result.trajectory, reference, robot.limits.effort)
    delay = delays_of_log(log)["p50"] * 1e-6  # [s] the twin's median from a sample to its command acting
    cal = Calibration.of_robot(robot)
    sim = simulate_experiment(as_sensed(exp, cal, delay=delay, physics_dt=1e-4))
    assert assert_follows(ours, sim, cal, STEP) == []  # against simulate with the same sensing and delay


def test_twin_killed_mid_run_stops_within_three_periods_with_its_status_and_log(tmp_path, capsys):
    exp = experiment(duration=3.0)
    twin, log = start_twin(tmp_path, exp)
    killed = {}

    def kill():
        killed["at"] = time.monotonic()
        os.kill(twin.pid, signal.SIGKILL)

    timer = after_enable(log, kill)
    out = tmp_path / "out"
    try:
        status = main(["run", "--device", f"serial:{twin.port}", "--law", "mpc", "--amplitude", str(STEP),
                       "--duration", "3", "--linearize-at", "control", "--out", str(out)])
    finally:
        timer.cancel()
        twin.stop()
    assert status == runtime.EXIT_DEVICE == 5
    metrics = json.loads((out / "metrics.json").read_text())
    reason = metrics["stop"]["reason"]
    # A killed process closes its end of the pty only once its memory is torn down (20-40 ms here):
    # the runtime stops before, at the second period in a row without a reply (each asked twice,
    # waited for 0.75 of a period): one logged, the second stops the run at its read, at most 2.75
    # periods after the last reply.
    assert metrics["stop"]["status"] == 5 and ("2 periods in a row" in reason or "the port failed" in reason)
    fresh = json.loads((out / "timing.json").read_text())["per_period"]["fresh"]
    if "2 periods in a row" in reason:
        assert fresh[-2:] == [1, 0]
    # Counted in the runtime's own schedule (its periods start at t_start + k PERIOD), not in wall time: the
    # kill's thread may wait for the GIL between reading the clock and os.kill, and the loop's wake-ups are late
    # on a loaded machine by what timing.json records; neither moves the stop to a later period.
    timing = json.loads((out / "timing.json").read_text())
    t_start = metrics["stop"]["monotonic_s"] - timing["wall_s"]
    killed_in = int((killed["at"] - t_start) // PERIOD)
    stopped_in = timing["periods"]  # the period whose read stopped the run (it is not logged)
    assert 0 <= killed_in and stopped_in - killed_in <= 3, (killed_in, stopped_in)
    assert (out / "trajectory.csv").is_file() and (out / "timing.json").is_file()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "exit status 5" in err[0]


def test_port_closed_one_line_and_a_safe_stop(tmp_path, capsys):
    exp = experiment(duration=3.0)
    twin, log = start_twin(tmp_path, exp)
    timer = after_enable(log, lambda: os.kill(twin.pid, signal.SIGTERM))  # the twin closes its end
    try:
        status = main(["run", "--device", f"serial:{twin.port}", "--law", "pd", "--amplitude", str(STEP),
                       "--duration", "3", *PTY_MISSING, "--out", str(tmp_path / "out")])
    finally:
        timer.cancel()
        twin.stop()
    assert status == 5
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the port failed" in err[0], err
    assert "stopped by SIGTERM" in log.read_text()


def run_in_a_process(out, stderr):
    """``armlaws run --device twin`` (PD, 20 s) in a child process, 0.3 s after its twin logged ENABLE:
    (the process, the twin's log, the twin's processes)."""
    proc = subprocess.Popen([sys.executable, "-m", "armlaws.lab.cli", "run", "--device", "twin", "--law", "pd",
                             "--amplitude", str(STEP), "--duration", "20", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=stderr, text=True)
    log = out / "twin.log"
    try:
        deadline = time.monotonic() + 60
        while not (log.is_file() and "ENABLE" in log.read_text()):
            assert time.monotonic() < deadline and proc.poll() is None, "the run did not start"
            time.sleep(0.05)
        time.sleep(0.3)
        return proc, log, psutil.Process(proc.pid).children()
    except BaseException:
        proc.kill()
        raise


def test_runtime_sigkilled_the_twins_watchdog_turns_outputs_off(tmp_path):
    proc, log, twins = run_in_a_process(tmp_path / "out", subprocess.DEVNULL)
    try:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        deadline = time.monotonic() + 5
        while "watchdog: no valid COMMAND" not in log.read_text():
            assert time.monotonic() < deadline, log.read_text()
            time.sleep(0.05)
    finally:
        if proc.poll() is None:
            proc.kill()
    silent = float(re.search(r"no valid COMMAND for ([\d.]+) ms", log.read_text()).group(1))
    # 3 periods of 5 ms, and the twin's wake-up after it (its select timeout aims at the instant)
    assert 15.0 <= silent <= 15.0 + 2.0
    gone = [p for p in twins if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
    deadline = time.monotonic() + 2.0
    while gone and time.monotonic() < deadline:
        time.sleep(0.05)
        gone = [p for p in gone if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
    assert not gone, "the twin outlived the runtime"
    # its own safe state first, then its end: the orphan's exit waited for the watchdog's outputs off
    lines = [line.split(" s  ", 1)[1] for line in log.read_text().splitlines()]
    ended = lines.index("the process that started it ended, and the outputs are off: serving stops")
    assert lines[ended - 1].startswith("watchdog: no valid COMMAND") and lines[ended + 1].startswith("end: ")


@pytest.mark.parametrize("sig, status, again", [(signal.SIGTERM, 143, False), (signal.SIGINT, 130, False),
                                               (signal.SIGHUP, 129, False), (signal.SIGTERM, 143, True)])
def test_sigterm_and_ctrl_c_stop_safely_with_their_status(tmp_path, sig, status, again):
    """Every stop signal writes the same files; a second SIGTERM during the cleanup interrupts nothing.
    A run the machine stalled into a timing stop before the signal is made once more (``unless_stalled``)."""
    runs = []

    def attempt(n):
        out = tmp_path / f"out{n}"
        proc, log, twins = run_in_a_process(out, subprocess.PIPE)
        try:
            proc.send_signal(sig)
            if again:
                time.sleep(0.005)
                proc.send_signal(signal.SIGTERM)
            code = proc.wait(20)
        finally:
            if proc.poll() is None:
                proc.kill()
        err = proc.stderr.read()
        runs.append((out, log, twins))
        return code, "", err

    code, _, err = unless_stalled(attempt)
    assert code == status, err
    out, log, twins = runs[-1]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["stop"]["status"] == status
    assert {"trajectory.csv", "metrics.json", "timing.json", "response.png"} <= {f.name for f in out.iterdir()}
    text = log.read_text()
    assert text.index("DISABLE") < text.index("stopped by SIGTERM")  # disabled by the runtime, then ended
    assert len(err.strip().splitlines()) == 1
    assert not [p for _, _, ts in runs for p in ts if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
