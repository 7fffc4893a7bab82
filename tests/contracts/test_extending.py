"""The recipes of docs/extending.md: a law, a plant effect, a command, a robot and a study added
from a temporary module, each by one registry line, are seen in ``--help``, files and outputs.

They run in fresh processes. The plant effect comes in through the entry-point group
``armlaws.perturbations`` of a temporary distribution, as a plug-in does: it is imported only when
named (its keys and flags start with its name, ``bias``), so its scenario joins robustness when
named too (``tests/lab/test_perturbation_plugins.py`` checks the imports themselves). A built-in
effect is a line in ``sim/perturbations/registry.py``: ``PlantSettings`` is assembled from the
built-in entries when ``armlaws.sim.perturbations`` is first imported.
"""

from __future__ import annotations

import json
import textwrap

import pytest
from helpers import armlaws_with, fake_distribution, site_env

from armlaws.lab.cli.commands import CLI_COMMANDS
from armlaws.lab.studies.robustness import scenarios
from armlaws.sim.perturbations.registry import PERTURBATIONS

EXTENSION = '''
from dataclasses import dataclass

import numpy as np

from armlaws.ctrl.auxiliary import AuxiliaryLaw
from armlaws.core.fields import Number, PerJoint, Settings, setting
from armlaws.sim.plant_effect import Perturbation, PlantEffect, Scenario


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
from armlaws.lab.cli.commands import CLI_COMMANDS
CLI_COMMANDS.add("hello", "my_extension", help="greet")
from armlaws.lab.cli import main
from armlaws.lab.studies.robustness import scenarios
from armlaws.lab.studies.robustness import scenario
print("SCENARIOS", json.dumps([s.name for s in scenarios()]), scenario("bias").name)
sys.exit(main(sys.argv[1:]))
'''


def _run(forked, tmp_path, *argv):
    """DRIVER with ARGV in a process of its own (forked from the suite's interpreter that has the
    heavy libraries imported), the extension a distribution on its PYTHONPATH."""
    fake_distribution(tmp_path, "my_extension", EXTENSION, "armlaws.perturbations", "bias = my_extension:EFFECT")
    return forked.run(DRIVER, tmp_path, timeout=300, argv=argv, env=site_env(tmp_path))


@pytest.mark.slow
def test_a_law_an_effect_and_a_command_added_in_a_module_are_everywhere(forked, tmp_path):
    top = _run(forked, tmp_path, "--help")
    assert top.returncode == 0, top.stderr
    assert "hello" in top.stdout and "greet" in top.stdout  # the command, listed
    default, named = top.stdout.splitlines()[0].rsplit(" ", 1)
    assert '"bias"' not in default and named == "bias"  # the effect's scenario joins robustness when named

    help_ = _run(forked, tmp_path, "simulate", "--help")
    assert help_.returncode == 0, help_.stderr
    assert "--gain" in help_.stdout and "my-law" in help_.stdout and "--bias" in help_.stdout

    rob = _run(forked, tmp_path, "robustness", "--help")
    assert "my-law" in rob.stdout.split("--laws", 2)[-1]  # among the known laws
    assert "bias" in " ".join(rob.stdout.split("--scenarios", 2)[-1].split())

    hello = _run(forked, tmp_path, "hello", "--what", "arm")
    assert hello.returncode == 0 and hello.stdout.splitlines()[-1] == "hello arm"

    out = tmp_path / "run"
    sim = _run(forked, tmp_path, "simulate", "--law", "my-law", "--gain", "8", "--bias", "0.5", "--plant", "paper",
               "--duration", "0.2", "--out", str(out))
    assert sim.returncode == 0, sim.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["law"] == "my-law" and metrics["plant"] == "paper"
    assert metrics["perturbations"]["active"] == ["bias"] and metrics["perturbations"]["bias"] == 0.5
    assert (out / "trajectory.csv").read_text().splitlines()[0].startswith("t,q_ref_waist")


def test_this_process_is_left_as_it_was():
    """The additions lived in the child processes only: the expected lists here are the registries'."""
    assert "hello" not in CLI_COMMANDS
    assert [s.name for s in scenarios()][0] == "nominal"
    names = [s.name for s in scenarios()]
    assert len(names) == len(set(names))
    for effect in PERTURBATIONS.names():
        for case in PERTURBATIONS.load(effect).scenarios:
            assert case.name in names


def _chain_urdf(path, n=3):
    links = ['<link name="base"/>']
    joints = []
    for i in range(1, n + 1):
        links.append(f'<link name="l{i}"><inertial><origin xyz="0 0 0.05"/><mass value="1"/>'
                     '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>')
        parent = "base" if i == 1 else f"l{i - 1}"
        axis = "0 0 1" if i % 2 else "0 1 0"
        joints.append(f'<joint name="j{i}" type="revolute"><parent link="{parent}"/><child link="l{i}"/>'
                      f'<origin xyz="0 0 0.1"/><axis xyz="{axis}"/>'
                      '<limit lower="-2" upper="2" effort="20" velocity="3"/></joint>')
    path.write_text(f'<robot name="mini">{"".join(links)}{"".join(joints)}</robot>')
    return path


