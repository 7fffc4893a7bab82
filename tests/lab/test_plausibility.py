"""Implausible input through the CLI (armlaws.lab.plausibility, armlaws.lab.cli.units): refused in
one line (exit 2) or warned in one line, as docs/reference.md documents."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from helpers import cli, one_error, run_on_twin_pty

from armlaws.core.io import strict_json
from armlaws.lab.cli import units

QUIET = ["--joint-limits", "off", "--collisions", "off"]


def _warnings(err: str) -> list:
    return [line for line in err.splitlines() if line.startswith("armlaws simulate: warning: ")]


def test_a_control_period_meant_in_milliseconds_is_refused(tmp_path, capsys):
    code, _, err = cli(capsys, "simulate", "--control-period", "5", "--out", str(tmp_path / "o"))
    assert code == 2
    assert one_error(err, "simulate") == (
        "armlaws simulate: error: --control-period 5: control_period=5 s is not shorter than half of duration=8 s: "
        "the run would "
        "hold 1.6 control periods (at least 2); the period is in seconds (5 ms is 0.005, or 5ms on the command line)")
    assert not (tmp_path / "o").exists()


def test_a_period_equal_to_the_duration_is_refused_and_two_periods_run(tmp_path, capsys):
    assert cli(capsys, "simulate", "--control-period", "0.1", "--duration", "0.1", *QUIET,
               "--out", str(tmp_path / "a"))[0] == 2
    code, _, err = cli(capsys, "simulate", "--control-period", "0.05", "--duration", "0.1", *QUIET,
                       "--out", str(tmp_path / "b"))
    assert code == 0, err


@pytest.mark.parametrize("text, unit, value", [
    ("30deg", "rad", math.pi / 6), ("2rad", "rad", 2.0), ("-15deg", "rad", -math.pi / 12), ("5ms", "s", 0.005),
    ("0.1s", "s", 0.1), ("250us", "s", 250e-6), ("1e-3", "s", 1e-3), ("10deg/s", "rad/s", math.pi / 18),
    ("2kHz", "Hz", 2000.0),
])
def test_unit_suffixes_convert_to_the_fields_unit(text, unit, value):
    assert units.value_in(text, unit) == pytest.approx(value, rel=1e-15)


def test_suffixed_options_reach_the_run(tmp_path, capsys):
    """--control-period 5ms --duration 100ms --amplitude 0,30deg,-0.1,0 is the run of 0.005 s, 0.1 s and
    pi/6 rad on the shoulder: its log's final reference says so."""
    out = tmp_path / "o"
    code, _, err = cli(capsys, "simulate", "--control-period", "5ms", "--duration", "100ms", "--amplitude",
                       "0,30deg,-0.1,0", *QUIET, "--out", str(out))
    assert code == 0, err
    metrics = strict_json.loads((out / "metrics.json").read_text())
    assert metrics["control_period_s"] == 0.005 and metrics["duration_s"] == 0.1
    last = (out / "trajectory.csv").read_text().splitlines()
    header, row = last[0].split(","), last[-1].split(",")
    assert float(row[header.index("q_ref_shoulder")]) == pytest.approx(math.pi / 6, abs=1e-12)
    assert float(row[header.index("q_ref_elbow")]) == pytest.approx(-0.1, abs=1e-12)


@pytest.mark.parametrize("argv, line", [
    (["--duration", "30deg"], "argument --duration: '30deg' is an angle [deg]; expected a time [s] "
                              "(s, ms, us, min), e.g. 1 or 5ms"),
    (["--amplitude", "5ms"], "argument --amplitude: '5ms' is a time [ms]; expected an angle [rad] "
                             "(rad, deg, mrad), e.g. 1 or 30deg"),
    (["--duration", "8furlongs"], "argument --duration: '8furlongs' is an unknown unit 'furlongs'; expected "
                                  "a time [s] (s, ms, us, min), e.g. 1 or 5ms"),
])
def test_a_suffix_of_another_quantity_is_refused_naming_the_unit(tmp_path, capsys, argv, line):
    code, _, err = cli(capsys, "simulate", *argv, "--out", str(tmp_path / "o"))
    assert code == 2
    assert one_error(err, "simulate") == f"armlaws simulate: error: {line}"


