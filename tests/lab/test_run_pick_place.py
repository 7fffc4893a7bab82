"""``armlaws run --device twin --reference pick-place --collisions resolve``: the gripper's channel on
the wire (``armlaws.hw.protocol`` version 3: GRIP and the opening in STATE), the twin's plant
stepped by ``simulate``'s contact step with the task's block and jaws, and the run's log with the
objects' poses and contact forces.

The task's runs go through the command line's whole path with the twin the command builds
(``twin_for``) reached in-process on a virtual clock (``armlaws.emu.loopback``), as
``test_run_shared_options`` does: deterministic, whatever the machine's load. On a pty in real
time the twin keeps up with the contact step on this machine in some runs only (docs/hardware.md
quotes its logs); ``test_the_twin_on_its_pty_serves_the_gripper_through_pyserial`` runs the
wire's own path (pyserial, the pty, the twin's process) at a period the load cannot decide.
"""

from __future__ import annotations

import dataclasses
import json
import time

import numpy as np
import pytest
from helpers import cli, one_error

from armlaws.emu.loopback import FrameHost, LoopbackDevice
from armlaws.emu.twin import RECORD, TwinSettings, delays_of_log
from armlaws.hw import protocol, runtime
from armlaws.hw.calibration import Calibration
from armlaws.hw.device import NOTHING_STARTED
from armlaws.hw.realtime import VirtualClock
from armlaws.hw.supervisor import LimitViolation, Supervisor
from armlaws.lab.device import registry as devices
from armlaws.lab.device.contact_record import MEASURED
from armlaws.lab.device.simulated import as_sensed
from armlaws.lab.device.twin_of import TWIN, twin_for
from armlaws.lab.experiment import Experiment, build_reference, controller_stack, load_robot
from armlaws.lab.experiment import run as simulate_experiment
from armlaws.sim.contact import pick_place
from armlaws.sim.loop import LoopSettings
from armlaws.sim.perturbations import PlantSettings
from armlaws.sim.references.pick_place import PickPlaceSettings
from armlaws.sim.trajectory import Trajectory

TASK = ["--reference", "pick-place", "--law", "mpc", "--collisions", "resolve"]
PERIOD = 0.005  # [s] the default control period
TRAVEL_UM = 65000  # [um] the jaws' travel, both together (urdf/ed7220c.toml [gripper.jaws])
# [m] the twin's placement against simulate's with the device's sensing (the calibration's encoders,
# the backward difference, the twin's measured delay): the twin's plant steps end at every frame's
# arrival (a REQUEST, a COMMAND and a GRIP each period) where simulate's keep the 1 ms grid, and its
# jaws follow the opening sampled each period where simulate's follow the schedule itself, so the
# two runs are not the same sums; measured 0.02 mm apart
AGREEMENT = 1e-4


def task_experiment(duration=7.5, **plant) -> Experiment:
    """The task as ``run`` makes it of ``TASK`` (a device's defaults: the backward difference, eq. (10)
    at the samples)."""
    return Experiment(law="mpc", reference="pick-place", duration=duration,
                      plant=PlantSettings(collisions="resolve", **plant),
                      loop=LoopSettings(linearize_at="control"))


# ------------------------------------------------------------------------------------------ the frames

def test_grip_and_the_version_3_state_round_trip_and_the_arms_frames_stay():
    assert protocol.parse_grip(protocol.grip_payload(20000)) == 20000
    assert protocol.grip_payload(20000) == b"\x20\x4e"  # uint16, little-endian
    state = protocol.parse_state(protocol.state_payload(7, protocol.ENABLED, [1, -2], switches=0, opening_um=49998))
    assert (state.version, state.counts, state.opening_um) == (3, (1, -2), 49998)
    # versions 1 and 2 as documented before: the same bytes, no opening
    assert protocol.state_payload(7, 1, [1, -2]) == bytes.fromhex("07000000" "0100" "02" "01000000" "feffffff")
    assert protocol.parse_state(protocol.state_payload(7, 1, [1], switches=1, homed=1)).opening_um is None
    with pytest.raises(ValueError, match="GRIP payload of 1 bytes; expected 2"):
        protocol.parse_grip(b"\x01")
    with pytest.raises(ValueError, match="GRIP opening 70000 um outside the frame's uint16 range"):
        protocol.grip_payload(70000)
    with pytest.raises(ValueError, match=r"expected 15 \(version 1\), 18 \(version 2\) or 20 \(version 3\)"):
        protocol.parse_state(protocol.state_payload(7, 1, [1, 2], switches=0, opening_um=1)[:-1])