@pytest.mark.slow
def test_a_bundled_robot_resolves_its_own_urdf_locks_and_start(tmp_path, capsys):
    """One catalogue line: --robot, Robot.from_urdf and armlaws robots use its own file, locks and
    start (they used to give it the ED7220C's)."""
    from armlaws.lab.cli import main
    from armlaws.sim.model.catalogue import BUNDLED
    from armlaws.sim.model.resolve import available, resolve
    from armlaws.sim.model.robot import Robot

    urdf = _chain_urdf(tmp_path / "mini.urdf")
    BUNDLED.add("mini", str(urdf), lock=("j3",), lock_reason="the test's choice", start_reason="q = 0, its zero",
                help="a three-joint test chain")
    try:
        arm = resolve("mini").robot
        assert arm.joint_names == ["j1", "j2"] and arm.locked == ("j3",)
        assert arm.start[1] == "q = 0, its zero"
        direct = Robot.from_urdf(urdf)
        assert direct.locked == ("j3",) and direct.start[1] == "q = 0, its zero"
        row = next(r for r in available() if r["name"] == "mini")
        assert row["nv"] == 2 and row["locked"] == {"j3": "the test's choice"}
        assert row["description"] == "a three-joint test chain"
        assert main(["robots"]) == 0
        lines = capsys.readouterr().out.splitlines()
        at = next(i for i, x in enumerate(lines) if x.startswith("mini"))
        assert lines[at].split()[1:] == ["2", "j3", "(the", "test's", "choice)"]
        assert lines[at + 1].strip() == "a three-joint test chain"  # its description, under its row
        assert main(["robots", "mini"]) == 0
        assert capsys.readouterr().out.splitlines()[-1] == "a three-joint test chain"
        assert Robot.from_urdf().locked == ("wrist_roll",)  # the ED7220C keeps its own
    finally:
        BUNDLED.remove("mini")


@pytest.mark.slow
def test_a_broken_plant_effect_plugin_is_one_line_and_the_builtins_still_work(forked, tmp_path):
    """Not named, a broken plug-in is not imported and says nothing; named (its flag), it is the
    command's one line; ``--help`` lists it as broken."""
    fake_distribution(tmp_path, "broken_effect", "raise ImportError('needs a missing library')\n",
                      "armlaws.perturbations", "wobble = broken_effect:EFFECT")

    def armlaws(*argv):
        return armlaws_with(forked, argv, tmp_path, tmp_path)

    reason = ("plug-in perturbation 'wobble' from broken_effect cannot be loaded (broken_effect:EFFECT): "
              "ImportError: needs a missing library")
    proc = armlaws("simulate", "--viscous", "0.05", "--duration", "0.2", "--out", "o")
    assert proc.returncode == 0, proc.stderr
    assert "wobble" not in proc.stderr
    metrics = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert metrics["perturbations"]["active"] == ["saturation", "friction"]  # the physical plant's torque limits too
    named = armlaws("simulate", "--wobble-amplitude", "0.1", "--duration", "0.2", "--out", "w")
    assert named.returncode == 2
    assert named.stderr.strip().splitlines() == [f"armlaws simulate: error: {reason}"]
    listed = armlaws("simulate", "--help")
    assert listed.returncode == 0 and "--viscous" in listed.stdout
    assert listed.stderr.strip().splitlines() == [f"armlaws: warning: {reason}"]


STUDY = '''
from dataclasses import replace

from armlaws.lab.experiment import run
from armlaws.lab.studies.study import Written
from armlaws.core.io.atomic import write_text


def tiny(ctx):
    """The MPC step's shoulder overshoot on the paper's plant, 1 s."""
    result = run(replace(ctx.step("mpc"), duration=1.0))
    os_ = result.metrics["joints"]["shoulder"]["overshoot_pct"]
    write_text(ctx.out / "tiny.md", f"# Tiny\\n\\novershoot {os_}\\n")
    return Written(["tiny.md"], {"tiny_overshoot_pct": os_}, "A tiny study", [f"- MPC overshoot: {os_:.1f} %."])
'''


def test_a_study_added_in_a_module_runs_writes_and_is_summarized(tmp_path, monkeypatch):
    """One registry line: reproduce's study loop runs it, its file is written, its facts and its
    section join the summary (the whole reproduce run is the session fixture's, tests/lab/test_paper.py)."""
    from armlaws.lab.studies.registry import STUDIES
    from armlaws.lab.studies.reproduce import _signatures, _step, files_written, run_studies, study_lines
    from armlaws.lab.studies.study import Context

    (tmp_path / "my_study.py").write_text(textwrap.dedent(STUDY))
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "out"
    out.mkdir()
    STUDIES.add("tiny", "my_study:tiny", help="a tiny study")
    try:
        assert STUDIES.names()[-1] == "tiny"
        before = _signatures(out)
        written = run_studies(Context(out, _step), names=("tiny",))
        assert files_written(out, before) == ["tiny.md"] == written["tiny"].files
        overshoot = written["tiny"].facts["tiny_overshoot_pct"]
        assert f"overshoot {overshoot}" in (out / "tiny.md").read_text()
        assert study_lines(written) == ["", "## A tiny study", "", f"- MPC overshoot: {overshoot:.1f} %."]
        assert overshoot == pytest.approx(7.8, abs=0.05)  # Table III's MPC (1), as 8 s give it: peak at 0.86 s
    finally:
        STUDIES.remove("tiny")
