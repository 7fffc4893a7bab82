"""The compiled physics step (sim/_advance.cpp, armlaws.sim.compiled) against the Python stepper."""

from __future__ import annotations

import importlib
import re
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


def _advance_args(robot, n=1, threads=1):
    """Arguments of one compiled call on ``n`` columns of the ED7220C (state rows (n, nv))."""
    cm, pm = robot.model, robot.copy().model
    nv = robot.nv
    q, v, u, tau = np.full((n, nv), 0.1), np.full((n, nv), 0.2), np.ones((n, nv)), np.zeros((n, nv))
    return [cm, [cm.createData() for _ in range(threads)], pm, [pm.createData() for _ in range(threads)],
            q, v, u, tau, 1e-3, 5, 0.0]


@needs_extension
def test_the_extension_refuses_bad_arguments_without_touching_the_state():
    robot = Robot.from_urdf()
    good = _advance_args(robot, n=2)
    advance = compiled._advance.advance
    q, v = good[4], good[5]
    read_only = q.copy()
    read_only.flags.writeable = False
    cases = {
        0: (1, TypeError, "advance takes a pinocchio Model for the controller, then for the plant"),
        1: ([], TypeError, "advance takes two lists of pinocchio Data of one length"),
        3: ([1], TypeError, "advance takes two lists of pinocchio Data of one length"),
        4: (q[:, :-1].copy(), ValueError, "q must be a float64 array of shape (2, 4)"),
        5: (v.astype(np.float32), ValueError, "v must be a float64 array of shape (2, 4)"),
        6: (np.ones((4, 2)).T, TypeError, "u must be a contiguous float64 array"),
        7: (np.zeros((3, 4)), ValueError, "tau must be a float64 array of shape (2, 4)"),
        8: (float("nan"), ValueError, "advance needs finite dt > 0 [s], finite t0 [s] and substeps >= 1 (got "
                                      "dt=nan, t0=0, substeps=5)"),
        9: (0, ValueError, "(got dt=0.001, t0=0, substeps=0)"),
        10: (float("inf"), ValueError, "(got dt=0.001, t0=inf, substeps=5)"),
    }
    for index, (value, error, message) in cases.items():
        args = list(good)
        args[index] = value
        with pytest.raises(error, match=re.escape(message)):
            advance(*args)
    with pytest.raises(TypeError, match="q must be a writable"):
        advance(*good[:4], read_only, *good[5:])
    with pytest.raises(ValueError, match=re.escape("active must be a uint8 vector of length 2")):
        advance(*good, False, np.ones(3, dtype=np.uint8))
    with pytest.raises(TypeError, match="stops must be a tuple of the 10 arrays"):
        advance(*good, False, None, (1, 2))
    np.testing.assert_array_equal(q, 0.1)
    np.testing.assert_array_equal(v, 0.2)
    assert advance(*good) is None
    assert np.isfinite(q).all() and not np.array_equal(q, np.full((2, 4), 0.1))
    moved = q.copy()
    advance(*good, False, np.array([1, 0], dtype=np.uint8))  # column 1 is skipped
    assert not np.array_equal(q[0], moved[0]) and np.array_equal(q[1], moved[1])


@needs_extension
def test_one_compiled_step_is_pinocchios_rnea_aba_and_numpys_euler():
    """Against the operations written out with pinocchio.rnea / pinocchio.aba and numpy: the
    dynamics are Pinocchio's own calls, the update v + dt a, q + dt v rounded as numpy does
    (twice: the extension is built without fused multiply-adds). Equal bit for bit, for every
    column of a call on several threads."""
    robot = Robot.from_urdf()
    rng = np.random.default_rng(3)
    cm, pm = robot.model, robot.copy().model
    cd, pd = cm.createData(), pm.createData()
    n, nv = 7, robot.nv
    q, v, u = rng.uniform(-1, 1, (n, nv)), rng.uniform(-2, 2, (n, nv)), rng.uniform(-1, 1, (n, nv))
    tau = np.array([pin.rnea(cm, cd, q[c], v[c], u[c] - v[c] - q[c]) for c in range(n)])
    qq, vv = q.copy(), v.copy()
    compiled._advance.advance(cm, [cm.createData(), cm.createData()], pm, [pm.createData(), pm.createData()],
                              qq, vv, u, tau, 1e-3, 3, 0.0)
    for c in range(n):
        qc, vc, torque = q[c], v[c], tau[c]
        for i in range(3):
            if i:
                torque = pin.rnea(cm, cd, qc, vc, (u[c] - vc) - qc)
            a = pin.aba(pm, pd, qc, vc, torque, pin.Convention.WORLD)
            vc = vc + 1e-3 * a
            qc = qc + 1e-3 * vc
        np.testing.assert_array_equal(vv[c], vc)
        np.testing.assert_array_equal(qq[c], qc)


