"""Parameter sweeps: many experiments from one spec (``armlaws.lab.sweep.spec``), on any
``concurrent.futures.Executor``.

``run_sweep`` submits the points not yet finished to an executor (a process
pool, or Dask through ``Client.get_executor()``: the same code path), and
writes each point's record to ``OUT/points/NNNNNN.json`` as soon as it
returns, atomically (temporary file + ``os.replace``), from the submitting
process. A point that raises is recorded with its error (status "failed"),
one whose worker died with status "lost"; the sweep goes on. ``resume=True``
skips points whose record exists and whose parameters match, except lost ones.
At the end the records become one table, ``table.csv`` (and ``table.parquet``
when pyarrow is installed).
"""

from __future__ import annotations

import contextlib
import json
import time
import traceback
from concurrent.futures import as_completed
from pathlib import Path

import numpy as np

from armlaws.core.errors import ConfigError, OutputError
from armlaws.core.io import strict_json
from armlaws.core.io.atomic import write_bytes, write_text
from armlaws.core.io.csv_table import read_table, write_dict_rows
from armlaws.lab import numeric_warnings
from armlaws.lab.experiment import run
from armlaws.lab.folder_lock import folder_lock
from armlaws.lab.sweep import batched
from armlaws.lab.sweep.bounds import Bounds, flags
from armlaws.lab.sweep.spec import Point, Spec, check_points, experiment_of, load_spec, parse_spec

__all__ = ["Point", "Spec", "experiment_of", "load_spec", "parse_spec", "run_point", "run_sweep",
           "read_table", "write_table", "SUMMARY", "TIMING"]

# Metrics of every point, reduced over joints (max), for the table's first columns and plots;
# the table calls them joints_max.<metric>.
SUMMARY = ("settling_time_5pct_s", "settling_time_2pct_s", "overshoot_pct", "rise_time_10_90_s",
           "steady_state_error_rad", "rms_error_rad", "max_error_rad", "max_abs_torque_Nm")
# Columns that measure the machine, not the physics (they differ between identical runs).
TIMING = ("wall_time_s", "real_time_factor", "point_wall_time_s")


def run_point(point: Point) -> dict:
    """Run one point (in a worker): its record, with ``status`` "ok", "diverged", "stopped" (by a
    monitor: ``--collisions stop``) or "failed".

    Never raises for a bad point: the error is in the record.
    """
    numeric_warnings.quiet()  # also on a Dask worker, which armlaws did not start: the record says it diverged
    start = time.perf_counter()
    record = {"index": point.index, "key": point.key, "params": point.params,
              "status": "ok", "error": None, "metrics": {}}
    try:
        result = run(experiment_of(point))
        record["metrics"] = flat_metrics(result.metrics)
        if result.error is not None:
            record["status"], record["error"] = batched.status_of(result.error), str(result.error)
    except Exception as exc:  # a failing point is recorded, not raised
        record["status"] = "failed"
        record["error"] = f"{type(exc).__name__}: {exc}"
        record["traceback"] = traceback.format_exc(limit=-3)
    record["metrics"]["point_wall_time_s"] = time.perf_counter() - start
    return record


def flat_metrics(metrics: dict) -> dict:
    """metrics.json of a run as one flat row: scalars, max over joints, then per joint."""
    row = {}
    for k, v in metrics.items():
        if k != "joints" and (v is None or isinstance(v, (bool, int, float, str))):
            row[k] = v
    joints = metrics.get("joints", {})
    for name in SUMMARY:
        values = [j.get(name) for j in joints.values()]
        if any(v is None for v in values) or not values:
            row[f"joints_max.{name}"] = None  # undefined on some joint (e.g. never settled)
        else:
            row[f"joints_max.{name}"] = float(max(values))
    for joint, values in joints.items():
        for k, v in values.items():
            row[f"{joint}.{k}"] = v
    # for the flags (armlaws.lab.sweep.bounds): time at a position limit, over joints [s]; warnings
    stops = (metrics.get("joint_limits") or {}).get("joints", {})
    row["time_at_limit_s"] = float(sum(j.get("time_at_stop_s") or 0.0 for j in stops.values())) if stops else None
    row["warnings"] = len(metrics.get("warnings") or ())
    return row


