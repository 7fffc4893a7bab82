"""The gripper's opening on any reference: ``--gripper MM|T:MM,...`` (``Experiment.gripper``,
``gripper = ...`` in an experiment file), in mm on the user's side.

Checks: locked by default (no jaw columns in the log, the paper's rigid gripper); commanded on a
step reference, the jaws close from 50 to 20 mm no faster than their motors' no-load speed
(0.05 m/s a jaw: the opening at most 0.1 m/s) and settle on the command (within 0.05 mm); from
an experiment file the same; refused in one line (exit 2) without ``--collisions resolve``, on a
robot without the jaws, beyond their 65 mm travel, on the pick-place task (which drives the jaws
itself), and for a schedule that is not one.
"""

from __future__ import annotations

import numpy as np
import pytest

from armlaws.core.errors import ConfigError
from armlaws.lab.cli import main
from armlaws.lab.experiment import Experiment, run
from armlaws.sim.contact.gripper import OpeningSchedule, parse_opening
from armlaws.sim.trajectory import Trajectory

SPEED = 0.05  # [m/s] each jaw's no-load speed (urdf/ed7220c.toml [gripper.jaws], the URDF's velocity limit)


def _cli(capsys, tmp_path, *argv):
    try:
        code = main(["simulate", "--duration", "1.0", "--out", str(tmp_path / "out"), *argv])
    except SystemExit as exc:  # argparse refuses an option's value itself, with status 2
        code = exc.code
    return code, capsys.readouterr().err.strip().splitlines()


def test_the_gripper_is_locked_by_default():
    result = run(Experiment(duration=0.1, plant={"collisions": "resolve"}))
    assert result.experiment.gripper is None
    assert not [k for k in result.trajectory.contact if "jaw" in k or "gripper" in k]


def test_commanded_on_a_step_the_jaws_close_at_their_motors_speed_and_settle(tmp_path, capsys):
    code, err = _cli(capsys, tmp_path, "--collisions", "resolve", "--amplitude", "0.2", "--gripper", "0:50,0.2:20")
    assert code == 0, err
    traj = Trajectory.from_csv(tmp_path / "out" / "trajectory.csv")
    opening, t = traj.contact["contact_gripper_opening_m"], traj.t
    assert opening[0] == pytest.approx(0.050, abs=1e-9)  # the jaws start at the command
    # held until 0.2 s: the arm's step shakes the jaws (1.47 kg each on their 2000 N/m law) by micrometres
    assert np.abs(opening[t < 0.2] - 0.050).max() < 0.01e-3
    rate = np.diff(opening) / np.diff(t)
    assert rate.min() >= -2 * SPEED * 1.001, rate.min()  # [m/s] both jaws at most their no-load speed
    assert rate.min() < -1.5 * SPEED  # and near it: the motors are the limit, not the law
    assert abs(opening[-1] - 0.020) < 0.05e-3, opening[-1]
    assert np.abs(traj.q[-1] - 0.2).max() < 0.05  # the arm ran its step meanwhile [rad]


def test_the_gripper_from_an_experiment_file(tmp_path, capsys):
    config = tmp_path / "exp.toml"
    config.write_text('duration = 0.6\namplitude = 0.0\ngripper = [[0.0, 30.0], [0.1, 40.0]]  # [s, mm]\n\n'
                      '[plant]\ncollisions = "resolve"\n')
    assert main(["simulate", "--config", str(config), "--out", str(tmp_path / "out")]) == 0
    traj = Trajectory.from_csv(tmp_path / "out" / "trajectory.csv")
    assert traj.contact["contact_gripper_opening_m"][-1] == pytest.approx(0.040, abs=0.05e-3)


@pytest.mark.parametrize("argv, line", [
    (["--gripper", "20"], "armlaws simulate: error: --gripper 20: gripper=20: the jaws need collisions='resolve' "
                          "(simulate's contact step drives them and holds what they grip)"),
    (["--gripper", "80", "--collisions", "resolve"],
     "armlaws simulate: error: --gripper 80: gripper=80: opening 80 mm exceeds the jaws' travel, 0 to 65 mm"),
    (["--gripper", "0:50,1:80", "--collisions", "resolve"],  # the flag as typed, then the file's key
     "armlaws simulate: error: --gripper 0:50,1:80: gripper=0:50,1:80: opening 80 mm exceeds the jaws' travel, 0 "
     "to 65 mm"),
    (["--gripper", "20", "--collisions", "resolve", "--reference", "pick-place"],
     "armlaws simulate: error: gripper does not apply to reference='pick-place': the task opens and closes the "
     "jaws itself (its [task] open_mm, grip_mm)"),
    (["--gripper", "1:50"], "armlaws simulate: error: argument --gripper: '1:50': expected MM or T:MM,T:MM,... (an "
                            "opening [mm] >= 0, or (t [s], opening [mm]) pairs with times increasing from 0), e.g. "
                            "20 or 0:50,1.5:20"),
    (["--gripper", "-3"], "armlaws simulate: error: argument --gripper: '-3': expected MM or T:MM,T:MM,... (an "
                          "opening [mm] >= 0, or (t [s], opening [mm]) pairs with times increasing from 0), e.g. "
                          "20 or 0:50,1.5:20"),
])
def test_bad_gripper_settings_are_one_line_and_exit_2(tmp_path, capsys, argv, line):
    code, err = _cli(capsys, tmp_path, *argv)
    assert code == 2 and err[-1] == line, err
    assert not any("Traceback" in e for e in err)


def test_a_robot_without_the_jaws_is_refused_in_one_line(tmp_path, capsys):
    code, err = _cli(capsys, tmp_path, "--gripper", "20", "--collisions", "resolve", "--robot", "ur5")
    assert code == 2 and err[-1].startswith("armlaws simulate: error: --gripper 20: gripper=20: the gripper's jaws "
                                            "are the bundled ED7220C's (ed7220c.urdf); robot 'ur5' is "), err


def test_the_schedule_check_and_parser():
    assert OpeningSchedule()(20) == ((0.0, 20.0),)
    assert OpeningSchedule()([[0, 50], [1.5, 20]]) == ((0.0, 50.0), (1.5, 20.0))
    assert parse_opening("0:50,1.5:20") == ((0.0, 50.0), (1.5, 20.0))
    with pytest.raises(ConfigError, match=r"gripper=\[\[0\.5, 20\.0\]\] must be one opening"):
        Experiment(gripper=[[0.5, 20.0]])
    with pytest.raises(ConfigError, match="must be one opening"):
        Experiment(gripper=True)
