"""Whole samples in the compiled call (``armlaws.sim._advance.samples``) against the Python loop.

With a linear law (PD, the incremental MPC, H-infinity: ``armlaws.ctrl.linear_law``) and hooks
that have a compiled form (the saturation, the torque disturbances, the encoder's noise drawn
ahead), one call runs the loop's body for many samples: the law's update, eq. (10) at the
sample, the period, the log rows and the divergence test. Its trajectory must be the Python
loop's (``ARMLAWS_COMPILED_STEP=off``) bit for bit: ``==``, not a tolerance, and so must the
hooks' and the stops' records.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from armlaws.core.errors import SimulationDiverged
from armlaws.ctrl import FeedbackLinearization
from armlaws.ctrl.auxiliary import AuxiliaryLaw
from armlaws.ctrl.laws import make
from armlaws.ctrl.mpc import MPCSettings
from armlaws.ctrl.mpc_preview import MPCPreview
from armlaws.sim import compiled
from armlaws.sim.loop import LoopSettings, simulate, simulate_columns
from armlaws.sim.perturbations import PlantSettings, TorqueDisturbance, build_plant
from armlaws.sim.references.joint import Step

needs_extension = pytest.mark.skipif(compiled._advance is None, reason=f"compiled step {compiled._MISSING}")
FIELDS = ("q", "v", "tau", "u_c")
# the Monte Carlo study's plant (benchmarks/bench_batch.py): encoder noise, band-limited torque
# noise on every joint, the torque limits; no joint stops or collision checks
NOISY = {"joint_limits": "off", "collisions": "off", "q_noise": 5e-4, "v_noise": 5e-3,
         "disturbances": (TorqueDisturbance("noise", (), 0.0, 2.0, 0.2, 5.0),)}


def _single(robot, law, plant, choice, monkeypatch, duration=2.0, amplitude=1.0, **loop):
    monkeypatch.setenv(compiled.VARIABLE, choice)
    controller = FeedbackLinearization(robot.copy(), make(law, control_period=0.005) if isinstance(law, str) else law)
    return simulate(plant, controller, Step(amplitude), duration, LoopSettings(**loop))


def _equal(a, b):
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@needs_extension
@pytest.mark.parametrize("law", ["pd", "mpc", "hinf"])
@pytest.mark.parametrize("plant", ["paper", "physical"])
def test_a_run_on_compiled_samples_is_the_python_loops_bit_for_bit(ed7220c, monkeypatch, calls, law, plant):
    """The paper's 1 rad step on the idealized plant, and on the physical one (the joint stops,
    the torque limits, collision checks after the run): one compiled call
    for the whole run, the Python loop's trajectory with ``==``, the stops' records too."""
    runs = []
    for choice in ("off", "require"):
        built = build_plant(ed7220c, PlantSettings.idealized() if plant == "paper" else PlantSettings())
        runs.append((_single(ed7220c, law, built, choice, monkeypatch).trajectory, built))
    assert calls["samples"] == 1  # 401 samples, Python once
    _equal(runs[1][0], runs[0][0])
    assert runs[0][0].q.shape == (401, 4)
    if plant == "paper":
        assert (runs[1][0].q[-1] > 0.5).all()  # it follows the step (H-infinity's is the slowest)
    else:
        assert runs[1][1].stops.summary() == runs[0][1].stops.summary()
        shoulder = runs[1][1].stops.summary()["joints"]["shoulder"]
        # PD and the MPC hold the shoulder at its 0.61 rad stop (H-infinity is still below it at 2 s)
        assert law == "hinf" or (shoulder["time_at_stop_s"] > 1.0 and runs[1][0].q[-1, 1] == shoulder["upper_rad"])


@needs_extension
@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("law", ["pd", "mpc", "hinf"])
def test_a_batch_on_compiled_samples_is_each_columns_python_run(ed7220c, monkeypatch, calls, law, threads):
    """N = 3 columns of one law, each its own gains, reference and plant seed, on the Monte Carlo's noisy plant:
    every column equals its single run on the Python loop, the saturation's records included;
    one or two threads."""
    params = {"pd": [{}, {"kp": 40.0, "kd": [5.0, 6.0, 7.0, 8.0]}, {"kp": 10.0}],
              "mpc": [{}, {"r_w": 2.0}, {"r_w": 0.3, "n_p": 150}],
              "hinf": [{}, {"wu": 0.05}, {}]}[law]
    cases = list(zip(params, (1.0, -0.8, 0.6), (3, 4, 5), strict=True))
    t = np.arange(401) * 0.005
    monkeypatch.setenv(compiled.VARIABLE, "require")

    def settings(seed):  # the last column's encoder also rounds to its counts (np.round: half to even)
        quanta = {"q_resolution": 2 * np.pi / 8192, "v_resolution": 1e-3} if seed == 5 else {}
        return PlantSettings(**NOISY, **quanta, seed=seed)
    plants = [build_plant(ed7220c, settings(seed)) for *_, seed in cases]
    controllers = [FeedbackLinearization(ed7220c.copy(), make(law, **p)) for p, *_ in cases]
    refs = np.stack([Step(amplitude).sample(t, np.zeros(4)) for _, amplitude, _ in cases], axis=2)
    batch = simulate_columns(plants, controllers, refs, 2.0, threads=threads)
    assert calls["samples"] == 1
    names = ed7220c.joint_names
    for c, (p, amplitude, seed) in enumerate(cases):
        plant = build_plant(ed7220c, settings(seed))
        single = _single(ed7220c, make(law, **p), plant, "off", monkeypatch, amplitude=amplitude)
        _equal(batch.trajectories[c], single.trajectory)
        hooks = {h.name: h for h in plant.perturbations}
        batched = {h.name: h for h in plants[c].perturbations}
        assert batched["saturation"].summary(names, 0.001) == hooks["saturation"].summary(names, 0.001)
    # the noise is there: the measured loop does not sit still at its reference
    assert np.abs(np.diff(batch.trajectories[0].tau[200:, 0])).max() > 1e-3
    encoders = [h for h in plants[2].perturbations if h.name == "encoder"]
    assert encoders and encoders[0].q_resolution == 2 * np.pi / 8192  # the counts were in the batch


@needs_extension
def test_a_batch_of_several_laws_runs_each_group_compiled(ed7220c, monkeypatch, calls):
    """PD, the MPC, H-infinity and a PD without kd (another structure: its kd column is skipped)
    side by side, interleaved: the laws stack into four groups (``LawGroups``), the compiled call
    steps each group's realization on its own columns, and every column is its Python run."""
    cases = [("pd", {}), ("mpc", {}), ("hinf", {}), ("pd", {"kd": 0.0, "kp": 8.0}), ("mpc", {"r_w": 2.0}), ("pd", {})]
    t = np.arange(401) * 0.005
    monkeypatch.setenv(compiled.VARIABLE, "require")
    plants = [build_plant(ed7220c, PlantSettings(**NOISY, seed=c)) for c in range(len(cases))]
    controllers = [FeedbackLinearization(ed7220c.copy(), make(law, **p)) for law, p in cases]
    refs = np.stack([Step(0.5 + 0.1 * c).sample(t, np.zeros(4)) for c in range(len(cases))], axis=2)
    batch = simulate_columns(plants, controllers, refs, 2.0)
    assert calls["samples"] == 1
    for c, (law, p) in enumerate(cases):
        single = _single(ed7220c, make(law, **p), build_plant(ed7220c, PlantSettings(**NOISY, seed=c)), "off",
                         monkeypatch, amplitude=0.5 + 0.1 * c)
        _equal(batch.trajectories[c], single.trajectory)


