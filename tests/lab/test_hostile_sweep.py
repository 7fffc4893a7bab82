"""Hostile sweeps: bad specs in one line, one sweep per folder (a lock, stale locks taken
over), resume over records that are not point records, and signals that stop a sweep cleanly
without leaving a worker behind."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time

import psutil
import pytest
from helpers import CountingExecutor

from armlaws.core.errors import ConfigError
from armlaws.core.io import strict_json
from armlaws.lab.cli import main
from armlaws.lab.folder_lock import LOCK_NAME, FolderBusy, folder_lock
from armlaws.lab.sweep.run import load_spec, read_table, record_path, run_sweep

FAST = """
name = "fast"
[base]
law = "pd"
duration = 0.2
[random]
draws = 6
seed = 3
amplitude = { uniform = [0.1, 0.5] }
"""
# About 0.2 s a point on a quiet machine: a signal lands while points run.
SLOW = FAST.replace("duration = 0.2", "duration = 20.0").replace("draws = 6", "draws = 40")
CLI = [sys.executable, "-c", "import sys; from armlaws.lab.cli import main; sys.exit(main())"]


def _write(tmp_path, text, name="spec.toml"):
    path = tmp_path / name
    path.write_text(text) if isinstance(text, str) else path.write_bytes(text)
    return path


# -- specs ------------------------------------------------------------------------------

BAD_SPECS = [
    ("base_number", "base = 3\n", r"base = 3 must be a table \(\[base\] with experiment keys\)"),
    ("grid_number", "grid = 3\n", r"grid = 3 must be a table"),
    ("random_number", "random = 3\n", r"random = 3 must be a table"),
    ("uniform_text", "[random]\ndraws = 2\namplitude = { uniform = [0, 'b'] }\n",
     r"\[random\] 'amplitude': uniform = \[0, 'b'\]: high='b' must be a number"),
    ("normal_negative_std", "[random]\ndraws = 2\namplitude = { normal = [0.3, -0.1] }\n",
     r"normal = \[0.3, -0.1\]: std=-0.1 must be finite and >= 0"),
    ("normal_nan_std", "[random]\ndraws = 2\namplitude = { normal = [0.3, nan] }\n", r"std=nan must be"),
    ("uniform_inf", "[random]\ndraws = 2\namplitude = { uniform = [0, inf] }\n", r"high=inf must be a finite"),
    ("uniform_overflow", "[random]\ndraws = 2\namplitude = { uniform = [-1e308, 1e308] }\n",
     r"high - low overflows"),
    ("integers_float", "[random]\ndraws = 2\n'law_params.kp' = { integers = [0.5, 3] }\n",
     r"low=0.5 must be an integer"),
    ("loguniform_bool", "[random]\ndraws = 2\namplitude = { loguniform = [1, true] }\n", r"high=True must be a number"),
    ("grid_and_random", "[grid]\namplitude = [0.1, 0.2]\n[random]\ndraws = 2\namplitude = { uniform = [0, 1] }\n",
     r"'amplitude' is an axis of both \[grid\] and \[random\]"),
]


@pytest.mark.parametrize(("name", "text", "pattern"), BAD_SPECS, ids=[c[0] for c in BAD_SPECS])
def test_bad_spec_is_one_line_exit_2(tmp_path, capfd, name, text, pattern):
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError, match=pattern):
        load_spec(path)
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--workers", "1"]) == 2
    err = capfd.readouterr().err
    assert err.count("\n") == 1 and err.startswith("armlaws sweep: error: "), err
    assert not (tmp_path / "o").exists()


BAD_COUNTS = [  # each refused before a line of the plan is printed or a worker starts
    (["--threads", "0"], r"threads=0 must be an integer in \[1, 256\]"),  # was read as the default
    (["--threads", "-2"], r"threads=-2 must be an integer in \[1, 256\]"),  # failed every point
    (["--threads", "100000"], r"threads=100000 must be"),  # crashed the workers
    (["--workers", "0"], r"workers=0 must be an integer in \[1, \d+\]"),
    (["--workers", "100000"], r"workers=100000 must be"),  # got the sweep killed
]


@pytest.mark.parametrize(("flags", "pattern"), BAD_COUNTS, ids=[" ".join(c[0]) for c in BAD_COUNTS])
def test_bad_workers_and_threads_are_one_line_before_the_plan(tmp_path, capfd, flags, pattern):
    path = _write(tmp_path, FAST)
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), *flags]) == 2
    out, err = capfd.readouterr()
    assert out == "" and err.count("\n") == 1 and err.startswith("armlaws sweep: error: "), (out, err)
    assert re.search(pattern, err), err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(("flags", "message"), [
    (["--laws", ""], "--laws is empty; expected one name or more, separated by commas"),
    (["--laws", "pd,pd"], "--laws names 'pd' more than once"),  # ran every case twice
    (["--scenarios", ",,"], "--scenarios is empty; expected one name or more, separated by commas"),
    (["--threads", "100000"], "threads=100000 must be an integer in [1, 256]"),  # a segmentation fault
])
def test_bad_robustness_lists_and_threads_are_one_line(tmp_path, capfd, flags, message):
    assert main(["robustness", "--out", str(tmp_path / "o"), "--no-plots", *flags]) == 2
    assert capfd.readouterr().err == f"armlaws robustness: error: {message}\n"
    assert not (tmp_path / "o").exists()


def test_binary_spec_is_one_line(tmp_path, capfd):
    path = _write(tmp_path, bytes(range(256)))
    assert main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capfd.readouterr().err
    assert err == f"armlaws sweep: error: sweep spec {str(path)!r} is not a text file (not UTF-8)\n"


def test_grid_values_are_not_dropped(tmp_path):
    """Before, [random] silently replaced the [grid] values of a shared key; with distinct keys
    both axes are in every point."""
    spec = load_spec(_write(tmp_path, "[grid]\namplitude = [0.1, 0.2]\n[random]\ndraws = 2\n"
                                      "'law_params.kp' = { uniform = [4, 8] }\n"))
    assert [p.params["amplitude"] for p in spec.points()] == [0.1, 0.1, 0.2, 0.2]


# -- resume over records that are not point records -----------------------------------------


def test_resume_recomputes_what_is_not_a_record_of_the_point(tmp_path):
    """Garbage, a JSON list, a record of another spec, a record without its fields: each point
    runs again and its file is replaced (said once); it used to crash (AttributeError on the
    list) or break the table (KeyError)."""
    spec = load_spec(_write(tmp_path, FAST))
    other = load_spec(_write(tmp_path, FAST.replace("seed = 3", "seed = 4"), "other.toml"))
    out = tmp_path / "out"
    with CountingExecutor() as ex:
        reference = run_sweep(spec, out, ex)
    with CountingExecutor() as ex:
        foreign = run_sweep(other, tmp_path / "other", ex)
    record_path(out, 0).write_text("{not json")
    record_path(out, 1).write_text("[1, 2, 3]\n")
    record_path(out, 2).write_text(json.dumps(foreign[2]))
    record_path(out, 3).write_text(json.dumps({"index": 3, "key": reference[3]["key"]}))
    record_path(out, 4).write_bytes(b"\xff\xfe\x00")
    notes = []
    with CountingExecutor() as ex:
        records = run_sweep(spec, out, ex, resume=True, notify=notes.append)
        assert ex.submitted == 5
    assert notes == [f"5 record(s) in {out / 'points'} are not finished records of this spec's points "
                     "(unreadable, edited point, lost worker): they are run again and replaced"]
    assert [r["params"] for r in records] == [r["params"] for r in reference]
    for i in range(6):
        rec = strict_json.loads(record_path(out, i).read_text())
        assert rec["key"] == reference[i]["key"] and rec["status"] == "ok"
    assert len(read_table(out / "table.csv")[1]) == 6


def test_cli_resume_over_garbage_is_fine(tmp_path, capfd):
    path = _write(tmp_path, FAST)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 0
    record_path(out, 2).write_text("[]")
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--resume"]) == 0
    assert "1 record(s) in" in capfd.readouterr().out
    assert strict_json.loads(record_path(out, 2).read_text())["status"] == "ok"


# -- one sweep per folder ---------------------------------------------------------------


def _hold_lock(folder, tmp_path):
    """A process that holds ``folder``'s lock until killed."""
    code = ("import sys, time; from armlaws.lab.folder_lock import folder_lock\n"
            f"with folder_lock({str(folder)!r}):\n    print('locked', flush=True); time.sleep(600)\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, cwd=tmp_path)
    assert proc.stdout.readline() == "locked\n"
    return proc


def test_a_held_folder_is_refused_in_one_line(tmp_path, capfd):
    path = _write(tmp_path, FAST)
    out = tmp_path / "out"
    out.mkdir()
    holder = _hold_lock(out, tmp_path)
    try:
        with pytest.raises(FolderBusy, match=rf"in use by another sweep \(pid {holder.pid} on "):
            run_sweep(load_spec(path), out, CountingExecutor(), resume=True)
        assert main(["sweep", str(path), "--out", str(out), "--resume", "--workers", "1"]) == 2
        err = capfd.readouterr().err
        assert err.count("\n") == 1 and f"pid {holder.pid}" in err and "choose another --out" in err, err
        assert not list((out / "points").glob("*.json"))
    finally:
        holder.kill()
        holder.wait()


def test_a_stale_lock_is_taken_over(tmp_path):
    """A run killed while holding the lock leaves the file; the kernel dropped the lock."""
    path = _write(tmp_path, FAST)
    out = tmp_path / "out"
    out.mkdir()
    holder = _hold_lock(out, tmp_path)
    holder.kill()
    holder.wait()
    assert f'"pid": {holder.pid}' in (out / LOCK_NAME).read_text()
    notes = []
    with CountingExecutor() as ex:
        run_sweep(load_spec(path), out, ex, resume=True, notify=notes.append)
    assert any(f"taking over the lock {out / LOCK_NAME} of a sweep no longer running (pid {holder.pid}" in n
               for n in notes), notes
    assert not (out / LOCK_NAME).exists()  # removed at the end of a normal run


def test_the_lock_is_released_on_error(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(RuntimeError), folder_lock(out.mkdir() or out):
        raise RuntimeError("boom")
    assert not (out / LOCK_NAME).exists()
    with folder_lock(out):
        assert (out / LOCK_NAME).exists()


@pytest.mark.slow
def test_two_cli_resumes_at_once(tmp_path):
    """The second ``--resume`` of one folder refuses while the first runs (it used to crash
    about one time in eight); the first finishes its table."""
    path = _write(tmp_path, SLOW)
    out = tmp_path / "out"
    args = ["sweep", str(path), "--out", str(out), "--workers", "1", "--resume"]
    first = subprocess.Popen(CLI + args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path)
    try:
        deadline = time.monotonic() + 60
        while not (out / LOCK_NAME).is_file() and time.monotonic() < deadline:
            time.sleep(0.02)
        second = subprocess.run(CLI + args, capture_output=True, text=True, cwd=tmp_path, timeout=120)
        assert first.poll() is None  # the first was still running
    finally:
        first.send_signal(signal.SIGTERM)
        first.wait(timeout=60)
    assert second.returncode == 2
    assert second.stderr.count("\n") == 1, second.stderr
    assert f"in use by another sweep (pid {first.pid} on " in second.stderr


# -- signals ------------------------------------------------------------------------------


def _start(tmp_path, spec_text, *extra):
    """A CLI sweep, once it wrote 3 records; its stderr goes to tmp_path/stderr.txt (a pipe
    would be held open by workers that outlive it)."""
    path = _write(tmp_path, spec_text)
    out = tmp_path / "out"
    with open(tmp_path / "stderr.txt", "w") as err:
        proc = subprocess.Popen(CLI + ["sweep", str(path), "--out", str(out), *extra], stdout=subprocess.DEVNULL,
                                stderr=err, cwd=tmp_path)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if (out / "points").is_dir() and len(list((out / "points").glob("*.json"))) >= 3:
            break
        time.sleep(0.02)
    assert proc.poll() is None, (tmp_path / "stderr.txt").read_text()[-2000:]
    return path, out, proc, psutil.Process(proc.pid).children(recursive=True)


def _stop(proc, sig, processes, still_running, tmp_path) -> tuple:
    """Send ``sig``, wait for the sweep; (stderr, processes still running 3 s later), which
    are then killed."""
    proc.send_signal(sig)
    proc.wait(timeout=60)
    left = still_running(processes, 3.0)
    for p in left:
        p.kill()
    return (tmp_path / "stderr.txt").read_text(), left


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM, signal.SIGHUP], ids=lambda s: s.name)
def test_no_worker_outlives_the_sweep(tmp_path, still_running, sig):
    """Workers used to outlive a killed sweep (SIGKILL, SIGTERM) and run their point on."""
    _, out, proc, workers = _start(tmp_path, SLOW, "--workers", "2")
    assert len(workers) == 2
    err, left = _stop(proc, sig, workers, still_running, tmp_path)
    assert not left, f"{len(left)} worker(s) still running 3 s after the sweep ended"
    if sig != signal.SIGKILL:  # a clean stop: one line, its status, the lock gone
        assert proc.returncode == 128 + sig
        last = err.replace("\r", "\n").strip().splitlines()[-1]
        assert last.startswith(f"armlaws sweep: stopped by {sig.name}: ") and "--resume" in last
        assert not (out / LOCK_NAME).exists()
        assert "Traceback" not in err
    for rec in (out / "points").glob("*.json"):
        strict_json.loads(rec.read_text())  # whole records only