@needs_extension
@pytest.mark.parametrize("threads", [1, 2])
def test_columns_of_a_compiled_batch_are_their_single_runs(ed7220c, monkeypatch, threads):
    """simulate_columns on the compiled step: each column (its own law, gains and start) equals
    its single run bit for bit, on one thread or two, joint stops enforced with two joints at
    their stops at once (the impulse's written-out solve)."""
    from armlaws.sim.loop import simulate_columns
    from armlaws.sim.perturbations import PlantSettings, build_plant

    monkeypatch.setenv(compiled.VARIABLE, "require")
    settings = PlantSettings(collisions="off", restitution=0.2)
    # [2.5, 1.5, 2.5, 2.5] rad drives the shoulder, elbow and wrist into their stops together
    cases = [("mpc", {}, 1.0), ("pd", {"kp": 40.0}, [2.5, 1.5, 2.5, 2.5]), ("hinf", {}, 0.8), ("pd", {}, -1.2)]
    n = 401
    t = np.arange(n) * 0.005
    plants, controllers, refs = [], [], []
    for law, params, amplitude in cases:
        plants.append(build_plant(ed7220c, settings))
        controllers.append(FeedbackLinearization(ed7220c.copy(), make(law, **params)))
        refs.append(Step(amplitude).sample(t, np.zeros(4)))
    batch = simulate_columns(plants, controllers, np.stack(refs, axis=2), 2.0, threads=threads)
    for c, (law, params, amplitude) in enumerate(cases):
        for choice in ("require", "off"):  # the single run on the compiled step and the Python one
            monkeypatch.setenv(compiled.VARIABLE, choice)
            plant = build_plant(ed7220c, settings)
            single = simulate(plant, FeedbackLinearization(ed7220c.copy(), make(law, **params)), Step(amplitude),
                              2.0)
            np.testing.assert_array_equal(batch.trajectories[c].q, single.trajectory.q)
            np.testing.assert_array_equal(batch.trajectories[c].tau, single.trajectory.tau)
            assert plants[c].stops.summary() == plant.stops.summary()
            names = ed7220c.joint_names  # the torque limits (on by default) and their records too
            assert plants[c].perturbations[0].summary(names, 0.001) == plant.perturbations[0].summary(names, 0.001)
    at_stop = plants[1].stops.summary()["joints"]
    assert sum(row["time_at_stop_s"] > 0.5 for row in at_stop.values()) == 3