def record_path(out: Path, index: int) -> Path:
    return Path(out) / "points" / f"{index:06d}.json"


STATUSES = ("ok", "failed", "diverged", "stopped")  # of a finished point ("lost" ones run again)


def is_record_of(rec, point: Point) -> bool:
    """Whether ``rec`` (parsed JSON) is a finished record of ``point``: a table with its index
    and key, its params, a known status and a metrics table."""
    return (isinstance(rec, dict) and rec.get("index") == point.index and rec.get("key") == point.key
            and isinstance(rec.get("params"), dict) and rec.get("status") in STATUSES
            and isinstance(rec.get("metrics"), dict))


def finished(out, points) -> dict:
    """Records already written for these points (index -> record).

    A file that is not a finished record of its point (unreadable, not JSON, a JSON list, a
    record of another spec or of an edited point, a lost point) is not one: the point runs
    again and its new record replaces the file. Refusing instead would leave the user to
    delete files by hand, and ``points/`` belongs to the sweep (written by ``run_sweep``
    only, atomically), so such a file is stale, never the only copy of a result.
    """
    done = {}
    for p in points:
        path = record_path(out, p.index)
        if not path.is_file():
            continue
        try:
            rec = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError):  # ValueError: JSONDecodeError
            continue
        if is_record_of(rec, p):
            done[p.index] = rec
    return done


def points_folder(out) -> Path:
    """``out/points``, created if missing; OutputError if it is a symbolic link or not a folder
    (the records would land wherever it leads)."""
    folder = Path(out) / "points"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create {folder}: {exc.strerror or exc}") from None
    if folder.is_symlink() or not folder.is_dir():
        raise OutputError(f"{folder} is {'a symbolic link' if folder.is_symlink() else 'not a folder'}; "
                          "a sweep writes its records in a folder of its own: remove it, or choose another --out")
    return folder


def run_sweep(spec: Spec, out, executor, resume: bool = False, progress=None, notify=None,
              lock: bool = True, batch=None, threads=None, workers: int = 1, bounds: Bounds | None = None) -> list:
    """Run every point of ``spec`` not yet in ``out`` on ``executor``.

    Parameters
    ----------
    spec : Spec
    out : str or Path
        Output folder: ``points/`` records, ``table.csv``, ``table.parquet``.
    executor : concurrent.futures.Executor
        Anything with ``submit`` returning ``concurrent.futures.Future``s
        (ProcessPoolExecutor, Dask's ``Client.get_executor()``, ...).
    resume : bool
        Keep the records already in ``out`` (else ``out`` must hold none).
    progress : callable, optional
        ``progress(total, done_before) -> bar`` with ``advance(n)`` and
        ``close()`` (``armlaws.core.progress.Progress``); None for no bar.
    notify : callable, optional
        ``notify(line)`` for what a user should know (a stale lock taken over, records
        replaced); None says nothing.
    lock : bool
        Hold ``out``'s lock (``armlaws.lab.folder_lock.folder_lock``) while running; False
        when the caller holds it already.
    batch : int, optional
        [points] submit the points sharing a plant model as batches of up to this many, stepped
        in lock-step (``armlaws.lab.sweep.batched``); None: one task per point.
    threads : int, optional
        Threads of a batch's parallel algorithms (default: the cores a worker may use).
    workers : int
        Workers of ``executor``: a group of points is cut into at least this many batches.
    bounds : Bounds, optional
        What a plausible point stays within: the table's ``flags`` (``armlaws.lab.sweep.bounds``).

    Returns
    -------
    list of dict
        Every point's record, in point order.

    Raises
    ------
    FolderBusy
        Another sweep is running in ``out`` (``armlaws.lab.folder_lock``).
    ConfigError
        ``out`` holds finished points and ``resume`` is False; a point's key its experiment
        would refuse (``spec.check_points``: before any point runs).
    """
    out = Path(out)
    points = spec.points()
    check_points(points, f"sweep {spec.name!r}")
    points_folder(out)
    with folder_lock(out, notify) if lock else contextlib.nullcontext():
        return _run_locked(spec, points, out, executor, resume, progress, notify, batch, threads, workers, bounds)