def test_the_supervisor_checks_every_grip_in_the_jaws_travel():
    robot = load_robot()
    sup = Supervisor(robot, "torque", PERIOD, gripper_travel=0.065)
    assert sup.grip(0.0, 0.02) == 20000 and sup.grips_clipped == 0
    assert sup.grip(0.0, 0.08) == TRAVEL_UM and sup.grip(0.0, -0.01) == 0 and sup.grips_clipped == 2
    with pytest.raises(LimitViolation, match=r"the gripper's opening nan m at t=0\.500 s is not finite"):
        sup.grip(0.5, float("nan"))
    with pytest.raises(LimitViolation, match="this run drives no gripper"):
        Supervisor(robot, "torque", PERIOD).grip(0.0, 0.02)
    assert sup.summary()["grips_clipped"] == 2 and "gripper_travel_m" not in Supervisor(robot, "torque",
                                                                                         PERIOD).summary()


def _host(tmp_path, exp):
    twin = twin_for(exp, TwinSettings(priority=0), log=tmp_path / "twin.log")
    return twin, FrameHost(twin)


def test_the_twin_refuses_a_grip_it_cannot_act_on_in_one_log_line(tmp_path):
    twin, host = _host(tmp_path, task_experiment())
    state = host.send(protocol.ENABLE, protocol.enable_payload(PERIOD, protocol.PROTOCOL_VERSION), 0.01)
    assert state.version == 3 and state.opening_um == 50000  # open 50 mm, the task's open_mm
    host.send(protocol.GRIP, protocol.grip_payload(65535), 0.011)  # [um] the frame's most: beyond the 65 mm travel
    state = host.send(protocol.REQUEST, at=0.012)
    assert state.status & protocol.KIND_REFUSED and twin.counters["grips"] == 0
    # a corrupted GRIP (a bit of its payload flipped: its CRC fails) is rejected, not acted on
    frame = bytearray(protocol.encode(protocol.GRIP, 9, protocol.grip_payload(20000)))
    frame[5] ^= 0x04
    twin.receive(bytes(frame), 0.013)
    state = host.send(protocol.REQUEST, at=0.014)
    assert state.status & protocol.BAD_FRAME and twin.counters["grips"] == 0
    twin.close()
    log = (tmp_path / "twin.log").read_text()
    assert "refused a GRIP: 65535 um is beyond the jaws' travel, 65000 um" in log
    # a version-1 host gets version-1 STATEs and its GRIP is refused; a twin without jaws refuses any
    twin, host = _host(tmp_path, task_experiment())
    state = host.send(protocol.ENABLE, protocol.enable_payload(PERIOD), 0.01)
    assert state.version == 1 and state.opening_um is None
    host.send(protocol.GRIP, protocol.grip_payload(20000), 0.011)
    assert host.send(protocol.REQUEST, at=0.012).status & protocol.KIND_REFUSED
    twin.close()
    assert "refused a GRIP: the host declared protocol version 1 (GRIP is version 3's)" in \
        (tmp_path / "twin.log").read_text()
    twin, host = _host(tmp_path, Experiment(duration=0.1, plant=PlantSettings(collisions="off")))
    assert host.send(protocol.ENABLE, protocol.enable_payload(PERIOD, protocol.PROTOCOL_VERSION), 0.01).version == 1
    host.send(protocol.GRIP, protocol.grip_payload(20000), 0.011)
    assert host.send(protocol.REQUEST, at=0.012).status & protocol.KIND_REFUSED
    twin.close()
    assert "refused a GRIP: the twin's plant has no gripper" in (tmp_path / "twin.log").read_text()


