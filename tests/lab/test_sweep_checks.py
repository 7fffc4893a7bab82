"""A sweep's spec resolved before any point runs, its exit status when points fail, and its
plausibility flags (armlaws.lab.sweep.spec.check_points, armlaws.lab.sweep.bounds), through the CLI."""

from __future__ import annotations

import math

import pytest
from helpers import cli, one_error

from armlaws.core import exits
from armlaws.core.io.csv_table import read_table
from armlaws.lab.sweep.bounds import Bounds, flags

ARGS = ["--workers", "1", "--batch", "off"]


def _spec(tmp_path, text):
    path = tmp_path / "spec.toml"
    path.write_text(text)
    return path


def test_a_misspelled_law_key_is_refused_before_any_point_runs(tmp_path, capsys):
    """The issue's typo: law_params.q_poss, every point of which used to fail with exit 0."""
    spec = _spec(tmp_path, '[base]\nlaw = "mpc"\nduration = 0.1\n[grid]\n"law_params.r_ww" = [0.1, 1.0]\n')
    out = tmp_path / "o"
    code, _, err = cli(capsys, "sweep", str(spec), "--out", str(out), *ARGS)
    assert code == 2
    line = one_error(err, "sweep")
    assert line.startswith(f"armlaws sweep: error: {spec}: point 0 (law 'mpc'): unknown key 'law_params.r_ww' "
                           "(did you mean 'r_w'?); expected one of ")
    assert not out.exists()  # nothing written, no worker started


def test_a_key_of_another_law_on_a_law_axis_is_refused_naming_the_point(tmp_path, capsys):
    spec = _spec(tmp_path, '[base]\nduration = 0.1\n[base.law_params]\nkp = 10.0\n[grid]\nlaw = ["pd", "mpc"]\n')
    code, _, err = cli(capsys, "sweep", str(spec), "--out", str(tmp_path / "o"), *ARGS)
    assert code == 2
    assert "point 1 (law 'mpc'): unknown key 'law_params.kp'" in one_error(err, "sweep")


def test_failed_points_give_a_non_zero_exit_with_their_count(tmp_path, capsys):
    """Points whose value the experiment refuses (kp < 0) fail as points; the sweep finishes,
    writes its table and exits with SWEEP_FAILED, saying how many."""
    spec = _spec(tmp_path, '[base]\nduration = 0.1\n[grid]\n"law_params.kp" = [-1.0, 10.0, -2.0]\n')
    out = tmp_path / "o"
    code, stdout, err = cli(capsys, "sweep", str(spec), "--out", str(out), *ARGS)
    assert code == exits.SWEEP_FAILED == 7
    assert "1 ok, 0 diverged, 2 failed" in stdout
    assert err.strip().splitlines()[-1] == (f"armlaws sweep: 2 of 3 points failed (exit status 7; their errors are "
                                            f"in {out / 'table.csv'})")
    _, rows = read_table(out / "table.csv")
    assert [r["status"] for r in rows] == ["failed", "ok", "failed"]
    assert exits.SWEEP_FAILED in exits.MEANINGS


def test_a_sweep_of_good_points_exits_0(tmp_path, capsys):
    spec = _spec(tmp_path, '[base]\nduration = 0.1\nplant = "paper"\namplitude = 0.3\n[grid]\n'
                           '"law_params.kp" = [10.0, 20.0]\n')
    code, stdout, err = cli(capsys, "sweep", str(spec), "--out", str(tmp_path / "o"), *ARGS)
    assert code == 0, err
    assert "2 ok, 0 diverged, 0 failed" in stdout


