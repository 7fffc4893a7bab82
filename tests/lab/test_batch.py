"""Batched closed-loop rollouts: every column is its single run, bit for bit, records and all."""

from __future__ import annotations

import numpy as np
import pytest

from armlaws.core.errors import ConfigError, NotBatchable, RunStopped, SimulationDiverged
from armlaws.lab.batch import run_experiments
from armlaws.lab.experiment import Experiment, run
from armlaws.sim.perturbations import Perturbation, PlantSettings, TorqueDisturbance

TIMING = ("wall_time_s", "real_time_factor")

IDEAL = PlantSettings.idealized
MIXED = [  # one plant model (the nominal ED7220C), everything else varies per column
    Experiment(law="mpc", duration=3.0, plant=IDEAL()),
    Experiment(law="mpc", duration=3.0, amplitude=[0.5, -0.3, 0.8, 1.2], law_params={"r_w": 2.0, "n_p": 150},
               plant=IDEAL(seed=4, q_noise=5e-4, v_noise=5e-3, q_resolution=2 * np.pi / 8192)),
    Experiment(law="pd", duration=3.0, reference="sine", amplitude=0.4, law_params={"kp": [10.0, 20.0, 30.0, 40.0]},
               plant=IDEAL(viscous=0.05, coulomb=0.1)),
    Experiment(law="pd", duration=3.0, reference="ramp", q0=[0.2, -0.1, 0.3, 0.0],
               plant=IDEAL(saturation=True), effort_scale=0.3),
    Experiment(law="hinf", duration=3.0, amplitude=0.7,
               plant=IDEAL(seed=9, disturbances=(TorqueDisturbance("noise", ("shoulder",), 0.2, 1.5, 0.5, 3.0),
                                                 TorqueDisturbance("pulse", (), 1.0, 0.1, 1.0),
                                                 TorqueDisturbance("step", ("elbow",), 2.0, magnitude=-0.5)))),
    Experiment(law="hinf", duration=3.0, law_params={"wu": 0.05}, plant=IDEAL(seed=2, v_noise=1e-2)),
    Experiment(law="mpc", duration=3.0, plant=IDEAL(seed=5, q_noise=1e-3,
               disturbances=(TorqueDisturbance("noise", ("waist", "wrist_pitch"), 0.0, 3.0, 0.3, 8.0),))),
    # the positional form (cost on u, u_c = K_y r - K_mpc x, not accumulated) beside the paper's
    Experiment(law="mpc", duration=3.0, law_params={"form": "positional", "r_w": 0.00292864, "beyond_nc": "zero"},
               plant=IDEAL(seed=6, q_noise=5e-4)),
    Experiment(law="mpc", duration=3.0, amplitude=0.6, law_params={"form": "positional", "r_w": 0.01},
               plant=IDEAL()),
]


def _same(batched, single):
    """A batched result equals its single run: the trajectory bit for bit (column c performs the
    operations of its single run), every metric but the timing exactly."""
    for name in ("q", "v", "tau", "u_c", "q_ref"):
        a, b = getattr(batched.trajectory, name), getattr(single.trajectory, name)
        assert a.shape == b.shape, name
        np.testing.assert_array_equal(a, b, err_msg=name)
    for key, value in single.metrics.items():
        if key == "law_design":  # mpc-qp reports its solve times
            value = {k: x for k, x in value.items() if "time" not in k}
            assert {k: x for k, x in batched.metrics[key].items() if "time" not in k} == value
        elif key not in TIMING:
            assert batched.metrics[key] == value, key
    assert batched.events == single.events
    assert (batched.error is None) == (single.error is None)
    if single.error is not None:
        assert type(batched.error) is type(single.error) and str(batched.error) == str(single.error)


def test_a_mixed_batch_equals_its_single_runs():
    """Laws, law settings, references, amplitudes, starts, seeds, encoder noise, torque noise,
    pulses and steps, friction and saturation differ per column; one batch steps them all."""
    outcomes, plan = run_experiments(MIXED, threads=2)
    assert len(plan.batches) == 1 and not plan.single
    for exp, batched in zip(MIXED, outcomes, strict=True):
        _same(batched, run(exp))


