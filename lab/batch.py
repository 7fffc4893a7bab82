"""Many experiments at once: the runs that share a plant model in batches, in lock-step.

``run_experiments(experiments)`` gives what ``armlaws.lab.experiment.run`` gives for each of
them, in order. Experiments that share the robot, the plant's model (model-changing
perturbations: payload, link mass scaling), the loop settings, the duration and the plant's
physical checks (joint stops, collisions) form a group; a group is stepped as batches of up to
``batch`` columns (``armlaws.sim.batch``), every column with its own law settings, reference,
amplitude, start, seed and torque or sensor perturbations. What a batch does not vectorize runs
on the single loop (``plan`` says which and why): ``mpc-qp`` (one QP per point and sample), the
MPC preview and the reference feedforward, integrators other than semi-implicit Euler, and plant
hooks without a batched form (e.g. an actuator model). Each batched run's result equals its
single run's to round-off (tests/lab/test_batch.py); its wall time is its share of the batch's.
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass

import numpy as np

from armlaws.core.errors import ArmlawsError, ConfigError
from armlaws.core.fields import Integer, require
from armlaws.ctrl.batch import BATCH_LAWS, BatchLinearization
from armlaws.ctrl.computed_torque import FeedbackLinearization
from armlaws.ctrl.laws import law_class
from armlaws.ctrl.laws import make as make_law
from armlaws.lab.experiment import (
    Experiment,
    build_reference,
    check_per_joint,
    load_robot,
    result_of,
    run,
    start_of,
)
from armlaws.sim import integrators
from armlaws.sim.batch.loop import simulate_batch
from armlaws.sim.batch.perturbations import BATCHED, NotBatchable
from armlaws.sim.batch.plant import BatchPlant
from armlaws.sim.batch.threads import check_threads
from armlaws.sim.model.collision import CollisionModel
from armlaws.sim.perturbations import build_plant, scale_effort
from armlaws.sim.perturbations.registry import effects

AUTO_BATCH = 256  # [runs] per batch by default: an 8 s run logs 4 x 1601 x nv floats (205 kB for nv = 4)


def default_threads() -> int:
    """The cores this process may use (``os.sched_getaffinity``, else the CPU count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on every platform
        return max(1, os.cpu_count() or 1)


def batch_size(text) -> int | None:
    """``--batch``: a number of runs, ``auto`` (``AUTO_BATCH``) or ``off`` (None: no batches)."""
    if text in (None, "auto"):
        return AUTO_BATCH
    if text == "off":
        return None
    try:
        value = int(text)
    except (TypeError, ValueError):
        raise ConfigError(f"--batch {text!r}: expected a number of runs, auto or off") from None
    return require("--batch", value, Integer(lo=1), "runs")


def model_key(exp: Experiment) -> dict:
    """What makes the plant's model: the robot, its locks and the model-changing perturbations."""
    p = exp.plant
    changes = {f.name: getattr(p, f.name) for effect in effects() if effect.stage == "model"
               for f in dataclasses.fields(effect.settings_class)}
    return {"robot": exp.robot, "locked": exp.locked, "model": changes}


def group_key(exp: Experiment) -> str:
    """What the runs of one batch must share: the plant model, the loop and duration, and whether
    the joints have stops (their mode, restitution and the collision checks are per run)."""
    shared = {**model_key(exp), "loop": dataclasses.asdict(exp.loop), "duration": exp.duration,
              "stops": exp.plant.joint_limits != "off"}
    return json.dumps(shared, sort_keys=True, default=str)


def single_reason(exp: Experiment) -> str | None:
    """Why ``exp`` runs on the single loop (one line), or None if a batch can step it."""
    if law_class(exp.law) not in BATCH_LAWS:
        return f"law {exp.law!r} has no batched form"
    if exp.feedforward or exp.preview:
        return "the reference feedforward and the MPC preview are not batched"
    if exp.actuators is not None:  # their armature changes both models, their envelope the torque
        return "actuator models are not batched"
    if not integrators.INTEGRATORS.entry(exp.loop.integrator).data.get("inline"):
        return f"integrator {exp.loop.integrator!r}: batches step semi-implicit Euler only"
    return None


@dataclass
class Plan:
    """How a list of experiments runs: batches of indices, and the single runs with their reason."""

    batches: list
    single: list  # (index, reason)

    def describe(self) -> str:
        """One line for the output of sweeps and studies."""
        sizes = [len(b) for b in self.batches]
        batched = (f"{sum(sizes)} in {len(sizes)} batch{'es' if len(sizes) != 1 else ''} of up to "
                   f"{max(sizes)} sharing a plant model" if sizes else "none batched")
        if not self.single:
            return f"batched: {batched}"
        reasons = sorted({r for _, r in self.single})
        return f"batched: {batched}; {len(self.single)} on the single loop ({'; '.join(reasons)})"


def plan(experiments, batch: int | None = None, spread: int = 1) -> Plan:
    """Group ``experiments`` into batches of at most ``batch`` runs (default ``AUTO_BATCH``), a group
    cut into at least ``spread`` batches when it has that many runs (one per worker of a pool)."""
    limit = AUTO_BATCH if batch is None else require("batch", batch, Integer(lo=1), "runs")
    groups, single = {}, []
    for i, exp in enumerate(experiments):
        reason = single_reason(exp)
        if reason is not None:
            single.append((i, reason))
            continue
        groups.setdefault(group_key(exp), []).append(i)
    batches = []
    for members in groups.values():
        size = max(1, min(limit, -(-len(members) // max(1, spread))))
        batches += [members[k:k + size] for k in range(0, len(members), size)]
    return Plan(batches, single)


def make_law_cached(exp: Experiment, cache: dict):
    """The experiment's auxiliary law, one design per distinct setting (designs are only read)."""
    key = (exp.law, exp.loop.control_period, json.dumps(exp.law_params, sort_keys=True, default=str))
    if key not in cache:
        cache[key] = make_law(exp.law, control_period=exp.loop.control_period, **exp.law_params)
    return cache[key]


class _Prepared:
    """One batched run before the loop: what ``lab.experiment.run`` builds for it."""

    def __init__(self, exp, robots, laws, collisions):
        self.exp = exp
        key = (exp.robot, None if exp.locked is None else tuple(exp.locked))
        if key not in robots:
            robots[key] = load_robot(exp.robot, exp.locked)
        robot = robots[key]
        if np.any(np.asarray(exp.effort_scale, dtype=float) != 1.0):
            robot = scale_effort(robot, exp.effort_scale)
        check_per_joint(exp, robot)  # as lab.experiment.run, before anything is built
        self.robot = robot
        self.reference = build_reference(exp, robot)
        self.law = make_law_cached(exp, laws)
        self.controller = FeedbackLinearization(robots[key], self.law)  # the model is only read
        self.q0, self.q0_source = start_of(exp, robot, self.reference)
        shared = None
        if exp.plant.collisions != "off":
            table = None if exp.plant.table_height == "none" else exp.plant.table_height
            ckey = (json.dumps(model_key(exp), sort_keys=True, default=str), str(table),
                    np.asarray(self.q0, float).tobytes())
            if ckey not in collisions:
                collisions[ckey] = CollisionModel(robot, self.q0, table)
            shared = collisions[ckey]
        self.plant = build_plant(robot, exp.plant, exp.loop.physics_dt, self.q0, collisions=shared)
        unknown = [type(h).__name__ for h in self.plant.perturbations if type(h) not in BATCHED]
        if unknown:
            raise NotBatchable(f"plant hook {', '.join(unknown)} has no batched form")
        if self.plant.stops is not None:
            self.plant.stops.check_start(self.q0)


def run_experiments(experiments, batch: int | None = None, threads: int | None = None):
    """Run every experiment: ``(outcomes, plan)``, an outcome per experiment in order, its
    ``Result`` or the ``ArmlawsError`` that stopped it before the loop (as ``run`` raises it).

    Parameters
    ----------
    experiments : sequence of Experiment
    batch : int, optional
        [runs] largest batch (default ``AUTO_BATCH``).
    threads : int, optional
        Threads of Pinocchio's parallel algorithms (default: the cores this process may use).
    """
    experiments = list(experiments)
    threads = default_threads() if threads is None else check_threads(threads)
    the_plan = plan(experiments, batch)
    outcomes = [None] * len(experiments)
    robots, laws, collisions = {}, {}, {}
    for indices in the_plan.batches:
        ready = []
        for i in indices:
            try:
                ready.append((i, _Prepared(experiments[i], robots, laws, collisions)))
            except NotBatchable as exc:
                the_plan.single.append((i, str(exc)))
            except ArmlawsError as exc:
                outcomes[i] = exc
        if ready:
            _run_batch(ready, outcomes, threads)
    for i, _ in the_plan.single:
        try:
            outcomes[i] = run(experiments[i])
        except ArmlawsError as exc:
            outcomes[i] = exc
    return outcomes, the_plan


def _run_batch(ready, outcomes, threads: int) -> None:
    first = ready[0][1]
    exp = first.exp
    n = int(round(exp.duration / exp.loop.control_period)) + 1
    t = np.arange(n) * exp.loop.control_period
    plant = BatchPlant([p.plant for _, p in ready], threads)
    controller = BatchLinearization(first.controller.model, [p.law for _, p in ready], threads)
    q0 = np.column_stack([p.q0 for _, p in ready])
    q_ref = np.stack([np.asarray(p.reference.sample(t, p.q0), float) for _, p in ready], axis=2)
    result = simulate_batch(plant, controller, q_ref, exp.duration, exp.loop, q0=q0)
    share = result.wall_time / len(ready)
    for (i, p), trajectory, error in zip(ready, result.trajectories, result.errors, strict=True):
        outcomes[i] = result_of(p.exp, p.robot, p.controller, p.plant, p.reference, trajectory, share, error,
                                p.q0, p.q0_source)