def test_a_reference_beyond_a_limit_is_warned_in_rad_and_degrees(tmp_path, capsys):
    """The default 1 rad step on the ED7220C's shoulder, whose upper limit is 35 deg = 0.6109 rad:
    0.3891 rad = 22.3 deg beyond it."""
    out = tmp_path / "o"
    code, _, err = cli(capsys, "simulate", "--duration", "0.1", "--out", str(out))
    assert code == 0, err
    line = ("the step reference takes shoulder to 1 rad (57.3 deg), 0.3891 rad (22.3 deg) beyond its upper limit "
            "0.6109 rad (35 deg) (it stops there)")
    assert f"armlaws simulate: warning: {line}" in _warnings(err)
    assert json.loads((out / "metrics.json").read_text())["warnings"][0] == line
    assert math.isclose(math.degrees(0.61086524), 35.0, abs_tol=1e-6)  # the URDF's limit is 35 deg


def test_amplitude_meant_in_degrees_is_refused_on_a_plant_that_enforces_limits(tmp_path, capsys):
    code, _, err = cli(capsys, "simulate", "--amplitude", "30", "--out", str(tmp_path / "o"))
    assert code == 2
    assert one_error(err, "simulate") == (
        "armlaws simulate: error: the step reference takes waist to 30 rad (1719 deg), 27.29 rad (1564 deg) "
        "beyond its upper limit 2.705 rad (155 deg): more than its whole range 5.411 rad (310 deg), on a plant "
        "that enforces the limits (an angle meant in degrees? write 30deg)")
    code, _, err = cli(capsys, "simulate", "--amplitude", "30deg", "--duration", "0.1", "--out", str(tmp_path / "d"))
    assert code == 0, err
    assert not any("takes waist" in w for w in _warnings(err))  # 30 deg is inside the waist's 155 deg


def test_without_enforced_limits_a_far_reference_is_a_warning_per_joint(tmp_path, capsys):
    code, _, err = cli(capsys, "simulate", "--amplitude", "30", "--duration", "0.05", *QUIET,
                       "--out", str(tmp_path / "o"))
    assert code == 0, err
    beyond = [w for w in _warnings(err) if "beyond its upper limit" in w]
    assert len(beyond) == 4 and all("(it stops there)" not in w for w in beyond)


def test_a_run_too_short_for_its_step_metrics_is_warned(tmp_path, capsys):
    """The paper's plant, 0.5 rad steps (inside every limit), PD: 0.05 s ends while every joint is
    still converging (its settling time is None); 3 s settles them and warns nothing."""
    short, long_ = tmp_path / "short", tmp_path / "long"
    code, _, err = cli(capsys, "simulate", "--plant", "paper", "--amplitude", "0.5", "--duration", "0.05",
                       "--out", str(short))
    assert code == 0, err
    assert _warnings(err) == [
        "armlaws simulate: warning: duration=0.05 s ended while waist, shoulder, elbow, wrist_pitch was still "
        "converging to the step, not settled within 2 %: the step metrics (settling, and rise or overshoot if "
        "not reached) are None; a longer duration gives them"]
    joints = json.loads((short / "metrics.json").read_text())["joints"]
    assert all(row["settling_time_2pct_s"] is None for row in joints.values())
    code, _, err = cli(capsys, "simulate", "--plant", "paper", "--amplitude", "0.5", "--duration", "3",
                       "--out", str(long_))
    assert code == 0, err
    assert _warnings(err) == []
    joints = json.loads((long_ / "metrics.json").read_text())["joints"]
    settled = [row["settling_time_2pct_s"] for row in joints.values()]
    assert all(s is not None and 0.0 < s < 3.0 for s in settled)
    assert np.isfinite(settled).all()


def test_a_run_on_a_device_warns_and_refuses_as_simulate_does(tmp_path, capsys):
    """``armlaws run`` prints and records the same lines, the reference checked from the device's
    own first reading (the twin starts at the arm's zero); a reference far beyond a limit is refused
    before the device is opened, so nothing is written."""
    out = tmp_path / "o"
    code, _, err = run_on_twin_pty(capsys, out, "--law", "pd", "--amplitude", "0.7", "--duration", "0.2")
    assert code == 0, err
    line = ("the step reference takes shoulder to 0.7 rad (40.11 deg), 0.08913 rad (5.107 deg) beyond its upper "
            "limit 0.6109 rad (35 deg)")
    printed = [x for x in err.splitlines() if x.startswith("armlaws run: warning: ")]
    assert printed[0] == f"armlaws run: warning: {line}"
    recorded = json.loads((out / "metrics.json").read_text())["warnings"]
    assert recorded == [x.removeprefix("armlaws run: warning: ") for x in printed]
    assert "still converging" in recorded[-1]  # 0.2 s: the PD's steps have not settled
    far = tmp_path / "far"
    code, _, err = cli(capsys, "run", "--device", "twin", "--amplitude", "30", "--out", str(far))
    assert code == 2 and "more than its whole range 5.411 rad (310 deg)" in one_error(err, "run")
    assert not far.exists() or not any(far.iterdir())