def test_the_physical_plant_stops_and_contacts_are_the_single_runs():
    """Joint stops enforced (the shoulder's 0.61 rad limit is in the way of a 1 rad step) and
    watched, collisions reported and stopping: trajectories and records as the single runs'."""
    big = [2.0, 1.0, 2.2, 2.2]  # [rad] the elbow and wrist fold into the arm
    groups = [
        [Experiment(law="mpc", duration=2.0), Experiment(law="pd", duration=2.0, amplitude=big),
         Experiment(law="hinf", duration=2.0, amplitude=[1.0, 0.5, -1.0, 0.3], plant=PlantSettings(restitution=0.5))],
        [Experiment(law="pd", duration=2.0, amplitude=big, plant=PlantSettings(joint_limits="warn")),
         Experiment(law="mpc", duration=2.0, plant=PlantSettings(joint_limits="warn", seed=1, q_noise=1e-3))],
        [Experiment(law="pd", duration=2.0, amplitude=big, plant=PlantSettings(collisions="stop")),
         Experiment(law="mpc", duration=2.0, amplitude=0.3, plant=PlantSettings(collisions="stop"))],
    ]
    singles = []
    for group in groups:
        outcomes, plan = run_experiments(group, threads=2)
        assert len(plan.batches) == 1
        singles.append([run(exp) for exp in group])
        for batched, single in zip(outcomes, singles[-1], strict=True):
            _same(batched, single)
    enforced, watched, stopping = singles
    assert all(s.metrics["joint_limits"]["first_event"] is not None for s in enforced[:2])
    assert watched[0].metrics["joint_limits"]["joints"]["shoulder"]["worst_excess_rad"] > 0
    assert isinstance(stopping[0].error, RunStopped) and stopping[1].error is None


def test_a_diverging_column_ends_alone():
    """A column thrown off by a huge disturbance ends where its single run does; the others go on."""
    kick = TorqueDisturbance("step", ("wrist_pitch",), 0.5, magnitude=1e6)
    group = [Experiment(law="pd", duration=2.0, plant=IDEAL()),
             Experiment(law="pd", duration=2.0, plant=IDEAL(disturbances=(kick,))),
             Experiment(law="mpc", duration=2.0, plant=IDEAL())]
    outcomes, _ = run_experiments(group, threads=2)
    singles = [run(exp) for exp in group]
    assert isinstance(singles[1].error, SimulationDiverged)
    for batched, single in zip(outcomes, singles, strict=True):
        _same(batched, single)
    assert len(outcomes[0].trajectory) == len(outcomes[2].trajectory) == 401


def test_runs_are_grouped_by_plant_model_and_one_column_laws_run_alone():
    """Plant models (payload, link masses, motors) make groups; the feedforward and mpc-qp step
    one column at a time (their own declaration) and run alone; the counts add up."""
    group = [Experiment(law="pd", duration=0.5), Experiment(law="pd", duration=0.5, plant=PlantSettings(payload=1.0)),
             Experiment(law="mpc", duration=0.5, plant=PlantSettings(payload=1.0)),
             Experiment(law="pd", duration=0.5, plant=PlantSettings(link_mass_scale=1.3)),
             Experiment(law="mpc", duration=0.5, feedforward=True), Experiment(law="mpc-qp", duration=0.2),
             Experiment(law="mpc", duration=0.5, actuators="robot"),
             Experiment(law="hinf", duration=0.5, actuators="robot", armature_in_controller=False)]
    outcomes, plan = run_experiments(group, batch=8, threads=1)
    assert sorted(len(b) for b in plan.batches) == [1, 1, 1, 1, 2]
    assert sorted(i for i, _ in plan.single) == [4, 5]
    assert sum(len(b) for b in plan.batches) + len(plan.single) == len(group)
    line = plan.describe()
    assert "6 in 5 batches" in line and "2 on the single loop" in line and "mpc-qp" in line
    assert "feedforward steps one column at a time" in line
    assert outcomes[6].metrics["actuators"]["armature_in_controller"] is True
    assert outcomes[7].metrics["actuators"]["armature_in_controller"] is False
    for exp, batched in zip(group, outcomes, strict=True):
        _same(batched, run(exp))


def test_a_hook_that_steps_one_run_leaves_its_batch_and_the_counts_add_up(monkeypatch):
    """A plant hook declaring no column form (here friction, its declaration switched off) moves
    its run from its batch to the single loop: counted once, the result still its single run's."""
    from armlaws.sim.perturbations.friction import Friction

    monkeypatch.setattr(Friction, "columns", False)
    group = [Experiment(law="pd", duration=0.3, plant=IDEAL()), Experiment(law="mpc", duration=0.3, plant=IDEAL()),
             Experiment(law="pd", duration=0.3, plant=IDEAL(viscous=0.05)),
             Experiment(law="hinf", duration=0.3, plant=IDEAL(coulomb=0.1))]
    outcomes, plan = run_experiments(group, threads=1)
    assert [len(b) for b in plan.batches] == [2] and sorted(i for i, _ in plan.single) == [2, 3]
    line = plan.describe()
    assert line == ("batched: 2 in 1 batch of up to 2 sharing a plant model; 2 on the single loop (plant hook "
                    "Friction steps one run at a time)")
    for exp, batched in zip(group, outcomes, strict=True):
        _same(batched, run(exp))


