"""Sweeps: spec checks, failing points recorded, kill + resume, and the Dask path."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import CountingExecutor

from armlaws.core import exits
from armlaws.core.errors import ConfigError
from armlaws.core.io import strict_json
from armlaws.lab.sweep.run import TIMING, load_spec, parse_spec, read_table, run_sweep

# Short PD steps: the grid has a point whose law does not exist (it must fail and be recorded).
SPEC = """
name = "test"
[base]
law = "pd"
reference = "step"
duration = 0.3
[grid]
law = ["pd", "no_such_law"]
"law_params.kp" = [4.0, 24.0]
[random]
draws = 2
seed = 7
amplitude = { uniform = [0.1, 0.5] }
"""


def _spec(tmp_path, text=SPEC):
    path = tmp_path / "spec.toml"
    path.write_text(text)
    return load_spec(path)


def _physics(path):
    """Table rows without the timing columns (they measure the machine)."""
    columns, rows = read_table(path)
    keep = [c for c in columns if c not in TIMING]
    return keep, [{c: r[c] for c in keep} for r in rows]


def test_points_are_the_grid_times_the_draws(tmp_path):
    spec = _spec(tmp_path)
    points = spec.points()
    assert len(points) == 2 * 2 * 2
    assert [p.index for p in points] == list(range(8))
    # a draw depends on its seed and index only: the same amplitude at every grid point
    amps = [p.params["amplitude"] for p in points]
    assert amps[0::2] == [amps[0]] * 4 and amps[1::2] == [amps[1]] * 4
    assert amps[0] == pytest.approx(np.random.default_rng([7, 0]).uniform(0.1, 0.5))


def test_failing_point_is_recorded_and_the_sweep_finishes(tmp_path):
    spec = _spec(tmp_path)
    with CountingExecutor() as ex:
        records = run_sweep(spec, tmp_path / "out", ex)
    assert [r["status"] for r in records] == ["ok"] * 4 + ["failed"] * 4
    assert all("law='no_such_law'" in r["error"] for r in records[4:])
    _, rows = read_table(tmp_path / "out" / "table.csv")
    assert len(rows) == 8
    assert rows[5]["status"] == "failed" and "ConfigError" in rows[5]["error"]
    # PD with kp = 24 settles near 0.67 s at 5 %; 0.3 s is too short: None, said as empty
    assert rows[2]["joints_max.settling_time_5pct_s"] == ""
    assert float(rows[0]["waist.max_abs_torque_Nm"]) > 0
    # records are on disk, one file per point
    assert len(list((tmp_path / "out" / "points").glob("*.json"))) == 8


def test_resume_runs_only_the_missing_points(tmp_path):
    spec = _spec(tmp_path)
    with CountingExecutor() as ex:
        run_sweep(spec, tmp_path / "full", ex)
    reference = _physics(tmp_path / "full" / "table.csv")
    out = tmp_path / "part"
    with CountingExecutor() as ex:
        run_sweep(spec, out, ex)
    for i in (1, 4, 6):
        (out / "points" / f"{i:06d}.json").unlink()
    with pytest.raises(ConfigError, match="--resume"):
        run_sweep(spec, out, CountingExecutor())
    with CountingExecutor() as ex:
        run_sweep(spec, out, ex, resume=True)
        assert ex.submitted == 3
    assert _physics(out / "table.csv") == reference


def test_killed_sweep_resumes_to_the_same_table(tmp_path):
    """SIGKILL a CLI sweep halfway; --resume computes only the missing points."""
    text = SPEC.replace("duration = 0.3", "duration = 1.5").replace("draws = 2", "draws = 4")
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(text)
    spec = load_spec(spec_path)
    with CountingExecutor() as ex:
        run_sweep(spec, tmp_path / "full", ex)
    out = tmp_path / "killed"
    cmd = [sys.executable, "-c", "import sys; from armlaws.lab.cli import main; sys.exit(main())",
           "sweep", str(spec_path), "--out", str(out), "--workers", "1"]
    # cwd outside the checkout: "python -c" puts the cwd first on sys.path, which would import the
    # checkout's packages instead of the installed ones the in-process sweep uses.
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True, cwd=tmp_path)
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline:
            n = len(list((out / "points").glob("*.json"))) if (out / "points").is_dir() else 0
            if n >= 4 or proc.poll() is not None:
                break
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the CLI and its pool worker
        proc.wait()
    done = len(list((out / "points").glob("*.json")))
    assert 4 <= done < 16, f"kill came at {done} of 16 points"
    assert not (out / "table.csv").exists()
    for path in (out / "points").glob("*.json"):
        strict_json.loads(path.read_text())  # every record is whole (atomic writes)
    with CountingExecutor() as ex:
        run_sweep(spec, out, ex, resume=True)
        assert ex.submitted == 16 - done
    assert _physics(out / "table.csv") == _physics(tmp_path / "full" / "table.csv")


def test_a_changed_point_is_recomputed_on_resume(tmp_path):
    spec = _spec(tmp_path)
    out = tmp_path / "out"
    with CountingExecutor() as ex:
        run_sweep(spec, out, ex)
    changed = _spec(tmp_path, SPEC.replace("duration = 0.3", "duration = 0.2"))
    with CountingExecutor() as ex:
        run_sweep(changed, out, ex, resume=True)
        assert ex.submitted == 8


def test_dask_local_cluster_runs_the_same_spec(tmp_path):
    from armlaws.lab.sweep.executors import open_executor

    spec = _spec(tmp_path)
    with CountingExecutor() as ex:
        run_sweep(spec, tmp_path / "threads", ex)
    with open_executor(workers=2, dask="local") as ex:
        assert type(ex).__name__ == "ClientExecutor"
        info = ex._client.scheduler_info()  # the executor's client (distributed.cfexecutor)
        addresses = [info["address"], *info["workers"]]
        assert len(addresses) == 3 and all(a.startswith("tcp://127.0.0.1:") for a in addresses)
        records = run_sweep(spec, tmp_path / "dask", ex)
    assert [r["status"] for r in records] == ["ok"] * 4 + ["failed"] * 4
    assert _physics(tmp_path / "dask" / "table.csv") == _physics(tmp_path / "threads" / "table.csv")


def test_process_pool_path(tmp_path):
    from armlaws.lab.sweep.executors import open_executor

    spec = _spec(tmp_path)
    with open_executor(workers=2) as ex:
        records = run_sweep(spec, tmp_path / "pool", ex)
    assert sum(r["status"] == "ok" for r in records) == 4


@pytest.mark.parametrize(("text", "match"), [
    ("[base]\nlaww = 'pd'\n", "'laww' is not an experiment field"),
    ("[grid]\n'loop.physics_step' = [0.001]\n", "LoopSettings has no field 'physics_step'"),
    ("[grid]\nlaw = []\n", "must be a non-empty list"),
    ("[random]\ndraws = 2\namplitude = { gauss = [0, 1] }\n", "must be one of"),
    ("[random]\namplitude = { uniform = [0, 1] }\n", "needs draws = N"),
    ("[random]\ndraws = 2\namplitude = { uniform = [1, 0] }\n", "needs low < high"),
    ("[axes]\nx = 1\n", "unknown key 'axes'; expected one of base, grid, name, random"),
])
def test_bad_specs_name_the_key(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_spec(path)


def test_cli_sweep(tmp_path, capsys):
    from armlaws.lab.cli import main

    path = tmp_path / "spec.toml"
    path.write_text(SPEC)
    # four points name an unknown law: they fail as points, and the sweep says so in its exit status
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--workers", "1"]) == exits.SWEEP_FAILED
    out, err = capsys.readouterr()
    assert "8 points" in out and "4 ok, 0 diverged, 4 failed" in out
    assert "point/s" not in err and "it/s" not in err  # no bar when stderr is not a terminal
    assert (tmp_path / "o" / "plots").is_dir()
    assert any(Path(tmp_path / "o" / "plots").glob("*__vs__law_params_kp.png"))
    assert main(["sweep", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "x")]) == 2


def test_parse_spec_without_random_is_one_draw():
    spec = parse_spec({"base": {"duration": 0.1}, "grid": {"law": ["pd", "hinf"]}})
    assert spec.draws == 1 and len(spec.points()) == 2


def test_base_from_an_experiment_file(tmp_path):
    from armlaws.lab.sweep.run import experiment_of

    (tmp_path / "exp.toml").write_text('law = "mpc"\nduration = 0.2\n[law_params]\nn_c = 10\n')
    (tmp_path / "spec.toml").write_text(
        'experiment = "exp.toml"\n[base]\nduration = 0.3\n[grid]\n"law_params.n_p" = [100, 200]\n')
    spec = load_spec(tmp_path / "spec.toml")
    exps = [experiment_of(p) for p in spec.points()]
    assert [e.law_params for e in exps] == [{"n_c": 10, "n_p": 100}, {"n_c": 10, "n_p": 200}]
    assert {e.law for e in exps} == {"mpc"} and {e.duration for e in exps} == {0.3}


def test_parquet_table_matches_the_csv(tmp_path):
    import pyarrow.parquet as pq  # in the test extra; the parquet extra for users

    spec = _spec(tmp_path)
    with CountingExecutor() as ex:
        run_sweep(spec, tmp_path / "out", ex)
    columns, rows = read_table(tmp_path / "out" / "table.csv")
    table = pq.read_table(tmp_path / "out" / "table.parquet").to_pylist()
    assert list(table[0]) == columns and len(table) == len(rows) == 8
    for csv_row, pq_row in zip(rows, table, strict=True):
        for c in columns:
            want, got = csv_row[c], pq_row[c]
            if want == "":
                assert got is None, c
            elif isinstance(got, bool):
                assert str(got) == want, c
            elif isinstance(got, float):
                assert got == pytest.approx(float(want), rel=1e-12), c
            else:
                assert got == want, c


def test_a_lost_worker_is_recorded_and_rerun_on_resume(tmp_path):
    from concurrent.futures import Executor, Future
    from concurrent.futures.process import BrokenProcessPool

    class DiesOnPoint3(Executor):
        def submit(self, fn, point):
            f = Future()
            if point.index == 3:
                f.set_exception(BrokenProcessPool("a child process terminated abruptly"))
            else:
                f.set_result(fn(point))
            return f

    spec = _spec(tmp_path)
    records = run_sweep(spec, tmp_path / "out", DiesOnPoint3())
    assert records[3]["status"] == "lost" and "BrokenProcessPool" in records[3]["error"]
    with CountingExecutor() as ex:
        records = run_sweep(spec, tmp_path / "out", ex, resume=True)
        assert ex.submitted == 1
    assert records[3]["status"] == "ok"