def test_a_run_that_drives_a_gripper_stops_on_a_device_without_one(tmp_path):
    """The runtime's own check (status 5, one reason), for a caller that bypasses the CLI's refusal."""
    exp = Experiment(duration=0.1, plant=PlantSettings(collisions="off"), loop=LoopSettings(linearize_at="control"))
    robot = load_robot()
    reference = build_reference(exp, robot)
    cal = Calibration.of_robot(robot)
    twin = twin_for(exp, TwinSettings(priority=0), cal)
    clock = VirtualClock()
    stack = controller_stack(exp, robot, reference, None, sensor=(1.0 / cal.resolution(), "backward-difference"))
    result = runtime.run(LoopbackDevice(twin, clock), stack, reference, exp.duration, PERIOD,
                         Supervisor(robot, "torque", PERIOD, gripper_travel=0.065), cal, clock=clock,
                         gripper=lambda t: 0.05)
    assert result.status == runtime.EXIT_DEVICE
    assert result.reason == "loopback twin has no gripper channel (protocol version 3's GRIP); the run drives a gripper"
    assert not twin.enabled  # the safe stop's DISABLE: outputs off


# ------------------------------------------------------------------------------------------ the command

@pytest.mark.parametrize(("argv", "line"), [
    (["--device", "twin", "--reference", "pick-place"],
     "reference='pick-place' needs collisions='resolve' (the jaws hold the block by their contact forces)"),
    (["--device", "mk4:/dev/null", *TASK],
     "--reference pick-place drives the gripper's jaws on the protocol's GRIP channel, which --device "
     "mk4:/dev/null does not have (the twin has it: --device twin --collisions resolve)"),
    (["--device", "serial:/dev/null", *TASK], "which --device serial:/dev/null does not have"),
    (["--device", "serial:/dev/null", "--collisions", "resolve"],
     "--collisions resolve describes the twin's plant (--device twin); on --device serial:/dev/null the arm's "
     "contacts are the real ones (drop it)"),
    (["--device", "twin", "--collisions", "warn"], "the contact report is simulate's"),
])
def test_what_a_device_cannot_do_with_the_task_is_refused_in_one_line(capsys, tmp_path, argv, line):
    out = tmp_path / "o"
    code, _, err = cli(capsys, "run", *argv, "--out", str(out))
    assert code == 2, err
    assert line in one_error(err, "run")
    assert not out.exists() or not any(out.iterdir())


def test_the_task_on_an_arm_without_the_jaws_is_refused_in_one_line(capsys, tmp_path):
    arm = tmp_path / "my_arm.urdf"
    arm.write_text(load_robot().source_xml())
    code, _, err = cli(capsys, "run", "--device", "twin", *TASK, "--robot", str(arm), "--out", str(tmp_path / "o"))
    assert code == 2
    assert "the gripper's jaws are the bundled ED7220C's (ed7220c.urdf)" in one_error(err, "run")


def test_a_grip_beyond_the_jaws_travel_in_the_experiment_file_is_refused(capsys, tmp_path):
    spec = tmp_path / "task.toml"
    spec.write_text('reference = "pick-place"\nlaw = "mpc"\n[plant]\ncollisions = "resolve"\n[task]\ngrip_mm = 70\n')
    code, _, err = cli(capsys, "run", "--device", "twin", "--config", str(spec), "--out", str(tmp_path / "o"))
    assert code == 2
    assert "grip_mm" in one_error(err, "run") and "70" in one_error(err, "run")


