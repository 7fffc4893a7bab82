"""Hostile input on a device run found by trying issue 30's examples again: a reference simulate
refuses, and a plant option beyond what the twin's plant integrates."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import cli, one_error

from armlaws.emu.loopback import LoopbackDevice
from armlaws.emu.twin import TwinSettings
from armlaws.hw import protocol, runtime
from armlaws.hw.calibration import Calibration
from armlaws.hw.realtime import VirtualClock
from armlaws.hw.supervisor import Supervisor
from armlaws.lab.device.twin_of import twin_for
from armlaws.lab.experiment import Experiment, build_reference, controller_stack, load_robot
from armlaws.sim.perturbations import PlantSettings

PERIOD = 0.005  # [s]


def test_a_reference_simulate_refuses_is_refused_on_a_device_in_the_same_words(capsys, tmp_path):
    """``--amplitude 30`` (meant in degrees) is refused before anything starts, as simulate refuses it
    (it ran on the twin, and the supervisor stopped it 10 ms in, exit 4)."""
    lines = {}
    for command in ("simulate", "run"):
        device = ["--device", "twin"] if command == "run" else []
        code, _, err = cli(capsys, command, *device, "--amplitude", "30", "--duration", "0.2",
                           "--out", str(tmp_path / command))
        assert code == 2, err
        lines[command] = one_error(err, command).split(": error: ", 1)[1]
        assert not (tmp_path / command / "metrics.json").exists()
    assert lines["run"] == lines["simulate"] and "write 30deg" in lines["run"]


def test_a_task_held_by_contact_forces_is_refused_on_a_device_without_resolve(capsys, tmp_path):
    """``--reference pick-place`` moved the twin's arm through the waypoints with no block and no jaws
    (exit 0): its block is held by the contact step, which the twin's plant has under ``--collisions
    resolve`` only (as simulate's; the task on the twin: ``test_run_pick_place``)."""
    out = tmp_path / "o"
    code, _, err = cli(capsys, "run", "--device", "twin", "--reference", "pick-place", "--out", str(out))
    assert code == 2
    assert one_error(err, "run").endswith("reference='pick-place' needs collisions='resolve' (the jaws hold the "
                                          "block by their contact forces)")
    assert not out.exists() or not any(out.iterdir())


def test_a_plant_that_diverges_is_a_fault_not_a_dead_twin(tmp_path):
    """A disturbance of 1e308 N m drives the twin's plant to NaN: the twin reports a FAULT with its
    outputs off and serves on (its child died with a ValueError traceback from a NaN count before)."""
    push = {"kind": "step", "joints": ["shoulder"], "start": 0.0, "duration": 1.0, "magnitude": 1e308}
    exp = Experiment(law="pd", amplitude=0.1, duration=0.2, plant=PlantSettings(collisions="off", disturbances=(push,)))
    robot = load_robot()
    cal = Calibration.of_robot(robot)
    reference = build_reference(exp, robot)
    clock = VirtualClock()
    twin = twin_for(exp, TwinSettings(priority=0), cal, log=tmp_path / "twin.log")
    stack = controller_stack(exp, robot, reference, None, sensor=(1.0 / cal.resolution(), "backward-difference"))
    result = runtime.run(LoopbackDevice(twin, clock), stack, reference, exp.duration, PERIOD,
                         Supervisor(robot, "torque", PERIOD), cal, clock=clock)
    assert result.status == runtime.EXIT_DEVICE and "fault" in result.reason
    assert twin.status & protocol.FAULT and np.all(np.isfinite(twin.q)) and np.all(np.isfinite(result.trajectory.q))
    assert "FAULT: the plant's state went non-finite" in (tmp_path / "twin.log").read_text()


@pytest.mark.parametrize("device", ["serial:/dev/null", "mk4:/dev/null"])
@pytest.mark.parametrize("argv, named", [
    (["--payload", "1"], "--payload: describes"),
    (["--q0", "0.1", "--viscous", "0.5"], "--viscous, --q0: describe"),
    (["--command", "position", "--servo-bandwidth", "12"], "--servo-bandwidth: describes"),
    (["--physics-dt", "0.0005"], "--physics-dt: describes"),
    (["--count-noise", "1", "--seed", "3"], "--seed, --count-noise: describe"),
])
def test_what_describes_the_twins_arm_is_refused_on_a_real_one(capsys, tmp_path, device, argv, named):
    """On a port (a bridge, the MK4) the arm is real: the options that describe an emulated one (its
    plant's effects, start, physics step, servo) would act on nothing, so they are refused by name
    before the port is opened (they were ignored)."""
    code, _, err = cli(capsys, "run", "--device", device, *argv, "--control-period", "0.2", "--out",
                       str(tmp_path / "out"))
    line = one_error(err, "run")
    assert code == 2 and named in line and f"on --device {device} the arm is the real one" in line, line
    assert not (tmp_path / "out").exists()
