"""Hostile outputs (issue 21): symbolic links where an output goes, a sweep lock that is not a
lock, names too long, and a disk that fills up after the first file, in every writer (CSV,
Parquet, JSON, PNG, HTML): one line naming the path, exit status 2, the completed files kept,
no temporary file left, and no file outside the output folder changed.
"""

from __future__ import annotations

import contextlib
import errno
import os
import subprocess
from pathlib import Path

import pytest
from helpers import cli as _cli
from helpers import one_error as _one_error

from armlaws.core.io import atomic

QUIET = ["--joint-limits", "off", "--collisions", "off"]
SPEC = "[base]\nduration = 0.05\n[grid]\namplitude = [0.5, 1.0, 1.5]\n"


def _links(tmp_path):
    """name -> (a path that is a symbolic link of that kind, what the line must say)."""
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "nowhere" / "deeper")
    loop_a, loop_b = tmp_path / "loop_a", tmp_path / "loop_b"
    loop_a.symlink_to(loop_b)
    loop_b.symlink_to(loop_a)
    proc = tmp_path / "into_proc"
    proc.symlink_to("/proc/self")
    return {"dangling": (str(dangling), f"is a symbolic link to {str(tmp_path / 'nowhere' / 'deeper')!r}, "
                                        "which does not exist"),
            "a loop": (str(loop_a), "is a loop of symbolic links"),
            "into /proc": (str(proc), "cannot write there"),
            "a name too long": (str(tmp_path / ("y" * 300)), "the name is too long")}


def _snapshot(folder: Path) -> dict:
    """Every path under ``folder`` (links not followed) -> its bytes, its link target or 'dir'."""
    out = {}
    for root, dirs, files in os.walk(folder):
        for name in dirs + files:
            p = Path(root) / name
            out[str(p)] = os.readlink(p) if p.is_symlink() else "dir" if p.is_dir() else p.read_bytes()
    return out


@pytest.mark.parametrize("case", ["dangling", "a loop", "into /proc", "a name too long"])
@pytest.mark.parametrize("command", [["simulate", "--duration", "0.05", *QUIET],
                                     ["robustness", "--laws", "pd", "--scenarios", "nominal"], ["sweep"]],
                         ids=["simulate", "robustness", "sweep"])
def test_an_output_folder_through_a_bad_link_is_refused_before_any_run(tmp_path, capsys, case, command):
    """A dangling link, a loop or a link into /proc ended in FileExistsError after the run."""
    if command == ["sweep"]:
        spec = tmp_path / "spec.toml"
        spec.write_text(SPEC)
        command = ["sweep", str(spec)]
    path, message = _links(tmp_path)[case]
    before = _snapshot(tmp_path)
    code, out, err = _cli(capsys, *command, "--out", path)
    assert code == 2, err
    assert message in _one_error(err, command[0])
    assert out == ""  # refused before anything ran
    assert _snapshot(tmp_path) == before  # nothing created, no link target written


@pytest.mark.parametrize("case", ["dangling", "a loop", "a name too long"])
def test_an_html_file_through_a_bad_link_is_refused(tmp_path, capsys, case):
    path, message = _links(tmp_path)[case]
    before = _snapshot(tmp_path)
    for argv in (["view", "--html", path], ["simulate", "--duration", "0.05", *QUIET, "--out",
                                            str(tmp_path / "o"), "--html", path]):
        code, out, err = _cli(capsys, *argv)
        assert code == 2 and message in _one_error(err, argv[0]), err
        assert _snapshot(tmp_path) == before


def test_a_link_to_a_folder_is_followed_once_and_written_there(tmp_path, capsys):
    target = tmp_path / "real"
    target.mkdir()
    (tmp_path / "link").symlink_to(target)
    code, _, err = _cli(capsys, "simulate", "--duration", "0.05", *QUIET, "--out", str(tmp_path / "link"))
    assert code == 0, err
    assert sorted(p.name for p in target.iterdir()) == ["armlaws-outputs.json", "metrics.json", "response.png",
                                                        "trajectory.csv"]
    assert (tmp_path / "link").is_symlink()


def test_a_planted_link_at_a_temporary_name_is_not_followed(tmp_path):
    """The temporary file beside the final name is created O_EXCL | O_NOFOLLOW: a link planted
    there is replaced, the file it points to untouched."""
    victim = tmp_path / "victim"
    victim.write_text("precious")
    out = tmp_path / "out"
    out.mkdir()
    (out / f".table.csv.{os.getpid()}.tmp").symlink_to(victim)
    (out / "metrics.json").symlink_to(victim)  # a link at the final name is replaced, not written through
    atomic.write_text(out / "table.csv", "a,b\n")
    atomic.write_text(out / "metrics.json", "{}\n")
    assert victim.read_text() == "precious"
    assert (out / "table.csv").read_text() == "a,b\n" and not (out / "metrics.json").is_symlink()
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "table.csv"]


@pytest.mark.parametrize("lock", ["a link to a file", "a dangling link", "a folder", "a FIFO"])
def test_a_sweep_lock_that_is_not_a_lock_file_is_refused(tmp_path, capsys, lock):
    """A sweep.lock linked to another file made the sweep overwrite it with the lock's JSON."""
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    out = tmp_path / "sw"
    out.mkdir()
    victim = tmp_path / "victim"
    victim.write_text("precious")
    path = out / "sweep.lock"
    if lock == "a link to a file":
        path.symlink_to(victim)
    elif lock == "a dangling link":
        path.symlink_to(tmp_path / "nothing")
    elif lock == "a folder":
        path.mkdir()
    else:
        os.mkfifo(path)
    code, _, err = _cli(capsys, "sweep", str(spec), "--out", str(out), "--workers", "1")
    assert code == 2
    what = {"a link to a file": "is a symbolic link, not a lock file", "a dangling link": "is a symbolic link, "
            "not a lock file", "a folder": "is a folder, not a lock file", "a FIFO": "is not a regular file"}[lock]
    assert f"the lock {path} {what}; remove it, or choose another --out" in _one_error(err, "sweep")
    assert victim.read_text() == "precious"
    assert not (tmp_path / "nothing").exists()
    assert not list((out / "points").iterdir())  # no point ran


