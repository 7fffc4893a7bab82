"""Parameter sweeps: many experiments from one spec, on any ``concurrent.futures.Executor``.

A spec (TOML) names a base experiment and the axes::

    experiment = "exp.toml"     # optional: an experiment file (sim.config) as the base
    [base]                      # Experiment fields, as in an experiment file, on top
    law = "mpc"
    reference = "step"
    duration = 4.0
    [base.law_params]
    n_c = 20

    [grid]                      # every combination of these values
    "law_params.n_p" = [50, 100, 150]
    "law_params.r_w" = [0.1, 0.631, 2.0]

    [random]                    # draws, each combined with every grid point
    draws = 5
    seed = 0
    "plant.payload" = { uniform = [0.0, 1.0] }        # [kg]
    "plant.seed" = { integers = [0, 1000] }

A key is a dotted path into the experiment: a field (``law``, ``amplitude``,
``robot``, ...), ``law_params.NAME``, or a field of a nested settings class
(``loop.physics_dt``, ``plant.link_mass_scale``). Distributions:
``uniform = [low, high]``, ``loguniform = [low, high]``, ``normal = [mean,
std]``, ``integers = [low, high)`` and ``choice = [values]``. Draw ``d`` uses
the generator ``default_rng([seed, d])``, so a point's values depend on its
draw only, never on the executor or on the order points finish.

``run_sweep`` submits the points not yet finished to an executor (a process
pool, or Dask through ``Client.get_executor()``: the same code path), and
writes each point's record to ``OUT/points/NNNNNN.json`` as soon as it
returns, atomically (temporary file + ``os.replace``), from the submitting
process. A point that raises is recorded with its error; the sweep goes on.
``resume=True`` skips points whose record exists (and whose parameters match).
At the end the records become one table, ``table.csv`` (and ``table.parquet``
when pyarrow is installed).
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import itertools
import json
import os
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.errors import ConfigError

DISTRIBUTIONS = ("uniform", "loguniform", "normal", "integers", "choice")
SPEC_KEYS = ("name", "base", "grid", "random")  # and experiment = FILE in a spec file
# Metrics of every point, reduced over joints (max), for the table's first columns and plots;
# the table calls them joints_max.<metric>.
SUMMARY = ("settling_time_5pct_s", "settling_time_2pct_s", "overshoot_pct", "rise_time_10_90_s",
           "steady_state_error_rad", "rms_error_rad", "max_error_rad", "max_abs_torque_Nm")
# Columns that measure the machine, not the physics (they differ between identical runs).
TIMING = ("wall_time_s", "real_time_factor", "point_wall_time_s")


@dataclass(frozen=True)
class Point:
    """One experiment of a sweep."""

    index: int  # [1] position in the spec's enumeration (grid-major, then draw)
    params: dict  # axis key -> value (JSON-serialisable)
    base: dict  # the spec's [base] table

    @property
    def key(self) -> str:
        """Hash of base and params: a record is reused on resume only if it matches."""
        text = json.dumps([self.base, self.params], sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Spec:
    """A parsed sweep spec."""

    base: dict  # Experiment fields (nested tables for law_params, loop, plant)
    grid: dict  # key -> list of values
    random: dict  # key -> {distribution: args}
    draws: int = 1  # [1] random draws per grid point (1 without [random])
    seed: int = 0  # [1] seed of the draws
    name: str = "sweep"

    @property
    def axes(self) -> list:
        return list(self.grid) + [k for k in self.random if k not in self.grid]

    def points(self) -> list:
        """Every point, grid-major then draw."""
        keys = list(self.grid)
        combos = list(itertools.product(*(self.grid[k] for k in keys))) if keys else [()]
        draws = [self._draw(d) for d in range(self.draws)]
        out = []
        for combo in combos:
            for drawn in draws:
                out.append(Point(len(out), {**dict(zip(keys, combo, strict=True)), **drawn}, self.base))
        return out

    def _draw(self, d: int) -> dict:
        rng = np.random.default_rng([self.seed, d])
        return {key: _sample(rng, key, dist) for key, dist in self.random.items()}


def _sample(rng, key, dist):
    (kind, args), = dist.items()
    if kind == "uniform":
        return float(rng.uniform(*args))
    if kind == "loguniform":
        return float(np.exp(rng.uniform(np.log(args[0]), np.log(args[1]))))
    if kind == "normal":
        return float(rng.normal(*args))
    if kind == "integers":
        return int(rng.integers(*args))
    return args[int(rng.integers(len(args)))]  # choice


def load_spec(path) -> Spec:
    """Read and check a spec file (TOML); ConfigError naming the bad key.

    ``experiment = "FILE.toml"`` (relative to the spec) starts the base from an
    experiment file (``armlaws simulate --config``); ``[base]`` goes on top.
    """
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"sweep spec {str(path)!r}: file not found")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"sweep spec {str(path)!r}: not valid TOML ({exc})") from None
    if "experiment" in data:
        from sim.config import merge, read

        file = (path.parent / str(data.pop("experiment"))).resolve()
        data["base"] = merge(read(file), data.get("base", {}))
    return parse_spec(data, where=str(path))


def parse_spec(data: dict, where: str = "spec") -> Spec:
    """Check a spec given as a dict (the TOML's tables)."""
    unknown = sorted(set(data) - set(SPEC_KEYS))
    if unknown:
        raise ConfigError(f"{where}: unknown table or key {', '.join(unknown)}; "
                          f"expected {', '.join(SPEC_KEYS)}")
    base = dict(data.get("base", {}))
    for key in _flatten(base):
        check_key(key, where, "[base]")
    grid = dict(data.get("grid", {}))
    for key, values in grid.items():
        check_key(key, where, "[grid]")
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{where}: [grid] {key!r} must be a non-empty list of values")
    random = dict(data.get("random", {}))
    draws = random.pop("draws", 1 if not random else None)
    seed = random.pop("seed", 0)
    if random and draws is None:
        raise ConfigError(f"{where}: [random] needs draws = N (draws per grid point)")
    if isinstance(draws, bool) or not isinstance(draws, int) or draws < 1:
        raise ConfigError(f"{where}: [random] draws={draws!r} must be an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"{where}: [random] seed={seed!r} must be an integer >= 0")
    for key, dist in random.items():
        check_key(key, where, "[random]")
        _check_distribution(key, dist, where)
    return Spec(base, grid, random, draws, seed, str(data.get("name", "sweep")))


def _check_distribution(key, dist, where):
    if not isinstance(dist, dict) or len(dist) != 1 or next(iter(dist)) not in DISTRIBUTIONS:
        raise ConfigError(f"{where}: [random] {key!r} = {dist!r} must be one of "
                          + ", ".join(f"{{ {d} = [...] }}" for d in DISTRIBUTIONS))
    (kind, args), = dist.items()
    if not isinstance(args, list) or (kind != "choice" and len(args) != 2) or not args:
        raise ConfigError(f"{where}: [random] {key!r}: {kind} takes "
                          + ("a non-empty list" if kind == "choice" else "[a, b]"))
    if kind == "loguniform" and not (args[0] > 0 and args[1] > 0):
        raise ConfigError(f"{where}: [random] {key!r}: loguniform bounds must be positive")
    if kind in ("uniform", "loguniform", "integers") and not args[0] < args[1]:
        raise ConfigError(f"{where}: [random] {key!r}: {kind} needs low < high, got {args}")


def _flatten(table: dict) -> dict:
    """{"law_params": {"n_p": 1}} -> {"law_params.n_p": 1}, one level, for the nested
    fields of ``_nested_fields``; other values (lists, tables) stay as they are."""
    nested = _nested_fields()
    out = {}
    for k, v in table.items():
        if isinstance(v, dict) and k in nested:
            out.update({f"{k}.{kk}": vv for kk, vv in v.items()})
        else:
            out[k] = v
    return out


def _nested_fields() -> dict:
    """Experiment fields holding a table: name -> settings dataclass (None: a free dict)."""
    from sim.experiment import Experiment

    out = {}
    for f in dataclasses.fields(Experiment):
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        if isinstance(default, dict):
            out[f.name] = None
        elif dataclasses.is_dataclass(default):
            out[f.name] = type(default)
    return out


def check_key(key: str, where: str = "spec", table: str = "") -> None:
    """ConfigError unless ``key`` names an Experiment field (dotted for nested settings)."""
    from sim.experiment import Experiment

    fields = [f.name for f in dataclasses.fields(Experiment)]
    nested = _nested_fields()
    head, _, rest = key.partition(".")
    if head not in fields:
        raise ConfigError(f"{where}: {table} key {key!r}: {head!r} is not an experiment field; "
                          f"expected one of {', '.join(fields)}")
    if rest and head not in nested:
        raise ConfigError(f"{where}: {table} key {key!r}: {head!r} has no sub-keys")
    settings = nested.get(head)
    if rest and settings is not None:
        names = [f.name for f in dataclasses.fields(settings)]
        if rest not in names:
            raise ConfigError(f"{where}: {table} key {key!r}: {settings.__name__} has no field "
                              f"{rest!r}; expected one of {', '.join(names)}")


def experiment_of(point: Point):
    """The ``Experiment`` of a point: the point's values over the base, built as an
    experiment file is (``sim.config.experiment_from_dict``)."""
    from sim.config import experiment_from_dict, merge

    override = {}
    for key, value in point.params.items():
        head, _, rest = key.partition(".")
        if rest:
            override.setdefault(head, {})[rest] = value
        else:
            override[head] = value
    return experiment_from_dict(merge(point.base, override), source=f"sweep point {point.index}")


def run_point(point: Point) -> dict:
    """Run one point (in a worker): its record, with ``status`` "ok" or "failed".

    Never raises for a bad point: the error is in the record.
    """
    from sim.experiment import run

    start = time.perf_counter()
    record = {"index": point.index, "key": point.key, "params": point.params,
              "status": "ok", "error": None, "metrics": {}}
    try:
        result = run(experiment_of(point))
        record["metrics"] = flat_metrics(result.metrics)
        if result.error is not None:
            record["status"], record["error"] = "diverged", str(result.error)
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
    return row


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def record_path(out: Path, index: int) -> Path:
    return Path(out) / "points" / f"{index:06d}.json"


def finished(out, points) -> dict:
    """Records already written for these points (index -> record), matching keys only."""
    done = {}
    for p in points:
        path = record_path(out, p.index)
        if not path.is_file():
            continue
        try:
            rec = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            continue  # cannot happen with atomic writes; recompute if it does
        if rec.get("key") == p.key:
            done[p.index] = rec
    return done


def run_sweep(spec: Spec, out, executor, resume: bool = False, progress=None) -> list:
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
        ``progress(total, done_before) -> bar`` with ``update(n)`` and
        ``close()`` (e.g. tqdm); None for no bar.

    Returns
    -------
    list of dict
        Every point's record, in point order.
    """
    from concurrent.futures import as_completed

    out = Path(out)
    points = spec.points()
    (out / "points").mkdir(parents=True, exist_ok=True)
    done = finished(out, points)
    if done and not resume:
        raise ConfigError(f"{out} already holds {len(done)} finished points of this sweep; "
                          "pass --resume to continue it, or choose another --out")
    todo = [p for p in points if p.index not in done]
    bar = progress(len(points), len(done)) if progress is not None else None
    futures = {executor.submit(run_point, p): p for p in todo}
    try:
        for future in as_completed(futures):
            p = futures[future]
            try:
                rec = future.result()
            except Exception as exc:  # the worker itself died (not a failing point)
                rec = {"index": p.index, "key": p.key, "params": p.params, "status": "failed",
                       "error": f"worker lost: {type(exc).__name__}: {exc}", "metrics": {}}
            _write_atomic(record_path(out, p.index), json.dumps(rec, default=_json) + "\n")
            done[p.index] = rec
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        for f in futures:
            f.cancel()
    records = [done[p.index] for p in points]
    write_table(records, spec.axes, out)
    return records


def _json(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


def table_rows(records, axes) -> tuple:
    """(columns, rows) of the sweep table: index, status, axes, summary, the rest, error."""
    rows = []
    for rec in records:
        row = {"index": rec["index"], "status": rec["status"]}
        row.update({k: _cell(rec["params"].get(k)) for k in axes})
        row.update({k: _cell(v) for k, v in rec["metrics"].items()})
        row["error"] = rec.get("error")
        rows.append(row)
    first = ["index", "status", *axes, *(f"joints_max.{m}" for m in SUMMARY)]
    rest = []
    for row in rows:
        rest += [k for k in row if k not in first and k != "error" and k not in rest]
    return first + rest + ["error"], rows


def _cell(value):
    """Lists (per-joint amplitudes, disturbances) go in one cell as JSON."""
    return json.dumps(value, default=_json) if isinstance(value, (list, dict, tuple)) else value


def write_table(records, axes, out) -> list:
    """table.csv (and table.parquet with pyarrow); returns the files written."""
    out = Path(out)
    columns, rows = table_rows(records, axes)
    buf = out / ".table.csv.tmp"
    with buf.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns, restval="")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: "" if v is None else v for k, v in row.items()})
    os.replace(buf, out / "table.csv")
    written = [out / "table.csv"]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    table = pa.Table.from_pylist([{c: _parquet_cell(row.get(c)) for c in columns} for row in rows])
    pq.write_table(table, out / "table.parquet")
    written.append(out / "table.parquet")
    return written


def _parquet_cell(value):
    # One type per column: numbers as float, text as text (bools and ints become float).
    if value is None:
        return None
    if isinstance(value, (bool, int, float, np.number)):
        return float(value)
    return str(value)


def read_table(path) -> tuple:
    """(columns, rows) of a table.csv, cells as text (for comparisons and plots)."""
    with Path(path).open(newline="") as fh:
        reader = csv.DictReader(fh)
        return list(reader.fieldnames), list(reader)