def _run_locked(spec, points, out, executor, resume, progress, notify, batch, threads, workers, bounds) -> list:
    done = finished(out, points)
    if done and not resume:
        raise ConfigError(f"{out} already holds {len(done)} finished points of this sweep; "
                          "pass --resume to continue it, or choose another --out")
    stale = sum(record_path(out, p.index).is_file() for p in points if p.index not in done)
    if stale and notify is not None:
        notify(f"{stale} record(s) in {out / 'points'} are not finished records of this spec's "
               "points (unreadable, edited point, lost worker): they are run again and replaced")
    todo = [p for p in points if p.index not in done]
    bar = progress(len(points), len(done)) if progress is not None else None
    if batch:  # one task per batch of points sharing a plant model
        futures = {executor.submit(batched.run_points, task, flat_metrics, threads): [p for p, _ in task]
                   for task in batched.tasks(todo, batch, workers)[0]}
    else:
        futures = {executor.submit(run_point, p): [p] for p in todo}
    try:
        for future in as_completed(futures):
            try:
                recs = future.result()
                recs = recs if isinstance(recs, list) else [recs]
            except Exception as exc:  # the worker itself died: not the points' fault
                recs = [{"index": p.index, "key": p.key, "params": p.params, "status": "lost",
                         "error": f"worker lost: {type(exc).__name__}: {exc}", "metrics": {}} for p in futures[future]]
            for p, rec in zip(futures[future], recs, strict=True):
                write_text(record_path(out, p.index), strict_json.dumps(rec) + "\n")
                done[p.index] = rec
            if bar is not None:
                bar.advance(len(recs))
    finally:
        if bar is not None:
            bar.close()
        for f in futures:
            f.cancel()
    records = [done[p.index] for p in points]
    write_table(records, spec.axes, out, bounds)
    return records


def _json(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


def table_rows(records, axes, bounds: Bounds | None = None) -> tuple:
    """(columns, rows) of the sweep table: index, status, flags (``armlaws.lab.sweep.bounds``),
    axes, summary, the rest, error."""
    bounds = bounds or Bounds()
    rows = []
    for rec in records:
        row = {"index": rec["index"], "status": rec["status"], "flags": ";".join(flags(rec, bounds)) or None}
        row.update({k: _cell(rec["params"].get(k)) for k in axes})
        row.update({k: _cell(v) for k, v in rec["metrics"].items()})
        row["error"] = rec.get("error")
        rows.append(row)
    first = ["index", "status", "flags", *axes, *(f"joints_max.{m}" for m in SUMMARY)]
    rest = []
    for row in rows:
        rest += [k for k in row if k not in first and k != "error" and k not in rest]
    return first + rest + ["error"], rows


def _cell(value):
    """Lists (per-joint amplitudes, disturbances) go in one cell as JSON."""
    return json.dumps(value, default=_json) if isinstance(value, (list, dict, tuple)) else value


def write_table(records, axes, out, bounds: Bounds | None = None) -> list:
    """table.csv (and table.parquet with pyarrow); returns the files written."""
    out = Path(out)
    columns, rows = table_rows(records, axes, bounds)
    write_dict_rows(out / "table.csv", columns, rows)
    written = [out / "table.csv"]
    try:  # the optional Parquet table: pyarrow is an extra
        import pyarrow as pa
        import pyarrow.parquet as pq  # (the same extra)
    except ImportError:
        return written
    kinds = {c: _column_kind([row.get(c) for row in rows]) for c in columns}
    table = pa.Table.from_pylist([{c: _parquet_cell(row.get(c), kinds[c]) for c in columns}
                                  for row in rows])
    buffer = pa.BufferOutputStream()  # then written atomically: a full disk names the file, table.csv stays
    pq.write_table(table, buffer)
    written.append(write_bytes(out / "table.parquet", buffer.getvalue().to_pybytes()))
    return written


def _column_kind(values) -> type:
    """One Parquet type per column: bool, float (any number), else str."""
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, (bool, np.bool_)) for v in present):
        return bool
    if all(isinstance(v, (int, float, np.number)) and not isinstance(v, bool) for v in present):
        return float
    return str


def _parquet_cell(value, kind):
    return None if value is None else kind(value)
