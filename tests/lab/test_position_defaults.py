"""The PD law's defaults through the arm's own position servo (``--command position``): its
``servo_defaults`` (kp = kd = 0), since 24 and 7, designed on eq. (10)'s joint, diverge there."""

from __future__ import annotations

import json

from helpers import cli

from armlaws.ctrl.laws import resolved_params
from armlaws.ctrl.pd import PD

ARGS = ["--command", "position", "--law", "pd", "--amplitude", "0.1", "--joint-limits", "enforce",
        "--collisions", "off"]


def test_through_the_servo_the_pd_defaults_to_the_reference_and_records_it(tmp_path, capsys):
    out = tmp_path / "o"
    code, _, err = cli(capsys, "simulate", *ARGS, "--duration", "3", "--out", str(out))
    assert code == 0, err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["experiment"]["law_params"] == {"kp": 0.0, "kd": 0.0}
    assert metrics["law_design"]["kp"] == 0.0 and not metrics["diverged"]
    # the servo's own step: the shoulder and elbow overshoot (72 %, 121 %), and every joint settles
    assert all(j["settling_time_5pct_s"] < 2.0 for j in metrics["joints"].values()), metrics["joints"]


def test_the_torque_defaults_through_the_servo_are_unstable_and_given_gains_are_used_as_given(tmp_path, capsys):
    # at the effort limits the joints swing (shoulder and elbow past 200 % of the step); ideal torque diverges
    out = tmp_path / "o"
    code, _, err = cli(capsys, "simulate", *ARGS, "--kp", "24", "--kd", "7", "--duration", "1", "--out", str(out))
    joints = json.loads((out / "metrics.json").read_text())["joints"]
    assert code == 0 and min(joints["shoulder"]["overshoot_pct"], joints["elbow"]["overshoot_pct"]) > 200
    code, _, err = cli(capsys, "simulate", *ARGS, "--kp", "24", "--kd", "7", "--duration", "1", "--no-saturate",
                       "--out", str(tmp_path / "ideal"))
    assert code == 2 and "diverged" in err
    assert resolved_params("pd", {"kp": 1.0}, "position") == {"kp": 1.0, "kd": 0.0}
    assert resolved_params("pd", {}, "torque") == {} and resolved_params("pd", {}, "voltage") == {}
    assert dict(PD.servo_defaults) == {"kp": 0.0, "kd": 0.0}
