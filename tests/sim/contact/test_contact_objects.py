"""Objects in a run of the arm (``--object``, ``[[plant.objects]]``) under ``--collisions resolve``.

Physics checks: a block and a cylinder placed on the table beside the arm stay where they were
put (less than 1 um over the run) while the arm moves, each carrying its weight m g (1 %); their
poses are recorded once per sample. The command line and experiment files take the objects with
their units; a bad one is one line, exit status 2.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from armlaws.ctrl import FeedbackLinearization
from armlaws.ctrl.pd import PD
from armlaws.lab.cli import main
from armlaws.sim.loop import LoopSettings, simulate
from armlaws.sim.plant_choice import build, plant_settings
from armlaws.sim.references import Step

G = 9.81  # [m/s^2]
OBJECTS = [{"kind": "block", "mass": 0.05, "size": [0.03, 0.03, 0.03], "position": [0.3, 0.2, 0.015]},
           {"kind": "cylinder", "mass": 0.08, "radius": 0.02, "height": 0.04, "position": [0.3, -0.2, 0.02]}]


def test_objects_beside_the_moving_arm_stay_put_and_carry_their_weight(ed7220c):
    settings = plant_settings({"collisions": "resolve", "objects": OBJECTS})
    plant = build(ed7220c, settings, 0.001)
    run = simulate(plant, FeedbackLinearization(ed7220c, PD()), Step(amplitude=[0.3, 0.2, 0.2, 0.0]), 0.5,
                   LoopSettings())
    contact = plant.contact
    assert len(contact.poses) == len(run.trajectory.t)  # one record per logged sample
    for i, obj in enumerate(settings.objects):
        start, last = contact.poses[0][i], contact.poses[-1][i]
        assert np.linalg.norm(last[:3] - start[:3]) < 1e-6
        weight = contact.object_forces[-1][i][2]
        assert abs(weight - obj.mass * G) < 0.01 * obj.mass * G
    summary = plant.monitors[0].summary()["resolved"]
    assert [o["name"] for o in summary["objects"]] == ["block0", "cylinder1"]


def test_the_command_line_takes_objects_and_reports_them(tmp_path):
    out = tmp_path / "o"
    assert main(["simulate", "--collisions", "resolve", "--object", "block:mass=0.05:position=0.3,0.2,0.015",
                 "--duration", "0.2", "--out", str(out)]) == 0
    resolved = json.loads((out / "metrics.json").read_text())["collisions"]["resolved"]
    assert resolved["objects"][0]["name"] == "block0"
    assert resolved["objects"][0]["moved_m"] < 1e-6


@pytest.mark.parametrize("args, message", [
    (["--collisions", "resolve", "--object", "block:mass=-1"], "object mass=-1.0 must be positive [kg]"),
    (["--collisions", "resolve", "--object", "sphere"], "objects[0].kind='sphere'; expected one of block, cylinder"),
    (["--collisions", "resolve", "--object", "block:colour=1"], "unknown key 'objects[0].colour'"),
    (["--collisions", "resolve", "--object", "block:mass=abc"], "mass='abc' must be a number"),
    (["--object", "block"], "objects=block0 need collisions='resolve'"),
])
def test_a_bad_object_is_one_line_and_exit_2(tmp_path, capsys, args, message):
    try:
        status = main(["simulate", *args, "--duration", "0.1", "--out", str(tmp_path)])
    except SystemExit as exc:  # a value the option's parser refuses: argparse's own exit
        status = exc.code
    assert status == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