def test_a_points_folder_that_is_a_link_is_refused(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    out, elsewhere = tmp_path / "sw", tmp_path / "elsewhere"
    out.mkdir()
    elsewhere.mkdir()
    (out / "points").symlink_to(elsewhere)
    code, _, err = _cli(capsys, "sweep", str(spec), "--out", str(out))
    assert code == 2
    assert f"{out / 'points'} is a symbolic link" in _one_error(err, "sweep")
    assert not list(elsewhere.iterdir())


# -- a full disk, in every writer -------------------------------------------------------------


def _full_at(monkeypatch, name: str):
    """Make the atomic writer's fsync of ``name``'s temporary file fail with ENOSPC."""
    real = atomic.os.fsync

    def fsync(fd):
        if os.readlink(f"/proc/self/fd/{fd}").endswith(f".{name}.{os.getpid()}.tmp"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd)

    monkeypatch.setattr(atomic.os, "fsync", fsync)


@pytest.mark.parametrize("name, kept", [("trajectory.csv", []), ("metrics.json", ["trajectory.csv"]),
                                        ("response.png", ["metrics.json", "trajectory.csv"])])
def test_a_full_disk_in_simulate_names_the_file_and_keeps_the_others(tmp_path, capsys, monkeypatch, name, kept):
    _full_at(monkeypatch, name)
    out = tmp_path / "o"
    code, _, err = _cli(capsys, "simulate", "--duration", "0.05", *QUIET, "--out", str(out))
    assert code == 2
    assert _one_error(err, "simulate") == (f"armlaws simulate: error: cannot write {out / name}: "
                                           "No space left on device")
    assert sorted(p.name for p in out.iterdir()) == kept  # no temporary file, no partial file


def test_a_full_disk_in_the_html_replay(tmp_path, capsys, monkeypatch):
    _full_at(monkeypatch, "replay.html")
    out, html = tmp_path / "o", tmp_path / "replay.html"
    code, _, err = _cli(capsys, "simulate", "--duration", "0.05", *QUIET, "--out", str(out), "--html", str(html))
    assert code == 2
    assert err.strip().splitlines()[-1] == f"armlaws simulate: error: cannot write {html}: No space left on device"
    assert "Traceback" not in err
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "response.png", "trajectory.csv"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


@pytest.mark.slow
@pytest.mark.parametrize("name, kept", [("table.parquet", {"table.csv", "points"}),
                                        ("table.csv", {"points"})])
def test_a_full_disk_in_a_sweep_keeps_the_records(tmp_path, capsys, monkeypatch, name, kept):
    pytest.importorskip("pyarrow")
    _full_at(monkeypatch, name)
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    out = tmp_path / "sw"
    code, _, err = _cli(capsys, "sweep", str(spec), "--out", str(out), "--workers", "1")
    assert code == 2
    assert err.strip().splitlines()[-1] == f"armlaws sweep: error: cannot write {out / name}: No space left on device"
    assert "Traceback" not in err
    assert {p.name for p in out.iterdir()} == kept
    assert len(list((out / "points").iterdir())) == 3


@pytest.mark.slow
def test_a_full_disk_in_the_plots(tmp_path, capsys, monkeypatch):
    _full_at(monkeypatch, "real_time_factor__vs__amplitude.png")
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    out = tmp_path / "sw"
    code, _, err = _cli(capsys, "sweep", str(spec), "--out", str(out), "--workers", "1")
    assert code == 2
    assert err.strip().splitlines()[-1].endswith("real_time_factor__vs__amplitude.png: No space left on device")
    assert (out / "table.csv").is_file() and not any(p.name.endswith(".tmp") for p in (out / "plots").iterdir())


@contextlib.contextmanager
def _tmpfs(folder: Path, size: str):
    folder.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)],
                                           capture_output=True).returncode != 0:
        pytest.skip("mounting a tmpfs needs root")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=True)


@pytest.mark.slow
def test_a_really_full_disk_after_the_table(tmp_path, capsys):
    """On a 32 kB tmpfs (4 kB pages: the lock, three records and table.csv fit, table.parquet of
    about 22 kB does not): the issue's case, without monkeypatching."""
    pytest.importorskip("pyarrow")
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    with _tmpfs(tmp_path / "disk", "32k") as disk:
        out = disk / "sw"
        code, _, err = _cli(capsys, "sweep", str(spec), "--out", str(out), "--workers", "1")
        assert code == 2
        assert err.strip().splitlines()[-1] == (f"armlaws sweep: error: cannot write {out / 'table.parquet'}: "
                                                "No space left on device")
        assert sorted(p.name for p in out.iterdir()) == ["points", "table.csv"]
        assert len((out / "table.csv").read_text().splitlines()) == 4  # whole: header and three points
    with _tmpfs(tmp_path / "disk2", "64k") as disk:  # a simulate: the PNG does not fit
        code, _, err = _cli(capsys, "simulate", "--duration", "0.05", *QUIET, "--out", str(disk / "o"))
        assert code == 2
        assert _one_error(err, "simulate").endswith("response.png: No space left on device")
        assert sorted(p.name for p in (disk / "o").iterdir()) == ["metrics.json", "trajectory.csv"]
