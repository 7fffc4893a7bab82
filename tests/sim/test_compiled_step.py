"""The compiled physics step (sim/_advance.cpp, armlaws.sim.compiled) against the Python stepper."""

from __future__ import annotations

import importlib
import shutil

import numpy as np
import pinocchio as pin
import pytest

from armlaws.core.errors import ConfigError, SimulationDiverged
from armlaws.ctrl import FeedbackLinearization
from armlaws.ctrl.laws import make
from armlaws.sim import compiled
from armlaws.sim.loop import LoopSettings, simulate
from armlaws.sim.model.robot import Robot
from armlaws.sim.references.joint import Step

needs_extension = pytest.mark.skipif(compiled._advance is None, reason=f"compiled step {compiled._MISSING}")


def _run(robot, law, monkeypatch, choice, duration=2.0, controller_robot=None, **settings):
    monkeypatch.setenv(compiled.VARIABLE, choice)
    controller = FeedbackLinearization((controller_robot or robot).copy(), law)
    return simulate(robot, controller, Step(1.0), duration, LoopSettings(**settings), plant="paper").trajectory


def test_the_install_built_the_compiled_step_when_a_compiler_is_here():
    """A machine with a C++ compiler (CI installs g++) must have the extension: a build that
    silently left it out would otherwise pass every other test on the Python stepper."""
    if not (shutil.which("c++") or shutil.which("g++")):
        pytest.skip("no C++ compiler here: the package installs without the compiled step")
    assert compiled._advance is not None, compiled._MISSING
    assert compiled.status().startswith("compiled physics step")


@needs_extension
@pytest.mark.parametrize("law", ["mpc", "hinf", "pd"])
def test_the_compiled_period_equals_the_python_stepper(ed7220c, monkeypatch, law):
    """The paper's loop (eq. 10 at every physics step): the same trajectory bit for bit."""
    runs = [_run(ed7220c, make(law, control_period=0.005), monkeypatch, choice) for choice in ("off", "require")]
    assert runs[0].q.shape == runs[1].q.shape == (401, 4)
    np.testing.assert_array_equal(runs[1].q, runs[0].q)
    np.testing.assert_array_equal(runs[1].v, runs[0].v)
    np.testing.assert_array_equal(runs[1].tau, runs[0].tau)
    assert (runs[1].q[-1] > 0.5).all()  # and it follows the 1 rad step (H-infinity's is the slowest)


@needs_extension
def test_a_wrong_controller_model_and_ten_substeps_agree_too(ed7220c_full, monkeypatch):
    """The controller's model differs from the plant's (masses +20 %): RNEA runs on one, ABA on the
    other, as in the Python stepper; 0.5 ms physics steps under a 5 ms period."""
    wrong = ed7220c_full.copy()
    for inertia in wrong.model.inertias[1:]:
        inertia.mass = 1.2 * inertia.mass
    runs = [_run(ed7220c_full, make("mpc", control_period=0.005), monkeypatch, choice, controller_robot=wrong,
                 physics_dt=0.0005) for choice in ("off", "require")]
    np.testing.assert_array_equal(runs[1].q, runs[0].q)
    offset = np.abs(runs[0].q[-1] - 1.0).max()
    assert offset > 1e-4  # the wrong model shows: the joints do not follow q'' + q' + q = u_c exactly


@needs_extension
def test_a_law_returning_a_list_runs_on_the_compiled_step(ed7220c, monkeypatch):
    from armlaws.ctrl.auxiliary import AuxiliaryLaw

    class Lister(AuxiliaryLaw):
        def reset(self, q0, v0):
            pass

        def update(self, t, q, v, q_ref):
            return [float(x) for x in q_ref]

    runs = [_run(ed7220c, Lister(), monkeypatch, choice, duration=0.5) for choice in ("off", "require")]
    np.testing.assert_array_equal(runs[1].q, runs[0].q)


@needs_extension
def test_a_diverging_run_on_the_compiled_step_stops_and_keeps_its_log(ed7220c, monkeypatch):
    law = make("pd", kp=1e9, kd=0.0)
    with pytest.raises(SimulationDiverged) as info:
        _run(ed7220c, law, monkeypatch, "require", duration=5.0, physics_dt=0.005)
    kept = info.value.trajectory
    assert 1 <= len(kept.t) < 1001 and np.isfinite(kept.q).all()