@pytest.mark.slow
def test_the_twin_places_a_50_g_block_02_m_across_as_simulate_does(twin_here, capsys, tmp_path):
    out = tmp_path / "twin"
    code, stdout, err = cli(capsys, "run", "--device", "twin", *TASK, "--duration", "7.5", "--out", str(out))
    assert code == 0, err
    task = PickPlaceSettings()
    assert task.block_mass == 0.05  # [kg]
    assert np.linalg.norm(np.subtract(task.goal, task.start)) == pytest.approx(0.2, abs=1e-12)  # [m] across
    metrics = json.loads((out / "metrics.json").read_text())
    m = metrics["pick_place"]
    assert m["success"] and m["placement_error_m"] <= pick_place.PLACE_TOLERANCE, m
    assert m["slip_m"] <= pick_place.SLIP_TOLERANCE, m  # no slip in the carry: where the arm was
    assert m["slip_through_encoders_m"] <= pick_place.SLIP_TOLERANCE, m  # nor as the encoders saw it
    assert metrics["supervisor"]["gripper_travel_m"] == pytest.approx(0.065, abs=1e-12)
    assert metrics["supervisor"]["grips_clipped"] == 0
    # simulate with the same settings and the device's sensing and delay
    robot = load_robot()
    cal = Calibration.of_robot(robot)
    delay = delays_of_log(out / "twin.log")["p50"] * 1e-6
    sim = simulate_experiment(as_sensed(task_experiment(), cal, delay=delay)).metrics["pick_place"]
    assert sim["success"]
    apart = np.linalg.norm(np.subtract(m["block_end_m"], sim["block_end_m"]))
    assert apart <= AGREEMENT, f"the twin placed the block {apart * 1e3:.3f} mm from simulate's placement"
    # the log: simulate's contact columns at every period, and the opening the STATEs reported
    traj = Trajectory.from_csv(out / "trajectory.csv")
    assert len(traj) == 1501 and "contact_block_x_m" in traj.contact and "contact_jaw_left_force_n" in traj.contact
    assert (out / RECORD).is_file()
    measured, truth = traj.contact[MEASURED], traj.contact["contact_gripper_opening_m"]
    assert np.max(np.abs(measured - truth)) <= 0.5e-6 + 1e-12  # [m] the STATE's micrometres
    carry = (traj.t >= 1.5) & (traj.t <= 4.5)  # lift to place: the jaws held apart by the 30 mm block
    assert np.all(measured[carry] > 0.0299)
    np.testing.assert_allclose(measured[traj.t <= 1.15], 0.05, rtol=0.0, atol=0.5e-6)  # open until the close
    np.testing.assert_allclose(traj.contact["contact_block_fz_n"][1:100], 0.05 * 9.81, rtol=1e-3)  # at rest


class CutLine(LoopbackDevice):
    """The loopback twin whose line goes dead at ``CUT`` [s] of the run (a pulled cable, a twin that
    stopped answering): from then on no frame reaches it and none comes back, while the twin runs on
    its own clock (its watchdog sees the silence)."""

    CUT = 2.0  # [s] after the run's first reading: the block gripped (1.15 s) and half lifted (1.5-2.3 s)

    def _send(self, kind, payload=b""):
        if self._t0 is not None and self._now() > self.CUT:
            self.twin.tick(self._now())
            return None
        return super()._send(kind, payload)

    def close(self):  # the twin runs on past the host's end, for its watchdog's 3 periods and one more
        self.twin.tick(self._now() + (protocol.WATCHDOG_PERIODS + 1) * PERIOD)
        super().close()


