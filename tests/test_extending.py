"""The recipes of docs/extending.md: a law and a command added in a temporary module, each one
registry line, are seen in ``--help``, in the files and in the outputs (in a fresh process).

Not covered yet: a plant effect (``PlantSettings`` is assembled from the perturbation registry
when ``armlaws.sim.perturbations`` is first imported, and importing the registry imports that
package, so an effect registered from outside the package's registry file arrives too late),
a bundled robot (its URDF must be package data of ``armlaws.urdf``) and a study (no studies
registry yet).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from armlaws.lab.cli.commands import COMMANDS
from armlaws.lab.studies.robustness import scenarios
from armlaws.sim.perturbations.registry import PERTURBATIONS

EXTENSION = '''
from dataclasses import dataclass

import numpy as np

from armlaws.ctrl.auxiliary import AuxiliaryLaw
from armlaws.sim.fields import Number, PerJoint, Settings, setting
from armlaws.sim.perturbations.perturbation import Perturbation, PlantEffect, Scenario


@dataclass(frozen=True)
class MyLawSettings(Settings):
    gain: float = setting(3.0, unit="1/s^2", check=Number(lo=0.0), flag="--gain", help="proportional gain")


class MyLaw(AuxiliaryLaw):
    """P only: u_c = q_ref + gain (q_ref - q)."""

    name = "my-law"
    settings_class = MyLawSettings

    def __init__(self, settings=MyLawSettings()):
        self.settings = settings

    def reset(self, q0, v0):
        pass

    def update(self, t, q, v, q_ref):
        return q_ref + self.settings.gain * (q_ref - q)


class Bias(Perturbation):
    name = "bias"

    def __init__(self, bias):
        self.bias = bias

    def torque(self, t, q, v, tau):
        return tau + self.bias


@dataclass(frozen=True)
class BiasSettings(Settings):
    bias: object = setting(0.0, unit="N m", check=PerJoint(Number()), flag="--bias", help="plant: a constant torque")


class BiasEffect(PlantEffect):
    name = "bias"
    settings_class = BiasSettings
    stage = "joint"
    scenarios = (Scenario("bias", "a constant 0.5 N m on every joint", {"bias": 0.5}),)

    def active(self, s):
        return bool(np.any(np.asarray(s.bias, float) != 0))

    def hooks(self, robot, s):
        return [Bias(np.broadcast_to(np.asarray(s.bias, float), (robot.nv,)).copy())]


EFFECT = BiasEffect()


def add_arguments(p):
    p.add_argument("--what", default="world", help="whom to greet")


def run(args):
    print(f"hello {args.what}")
    return 0
'''

DRIVER = '''
import json, sys
from armlaws.sim.perturbations.registry import PERTURBATIONS
from armlaws.ctrl.laws import LAWS
LAWS.add("my-law", "my_extension:MyLaw", help="P only")
from armlaws.lab.cli.commands import COMMANDS
COMMANDS.add("hello", "my_extension", help="greet")
from armlaws.lab.cli import main
from armlaws.lab.studies.robustness import scenarios
print("SCENARIOS", json.dumps([s.name for s in scenarios()]))
sys.exit(main(sys.argv[1:]))
'''


def _run(tmp_path, *argv):
    (tmp_path / "my_extension.py").write_text(textwrap.dedent(EXTENSION))
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, "-c", DRIVER, *argv], capture_output=True, text=True, cwd=tmp_path,
                          env=env, timeout=300)


@pytest.mark.slow
def test_a_law_an_effect_and_a_command_added_in_a_module_are_everywhere(tmp_path):
    top = _run(tmp_path, "--help")
    assert top.returncode == 0, top.stderr
    assert "hello" in top.stdout and "greet" in top.stdout  # the command, listed

    help_ = _run(tmp_path, "simulate", "--help")
    assert help_.returncode == 0, help_.stderr
    assert "--gain" in help_.stdout and "my-law" in help_.stdout

    rob = _run(tmp_path, "robustness", "--help")
    assert "my-law" in rob.stdout.split("--laws", 2)[-1]  # among the known laws

    hello = _run(tmp_path, "hello", "--what", "arm")
    assert hello.returncode == 0 and hello.stdout.splitlines()[-1] == "hello arm"

    out = tmp_path / "run"
    sim = _run(tmp_path, "simulate", "--law", "my-law", "--gain", "8", "--plant", "paper",
               "--duration", "0.2", "--out", str(out))
    assert sim.returncode == 0, sim.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["law"] == "my-law" and metrics["plant"] == "paper"
    assert metrics["law_design"] is not None and metrics["perturbations"]["active"] == []
    assert (out / "trajectory.csv").read_text().splitlines()[0].startswith("t,q_ref_waist")


def test_this_process_is_left_as_it_was():
    """The additions lived in the child processes only: the expected lists here are the registries'."""
    assert "hello" not in COMMANDS
    assert [s.name for s in scenarios()][0] == "nominal"
    names = [s.name for s in scenarios()]
    assert len(names) == len(set(names))
    for effect in PERTURBATIONS.names():
        for case in PERTURBATIONS.load(effect).scenarios:
            assert case.name in names