@needs_extension
@pytest.mark.parametrize("linearize_at", ["physics", "control"])
def test_the_torque_limits_and_a_held_torque_on_compiled_samples(ed7220c, monkeypatch, calls, linearize_at):
    """A PD law with a huge gain commands ~1e5 N m on the physical plant: the logged torque is
    the delivered one, the records of every clipped physics step equal the Python loop's; with
    eq. (10) held over the period too."""
    law = {"kp": 1e5, "kd": 300.0}
    runs, records = [], []
    for choice in ("off", "require"):
        plant = build_plant(ed7220c, PlantSettings(collisions="off"))
        runs.append(_single(ed7220c, make("pd", **law), plant, choice, monkeypatch, duration=1.0,
                            linearize_at=linearize_at).trajectory)
        records.append((plant.perturbations[0].summary(ed7220c.joint_names, 0.001), plant.stops.summary()))
    assert calls["samples"] == 1
    _equal(runs[1], runs[0])
    assert records[1] == records[0]
    assert np.all(np.abs(runs[1].tau) <= ed7220c.limits.effort)
    assert records[1][0]["first_event"] == {"time_s": 0.0, "joint": "waist"}


@needs_extension
def test_a_diverging_column_ends_alone_on_compiled_samples(ed7220c, monkeypatch, calls):
    """A PD gain of 1e9 at 5 ms physics steps diverges: the compiled call stops at the sample
    after whose period its speed fails the test, the loop ends that column with the Python
    loop's error and log, and calls again for the others, which run to the end."""
    laws = [make("pd", kp=1e9), make("pd")]  # one structure: one compiled law
    t = np.arange(1001) * 0.005
    results = []
    for choice in ("off", "require"):
        monkeypatch.setenv(compiled.VARIABLE, choice)
        plants = [build_plant(ed7220c, PlantSettings.idealized()) for _ in range(2)]
        controllers = [FeedbackLinearization(ed7220c.copy(), law) for law in laws]
        refs = np.stack([Step(1.0).sample(t, np.zeros(4))] * 2, axis=2)
        results.append(simulate_columns(plants, controllers, refs, 5.0, LoopSettings(physics_dt=0.005)))
    assert calls["samples"] == 2  # up to the divergence, then the rest
    python, ours = results
    assert isinstance(ours.errors[0], SimulationDiverged) and ours.errors[1] is None
    assert str(ours.errors[0]) == str(python.errors[0])
    for c in range(2):
        _equal(ours.trajectories[c], python.trajectories[c])
    assert 1 <= len(ours.trajectories[0].t) < 1001 == len(ours.trajectories[1].t)
    with pytest.raises(SimulationDiverged) as info:
        _single(ed7220c, make("pd", kp=1e9), build_plant(ed7220c, PlantSettings.idealized()), "require",
                monkeypatch, duration=5.0, physics_dt=0.005)
    assert info.value.trajectory.q.shape == python.trajectories[0].q.shape


