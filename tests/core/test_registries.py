"""One registry per family: what users see is read from it, and extending it is one file and one line.

Regression tests for the drift the registries removed (issue 10): help lists that missed
``mpc-qp`` and the task references, a misspelt flag in a message, ``python -m`` of the CLI
knowing only ``simulate``, and an added integrator silently replaced by RK4.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from helpers import armlaws_with, fake_distribution

from armlaws.core.io import strict_json
from armlaws.ctrl.laws import LAWS
from armlaws.lab.cli import build_parser, main
from armlaws.lab.experiment_file import load_experiment
from armlaws.sim import integrators
from armlaws.sim.loop import LoopSettings, simulate
from armlaws.sim.model.robot import Robot
from armlaws.sim.references.joint import Step
from armlaws.sim.references.registry import REFERENCES


def _help(capsys, *argv) -> str:
    with pytest.raises(SystemExit) as info:
        main([*argv, "--help"])
    assert info.value.code == 0
    return capsys.readouterr().out


def test_simulate_help_lists_every_law_and_reference(capsys):
    text = " ".join(_help(capsys, "simulate").split())
    for name in LAWS.names():
        assert f"{name}:" in text, name
    for name in REFERENCES.names():
        assert f"{name}:" in text, name
    assert "mpc-qp" in text and "waypoints" in text


def test_a_law_flag_of_another_law_is_named_as_typed(tmp_path, capsys):
    assert main(["simulate", "--law", "pd", "--rate-limit", "5", "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err == "armlaws simulate: error: --rate-limit does not apply to --law pd\n"


def test_python_m_runs_every_command(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "armlaws.lab.cli", "robots", "ed7220c"], capture_output=True,
                          text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "robot ed7220c" in proc.stdout and "wrist_roll (the paper's 4-joint model)" in proc.stdout


def test_every_command_of_the_registry_is_a_subcommand():
    from armlaws.lab.cli.commands import CLI_COMMANDS

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    assert list(sub.choices) == list(CLI_COMMANDS.names())


def test_top_level_help_imports_no_command_and_no_dynamics():
    """``armlaws --help`` reads the command registry only (it must stay fast: bench_cli.py)."""
    code = ("import sys\nfrom armlaws.lab.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n"
            "    pass\nprint(' '.join(sorted(m for m in sys.modules if m.startswith(('armlaws.lab.cli.', "
            "'pinocchio', 'numpy', 'scipy')))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.splitlines()[-1].split() == ["armlaws.lab.cli.app", "armlaws.lab.cli.commands"], out


# -- integrators: the loop steps whatever the registry names --------------------------


def test_an_added_integrator_is_the_one_the_loop_uses(ed7220c):
    calls = []

    def explicit_euler(model, accel, q, v, dt):
        calls.append(dt)
        return q + dt * v, v + dt * accel(q, v)

    integrators.INTEGRATORS.add("explicit-euler", explicit_euler, help="test only")
    try:
        from armlaws.ctrl import PD, FeedbackLinearization

        settings = LoopSettings(integrator="explicit-euler")
        run = simulate(ed7220c, FeedbackLinearization(ed7220c.copy(), PD()), Step(0.5), 0.1, settings, plant="paper")
        rk4 = simulate(ed7220c, FeedbackLinearization(ed7220c.copy(), PD()), Step(0.5), 0.1,
                       LoopSettings(integrator="rk4"), plant="paper")
    finally:
        integrators.INTEGRATORS.remove("explicit-euler")
    assert len(calls) == 100  # 0.1 s at 1 ms, every physics step through the registered stepper
    assert np.max(np.abs(run.trajectory.q - rk4.trajectory.q)) > 1e-6


def test_the_inline_hot_path_equals_its_registered_stepper(ed7220c):
    """The loop writes semi-implicit Euler out for speed; stepping it through the registry's
    function instead gives the same trajectory bit for bit."""
    from armlaws.ctrl import PD, FeedbackLinearization

    entry = integrators.INTEGRATORS.entry("semi-implicit")
    integrators.INTEGRATORS.add("semi-implicit-generic", entry.target, help="test only")
    try:
        runs = [simulate(ed7220c, FeedbackLinearization(ed7220c.copy(), PD()), Step(1.0), 0.5,
                         LoopSettings(integrator=name), plant="paper")
                for name in ("semi-implicit", "semi-implicit-generic")]
    finally:
        integrators.INTEGRATORS.remove("semi-implicit-generic")
    np.testing.assert_array_equal(runs[0].trajectory.q, runs[1].trajectory.q)
    np.testing.assert_array_equal(runs[0].trajectory.tau, runs[1].trajectory.tau)


# -- a new law: one file and one registry line ------------------------------------------

LAW_FILE = '''
"""A law for the tests: u_c = q_ref + gain (q_ref - q), no damping beyond the joint's own."""
from dataclasses import dataclass

from armlaws.ctrl.auxiliary import AuxiliaryLaw
from armlaws.core.fields import Number, Settings, setting


@dataclass(frozen=True)
class ProportionalSettings(Settings):
    gain: float = setting(3.0, unit="1/s^2", check=Number(lo=0.0), flag="--gain", help="proportional gain")


class Proportional(AuxiliaryLaw):
    """P only: u_c = q_ref + gain (q_ref - q)."""

    name = "proportional"
    settings_class = ProportionalSettings

    def __init__(self, settings=ProportionalSettings()):
        self.settings = settings

    def reset(self, q0, v0):
        pass

    def update(self, t, q, v, q_ref):
        return q_ref + self.settings.gain * (q_ref - q)