@needs_extension
def test_the_extension_refuses_bad_arguments_without_touching_the_state():
    robot = Robot.from_urdf()
    cm, pm = robot.model, robot.copy().model
    cd, pd = cm.createData(), pm.createData()
    n = robot.nv
    q, v, u, tau, a = np.full(n, 0.1), np.full(n, 0.2), np.ones(n), np.zeros(n), np.empty(n)
    advance = compiled._advance.advance
    good = (cm, cd, pm, pd, q, v, u, tau, a, 1e-3, 5, 0, np.full(n, -9.0), np.full(n, 9.0))
    read_only = q.copy()
    read_only.flags.writeable = False
    cases = {
        4: (q[:-1], ValueError, "q must be a float64 vector of length 4"),
        5: (v.astype(np.float32), ValueError, "v must be a float64 vector of length 4"),
        6: (u[::-1], TypeError, "u must be a contiguous float64 array"),
        7: (tau[:2], ValueError, "tau must be a float64 vector of length 4"),
        8: (np.empty(2 * n)[::2], TypeError, "a_des must be a writable contiguous float64 array"),
        0: (1, TypeError, "advance takes a pinocchio Model and Data"),
        9: (float("nan"), ValueError, "advance needs finite dt > 0 [s] and 0 <= first < substeps (got dt=nan, first=0, "
                                      "substeps=5)"),
        10: (0, ValueError, "0 <= first < substeps (got dt=0.001, first=0, substeps=0)"),
        11: (5, ValueError, "(got dt=0.001, first=5, substeps=5)"),
        12: (np.zeros(n + 1), ValueError, "lower must be a float64 vector of length 4"),
    }
    for index, (value, error, message) in cases.items():
        args = list(good)
        args[index] = value
        with pytest.raises(error, match=message.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")
                           .replace("]", r"\]").replace("+", r"\+")):
            advance(*args)
    with pytest.raises(TypeError, match="q must be a writable"):
        advance(cm, cd, pm, pd, read_only, v, u, tau, a, 1e-3, 5)
    with pytest.raises(TypeError, match="advance takes both lower and upper, or neither"):
        advance(cm, cd, pm, pd, q, v, u, tau, a, 1e-3, 5, 0, np.zeros(n))
    np.testing.assert_array_equal(q, 0.1)
    np.testing.assert_array_equal(v, 0.2)
    assert advance(*good) == 0  # no bound reached: ran to the end
    assert np.isfinite(q).all() and not np.array_equal(q, np.full(n, 0.1))
    below = q.copy()
    assert advance(cm, cd, pm, pd, q, v, u, tau, a, 1e-3, 5, 2, below - 1.0, below + 1e-9) == 3  # past upper
    assert advance(cm, cd, pm, pd, q, v, u, tau, a, 1e-3, 5) == 0  # without bounds: never stops early


@needs_extension
@pytest.mark.parametrize("fused", [False, True])
def test_one_compiled_step_is_pinocchios_rnea_aba_and_euler(fused):
    """Against the operations written out with pinocchio.rnea / pinocchio.aba: the dynamics are
    Pinocchio's own calls (equal bit for bit), the update v + dt a, q + dt v rounded as numpy
    does (twice) or as a fused multiply-add (once; emulated exactly with fractions)."""
    from fractions import Fraction

    def fma(a, x, y):
        return np.array([float(Fraction(a) * Fraction(xi) + Fraction(yi)) for xi, yi in zip(x, y, strict=True)])

    robot = Robot.from_urdf()
    rng = np.random.default_rng(3)
    cm, pm = robot.model, robot.copy().model
    cd, pd = cm.createData(), pm.createData()
    n = robot.nv
    for _ in range(20):
        q, v, u = rng.uniform(-1, 1, n), rng.uniform(-2, 2, n), rng.uniform(-1, 1, n)
        tau = pin.rnea(cm, cd, q, v, u - v - q)
        qq, vv = q.copy(), v.copy()
        compiled._advance.advance(cm, cd, pm, pd, qq, vv, u, tau, np.empty(n), 1e-3, 2, 0, None, None, fused)
        for i in range(2):
            if i:
                tau = pin.rnea(cm, cd, q, v, (u - v) - q)
            a = pin.aba(pm, pd, q, v, tau, pin.Convention.WORLD)
            v = fma(1e-3, a, v) if fused else v + 1e-3 * a
            q = fma(1e-3, v, q) if fused else q + 1e-3 * v
        np.testing.assert_array_equal(vv, v)
        np.testing.assert_array_equal(qq, q)


def test_the_choice_variable_is_checked(ed7220c, monkeypatch):
    monkeypatch.setenv(compiled.VARIABLE, "fast")
    with pytest.raises(ConfigError, match=r"^ARMLAWS_COMPILED_STEP='fast' must be one of auto, off, require$"):
        _run(ed7220c, make("pd"), monkeypatch, "fast", duration=0.1)
    monkeypatch.setenv(compiled.VARIABLE, "off")
    assert compiled.status() == "Python stepper (ARMLAWS_COMPILED_STEP=off)"
    assert compiled.advance_function() is None


def test_require_without_the_extension_says_why(ed7220c, monkeypatch):
    monkeypatch.setattr(compiled, "_advance", None)
    monkeypatch.setattr(compiled, "_MISSING", "not built or not loadable (test)")
    refusal = r"^ARMLAWS_COMPILED_STEP=require, but the compiled physics step is not built or not loadable \(test\)$"
    with pytest.raises(ConfigError, match=refusal):
        _run(ed7220c, make("pd"), monkeypatch, "require", duration=0.1)
    monkeypatch.setenv(compiled.VARIABLE, "auto")  # auto falls back to the Python stepper
    assert compiled.advance_function() is None
    assert compiled.status() == "Python stepper: the compiled physics step is not built or not loadable (test)"
    run = _run(ed7220c, make("pd"), monkeypatch, "auto", duration=0.1)
    assert run.q.shape == (21, 4)