@pytest.mark.slow
def test_sigterm_then_resume_gives_the_full_table(tmp_path, capfd, still_running):
    medium = SLOW.replace("duration = 20.0", "duration = 10.0").replace("draws = 40", "draws = 16")
    # batches of 2: records land two at a time, so the sweep is still mid-way when signalled
    # (by default its 16 points ran as two batches of 8, the second landing just after the first)
    path, out, proc, workers = _start(tmp_path, medium, "--workers", "2", "--batch", "2")
    assert _stop(proc, signal.SIGTERM, workers, still_running, tmp_path)[1] == []
    done = len(list((out / "points").glob("*.json")))
    assert 3 <= done < 16
    assert main(["sweep", str(path), "--out", str(out), "--workers", "2", "--batch", "2", "--resume"]) == 0
    printed = capfd.readouterr().out
    assert "16 ok, 0 diverged, 0 failed" in printed
    # the first line describes what the resumed command runs: the points left, in batches of 2
    todo = 16 - done
    first = printed.splitlines()[0]
    assert ": 16 points over " in first and f"({done} finished in {out}, {todo} to run)" in first, first
    assert f"batched: {todo} in {-(-todo // 2)} batches of up to 2 sharing a plant model" in first, first
    columns, rows = read_table(out / "table.csv")
    assert [r["status"] for r in rows] == ["ok"] * 16


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=lambda s: s.name)
def test_no_dask_worker_outlives_the_sweep(tmp_path, still_running, sig):
    """A LocalCluster's workers end by distributed's own parent check (SIGKILL), or by the
    clean stop closing the cluster (SIGTERM; SIGHUP takes the same path)."""
    _, out, proc, children = _start(tmp_path, SLOW, "--workers", "2", "--dask", "local")
    err, left = _stop(proc, sig, children, still_running, tmp_path)
    assert not left
    if sig == signal.SIGTERM:
        assert proc.returncode == 143 and "armlaws sweep: stopped by SIGTERM: " in err
        assert not (out / LOCK_NAME).exists()


def test_workers_ignore_the_parents_stop_handlers():
    """A forked worker inherits the CLI's handlers; worker_init restores the defaults."""
    code = ("import os, signal, sys\nfrom armlaws.lab.sweep.executors import worker_init\n"
            "signal.signal(signal.SIGTERM, lambda *a: sys.exit(7))\nworker_init(os.getppid())\n"
            "print(signal.getsignal(signal.SIGTERM) is signal.SIG_DFL, signal.getsignal(signal.SIGINT) "
            "is signal.SIG_IGN)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out == "True True\n"