'''


@pytest.fixture
def proportional_law(tmp_path, monkeypatch):
    (tmp_path / "test_proportional_law.py").write_text(LAW_FILE)
    monkeypatch.syspath_prepend(str(tmp_path))
    LAWS.add("proportional", "test_proportional_law:Proportional", help="P only (a test law)")
    yield
    LAWS.remove("proportional")
    sys.modules.pop("test_proportional_law", None)


def test_a_law_in_one_file_and_one_registry_line(proportional_law, tmp_path, capsys):
    text = _help(capsys, "simulate")
    assert "--gain" in text and "proportional: P only (a test law)" in " ".join(text.split())
    exp_file = tmp_path / "p.toml"
    exp_file.write_text('law = "proportional"\nduration = 2.0\n[law_params]\ngain = 8.0\n')
    exp = load_experiment(exp_file)
    assert exp.law_params == {"gain": 8.0}
    out = tmp_path / "run"
    # sampled at 1 ms so that the zero-order hold (0.8 pp more overshoot at 5 ms) stays under 0.5 pp
    assert main(["simulate", "--config", str(exp_file), "--gain", "15", "--control-period", "0.001",
                 "--joint-limits", "off", "--out", str(out)]) == 0
    m = strict_json.loads((out / "metrics.json").read_text())
    assert m["law"] == "proportional"
    # q'' + q' + (1 + gain) q = (1 + gain) r: unit DC gain, zeta = 1 / (2 sqrt(16)) = 0.125 (the
    # command line's gain 15, not the file's 8, which gives 58.8 %)
    shoulder = m["joints"]["shoulder"]
    assert shoulder["overshoot_pct"] == pytest.approx(100 * np.exp(-0.125 * np.pi / np.sqrt(1 - 0.125**2)), abs=0.5)
    bad = tmp_path / "bad.toml"
    bad.write_text('law = "proportional"\n[law_params]\ngain = "high"\n')
    with pytest.raises(Exception, match=r"bad.toml: \[law_params\] gain='high' must be a number"):
        load_experiment(bad)


# -- plug-ins: a law in another distribution, through the entry-point group ------------


def _distribution(root, name, module_source, entry):
    fake_distribution(root, name, module_source, "armlaws.laws", entry)


def test_a_plugin_law_installed_by_another_package(forked, tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    _distribution(site, "armlaws_plugin_demo", LAW_FILE, "plugin-p = armlaws_plugin_demo:Proportional")
    help_text = armlaws_with(forked, ["simulate", "--help"], site, tmp_path)
    assert help_text.returncode == 0, help_text.stderr
    flat = " ".join(help_text.stdout.split())
    assert "plugin-p: P only: u_c = q_ref + gain (q_ref - q)." in flat and "--gain" in flat
    run = armlaws_with(forked, ["simulate", "--law", "plugin-p", "--gain", "8", "--duration", "0.5", "--out", "o"],
                   site, tmp_path)
    assert run.returncode == 0, run.stderr
    assert strict_json.loads((tmp_path / "o" / "metrics.json").read_text())["law"] == "plugin-p"


def test_a_broken_plugin_is_one_line_and_the_builtins_still_work(forked, tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    _distribution(site, "armlaws_broken_demo", "raise ImportError('needs a missing library')\n",
                  "broken = armlaws_broken_demo:Law")
    run = armlaws_with(forked, ["simulate", "--law", "mpc", "--duration", "0.3", "--out", "o"], site, tmp_path)
    assert run.returncode == 0, run.stderr
    # the run's own lines (armlaws.lab.plausibility's warnings, the arm's first events) aside
    lines = [line for line in run.stderr.strip().splitlines() if not line.startswith("armlaws simulate: ")]
    assert lines == []  # a plug-in is imported only when named (--law broken, --help): not here
    # --help imports every plug-in to list its options
    listed = armlaws_with(forked, ["simulate", "--help"], site, tmp_path)
    assert listed.returncode == 0
    assert listed.stderr.strip().splitlines() == [
        "armlaws: warning: plug-in law 'broken' from armlaws_broken_demo cannot be loaded "
        "(armlaws_broken_demo:Law): ImportError: needs a missing library"]
    asked = armlaws_with(forked, ["simulate", "--law", "broken", "--duration", "0.3", "--out", "o2"], site, tmp_path)
    assert asked.returncode == 2
    assert asked.stderr.strip().splitlines()[-1] == (
        "armlaws simulate: error: plug-in law 'broken' from armlaws_broken_demo cannot be loaded "
        "(armlaws_broken_demo:Law): ImportError: needs a missing library")


def test_robots_and_references_come_from_their_registries():
    from armlaws.sim.model.catalogue import BUNDLED, entries

    assert [e.name for e in entries()][: len(BUNDLED)] == list(BUNDLED.names())
    assert Robot.from_urdf().locked == tuple(BUNDLED.entry("ed7220c").data["lock"])
    kinds = {e.name: e.data["kind"] for e in REFERENCES.entries()}
    assert kinds == {"step": "joint", "ramp": "joint", "sine": "joint", "line": "task", "circle": "task",
                     "waypoints": "task", "excitation": "task", "quintic": "task", "pick-place": "task"}