@needs_extension
def test_an_extension_built_against_another_pinocchio_is_not_used(monkeypatch):
    monkeypatch.setattr(pin, "__version__", "0.0.1")
    try:
        importlib.reload(compiled)
        assert compiled._advance is None
        assert "built against Pinocchio" in compiled._MISSING and "Pinocchio 0.0.1 runs" in compiled._MISSING
    finally:
        monkeypatch.undo()
        importlib.reload(compiled)
    assert compiled._advance is not None


@pytest.mark.parametrize("command", ["simulate", "sweep", "robots"])
def test_the_cli_refuses_a_bad_choice_before_any_command_runs(tmp_path, monkeypatch, capsys, command):
    """One line and exit 2 before anything is written; a sweep would otherwise have recorded a
    failure for each point on the single loop (and none for the batched ones)."""
    from armlaws.lab.cli import main

    spec = tmp_path / "spec.toml"
    spec.write_text('duration = 0.1\nlaw = "pd"\n[grid]\namplitude = [0.1, 0.2]\n')
    argv = {"simulate": ["simulate", "--duration", "0.1", "--out", str(tmp_path / "out")],
            "sweep": ["sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "1"],
            "robots": ["robots"]}[command]
    monkeypatch.setenv(compiled.VARIABLE, "yes")
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"armlaws {command}: error: ARMLAWS_COMPILED_STEP='yes' must be one of auto, off, require"]
    assert not (tmp_path / "out").exists()


@needs_extension
@pytest.mark.parametrize("restitution", [0.0, 0.3])
def test_joint_stops_on_the_compiled_step_equal_the_python_stepper(ed7220c, monkeypatch, restitution):
    """The 1 rad step drives the shoulder into its +35 deg stop: the compiled period returns at
    each step past the limit, the stop acts, the period resumes; against the Python stepper."""
    from armlaws.sim.perturbations import PlantSettings, build_plant

    runs, summaries = [], []
    for choice in ("off", "require"):
        monkeypatch.setenv(compiled.VARIABLE, choice)
        plant = build_plant(ed7220c, PlantSettings(joint_limits="enforce", restitution=restitution,
                                                   collisions="off"))
        assert plant.stops is not None and not plant.perturbations
        runs.append(simulate(plant, FeedbackLinearization(ed7220c.copy(), make("mpc", control_period=0.005)),
                             Step(1.0), 2.0).trajectory)
        summaries.append(plant.stops.summary())
    np.testing.assert_array_equal(runs[1].q, runs[0].q)
    np.testing.assert_array_equal(runs[1].v, runs[0].v)
    upper = ed7220c.limits.upper[1]
    assert runs[1].q[:, 1].max() == upper  # held at the stop, never past it
    first = [s["first_event"] for s in summaries]
    assert first[0] == first[1] and first[0]["joint"] == "shoulder"
    assert summaries[1] == summaries[0]


def test_the_blas_probe_names_what_daxpy_does():
    """blas_fuses says whether daxpy's y + a x matches the exactly rounded fused result on random
    numbers (where the two roundings differ in most of them)."""
    from fractions import Fraction

    from scipy.linalg.blas import daxpy

    rng = np.random.default_rng(5)
    for n in (1, 4, 7, 33):
        x, y, a = rng.standard_normal(n), rng.standard_normal(n) * 1e-3, 1e-3
        exact = np.array([float(Fraction(a) * Fraction(xi) + Fraction(yi)) for xi, yi in zip(x, y, strict=True)])
        out = y.copy()
        daxpy(x, out, a=a)
        if compiled.blas_fuses(n):
            np.testing.assert_array_equal(out, exact)
        else:
            np.testing.assert_array_equal(out, y + a * x)


@needs_extension
@pytest.mark.parametrize("joint_limits", ["off", "enforce"])
def test_the_held_torque_runs_compiled_and_equals_the_python_stepper(ed7220c, monkeypatch, joint_limits):
    """linearize_at = "control" (eq. 10 at the sample, its torque held over the period: ABA only)."""
    from armlaws.sim.perturbations import PlantSettings, build_plant

    runs = []
    for choice in ("off", "require"):
        monkeypatch.setenv(compiled.VARIABLE, choice)
        plant = build_plant(ed7220c, PlantSettings(joint_limits=joint_limits, collisions="off"))
        runs.append(simulate(plant, FeedbackLinearization(ed7220c.copy(), make("pd")), Step(1.0), 2.0,
                             LoopSettings(linearize_at="control")).trajectory)
    np.testing.assert_array_equal(runs[1].q, runs[0].q)
    np.testing.assert_array_equal(runs[1].tau, runs[0].tau)
    spread = np.ptp(runs[1].q, axis=1).max()  # held torques couple the joints: they no longer move alike
    assert spread > 1e-3, spread