@pytest.mark.slow
def test_the_line_cut_mid_grasp_stops_the_run_in_one_line_and_the_twin_turns_its_outputs_off(monkeypatch, capsys,
                                                                                            tmp_path):
    real_kind, real_run = devices.device_kind, runtime.run
    made = {}

    def open_cut(request):
        request.out.mkdir(parents=True, exist_ok=True)
        twin = twin_for(request.experiment, dataclasses.replace(request.twin, priority=0), request.calibration,
                        log=request.out / "twin.log")
        made["twin"] = twin
        return CutLine(twin, VirtualClock()), (lambda: NOTHING_STARTED), {"twin": {"in_process": True}}

    here = dataclasses.replace(TWIN, open=open_cut)
    monkeypatch.setattr(devices, "device_kind", lambda name: here if name == "twin" else real_kind(name))
    monkeypatch.setattr(runtime, "run", lambda device, *a, **kw: real_run(device, *a, clock=device.clock, **kw))
    out = tmp_path / "cut"
    code, _, err = cli(capsys, "run", "--device", "twin", *TASK, "--duration", "7.5", "--out", str(out))
    assert code == runtime.EXIT_DEVICE == 5
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert lines[0].startswith("armlaws run: stopped: no reading from the device for 2 periods in a row at t=2.0")
    twin = made["twin"]
    assert not twin.enabled and twin.counters["watchdog"] == 1  # the twin's watchdog: outputs off
    assert "watchdog: no valid COMMAND" in (out / "twin.log").read_text()
    # the run's files up to the stop, with the twin's record; the block held up in the jaws, which hold
    # (outputs off: the brake holds the arm, the jaws keep their opening)
    traj = Trajectory.from_csv(out / "trajectory.csv")
    assert 1.98 < traj.t[-1] < 2.02 and "contact_block_z_m" in traj.contact
    assert traj.contact["contact_block_z_m"][-1] > 0.02  # [m] lifted off the table (its centre 0.015 m on it)
    opening = float(np.sum(twin.contact.q[twin.gripper.q_index]))
    assert opening == pytest.approx(0.030, abs=5e-5)  # [m] the 30 mm block between the jaws
    block = twin.contact.scene.object_pose(twin.contact.q, 0)
    # still up: the last COMMAND held until the watchdog (3 periods) lifted it 2 mm more, then the brake
    assert traj.contact["contact_block_z_m"][-1] < block[2] < traj.contact["contact_block_z_m"][-1] + 0.003


@pytest.mark.slow
def test_the_twin_on_its_pty_serves_the_gripper_through_pyserial(tmp_path):
    """The wire's own path (pyserial, the pty, the twin's process): ENABLE answered in version 3 with
    the opening, GRIPs acted on, one beyond the travel refused; at a 0.1 s period, so the machine's
    load does not decide it (the run in real time: docs/hardware.md)."""
    import pinocchio as pin

    from armlaws.emu.process import DeviceProcess
    from armlaws.hw.device import Command
    from armlaws.hw.serial_device import SerialDevice

    exp = task_experiment()
    log = tmp_path / "twin.log"
    child = DeviceProcess(lambda: twin_for(exp, TwinSettings(), log=log), name="twin")
    robot = load_robot()
    cal = Calibration.of_robot(robot)
    device = SerialDevice(child.port, robot.nv, name="twin")
    period = 0.1  # [s]
    try:
        device.connect()
        device.enable(period)
        assert device.version == 3 and device.has_gripper()
        sample = device.read()
        assert sample.opening == pytest.approx(0.050, abs=1e-6)  # [m] open: the task's 50 mm
        q = cal.to_q(sample.counts)
        hold = Command("torque", pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q))
        openings = []
        for _ in range(8):  # 0.8 s: the jaws close on nothing (the arm starts above the block)
            device.write(hold)
            device.write_grip(20000)
            time.sleep(period)
            openings.append(device.read().opening)
        assert openings[-1] == pytest.approx(0.020, abs=2e-4), openings  # [m] at the 20 mm set
        device._send(protocol.GRIP, protocol.grip_payload(65535))  # past the supervisor, as a buggy host would
        device.write(hold)
        time.sleep(0.02)
        assert device.read().status & protocol.KIND_REFUSED
        device.disable()
    finally:
        device.close()
        child.stop()
    text = log.read_text()
    assert "refused a GRIP: 65535 um is beyond the jaws' travel, 65000 um" in text
    assert "DISABLE: outputs off" in text


