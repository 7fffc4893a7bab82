"""``armlaws sweep SPEC.toml --out DIR``: many experiments, a table and summary plots."""

from __future__ import annotations

import sys

from armlaws.core import exits, stops
from armlaws.core.progress import Progress
from armlaws.core.threads import check_threads
from armlaws.lab.batch import batch_size, default_threads
from armlaws.lab.cli import options
from armlaws.lab.folder_lock import folder_lock
from armlaws.lab.outputs import prepare_folder
from armlaws.lab.sweep import batched
from armlaws.lab.sweep.bounds import Bounds, flags
from armlaws.lab.sweep.executors import check_workers, open_executor
from armlaws.lab.sweep.run import SUMMARY, finished, load_spec, points_folder, run_sweep
from armlaws.lab.sweep.spec import check_points
from armlaws.viz.sweep_plots import save_summary_plots


def _bar(total: int, done: int) -> Progress:
    """The sweep's bar over its points, on a terminal only (``armlaws.core.progress``)."""
    return Progress(total, "sweep", unit="point", initial=done)


def run(args) -> int:
    spec = load_spec(args.spec)
    # checked before anything is written, printed or started (0 is refused, not read as the default)
    workers = default_threads() if args.workers is None else check_workers(args.workers, args.dask)
    threads = max(1, default_threads() // workers) if args.threads is None else check_threads(args.threads)
    batch = batch_size(args.batch)
    out = prepare_folder(args.out)
    points = spec.points()
    check_points(points, args.spec)  # every point's keys, before anything is written or started
    bounds = Bounds(**options.typed(args, args.options).get("bounds", {}))
    where = f"Dask ({args.dask})" if args.dask else f"{args.workers or 'all'} local processes"
    # what this command runs: with --resume, the points not finished yet (run_sweep reads them
    # again under the folder's lock)
    done = finished(out, points) if args.resume else {}
    todo = [p for p in points if p.index not in done]
    how = "one point per task" if batch is None else (f"{batched.tasks(todo, batch, workers)[1]}, "
                                                     f"{threads} thread{'s' if threads != 1 else ''} per batch")
    resumed = f" ({len(done)} finished in {out}, {len(todo)} to run)" if args.resume else ""
    print(f"sweep {spec.name!r}: {len(points)} points over {', '.join(spec.axes) or 'no axis'}{resumed}, "
          f"on {where}; {how}")
    claim = getattr(args, "claim", None)
    if claim is not None and args.overwrite and not args.resume:
        # now, not when the sweep ends: the earlier records would be read as finished points
        removed = claim.clear()
        if removed:
            print(f"--overwrite: removed the {len(removed)} files of the earlier run in {out}")
    points_folder(out)
    try:
        # The lock before the executor: a busy folder is refused before any worker starts.
        # SIGTERM and SIGHUP stop it cleanly (armlaws.core.stops): no new point starts, the
        # workers end, the records already written stay and --resume continues.
        with stops.stage("running the points"), folder_lock(out, print), \
                open_executor(args.workers, args.dask) as executor:
            records = run_sweep(spec, out, executor, resume=args.resume, progress=_bar, notify=print, lock=False,
                                batch=batch, threads=threads, workers=workers, bounds=bounds)
    except stops.Stopped as stop:
        kept = len(finished(out, points))
        print(f"armlaws sweep: stopped by {stop}: {kept} of {len(points)} points are "
              f"recorded in {out / 'points'}; run the same command with --resume to continue", file=sys.stderr)
        return stops.exit_status(stop)
    with stops.stage(f"plotting into {out / 'plots'} (the table and every record are written)"):
        plots = save_summary_plots(out / "table.csv", spec.axes,
                                   [f"joints_max.{m}" for m in SUMMARY] + ["real_time_factor"],
                                   out / "plots")
    failed = [r for r in records if r["status"] in ("failed", "lost")]
    diverged = [r for r in records if r["status"] == "diverged"]
    stopped = [r for r in records if r["status"] == "stopped"]
    flagged = sum(bool(flags(r, bounds)) for r in records)
    tables = "table.csv" + (", table.parquet" if (out / "table.parquet").is_file() else "")
    print(f"wrote {out}/{tables} and {len(plots)} plots in {out}/plots: "
          f"{len(records) - len(failed) - len(diverged) - len(stopped)} ok, {len(diverged)} diverged, "
          + (f"{len(stopped)} stopped (--collisions stop), " if stopped else "") + f"{len(failed)} failed; "
          f"{flagged} flagged (the table's flags column)")
    for r in failed[:5]:
        print(f"  point {r['index']} failed: {r['error']}")
    if failed:
        print(f"armlaws sweep: {len(failed)} of {len(records)} points failed (exit status {exits.SWEEP_FAILED}; "
              f"their errors are in {out / 'table.csv'})", file=sys.stderr)
        return exits.SWEEP_FAILED
    return 0


def add_arguments(p) -> None:
    p.add_argument("spec", help="sweep spec (TOML): [base], [grid], [random]; see lab/sweep/spec.py")
    options.add_out(p)
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes (default: one per CPU)")
    p.add_argument("--dask", default=None, metavar="tcp://HOST:PORT|local",
                   help="run on a Dask scheduler, or 'local' for a LocalCluster on 127.0.0.1")
    p.add_argument("--batch", default="auto", metavar="N|auto|off",
                   help="points sharing a plant model run as batches of up to N in lock-step (auto: up to "
                        "256; off: one point per task)")
    p.add_argument("--threads", type=int, default=None, metavar="N",
                   help="threads of a batch's parallel dynamics (default: the cores the process may use, "
                        "shared among the workers)")
    p.add_argument("--resume", action="store_true",
                   help="keep the points already finished in --out and run the rest")
    p.set_defaults(options=options.add_settings(p.add_argument_group("plausibility bounds (the table's flags)"),
                                                Bounds, ("bounds",)))