def test_batches_are_cut_at_the_batch_size():
    group = [Experiment(law="pd", duration=0.2, amplitude=a) for a in np.linspace(0.1, 1.0, 5).tolist()]
    _, plan = run_experiments(group, batch=2, threads=1)
    assert [len(b) for b in plan.batches] == [2, 2, 1]


def test_a_hook_without_column_form_runs_alone_and_is_refused_in_a_batch():
    from armlaws.sim.plant import stack_hooks

    class Backlash(Perturbation):
        name = "backlash"

    alone = stack_hooks([[Backlash()]], 4, 10, 1.0)
    assert len(alone) == 1 and alone[0].torque(0.0, np.zeros((4, 1)), np.zeros((4, 1)), np.ones((4, 1))).shape == (4, 1)
    with pytest.raises(NotBatchable, match="^the plant hook Backlash steps one run at a time$"):
        stack_hooks([[Backlash()], []], 4, 10, 1.0)


def _batch_in_a_worker() -> int:
    outcomes, _ = run_experiments([Experiment(law="pd", duration=0.2, plant=IDEAL())] * 2, threads=2)
    assert all(o.error is None for o in outcomes)
    from armlaws.core import threads

    return threads.usable(2)


def test_a_worker_forked_after_a_threaded_batch_runs_on_one_thread():
    """OpenMP is not fork-safe: a pool worker forked after this process ran threads would hang in
    its first threaded batch; it runs its batches on one thread instead."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    run_experiments([Experiment(law="pd", duration=0.2, plant=IDEAL())] * 2, threads=2)
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork")) as pool:
        assert pool.submit(_batch_in_a_worker).result(timeout=300) == 1


def test_a_batched_sweep_writes_the_table_of_one_point_per_task(tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    from armlaws.lab.sweep.run import TIMING as SWEEP_TIMING
    from armlaws.lab.sweep.run import parse_spec, read_table, run_sweep

    spec = parse_spec({"base": {"law": "mpc", "duration": 0.5, "plant": {"q_noise": 1e-3}},
                       "grid": {"law": ["pd", "mpc", "mpc-qp"], "plant.payload": [0.0, 0.5]},
                       "random": {"draws": 2, "seed": 1, "plant.seed": {"integers": [0, 100]},
                                  "amplitude": {"uniform": [0.2, 0.8]}}})
    tables = []
    for name, batch in (("alone", None), ("batched", 4)):
        with ThreadPoolExecutor(1) as executor:
            run_sweep(spec, tmp_path / name, executor, batch=batch, threads=1)
        columns, rows = read_table(tmp_path / name / "table.csv")
        tables.append([{c: r[c] for c in columns if c not in SWEEP_TIMING} for r in rows])
    assert tables[0] == tables[1] and len(tables[0]) == 12


def test_a_wrong_length_is_the_single_runs_error():
    """Per-joint settings are checked as the single loop checks them, before a batch is built."""
    group = [Experiment(law="pd", duration=0.2, amplitude=[0.1, 0.2]), Experiment(law="pd", duration=0.2)]
    outcomes, plan = run_experiments(group, threads=1)
    assert not plan.single
    with pytest.raises(ConfigError) as single:
        run(group[0])
    assert type(outcomes[0]) is ConfigError and str(outcomes[0]) == str(single.value)
    assert "amplitude has 2 values; expected 1 or 4" in str(single.value)
    _same(outcomes[1], run(group[1]))


def _law_stacks_its_own_columns(name):
    """A law class that declares columns stacks two differently set instances into one whose
    columns are each instance's own update, bit for bit."""
    from armlaws.ctrl.auxiliary import AuxiliaryLaw
    from armlaws.ctrl.laws import law_class, make

    cls = law_class(name)
    assert isinstance(cls.columns, bool), name
    if not cls.columns:
        with pytest.raises(NotBatchable, match="runs one column at a time"):
            cls.stack([])  # the declaration: no instance needed
        return False
    assert cls.stack.__func__ is not AuxiliaryLaw.stack.__func__, f"{name} declares columns but has no stack"
    variants = {"pd": {"kp": [10.0, 20.0, 30.0, 40.0]}, "mpc": {"r_w": 2.0}, "hinf": {"wu": 0.05}}
    laws = [make(name), make(name, **variants.get(name, {}))]
    stacked = cls.stack(laws)
    rng = np.random.default_rng(2)
    q0, v0 = rng.uniform(-1, 1, (2, 4, 2))
    stacked.reset(q0, v0)
    for c, law in enumerate(laws):
        law.reset(q0[:, c], v0[:, c])
    for k in range(5):
        q, v, r = rng.uniform(-1, 1, (3, 4, 2))
        u = stacked.update(0.005 * k, q, v, r)
        for c, law in enumerate(laws):
            np.testing.assert_array_equal(u[:, c], law.update(0.005 * k, q[:, c], v[:, c], r[:, c]))
    return True


