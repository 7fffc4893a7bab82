"""Sweep points in batches: the executor gets one task per batch of points sharing a plant model.

``tasks`` groups the points as ``armlaws.lab.batch.plan`` groups their experiments (a point whose
spec cannot be read is a task of its own, to be recorded as failed); ``run_points`` runs one task
in a worker, through ``armlaws.lab.batch.run_experiments``, and returns one record per point, the
record ``run_sweep`` writes for a point run alone (``armlaws.lab.sweep.run.run_point``). A task
carries the experiments ``tasks`` read for its points, so that a worker does not read each
point's spec again (about 0.5 ms a point).
"""

from __future__ import annotations

import time
import traceback

from armlaws.core.errors import ArmlawsError, RunStopped
from armlaws.lab.batch import plan, run_experiments
from armlaws.lab.sweep.spec import experiment_of


def tasks(points, batch: int | None = None, workers: int = 1) -> tuple:
    """``(tasks, plan line)``: lists of ``(point, experiment)`` pairs, those of one batch together
    (a group cut into at least ``workers`` batches), the others alone; the experiment is None for
    a point whose spec ``experiment_of`` refuses (a task of its own)."""
    readable, tasks_ = [], []
    for p in points:
        try:
            readable.append((p, experiment_of(p)))
        except ArmlawsError:
            tasks_.append([(p, None)])  # recorded as failed by run_points, as run_point records it
    the_plan = plan([exp for _, exp in readable], batch, spread=workers)
    tasks_ += [[readable[i] for i in members] for members in the_plan.batches]
    tasks_ += [[readable[i]] for i, _ in the_plan.single]
    return tasks_, the_plan.describe()


def run_points(task, flat_metrics, threads: int | None = None) -> list:
    """Run one task of ``tasks`` (in a worker): every point's record, in order (``run_point``'s
    fields).

    ``flat_metrics`` turns a run's metrics into the record's row (``run.flat_metrics``).
    """
    start = time.perf_counter()
    points = [p for p, _ in task]
    records = [{"index": p.index, "key": p.key, "params": p.params, "status": "ok", "error": None,
                "metrics": {}} for p in points]
    experiments, where = [], []
    for rec, (p, exp) in zip(records, task, strict=True):
        try:
            experiments.append(experiment_of(p) if exp is None else exp)  # None: its error, recorded
            where.append(rec)
        except Exception as exc:  # a failing point is recorded, not raised
            _failed(rec, exc)
    try:
        outcomes, _ = run_experiments(experiments, batch=max(1, len(experiments)), threads=threads)
    except Exception as exc:  # the batch itself failed: every point says why
        outcomes = [exc] * len(experiments)
    for rec, outcome in zip(where, outcomes, strict=True):
        if isinstance(outcome, Exception):
            _failed(rec, outcome)
            continue
        rec["metrics"] = flat_metrics(outcome.metrics)
        if outcome.error is not None:
            rec["status"], rec["error"] = status_of(outcome.error), str(outcome.error)
    share = (time.perf_counter() - start) / max(1, len(points))
    for rec in records:
        rec["metrics"]["point_wall_time_s"] = share
    return records


def _failed(record, exc) -> None:
    record["status"] = "failed"
    record["error"] = f"{type(exc).__name__}: {exc}"
    record["traceback"] = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__, limit=-3))


def status_of(error) -> str:
    """A finished point's status from its result's error: "stopped" by a monitor (``--collisions
    stop``, a contact, not a failure of the law), else "diverged"."""
    return "stopped" if isinstance(error, RunStopped) else "diverged"
