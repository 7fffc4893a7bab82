"""The physical plant's torque limits: each joint clipped at its URDF effort limit (the saturation
effect, on by default), or at its motors' envelope where the run models them; the paper's plant
keeps ideal torque sources."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from armlaws.core.fields import Number, Settings, setting
from armlaws.core.io import strict_json
from armlaws.ctrl import FeedbackLinearization
from armlaws.ctrl.auxiliary import AuxiliaryLaw
from armlaws.ctrl.laws import LAWS
from armlaws.lab.cli import main
from armlaws.lab.experiment import Experiment, run
from armlaws.sim.loop import simulate
from armlaws.sim.perturbations import PlantSettings, build_plant
from armlaws.sim.references.joint import Step

GAIN = 1e6  # [1/s^2] the plug-in's gain: eq. (10) then commands ~1e5-1e6 N m for a 1 rad error


@dataclass(frozen=True)
class HugeGainSettings(Settings):
    gain: float = setting(GAIN, unit="1/s^2", check=Number(lo=0.0), flag="--huge-gain", help="proportional gain")


class HugeGain(AuxiliaryLaw):
    """A plug-in law with a huge proportional gain: u_c = q_ref + gain (q_ref - q)."""

    name = "huge-gain"
    settings_class = HugeGainSettings

    def __init__(self, settings=HugeGainSettings()):
        self.settings = settings

    def reset(self, q0, v0):
        pass

    def update(self, t, q, v, q_ref):
        return q_ref + self.settings.gain * (q_ref - q)


@pytest.fixture
def huge_gain():
    LAWS.add("huge-gain", HugeGain, help="P with a huge gain (a test plug-in)")
    yield
    LAWS.remove("huge-gain")


def test_the_default_physical_plant_never_logs_a_torque_beyond_the_effort_limits(huge_gain, ed7220c):
    result = run(Experiment(law="huge-gain", duration=1.0))
    effort = ed7220c.limits.effort  # [30, 30, 15, 4] N m
    tau = result.trajectory.tau
    assert np.all(np.abs(tau) <= effort)  # every logged sample, every joint
    limits = result.metrics["torque_limits"]
    for j, name in enumerate(ed7220c.joint_names):
        row = limits["joints"][name]
        assert row["limit_Nm"] == effort[j]
        assert result.metrics["joints"][name]["max_abs_torque_Nm"] == effort[j]  # at the limit, not past it
        assert row["time_at_limit_s"] > 0.1  # [s] how long
        assert row["worst_excess_Nm"] > 1e3  # [N m] how far the command went past it
        assert row["peak_commanded_Nm"] == pytest.approx(effort[j] + row["worst_excess_Nm"])
    assert limits["first_event"] == {"time_s": 0.0, "joint": "waist"}
    assert any("waist's torque reached its 30 N m limit at t=0.000 s" in e for e in result.events)


def test_the_paper_plant_keeps_ideal_torque_sources(huge_gain, ed7220c):
    result = run(Experiment(law="huge-gain", duration=0.05, plant="paper"))
    assert "torque_limits" not in result.metrics
    assert np.abs(result.trajectory.tau).max() > 1e4  # what the law commands reaches the joints


def test_modelled_motors_replace_the_effort_limits(ed7220c):
    """With --actuators the motors' envelope is the limit: no second clip at the URDF efforts,
    and the logged torque is what the motors delivered."""
    result = run(Experiment(law="pd", law_params={"kp": 400.0}, duration=0.3, actuators="robot"))
    assert "torque_limits" not in result.metrics and "actuators" in result.metrics
    assert result.metrics["actuators"]["first_event"] is not None  # the motors were at their envelope
    stall = np.array([row["stall_torque_Nm"] for row in result.metrics["actuators"]["joints"].values()])
    # at rest the envelope is the stall torque; moving, it is lower while motoring, higher braking
    assert np.all(np.abs(result.trajectory.tau[0]) <= stall)


def test_the_command_line_switches_them(huge_gain, tmp_path, capsys):
    """--no-saturate: ideal torque sources on the physical plant; --plant paper --saturate: the
    paper's plant with the effort limits; the first saturation is one line on stderr."""
    assert main(["simulate", "--law", "huge-gain", "--duration", "0.05", "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err
    assert "armlaws simulate: waist's torque reached its 30 N m limit at t=0.000 s" in err
    m = strict_json.loads((tmp_path / "a" / "metrics.json").read_text())
    assert m["perturbations"]["saturation"] is True and m["joints"]["shoulder"]["max_abs_torque_Nm"] == 30.0

    assert main(["simulate", "--law", "huge-gain", "--no-saturate", "--duration", "0.05",
                 "--out", str(tmp_path / "b")]) == 0
    m = strict_json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert "torque_limits" not in m and m["joints"]["shoulder"]["max_abs_torque_Nm"] > 1e4
    assert m["plant"] == "custom (saturation=False)"

    assert main(["simulate", "--law", "huge-gain", "--plant", "paper", "--saturate", "--duration", "0.05",
                 "--out", str(tmp_path / "c")]) == 0
    m = strict_json.loads((tmp_path / "c" / "metrics.json").read_text())
    assert m["joints"]["elbow"]["max_abs_torque_Nm"] == 15.0 and m["torque_limits"]["joints"]["elbow"]["limit_Nm"] == 15


def test_a_joint_without_an_effort_limit_is_not_clipped(ed7220c):
    """A URDF joint with effort="0" (no limit given) runs on the default plant, unclipped."""
    robot = ed7220c.copy()
    robot.model.effortLimit[2] = 0.0  # the elbow: no limit in its URDF
    plant = build_plant(robot, PlantSettings(collisions="off"))
    limits = plant.perturbations[0].limit
    assert np.isinf(limits[2]) and np.array_equal(np.delete(limits, 2), np.delete(ed7220c.limits.effort, 2))
    tr = simulate(plant, FeedbackLinearization(robot.copy(), HugeGain()), Step(1.0), 0.02).trajectory
    assert np.abs(tr.tau[:, 2]).max() > 1e3 and np.abs(tr.tau[:, 1]).max() == 30.0
