"""Sweep scaling: the same 100-point sweep on 1 and 2 local worker processes, and on Dask.

Each point is an 8 s MPC step on the ED7220C (Np from a grid, amplitude and
r_w drawn). Prints the wall time of each run and the ratio 2 workers / 1
worker (the issue's target: under 0.5), measured in one run; the tables of
the runs must agree apart from timing columns. It first measures how much
faster pure-Python work runs on 2 processes than on 1 here: the bound of any
sweep speed-up on this machine.

Run: python benchmarks/bench_sweep.py [--points 100] [--no-dask]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from argtypes import count

from armlaws.lab.sweep.executors import open_executor
from armlaws.lab.sweep.run import TIMING, parse_spec, read_table, run_sweep


def spec(points: int):
    draws = max(1, points // 5)
    return parse_spec({
        "name": "bench",
        "base": {"law": "mpc", "reference": "step", "duration": 8.0},
        "grid": {"law_params.n_p": [100, 150, 200, 250, 300]},
        "random": {"draws": draws, "seed": 0,
                   "amplitude": {"uniform": [0.1, 1.0]},
                   "law_params.r_w": {"loguniform": [0.3, 3.0]}},
    })


def timed(sweep, out, workers, dask=None) -> float:
    start = time.perf_counter()
    with open_executor(workers, dask) as executor:
        run_sweep(sweep, out, executor)
    return time.perf_counter() - start


def _burn(n: int) -> int:
    s = 0
    for i in range(n):
        s += i * i
    return s


def parallel_capacity() -> float:
    """Time of 8 pure-Python jobs on 1 process over their time on 2: about 2 on a machine
    with two free cores, about 1 when the two CPUs share one core's throughput."""
    from concurrent.futures import ProcessPoolExecutor

    walls = []
    for workers in (1, 2):
        with ProcessPoolExecutor(workers) as pool:
            list(pool.map(_burn, [10] * workers))  # start the workers
            start = time.perf_counter()
            list(pool.map(_burn, [2_000_000] * 8))
            walls.append(time.perf_counter() - start)
    return walls[0] / walls[1]


def physics(path):
    columns, rows = read_table(path)
    return [{c: r[c] for c in columns if c not in TIMING} for r in rows]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=count(1, 100_000), default=100)
    parser.add_argument("--no-dask", action="store_true", help="skip the Dask LocalCluster run")
    args = parser.parse_args(argv)
    sweep = spec(args.points)
    n = len(sweep.points())
    capacity = parallel_capacity()
    print(f"{n} points (8 s MPC steps on the ED7220C), {os.cpu_count()} CPUs; a pure-Python "
          f"job runs {capacity:.2f}x faster on 2 processes than on 1 on this machine now\n")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        runs = [("process pool, 1 worker", 1, None), ("process pool, 2 workers", 2, None)]
        if not args.no_dask:
            runs.append(("Dask LocalCluster, 2 workers", 2, "local"))
        walls = {}
        for i, (label, workers, dask) in enumerate(runs):
            walls[label] = timed(sweep, tmp / str(i), workers, dask)
        tables = [physics(tmp / str(i) / "table.csv") for i in range(len(runs))]
    same = all(t == tables[0] for t in tables)
    one = walls["process pool, 1 worker"]
    print("| executor | wall [s] | per point [ms] | vs 1 worker |\n|---|---|---|---|")
    for label, wall in walls.items():
        print(f"| {label} | {wall:.2f} | {wall / n * 1e3:.0f} | {wall / one:.2f} |")
    ratio = walls["process pool, 2 workers"] / one
    print(f"\n2 workers / 1 worker: {ratio:.2f} (target < 0.5: {'met' if ratio < 0.5 else 'not met'});"
          f" tables identical apart from timing: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
