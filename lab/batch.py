"""Many experiments at once: the runs that share a plant model in batches of columns, in lock-step.

``run_experiments(experiments)`` gives what ``armlaws.lab.experiment.run`` gives for each of
them, in order: every run is prepared by the same ``armlaws.lab.experiment.prepare``, and the
runs that share the robot, the plant's model (model-changing perturbations, motors), the
controller's model, the loop settings, the duration and whether the joints have stops form a
group, stepped as batches of up to ``batch`` columns by the one loop
(``armlaws.sim.loop.simulate_columns``), every column with its own law settings, reference,
amplitude, start, seed and plant hooks. A run whose law or hooks step one column at a time
(their own declaration, ``columns``) runs on its own; ``plan`` says which and why, and its counts
add up to the number of runs. Each batched run's result equals its single run's bit for bit
(tests/lab/test_batch.py); its wall time is its share of the batch's.
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass

import numpy as np

from armlaws.core.caps import samples
from armlaws.core.errors import ArmlawsError, ConfigError
from armlaws.core.fields import Integer, require
from armlaws.core.progress import QUIET
from armlaws.core.threads import check_threads
from armlaws.ctrl.feedforward import steps_columns
from armlaws.ctrl.laws import law_class
from armlaws.lab.experiment import Experiment, model_key, prepare, result_of, run
from armlaws.sim.loop import simulate_columns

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


def group_key(exp: Experiment) -> str:
    """What the runs of one batch must share: the plant's and the controller's models, the loop
    and duration, and whether the joints have stops (their mode, restitution and the collision
    checks are per run)."""
    shared = {**model_key(exp), "armature_in_controller": exp.armature_in_controller if exp.actuators else None,
              "controller_model": exp.model,
              "loop": dataclasses.asdict(exp.loop), "duration": exp.duration,
              "stops": exp.plant.joint_limits != "off"}
    return json.dumps(shared, sort_keys=True, default=str)


def single_reason(exp: Experiment) -> str | None:
    """Why ``exp`` runs on its own (one line), or None if a batch can step it, from the
    declarations of its law and of the wrappers around it (``columns``)."""
    try:
        columns = law_class(exp.law).columns
    except ArmlawsError:
        return None  # the run's preparation reports it
    if not steps_columns(columns, exp.feedforward, exp.preview):
        what = "the reference feedforward" if exp.feedforward else "the MPC preview" if exp.preview else "it"
        return f"law {exp.law!r}: {what} steps one column at a time"
    return None


@dataclass
class Plan:
    """How a list of experiments runs: batches of indices, and the single runs with their reason."""

    batches: list
    single: list  # (index, reason)

    def move_to_single(self, index: int, reason: str) -> None:
        """Run ``index`` leaves its batch for the single loop (its hooks step one column at a time)."""
        for batch in self.batches:
            if index in batch:
                batch.remove(index)
        self.batches = [b for b in self.batches if b]
        self.single.append((index, reason))

    def describe(self) -> str:
        """One line for the output of sweeps and studies; its counts add up to the runs."""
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


def _columns_reason(prepared) -> str | None:
    """Why a prepared run cannot be a column of a batch: its controller or a plant hook steps one
    run at a time (their declaration, ``columns``)."""
    if not getattr(prepared.controller, "columns", False):
        return f"the controller {type(prepared.controller).__name__} steps one run at a time"
    for hook in prepared.plant.perturbations:
        if not getattr(hook, "columns", False):
            return f"plant hook {type(hook).__name__} steps one run at a time"
    return None


def run_experiments(experiments, batch: int | None = None, threads: int | None = None, progress=QUIET):
    """Run every experiment: ``(outcomes, plan)``, an outcome per experiment in order, its
    ``Result`` or the ``ArmlawsError`` that stopped it before the loop (as ``run`` raises it).

    Parameters
    ----------
    experiments : sequence of Experiment
    batch : int, optional
        [runs] largest batch (default ``AUTO_BATCH``).
    threads : int, optional
        Threads of Pinocchio's parallel algorithms and the compiled step (default: the cores this
        process may use).
    progress : armlaws.core.progress.Progress, optional
        Told what runs (a batch of N, or one experiment's law) and counts one unit per experiment
        done (default: quiet).
    """
    experiments = list(experiments)
    threads = default_threads() if threads is None else check_threads(threads)
    the_plan = plan(experiments, batch)
    outcomes = [None] * len(experiments)
    cache = {}
    for indices in [list(b) for b in the_plan.batches]:  # copies: move_to_single changes the plan's
        ready, moved = [], 0
        for i in indices:
            try:
                prepared = prepare(experiments[i], cache=cache)
            except ArmlawsError as exc:
                outcomes[i] = exc
                continue
            reason = _columns_reason(prepared)
            if reason is not None:
                the_plan.move_to_single(i, reason)
                moved += 1
            else:
                ready.append((i, prepared))
        if ready:
            progress.stage(f"a batch of {len(ready)} in lock-step")
            _run_batch(ready, outcomes, threads)
        progress.advance(len(indices) - moved)  # those moved count when they run on their own
    for i, _ in the_plan.single:
        progress.stage(f"{experiments[i].law} on its own")
        try:
            outcomes[i] = run(experiments[i])
        except ArmlawsError as exc:
            outcomes[i] = exc
        progress.advance()
    return outcomes, the_plan


def _run_batch(ready, outcomes, threads: int) -> None:
    exp = ready[0][1].experiment
    n = samples(exp.duration, exp.loop.control_period)  # the loop's own count of logged samples
    t = np.arange(n) * exp.loop.control_period
    q0 = np.column_stack([p.q0 for _, p in ready])
    q_ref = np.stack([np.asarray(p.reference.sample(t, p.q0), float) for _, p in ready], axis=2)
    result = simulate_columns([p.plant for _, p in ready], [p.controller for _, p in ready], q_ref, exp.duration,
                              exp.loop, q0=q0, threads=threads)
    share = result.wall_time / len(ready)
    for (i, p), trajectory, error in zip(ready, result.trajectories, result.errors, strict=True):
        outcomes[i] = result_of(p, trajectory, share, error)
