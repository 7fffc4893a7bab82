"""One plant choice, named: ``Experiment``, ``simulate`` and the command line take the same
setting (``armlaws.sim.plant_choice``), with the same default and start rule, and record it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from armlaws.core.errors import ConfigError
from armlaws.ctrl.computed_torque import FeedbackLinearization
from armlaws.ctrl.laws import make
from armlaws.lab.cli import main
from armlaws.lab.experiment import Experiment, run
from armlaws.lab.experiment_file import experiment_from_dict
from armlaws.lab.sweep.spec import check_key
from armlaws.sim import plant_choice
from armlaws.sim.loop import simulate
from armlaws.sim.perturbations import PlantSettings
from armlaws.sim.plant import Plant
from armlaws.sim.plant_choice import PLANTS, plant_settings
from armlaws.sim.references.joint import Step

DURATION = 1.0  # [s]: the shoulder reaches its +35 deg stop at 0.401 s on the physical arm


def _simulated(robot, plant):
    controller = FeedbackLinearization(robot.copy(), make("mpc", control_period=0.005))
    return simulate(robot, controller, Step(1.0), DURATION, plant=plant)


@pytest.mark.parametrize("plant", PLANTS.names())
def test_experiment_and_simulate_run_the_same_plant_from_the_same_start(ed7220c, plant):
    """The same name gives the same operations on both routes, so the trajectories are equal."""
    result = run(Experiment(law="mpc", duration=DURATION, plant=plant))
    direct = _simulated(ed7220c, plant)
    np.testing.assert_array_equal(result.trajectory.q, direct.trajectory.q)
    assert result.metrics["plant"] == direct.plant == plant
    np.testing.assert_array_equal(result.metrics["start"]["q0_rad"], direct.start[0])
    assert result.metrics["start"]["source"] == direct.start[1] == ed7220c.start[1]


def test_the_default_is_the_physical_arm_on_every_route(ed7220c):
    assert plant_choice.DEFAULT_PLANT == "physical"
    assert Experiment().plant == plant_settings("physical") == PlantSettings()
    direct = _simulated(ed7220c, None)
    assert direct.plant == "physical"
    shoulder = ed7220c.joint_names.index("shoulder")
    upper = ed7220c.limits.upper[shoulder]
    # the stop holds the shoulder at its limit (to rounding of the impulse), the paper's plant passes it
    assert direct.trajectory.q[:, shoulder].max() <= upper + 1e-12
    assert _simulated(ed7220c, "paper").trajectory.q[:, shoulder].max() > upper + 0.1


def test_the_paper_preset_is_the_idealized_plant():
    assert plant_settings("paper") == PlantSettings.idealized()
    assert plant_settings({"preset": "paper", "seed": 3}) == PlantSettings.idealized(seed=3)
    assert plant_choice.name_of(PlantSettings.idealized(viscous=0.05)) == "paper"  # perturbations listed apart
    assert plant_choice.name_of(PlantSettings(joint_limits="warn")) == "custom (joint_limits=warn)"


def test_a_plant_built_by_hand_runs_as_it_is(ed7220c):
    controller = FeedbackLinearization(ed7220c.copy(), make("pd"))
    assert simulate(Plant(ed7220c), controller, Step(0.1), 0.05).plant is None
    with pytest.raises(ConfigError, match="plant='paper' applies to a Robot; this arm is already a Plant"):
        simulate(Plant(ed7220c), controller, Step(0.1), 0.05, plant="paper")


@pytest.mark.parametrize("value, message", [
    ("papr", "plant='papr'; expected one of physical, paper, or a table of PlantSettings fields"),
    (3, "plant=3; expected one of physical, paper, or a table of PlantSettings fields"),
    ({"preset": "nope"}, "plant='nope'; expected one of physical, paper"),
    ({"preset": "paper", "seeed": 1}, "unknown key 'plant.seeed'"),
    ({"joint_limits": "maybe"}, "joint_limits='maybe'; expected one of enforce, warn, off"),
])
def test_a_bad_plant_is_one_line(value, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        Experiment(plant=value)


def test_a_wrong_start_shape_is_refused_before_the_plant_is_built(ed7220c):
    controller = FeedbackLinearization(ed7220c.copy(), make("pd"))
    with pytest.raises(ConfigError, match=r"q0 has shape \(2,\); expected \(4,\)"):
        simulate(ed7220c, controller, Step(0.1), 0.05, q0=[0.0, 0.0])


def test_files_sweeps_and_the_command_line_name_the_plant(tmp_path, capsys):
    paper = PlantSettings.idealized(seed=3)
    assert experiment_from_dict({"plant": "paper"}).plant == PlantSettings.idealized()
    assert experiment_from_dict({"plant": {"preset": "paper", "seed": 3}}).plant == paper
    check_key("plant.preset")  # a sweep may vary it
    exp = tmp_path / "exp.toml"
    exp.write_text('plant = "paper"\nlaw = "pd"\nduration = 0.2\n')
    assert main(["simulate", "--config", str(exp), "--seed", "3", "--out", str(tmp_path / "a")]) == 0
    metrics = json.loads((tmp_path / "a" / "metrics.json").read_text())
    assert metrics["plant"] == "paper" and metrics["perturbations"]["seed"] == 3
    out = capsys.readouterr().out
    assert ("plant paper: joint limits off, torque limits off, collisions off; start [0, 0, 0, 0] rad "
            "(q = 0, the paper's zero") in out
    assert main(["simulate", "--plant", "physical", "--duration", "0.2", "--out", str(tmp_path / "b")]) == 0
    assert json.loads((tmp_path / "b" / "metrics.json").read_text())["plant"] == "physical"
    assert main(["simulate", "--plant", "nope", "--out", str(tmp_path / "c")]) == 2
    assert capsys.readouterr().err.strip().endswith("plant='nope'; expected one of physical, paper")