def test_every_registered_law_and_plant_effect_steps_columns_or_says_it_does_not(ed7220c):
    """Walks the registries: each law and each hook an effect (or an actuator model) builds either
    steps columns through its own update (a stacked hook with an empty column is the identity
    there, and its other column is the hook alone) or declares that it does not."""
    from armlaws.ctrl.laws import LAWS
    from armlaws.sim.actuators.build import actuator
    from armlaws.sim.perturbations import PlantSettings
    from armlaws.sim.perturbations.registry import effects

    batchable_laws = [name for name in LAWS.names() if _law_stacks_its_own_columns(name)]
    assert {"pd", "mpc", "hinf"} <= set(batchable_laws)
    hooks = []
    for effect in effects():
        for scenario in effect.scenarios:
            settings = PlantSettings(**dict(scenario.plant))
            assert effect.active(settings), (effect.name, scenario.name)
            hooks += [(effect.name, h) for h in effect.hooks(ed7220c, settings)]
    hooks.append(("dc-motor", actuator("robot", ed7220c)))
    assert {name for name, _ in hooks} >= {"saturation", "friction", "disturbances", "encoder", "dc-motor"}
    rng = np.random.default_rng(4)
    for name, hook in hooks:
        assert isinstance(hook.columns, bool), name
        if not hook.columns:
            continue
        other = None if name != "dc-motor" else hook  # motors: every column of a batch has them
        hook.reset(np.random.default_rng(0))  # both stacks draw the hook's noise from the same seed
        stacked = type(hook).stack([hook, other], 4, 10, 1.0)
        hook.reset(np.random.default_rng(0))
        alone = type(hook).stack([hook], 4, 10, 1.0)
        for k in range(5):
            q, v, tau = rng.uniform(-2, 2, (3, 4, 2))
            if getattr(hook, "acts_on", "torque") == "sensor":
                both, one = stacked.measure(k, 0.3, q, v)[0], alone.measure(k, 0.3, q[:, :1], v[:, :1])[0]
            else:
                both, one = stacked.torque(0.3, q, v, tau), alone.torque(0.3, q[:, :1], v[:, :1], tau[:, :1])
            np.testing.assert_array_equal(both[:, :1], one, err_msg=name)
            if other is None and name != "encoder":
                np.testing.assert_array_equal(both[:, 1], tau[:, 1], err_msg=name)  # the identity


@pytest.mark.slow
def test_a_batch_of_every_column_law_and_effect_equals_its_single_runs_and_the_plan_adds_up():
    """Every law that steps columns under every plant effect's robustness scenario that keeps the
    model (and none), in one batch: each column its single run bit for bit."""
    from armlaws.ctrl.laws import LAWS, law_class
    from armlaws.sim.perturbations.registry import effects

    laws = [name for name in LAWS.names() if law_class(name).columns]
    scenarios = [{}] + [dict(s.plant) for e in effects() if e.stage != "model" for s in e.scenarios]
    group = [Experiment(law=law, duration=0.6, amplitude=0.4 + 0.1 * i, plant=IDEAL(seed=i, **plant))
             for i, (law, plant) in enumerate((law, plant) for law in laws for plant in scenarios)]
    group.append(Experiment(law="mpc-qp", duration=0.2, plant=IDEAL()))  # one column at a time
    outcomes, plan = run_experiments(group, threads=2)
    assert [len(b) for b in plan.batches] == [len(group) - 1] and [i for i, _ in plan.single] == [len(group) - 1]
    assert sum(len(b) for b in plan.batches) + len(plan.single) == len(group)
    for exp, batched in zip(group, outcomes, strict=True):
        _same(batched, run(exp))


def test_actuation_delays_and_their_jitter_run_as_one_batch_each_column_its_single_run():
    """A sweep over the command's delay (the sensing study's delay margins): the actuation delay
    stacks its columns, each with its own delay, jitter and stream, so the runs make one batch and
    each column is its single run bit for bit."""
    delays = [(0.0, 0.0), (0.001, 0.0), (0.0034, 0.0), (0.02, 0.0), (0.002, 0.003)]  # [s] delay, jitter
    group = [Experiment(law=law, duration=0.8, amplitude=0.5, plant=IDEAL(seed=i, actuation_delay=d, delay_jitter=j))
             for i, (d, j) in enumerate(delays) for law in ("mpc", "pd")]
    outcomes, plan = run_experiments(group, threads=1)
    assert [len(b) for b in plan.batches] == [len(group)] and plan.single == []
    for exp, batched in zip(group, outcomes, strict=True):
        _same(batched, run(exp))
