"""Batched closed-loop rollouts: every column is its single run, records and all."""

from __future__ import annotations

import numpy as np
import pytest

from armlaws.core.errors import ConfigError, RunStopped, SimulationDiverged
from armlaws.lab.batch import run_experiments
from armlaws.lab.experiment import Experiment, run
from armlaws.sim.batch.perturbations import NotBatchable, batch_hooks
from armlaws.sim.perturbations import Perturbation, PlantSettings, TorqueDisturbance

TIMING = ("wall_time_s", "real_time_factor")
TOL = 1e-12  # [rad, rad/s, N m] the issue's bound between a column and its single run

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
    """A batched result equals its single run: trajectory to TOL, every metric but the timing."""
    for name in ("q", "v", "tau", "u_c", "q_ref"):
        a, b = getattr(batched.trajectory, name), getattr(single.trajectory, name)
        assert a.shape == b.shape, name
        assert np.max(np.abs(a - b), initial=0.0) <= TOL, name
    for key, value in single.metrics.items():
        if key == "law_design":  # mpc-qp reports its solve times
            value = {k: x for k, x in value.items() if "time" not in k}
            assert {k: x for k, x in batched.metrics[key].items() if "time" not in k} == value
        elif key not in TIMING and key != "joints":
            assert batched.metrics[key] == value, key
    for joint, row in single.metrics["joints"].items():
        for key, value in row.items():
            assert batched.metrics["joints"][joint][key] == pytest.approx(value, abs=1e-9), (joint, key)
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


def test_runs_are_grouped_by_plant_model_and_refused_laws_run_alone():
    group = [Experiment(law="pd", duration=0.5), Experiment(law="pd", duration=0.5, plant=PlantSettings(payload=1.0)),
             Experiment(law="mpc", duration=0.5, plant=PlantSettings(payload=1.0)),
             Experiment(law="pd", duration=0.5, plant=PlantSettings(link_mass_scale=1.3)),
             Experiment(law="mpc", duration=0.5, feedforward=True), Experiment(law="mpc-qp", duration=0.2),
             Experiment(law="mpc", duration=0.5, actuators="robot")]
    outcomes, plan = run_experiments(group, batch=8, threads=1)
    assert sorted(len(b) for b in plan.batches) == [1, 1, 2]
    assert sorted(i for i, _ in plan.single) == [4, 5, 6]
    line = plan.describe()
    assert "4 in 3 batches" in line and "3 on the single loop" in line and "mpc-qp" in line
    assert "actuator models are not batched" in line
    assert outcomes[6].metrics["actuators"]["armature_in_controller"] is True
    for exp, batched in zip(group, outcomes, strict=True):
        _same(batched, run(exp))


def test_batches_are_cut_at_the_batch_size():
    group = [Experiment(law="pd", duration=0.2, amplitude=a) for a in np.linspace(0.1, 1.0, 5).tolist()]
    _, plan = run_experiments(group, batch=2, threads=1)
    assert [len(b) for b in plan.batches] == [2, 2, 1]


def test_a_hook_without_batched_form_is_refused_in_one_line():
    class Backlash(Perturbation):
        name = "backlash"

    with pytest.raises(NotBatchable, match="Backlash has no batched form"):
        batch_hooks([[Backlash()]], 4, 1.0, 10)


def _batch_in_a_worker() -> int:
    outcomes, _ = run_experiments([Experiment(law="pd", duration=0.2, plant=IDEAL())] * 2, threads=2)
    assert all(o.error is None for o in outcomes)
    from armlaws.sim.batch import threads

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