class _Plugin(AuxiliaryLaw):
    """A law of a plug-in: u_c = q_ref, written by hand (no realization)."""

    name = "plugin"

    def reset(self, q0, v0):
        pass

    def update(self, t, q, v, q_ref):
        return np.array(q_ref, dtype=float)


@needs_extension
@pytest.mark.parametrize("law", ["mpc-qp", "plugin", "preview"])
def test_a_law_that_is_not_linear_steps_in_python(ed7220c, monkeypatch, calls, law):
    """mpc-qp (a QP per sample), the MPC preview (its update of its own) and a plug-in's law have
    no realization: no compiled samples call, the loop steps them in Python, each sample's period
    still compiled, the same trajectory as on the Python stepper."""
    def build():
        if law == "plugin":
            return _Plugin()
        if law == "preview":
            return MPCPreview(MPCSettings(control_period=0.005), Step(1.0))
        return make(law, control_period=0.005, model=ed7220c)
    runs = [_single(ed7220c, build(), build_plant(ed7220c, PlantSettings.idealized()), choice, monkeypatch,
                    duration=0.5).trajectory for choice in ("off", "require")]
    assert calls["samples"] == 0
    _equal(runs[1], runs[0])


@needs_extension
def test_the_samples_call_refuses_bad_arguments_in_one_line(ed7220c):
    """A wrong array or term is a Python error naming it, before any state is touched."""
    model = ed7220c.model
    n, nv, samples = 2, 4, 3
    q, v = np.full((n, nv), 0.1), np.zeros((n, nv))
    logs = tuple(np.zeros(samples * n * nv) for _ in range(4))
    law = [(np.zeros(0), 0, np.array([1, 0, 1], dtype=np.int64), np.ones(n * nv), np.zeros(0, dtype=np.int64),
            np.zeros(0), np.arange(n))]
    good = [model, [model.createData()], model, [model.createData()], q, v, 0.001, 5, False,
            np.ones(n, dtype=np.uint8), None, (), law, None, logs, np.zeros(samples * n * nv),
            np.arange(samples) * 0.005, 0, 1e3]
    step = compiled._advance.samples
    bad_law = [(*law[0][:2], np.array([0, 0, 1], dtype=np.int64), *law[0][3:])]  # the state's row 0 of no state
    half = [(*law[0][:3], np.ones(nv), *law[0][4:6], np.array([1]))]  # column 0 has no law
    cases = {
        4: (q[:, :-1].copy(), ValueError, "q must be a float64 array of shape (2, 4)"),
        6: (0.0, ValueError, "samples needs finite dt > 0 [s] and substeps >= 1 (got dt=0, substeps=5)"),
        11: (((2, 1),), TypeError,
             "hooks[0] must be (0, saturation arrays), (1, disturbance arrays), (2, delay arrays) or "
             "(3, motor arrays)"),
        12: (bad_law, ValueError, "law term 0 of the output is not a (source, index, kind) that exists"),
        14: (logs[:3], TypeError, "logs must be a tuple (log_q, log_v, log_tau, log_u)"),
        13: (7, TypeError, "sensing must be None or a tuple (q_noise, v_noise, q_quantum, v_quantum)"),
        15: (np.zeros(5), ValueError, "ref must be a float64 vector of length 24"),
        17: (3, ValueError, "samples needs times of at least one sample and 0 <= k0 < samples (k0=3)"),
    }
    for index, (value, error, message) in cases.items():
        args = list(good)
        args[index] = value
        with pytest.raises(error, match=re.escape(message)):
            step(*args)
    with pytest.raises(ValueError, match="the laws' columns must cover every column"):
        step(*good[:12], half, *good[13:])
    np.testing.assert_array_equal(q, 0.1)
    assert step(*good) == samples - 1  # u_c = q_ref = 0 (its one term), every sample run, the log written
    assert np.array_equal(logs[0].reshape(samples, n, nv)[0], np.full((n, nv), 0.1))