@pytest.mark.slow
def test_points_beyond_their_bounds_are_flagged(tmp_path, capsys):
    """On the paper's plant (no joint limits, no contacts), 0.3 rad steps inside every limit. Around
    PD, eq. (10) closes q'' + (kd + 1) q' + (kp + 1) q = ... (the pd law's describe(): natural
    frequency sqrt(kp + 1), damping (kd + 1) / (2 sqrt(kp + 1))), so the continuous-time overshoot
    is exp(-pi z / sqrt(1 - z^2)): kp = 24, kd = 2 (z = 0.3) 37.2 %, kp = 24, kd = 7 (z = 0.8) 1.5 %;
    kp = 400 (wn = 20 rad/s, z = 0.075 and 0.2) 79 % and 53 % in continuous time, more at the 5 ms
    period. --max-overshoot 50 flags the two kp = 400 points, not the kp = 24 ones (kp = 400 also
    commands more than the effort limits: saturated). A 1 rad step on
    the physical plant stops the shoulder at its 0.6109 rad limit: flagged limits and warnings."""
    spec = _spec(tmp_path, '[base]\nduration = 3.0\nplant = "paper"\namplitude = 0.3\n[grid]\n'
                           '"law_params.kp" = [400.0, 24.0]\n"law_params.kd" = [2.0, 7.0]\n')
    code, stdout, err = cli(capsys, "sweep", str(spec), "--out", str(tmp_path / "o"), *ARGS, "--max-overshoot", "50")
    assert code == 0, err
    _, rows = read_table(tmp_path / "o" / "table.csv")
    by = {(float(r["law_params.kp"]), float(r["law_params.kd"])): r for r in rows}
    z = 3.0 / (2.0 * math.sqrt(25.0))
    closed_form = 100.0 * math.exp(-math.pi * z / math.sqrt(1.0 - z * z))  # 37.2 %
    assert float(by[(24.0, 2.0)]["joints_max.overshoot_pct"]) == pytest.approx(closed_form, abs=1.5)
    assert float(by[(24.0, 7.0)]["joints_max.overshoot_pct"]) < 5.0
    # kp = 400 also asks more torque than the joints' effort limits (the paper's plant gives it): saturated
    assert all({"overshoot", "saturated"} <= set(by[k]["flags"].split(";")) for k in ((400.0, 2.0), (400.0, 7.0)))
    assert all("overshoot" not in (by[k]["flags"] or "") for k in ((24.0, 2.0), (24.0, 7.0)))
    assert float(by[(400.0, 7.0)]["joints_max.overshoot_pct"]) > 50.0
    assert "4 ok, 0 diverged, 0 failed; 2 flagged" in stdout
    spec2 = _spec(tmp_path, '[base]\nduration = 1.0\n[grid]\n"law_params.kp" = [24.0]\n')
    code, _, err = cli(capsys, "sweep", str(spec2), "--out", str(tmp_path / "p"), *ARGS)
    assert code == 0, err
    _, rows = read_table(tmp_path / "p" / "table.csv")
    assert rows[0]["flags"].split(";")[:2] == ["limits", "warnings"]


def test_flags_of_records():
    bounds = Bounds(overshoot_pct=20.0)
    assert flags({"status": "diverged", "metrics": {}}, bounds) == ["diverged"]
    assert flags({"status": "ok", "metrics": {"joints_max.overshoot_pct": 25.0}}, bounds) == ["overshoot"]
    assert flags({"status": "ok", "metrics": {"joints_max.overshoot_pct": 15.0}}, bounds) == []
    # a joint without an overshoot (never reached) leaves joints_max None: the others still count
    assert flags({"status": "ok", "metrics": {"joints_max.overshoot_pct": None, "elbow.overshoot_pct": 130.0,
                                              "waist.overshoot_pct": None}}, bounds) == ["overshoot"]
    assert flags({"status": "ok", "metrics": {"time_at_limit_s": 0.2, "warnings": 1}}, bounds) == ["limits", "warnings"]
    # the plug-in law with a huge gain: 1.2e6 N m commanded against a 30 N m limit
    assert flags({"status": "ok", "metrics": {"waist.max_abs_torque_Nm": 1.2e6, "waist.effort_limit_Nm": 30.0,
                                              "elbow.max_abs_torque_Nm": 3.0, "elbow.effort_limit_Nm": 15.0}},
                 bounds) == ["saturated"]
    assert flags({"status": "ok", "metrics": {"waist.max_abs_torque_Nm": 29.0, "waist.effort_limit_Nm": 30.0}},
                 bounds) == []