@needs_extension
@pytest.mark.parametrize("linearize_at", ["physics", "control"])
def test_the_torque_limits_on_the_compiled_step_equal_the_python_stepper(ed7220c, monkeypatch, linearize_at):
    """The default physical plant clips each joint's torque at its effort limit (its one torque
    hook, ``Saturation``): the compiled period clips and records it itself. A PD law with a huge
    gain commands ~1e5 N m; the compiled run equals the Python one bit for bit, records included,
    and in a batch a column without saturation (infinite limits) beside one with it is unchanged."""
    from armlaws.sim.loop import simulate_columns
    from armlaws.sim.perturbations import PlantSettings, build_plant

    settings, names = PlantSettings(collisions="off"), ed7220c.joint_names
    law = {"kp": 1e5, "kd": 300.0}
    runs, records = [], []
    for choice in ("off", "require"):
        monkeypatch.setenv(compiled.VARIABLE, choice)
        plant = build_plant(ed7220c, settings)
        assert [p.name for p in plant.perturbations] == ["saturation"]
        runs.append(simulate(plant, FeedbackLinearization(ed7220c.copy(), make("pd", **law)), Step(1.0), 1.0,
                             LoopSettings(linearize_at=linearize_at)).trajectory)
        records.append(plant.perturbations[0].summary(names, 0.001))
    for key in ("q", "v", "tau", "u_c"):
        np.testing.assert_array_equal(getattr(runs[1], key), getattr(runs[0], key))
    assert records[1] == records[0]
    limits = ed7220c.limits.effort
    assert np.all(np.abs(runs[1].tau) <= limits)  # the log never passes a limit
    assert records[1]["first_event"] == {"time_s": 0.0, "joint": "waist"}
    assert all(row["worst_excess_Nm"] > 1e3 for row in records[1]["joints"].values())

    monkeypatch.setenv(compiled.VARIABLE, "require")
    plants = [build_plant(ed7220c, settings), build_plant(ed7220c, PlantSettings(collisions="off", saturation=False))]
    controllers = [FeedbackLinearization(ed7220c.copy(), make("pd", **law)) for _ in plants]
    refs = np.stack([Step(1.0).sample(np.arange(201) * 0.005, np.zeros(4))] * 2, axis=2)
    batch = simulate_columns(plants, controllers, refs, 1.0, LoopSettings(linearize_at=linearize_at))
    np.testing.assert_array_equal(batch.trajectories[0].q, runs[1].q)
    assert plants[0].perturbations[0].summary(names, 0.001) == records[1]
    free = batch.trajectories[1]
    assert np.abs(free.tau).max() > 1e3  # the column without saturation: ideal torque sources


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
    """The 1 rad step drives the shoulder into its +35 deg stop: the compiled period applies the
    stop and its impulse itself (``sim/_advance.cpp``); against the Python stepper."""
    from armlaws.sim.perturbations import PlantSettings, build_plant

    runs, summaries = [], []
    for choice in ("off", "require"):
        monkeypatch.setenv(compiled.VARIABLE, choice)
        plant = build_plant(ed7220c, PlantSettings(joint_limits="enforce", restitution=restitution,
                                                   collisions="off", saturation=False))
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


@needs_extension
@pytest.mark.parametrize("linearize_at", ["physics", "control"])
def test_torque_disturbances_on_the_compiled_period_equal_the_python_stepper(ed7220c, monkeypatch, linearize_at):
    """Every torque hook with a compiled form runs in the compiled period, not only the saturation:
    the torque limits, then band-limited torque noise and a step on the shoulder, with the samples
    call turned off (the loop's Python samples around one compiled ``advance`` per period) equal
    the Python stepper's run bit for bit, the saturation's records too."""
    from armlaws.sim.perturbations import PlantSettings, TorqueDisturbance, build_plant

    settings = PlantSettings(collisions="off", disturbances=(TorqueDisturbance("noise", (), 0.0, 2.0, 0.2, 5.0),
                                                            TorqueDisturbance("step", ("shoulder",), 0.3, 2.0, 3.0)))
    law = make("pd", kp=100.0, kd=20.0)
    advances = [0]
    real = compiled.advance_function

    def counted():
        step = real()

        def call(*args):
            advances[0] += 1
            return step(*args)
        return None if step is None else call

    runs, records = [], []
    for choice in ("off", "require"):
        monkeypatch.setenv(compiled.VARIABLE, choice)
        monkeypatch.setattr(compiled, "samples_function", lambda: None)
        monkeypatch.setattr(compiled, "advance_function", counted if choice == "require" else real)
        plant = build_plant(ed7220c, settings)
        assert [p.name for p in plant.perturbations] == ["saturation", "disturbances"]
        runs.append(simulate(plant, FeedbackLinearization(ed7220c.copy(), law), Step(1.0), 1.0,
                             LoopSettings(linearize_at=linearize_at)).trajectory)
        records.append(plant.perturbations[0].summary(ed7220c.joint_names, 0.001))
    assert advances[0] == 200
    for key in ("q", "v", "tau", "u_c"):
        np.testing.assert_array_equal(getattr(runs[1], key), getattr(runs[0], key))
    assert records[1] == records[0] and records[1]["first_event"] is not None
