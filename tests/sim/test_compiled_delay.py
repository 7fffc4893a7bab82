"""The actuation delay on the compiled step (``ActuationDelay.compiled_hook``) against the Python stepper.

The compiled twin keeps each column's commands and due times as the Python hook does and chooses
the newest one due by the same comparisons of the same sums: the trajectories, the torque logs
and the saturation's and stops' records after it are the Python stepper's bit for bit (``==``),
for a single run and for batches of delays (0, a delay between physics steps, delays longer
than the ``KEPT_ROWS`` commands first kept, so the buffers are moved and grown), on compiled
samples and on the compiled period (the samples call turned off). A column with
jitter has no compiled form: that run steps in Python.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from armlaws.ctrl import FeedbackLinearization
from armlaws.ctrl.laws import make
from armlaws.sim import compiled
from armlaws.sim.loop import LoopSettings, simulate, simulate_columns
from armlaws.sim.perturbations import PlantSettings, build_plant
from armlaws.sim.references.joint import Step
from armlaws.sim.sensing.actuation_delay import KEPT_ROWS, ActuationDelay

needs_extension = pytest.mark.skipif(compiled._advance is None, reason=f"compiled step {compiled._MISSING}")
FIELDS = ("q", "v", "tau", "u_c")
DT = 0.001  # [s] the loop's physics step (LoopSettings' default)
# [s] none, between two physics steps (acts as 2 ms), and 1.6 and 3.2 times the commands first kept
DELAYS = (0.0, 0.0015, (KEPT_ROWS + 40) * DT, (3 * KEPT_ROWS + 11) * DT)


# the sensing study's law; a stiff PD that drives the joints into their torque limits and stops
LAWS = {"mpc": {}, "stiff-pd": {"kp": 100.0, "kd": 20.0}}


def _plant(robot, delay, jitter=0.0):
    """The physical plant (torque limits, joint stops) with the delay first; no collision checks."""
    plant = build_plant(robot, PlantSettings(actuation_delay=delay, delay_jitter=jitter, collisions="off"))
    names = [p.name for p in plant.perturbations]
    assert names == (["actuation-delay", "saturation"] if delay or jitter else ["saturation"])
    return plant


def _law(law):
    return make("pd" if law == "stiff-pd" else law, control_period=0.005, **LAWS[law])


def _path(path, monkeypatch):
    """``period``: no compiled samples call, so the loop steps its samples in Python and each
    period in one compiled ``advance`` call."""
    if path == "period":
        monkeypatch.setattr(compiled, "samples_function", lambda: None)


def _expected_calls(path):
    return {"samples": 1, "advance": 0} if path == "samples" else {"samples": 0, "advance": 400}


def _single(robot, law, plant, choice, monkeypatch, duration=2.0, amplitude=1.0):
    monkeypatch.setenv(compiled.VARIABLE, choice)
    return simulate(plant, FeedbackLinearization(robot.copy(), _law(law)), Step(amplitude), duration,
                    LoopSettings()).trajectory


def _equal(a, b):
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def _records(plant, robot):
    """The saturation's and the stops' records of a run."""
    saturation = next(p for p in plant.perturbations if p.name == "saturation")
    return saturation.summary(robot.joint_names, DT), plant.stops.summary()


@needs_extension
@pytest.mark.parametrize("path", ["samples", "period"])
@pytest.mark.parametrize("law", list(LAWS))
@pytest.mark.parametrize("delay", DELAYS[1:])
def test_a_delayed_run_on_the_compiled_step_is_the_python_steppers_bit_for_bit(ed7220c, monkeypatch, calls, law,
                                                                             delay, path):
    """One run per delay, compiled (whole samples, or one period per call) and on the Python
    stepper: ``==``, the torque limits' and the stops' records too."""
    runs, records = [], []
    for choice in ("off", "require"):
        plant = _plant(ed7220c, delay)
        _path(path if choice == "require" else "samples", monkeypatch)
        runs.append(_single(ed7220c, law, plant, choice, monkeypatch))
        records.append(_records(plant, ed7220c))
    assert calls == _expected_calls(path)
    _equal(runs[1], runs[0])
    assert records[1] == records[0]
    undelayed = _single(ed7220c, law, _plant(ed7220c, 0.0), "require", monkeypatch)
    assert not np.array_equal(undelayed.q, runs[1].q)  # the delay acts
    assert records[1][1]["first_event"] is not None  # a joint at its stop
    if law == "stiff-pd":
        assert records[1][0]["first_event"] is not None  # the torque limits after the delay clip


@needs_extension
@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("path", ["samples", "period"])
@pytest.mark.parametrize("law", list(LAWS))
def test_a_batch_of_delays_on_the_compiled_step_is_each_delays_python_run(ed7220c, monkeypatch, calls, law,
                                                                        path, threads):
    """The delays of ``DELAYS`` as the columns of one batch (the first without a delay hook: the
    identity there, as the sensing study's scan starts), compiled on one or two threads: each
    column is its single run on the Python stepper, ``==``, the records too."""
    monkeypatch.setenv(compiled.VARIABLE, "require")
    _path(path, monkeypatch)
    plants = [_plant(ed7220c, d) for d in DELAYS]
    controllers = [FeedbackLinearization(ed7220c.copy(), _law(law)) for _ in DELAYS]
    refs = np.stack([Step(1.0).sample(np.arange(401) * 0.005, np.zeros(4))] * len(DELAYS), axis=2)
    batch = simulate_columns(plants, controllers, refs, 2.0, threads=threads)
    assert calls == _expected_calls(path)
    for c, delay in enumerate(DELAYS):
        plant = _plant(ed7220c, delay)
        single = _single(ed7220c, law, plant, "off", monkeypatch)
        assert batch.errors[c] is None
        _equal(batch.trajectories[c], single)
        assert _records(plants[c], ed7220c) == _records(plant, ed7220c)
    # the delays act: no two columns alike
    assert len({batch.trajectories[c].q.tobytes() for c in range(len(DELAYS))}) == len(DELAYS)


@needs_extension
def test_a_delay_between_physics_steps_acts_from_the_next_step_on_the_compiled_step(ed7220c, monkeypatch, calls):
    """1.5 ms on the 1 ms grid is 2 ms (``ActuationDelay``'s docstring): the compiled runs of the
    two are the same bits, and differ from 1 ms."""
    runs = [_single(ed7220c, "mpc", _plant(ed7220c, d), "require", monkeypatch) for d in (0.0015, 0.002, 0.001)]
    assert calls["samples"] == 3
    _equal(runs[0], runs[1])
    assert not np.array_equal(runs[0].q, runs[2].q)


@needs_extension
def test_a_delay_with_jitter_steps_in_python(ed7220c, monkeypatch, calls):
    """Jitter draws from the hook's generator at every command: it has no compiled form, the run
    steps in Python whatever the choice, and its result is the one of ``off``."""
    assert ActuationDelay(0.002, 0.003).compiled_hook() is None
    runs = [_single(ed7220c, "mpc", _plant(ed7220c, 0.002, 0.003), choice, monkeypatch, duration=0.5)
            for choice in ("off", "require")]
    assert calls == {"samples": 0, "advance": 0}
    _equal(runs[1], runs[0])


@needs_extension
def test_the_compiled_delay_refuses_a_bad_hook_in_one_line(ed7220c):
    """A delay hook with a wrong state, size or tolerance is a Python error naming what it should be."""
    model = ed7220c.model
    n, nv = 2, 4
    q, v = np.full((n, nv), 0.1), np.zeros((n, nv))
    good = [model, [model.createData()], model, [model.createData()], q, v, np.zeros((n, nv)), np.zeros((n, nv)),
            0.001, 5, 0.0, False, None, None]
    message = ("the delay must be (2, delays (N,), tolerance [s] >= 0, kept rows >= 2, a delay_state of N "
               "columns)")
    delays = np.zeros(n)
    for hook in [(2, delays, 1e-9, KEPT_ROWS, compiled.delay_state(3)), (2, delays, -1.0, KEPT_ROWS,
                                                                         compiled.delay_state(n)),
                 (2, delays, 1e-9, 1, compiled.delay_state(n)), (2, delays, 1e-9, KEPT_ROWS, "state")]:
        with pytest.raises(TypeError, match=re.escape(message)):
            compiled._advance.advance(*good, (hook,))
    with pytest.raises(ValueError, match=re.escape("delay delays must be a float64 vector of length 2")):
        compiled._advance.advance(*good, ((2, np.zeros(3), 1e-9, KEPT_ROWS, compiled.delay_state(n)),))
    with pytest.raises(ValueError, match=re.escape("delay_state needs columns >= 1 (got 0)")):
        compiled.delay_state(0)
    np.testing.assert_array_equal(q, 0.1)  # nothing stepped
    compiled._advance.advance(*good, ((2, delays, 1e-9, KEPT_ROWS, compiled.delay_state(n)),))
    assert not np.array_equal(q, np.full((n, nv), 0.1))  # the good hook steps: gravity pulls the arm
