"""Numbers at the edge of the float range, and the records they leave (issue 21): conversions
that would overflow (a replay's sleep, a sample count) refused at parse time in one line; no
numpy RuntimeWarning beside a diverging run's one line, in the CLI or in a sweep worker; a
point stopped by ``--collisions stop`` recorded as "stopped", not "diverged".
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest
from helpers import cli as _cli

import armlaws.lab.experiment as experiment
from armlaws.core.io import strict_json

QUIET = ["--joint-limits", "off", "--collisions", "off", "--no-saturate"]  # the paper's plant's settings


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and "Warning" not in err, err
    return lines[0]


@pytest.mark.parametrize("speed, message", [("1e-300", "'1e-300' must be in [0.001, 1e+06] (1 = real time)"),
                                            ("1e300", "'1e300' must be in [0.001, 1e+06]"),
                                            ("0", "'0' must be a finite number > 0"),
                                            ("nan", "'nan' must be a finite number > 0")])
def test_a_replay_speed_that_overflows_the_sleep_is_refused_at_parse_time(tmp_path, capsys, speed, message):
    code, out, err = _cli(capsys, "simulate", "--meshcat-speed", speed, "--out", str(tmp_path / "o"))
    assert code == 2 and out == ""
    assert message in _one_line(err)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv, message", [
    (["--control-period", "1e-300", "--physics-dt", "1e-300", "--duration", "1"],
     "duration=1 s at control_period=1e-300 s is 1e+300 samples; the most any run can log is"),
    (["--control-period", "5e-324", "--physics-dt", "5e-324", "--duration", "1e300"],
     "is inf samples; the most any run can log is"),
])
def test_a_sample_count_that_overflows_is_refused_at_parse_time(tmp_path, capsys, argv, message):
    code, _, err = _cli(capsys, "simulate", *argv, *QUIET, "--out", str(tmp_path / "o"))
    assert code == 2
    assert message in _one_line(err)


@pytest.mark.parametrize("argv", [["--kp", "1e300"], ["--amplitude", "1e300"],
                                  ["--disturbance", "step:all:0:1:1e300"]])
def test_a_diverging_run_prints_its_line_and_no_numpy_warning(tmp_path, capsys, monkeypatch, argv):
    """The metrics of a run that reached 1e300 overflow in numpy (made certain here by squaring
    a huge number in the metrics); stderr holds the divergence line alone."""
    real = experiment.joint_metrics

    def overflowing(*args, **kwargs):
        _ = np.float64(1e300) * np.float64(1e300), np.zeros(1) / np.zeros(1)  # overflow, invalid value
        return real(*args, **kwargs)

    monkeypatch.setattr(experiment, "joint_metrics", overflowing)
    with warnings.catch_warnings(record=True) as caught:  # what would reach stderr outside pytest
        warnings.simplefilter("always")
        code, _, err = _cli(capsys, "simulate", *argv, "--duration", "0.1", *QUIET, "--out", str(tmp_path / "o"))
    assert [w for w in caught if issubclass(w.category, RuntimeWarning)] == []
    assert code == 2
    assert _one_line(err).startswith("armlaws simulate: error: simulation diverged at t=")
    assert strict_json.loads((tmp_path / "o" / "metrics.json").read_text())["diverged"]


def test_sweep_workers_print_no_numpy_warning():
    """Each worker process quiets numpy's floating-point warnings when it starts
    (``armlaws.lab.sweep.executors.worker_init``); other warnings stay."""
    code = ("import os, warnings, numpy as np\n"
            "from armlaws.lab.sweep.executors import worker_init\n"
            "worker_init(os.getppid())\n"
            "np.float64(1e300) * np.float64(1e300); np.zeros(1) / np.zeros(1)\n"
            "warnings.warn('kept', UserWarning)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "RuntimeWarning" not in proc.stderr and "UserWarning: kept" in proc.stderr, proc.stderr


@pytest.mark.parametrize("batch", ["auto", "off"])
def test_a_point_stopped_by_a_collision_is_recorded_as_stopped(tmp_path, capsys, batch):
    """The shoulder lowered 1.5 rad puts the gripper on the table at t = 0.24 s: under
    --collisions stop the point ends there, which is not a divergence."""
    spec = tmp_path / "spec.toml"
    spec.write_text('[base]\nduration = 0.5\n[base.plant]\ncollisions = "stop"\njoint_limits = "off"\n'
                    "[grid]\namplitude = [[0.0, 1.5, 0.0, 0.0], [0.0, 0.1, 0.0, 0.0]]\n")
    out = tmp_path / "sw"
    code, stdout, err = _cli(capsys, "sweep", str(spec), "--out", str(out), "--workers", "1", "--batch", batch)
    assert code == 0, err
    records = [json.loads(p.read_text()) for p in sorted((out / "points").iterdir())]
    assert [r["status"] for r in records] == ["stopped", "ok"]
    assert records[0]["error"].startswith("run stopped at t=0.2400 s: first contact: gripper and table")
    assert "1 ok, 0 diverged, 1 stopped (--collisions stop), 0 failed" in stdout
