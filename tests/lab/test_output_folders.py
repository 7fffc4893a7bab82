"""One run per output folder, through the CLI: a folder holding another run's files is refused in
one line (exit 2) unless --overwrite, which removes the earlier run's files this run does not
rewrite and never a user's own files (armlaws.lab.outputs.claim_folder)."""

from __future__ import annotations

import json

import pytest
from helpers import cli, one_error, run_on_twin_pty

from armlaws.lab.outputs import MANIFEST

QUIET = ["--joint-limits", "off", "--collisions", "off"]
SIM = ["simulate", "--duration", "0.05", *QUIET]
SPEC = "[base]\nduration = 0.05\n[grid]\namplitude = [0.5, 1.0]\n"


def test_a_second_simulate_into_the_same_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "o"
    assert cli(capsys, *SIM, "--out", str(out))[0] == 0
    before = (out / "metrics.json").read_bytes()
    code, _, err = cli(capsys, *SIM, "--law", "mpc", "--out", str(out))
    assert code == 2
    assert one_error(err, "simulate") == (
        f"armlaws simulate: error: --out {out} holds the files of an earlier armlaws simulate (metrics.json, "
        "response.png, trajectory.csv): pass --overwrite to replace them (only those files are removed), "
        "or choose another --out")
    assert (out / "metrics.json").read_bytes() == before  # untouched


def test_the_default_folder_is_not_silently_reused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli(capsys, *SIM)[0] == 0  # ./out
    code, _, err = cli(capsys, *SIM)
    assert code == 2 and "--out out holds the files of an earlier armlaws simulate" in one_error(err, "simulate")


def test_a_folder_of_user_files_only_is_written(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert cli(capsys, *SIM, "--out", str(out))[0] == 0
    assert (out / "notes.txt").read_text() == "mine"


def test_overwrite_replaces_the_run_and_keeps_the_users_files(tmp_path, capsys):
    out = tmp_path / "o"
    assert cli(capsys, *SIM, "--out", str(out))[0] == 0
    (out / "notes.txt").write_text("mine")
    (out / "twin.log").write_text("an earlier twin's log\n")  # as a twin run leaves it (a KNOWN name)
    (out / "timing.json").write_text("{}\n")
    code, _, err = cli(capsys, *SIM, "--law", "mpc", "--out", str(out), "--overwrite")
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "metrics.json", "notes.txt", "response.png",
                                                     "trajectory.csv"]
    assert json.loads((out / "metrics.json").read_text())["law"] == "mpc"
    manifest = json.loads((out / MANIFEST).read_text())
    assert manifest["command"] == "simulate" and manifest["exit_status"] == 0
    assert manifest["files"] == ["metrics.json", "response.png", "trajectory.csv"]
    assert manifest["argv"][-1] == "--overwrite"


def test_a_refused_overwrite_run_leaves_the_earlier_files(tmp_path, capsys):
    """Bad input with --overwrite writes nothing, so it removes nothing."""
    out = tmp_path / "o"
    assert cli(capsys, *SIM, "--out", str(out))[0] == 0
    code, _, err = cli(capsys, *SIM, "--law", "nope", "--out", str(out), "--overwrite")
    assert code == 2
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "metrics.json", "response.png", "trajectory.csv"]


@pytest.mark.slow
def test_a_simulate_after_a_twin_run_leaves_no_timing_or_twin_log(tmp_path, capsys):
    out = tmp_path / "o"
    code, _, err = run_on_twin_pty(capsys, out, "--duration", "0.2")
    assert code == 0, err
    assert {"timing.json", "twin.log"} <= {p.name for p in out.iterdir()}
    code, _, err = cli(capsys, *SIM, "--out", str(out))
    assert code == 2 and "an earlier armlaws run" in one_error(err, "simulate")
    assert cli(capsys, *SIM, "--out", str(out), "--overwrite")[0] == 0
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "metrics.json", "response.png", "trajectory.csv"]


def test_identify_refuses_a_folder_of_a_simulate(tmp_path, capsys):
    run = tmp_path / "run"
    assert cli(capsys, *SIM, "--out", str(run))[0] == 0
    code, _, err = cli(capsys, "identify", str(run), "--out", str(run))
    assert code == 2 and "holds the files of an earlier armlaws simulate" in one_error(err, "identify")


@pytest.mark.slow
def test_a_sweep_over_an_earlier_sweep_needs_resume_or_overwrite(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    out = tmp_path / "sw"
    args = ["sweep", str(spec), "--out", str(out), "--workers", "1", "--batch", "off"]
    assert cli(capsys, *args)[0] == 0
    code, _, err = cli(capsys, *args)
    assert code == 2
    line = one_error(err, "sweep")
    assert "holds the files of an earlier armlaws sweep" in line and "--resume to continue it" in line
    (out / "points" / "mine.txt").write_text("mine")  # a user's file in the sweep's folder stays
    code, stdout, err = cli(capsys, *args, "--overwrite")
    assert code == 0, err
    assert "--overwrite: removed the" in stdout
    assert (out / "points" / "mine.txt").read_text() == "mine"
    assert len(list((out / "points").glob("*.json"))) == 2
    assert cli(capsys, *args, "--resume")[0] == 0  # the records kept, the manifest lists them
    assert sum(n.startswith("points") for n in json.loads((out / MANIFEST).read_text())["files"]) >= 2


def test_robustness_refuses_its_earlier_folder_and_overwrites_on_request(tmp_path, capsys):
    out = tmp_path / "rb"
    args = ["robustness", "--duration", "0.1", "--laws", "pd", "--scenarios", "nominal", "--no-plots",
            "--out", str(out)]
    assert cli(capsys, *args)[0] == 0
    code, _, err = cli(capsys, *args)
    assert code == 2 and "holds the files of an earlier armlaws robustness (robustness.csv, robustness.md)" in \
        one_error(err, "robustness")
    assert cli(capsys, *args, "--overwrite")[0] == 0
    assert json.loads((out / MANIFEST).read_text())["files"] == ["robustness.csv", "robustness.md"]


def test_resume_continues_a_sweep_only(tmp_path, capsys):
    """--resume over another command's folder would record its files as the sweep's."""
    out = tmp_path / "o"
    assert cli(capsys, *SIM, "--out", str(out))[0] == 0
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    code, _, err = cli(capsys, "sweep", str(spec), "--out", str(out), "--resume", "--workers", "1")
    assert code == 2
    assert one_error(err, "sweep") == (f"armlaws sweep: error: --resume: --out {out} holds the files of an earlier "
                                       "armlaws simulate, not of a sweep: pass --overwrite to replace them, or choose "
                                       "another --out")