def test_a_malformed_grip_is_a_bad_frame_and_logged(tmp_path):
    twin, host = _host(tmp_path, task_experiment())
    host.send(protocol.ENABLE, protocol.enable_payload(PERIOD, protocol.PROTOCOL_VERSION), 0.01)
    host.send(protocol.GRIP, b"\x20", 0.011)  # one byte: its CRC right, its payload short
    assert host.send(protocol.REQUEST, at=0.012).status & protocol.BAD_FRAME and twin.counters["grips"] == 0
    twin.close()
    assert "malformed GRIP frame: GRIP payload of 1 bytes; expected 2" in (tmp_path / "twin.log").read_text()


def test_objects_on_the_twin_are_in_the_runs_log_and_an_unreadable_record_is_one_warning(twin_here, capsys,
                                                                                        tmp_path, monkeypatch):
    block = "block:mass=0.05:size=0.03,0.03,0.03:friction=0.5:position=0.3,0.2,0.015"
    argv = ["--collisions", "resolve", "--object", block, "--amplitude", "0.1", "--duration", "0.3"]
    out = tmp_path / "objects"
    code, _, err = cli(capsys, "run", "--device", "twin", *argv, "--out", str(out))
    assert code == 0, err
    traj = Trajectory.from_csv(out / "trajectory.csv")
    np.testing.assert_allclose(traj.contact["contact_block0_fz_n"][1:], 0.05 * 9.81, rtol=1e-3)  # at rest: m g
    np.testing.assert_allclose(traj.contact["contact_block0_z_m"], 0.015, atol=1e-9)
    # a record that cannot be read (a truncated file): the run's files all the same, one warning line
    from armlaws.emu import twin as twin_module

    def truncated(self):
        self.record_path.write_bytes(b"PK\x03\x04")
    monkeypatch.setattr(twin_module.Twin, "write_record", truncated)
    out = tmp_path / "broken"
    code, _, err = cli(capsys, "run", "--device", "twin", *argv, "--out", str(out))
    assert code == 0
    warned = [line for line in err.strip().splitlines() if "contact record" in line]
    assert warned == [f"armlaws run: warning: the twin's contact record {str(out / RECORD)!r} cannot be read: File "
                      "is not a zip file; the run's files have no contact columns"] and "Traceback" not in err
    assert (out / "trajectory.csv").is_file() and not Trajectory.from_csv(out / "trajectory.csv").contact


@pytest.mark.slow
@pytest.mark.xdist_group("wall-clock")  # a twin keeping time on a pty
def test_the_twin_killed_during_the_task_is_one_line_and_exit_5(capsys, tmp_path):
    """The twin's process SIGKILLed 0.1 s into the task (its jaws commanded every period, long before the
    grasp, whose contact steps the twin cannot always keep in real time): the run stops with exit status
    5 in one line, its files written (no contact columns: a killed twin leaves no record), no traceback."""
    import os
    import re
    import signal
    import threading

    out = tmp_path / "killed"
    killed = {}

    def kill_after_enable():
        log, deadline = out / "twin.log", time.monotonic() + 60
        while not (log.is_file() and "ENABLE" in log.read_text()):
            if time.monotonic() > deadline:
                return
            time.sleep(0.02)
        time.sleep(0.1)
        pid = int(re.search(r"twin \(pid (\d+)\)", log.read_text()).group(1))
        killed["at"] = time.monotonic()
        os.kill(pid, signal.SIGKILL)

    thread = threading.Thread(target=kill_after_enable, daemon=True)
    thread.start()
    code, _, err = cli(capsys, "run", "--device", "twin", *TASK, "--duration", "3", "--out", str(out))
    thread.join(5)
    assert code == runtime.EXIT_DEVICE == 5
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("armlaws run: stopped: ") and "Traceback" not in err
    metrics = json.loads((out / "metrics.json").read_text())
    assert "at" in killed and killed["at"] < metrics["stop"]["monotonic_s"]  # the kill stopped it
    assert "pick_place" not in metrics and not (out / RECORD).exists()
    assert not Trajectory.from_csv(out / "trajectory.csv").contact
