"""TOML experiment files, and the command line overriding them."""

from __future__ import annotations

import numpy as np
import pytest

from armlaws.core.errors import ConfigError
from armlaws.core.io import strict_json
from armlaws.lab.cli import main
from armlaws.lab.experiment_file import experiment_from_dict, load_experiment, merge
from armlaws.sim.perturbations import TorqueDisturbance

EXP = """
law = "mpc-qp"
reference = "step"
amplitude = [2.0, -1.0, 1.5, 1.5]
duration = 0.3
effort_scale = 0.3

[law_params]
solver = "proxqp"
rate_limit = 50.0

[loop]
physics_dt = 0.001

[plant]
seed = 3
saturation = true
payload = 0.5
viscous = [0.1, 0.1, 0.05, 0.01]

[[plant.disturbances]]
kind = "pulse"
joints = ["shoulder"]
start = 0.1
duration = 0.05
magnitude = 2.0
"""


@pytest.fixture
def exp_file(tmp_path):
    path = tmp_path / "exp.toml"
    path.write_text(EXP)
    return path


def test_file_becomes_an_experiment(exp_file):
    exp = load_experiment(exp_file)
    assert exp.law == "mpc-qp" and exp.duration == 0.3 and exp.effort_scale == 0.3
    assert exp.law_params == {"solver": "proxqp", "rate_limit": 50.0}
    assert exp.plant.seed == 3 and exp.plant.saturation and exp.plant.payload == 0.5
    assert exp.plant.disturbances == (TorqueDisturbance("pulse", ("shoulder",), 0.1, 0.05, 2.0),)
    assert exp.plant.active() == ["saturation", "friction", "payload", "disturbances"]


def test_overrides_win_and_tables_merge_key_by_key(exp_file):
    exp = load_experiment(exp_file, {"duration": 0.2, "plant": {"seed": 9},
                                     "law_params": {"solver": "proxqp", "n_c": 10}})
    assert exp.duration == 0.2
    assert exp.plant.seed == 9 and exp.plant.payload == 0.5  # the rest of [plant] stays
    assert exp.law_params == {"solver": "proxqp", "rate_limit": 50.0, "n_c": 10}
    assert merge({"a": 1, "plant": {"x": 1}}, {"plant": {"y": 2}}) == {"a": 1, "plant": {"x": 1, "y": 2}}


@pytest.mark.parametrize("data, match", [
    ({"durations": 1.0}, r"unknown key 'durations' \(did you mean 'duration'\?\); expected one of .*duration"),
    ({"plant": {"viscus": 0.1}}, r"unknown key 'plant.viscus' \(did you mean 'viscous'\?\); expected one of .*viscous"),
    ({"loop": {"dt": 0.001}}, "unknown key 'loop.dt'; expected one of .*physics_dt"),
    ({"law": "mpc", "law_params": {"solver": "osqp"}}, "unknown key 'law_params.solver'"),
    ({"plant": {"disturbances": [{"kind": "pulse", "when": 1.0}]}},
     r"unknown key 'plant.disturbances\[0\].when'"),
    ({"plant": 3}, "'plant' must be a table"),
    ({"law": "lqr"}, "law='lqr'; expected one of"),
])
def test_unknown_keys_are_errors_naming_the_key(data, match):
    with pytest.raises(ConfigError, match=match):
        experiment_from_dict(data, source="exp.toml")


def test_task_tables_become_the_task_description():
    exp = experiment_from_dict({"reference": "line", "task": {"timing": "trapezoid"},
                                "line": {"duration": 2.0}})
    assert exp.task == {"task": {"timing": "trapezoid"}, "line": {"duration": 2.0}}
    assert experiment_from_dict({"law": "pd"}).task is None


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(ConfigError, match="cannot be read"):
        load_experiment(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("law = \n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_experiment(bad)


def test_cli_runs_the_file_and_its_options_override_it(exp_file, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "--config", str(exp_file), "--duration", "0.2", "--seed", "5",
                 "--out", str(out)]) == 0
    m = strict_json.loads((out / "metrics.json").read_text())
    assert m["law"] == "mpc-qp" and m["duration_s"] == 0.2  # from the command line
    assert m["perturbations"]["seed"] == 5 and m["perturbations"]["payload"] == 0.5
    assert m["effort_scale"] == 0.3
    assert m["qp_failures"] == 0
    for j in m["joints"].values():  # effort_limit_Nm is the scaled limit, and it holds
        assert j["max_abs_torque_Nm"] <= j["effort_limit_Nm"]
    np.testing.assert_allclose([j["effort_limit_Nm"] for j in m["joints"].values()],
                               [9.0, 9.0, 4.5, 1.2])


def test_cli_option_typed_with_its_default_value_still_overrides(tmp_path):
    """--law pd and --seed 0 are the parser's defaults; typed, they still beat the file."""
    exp_file = tmp_path / "mpc.toml"
    exp_file.write_text('law = "mpc"\nduration = 0.3\neffort_scale = 0.5\n[plant]\nseed = 3\npayload = 0.5\n')
    out = tmp_path / "run"
    assert main(["simulate", "--config", str(exp_file), "--law", "pd", "--seed", "0",
                 "--effort-scale", "1.0", "--out", str(out)]) == 0
    m = strict_json.loads((out / "metrics.json").read_text())
    assert m["law"] == "pd" and m["perturbations"]["seed"] == 0 and m["effort_scale"] == 1.0
    assert m["duration_s"] == 0.3 and m["perturbations"]["payload"] == 0.5  # from the file


def test_cli_perturbation_flags_without_a_file(tmp_path):
    out = tmp_path / "run"
    assert main(["simulate", "--law", "pd", "--duration", "0.2", "--payload", "1.0", "--viscous",
                 "0.1", "--disturbance", "pulse:shoulder+elbow:0.05:0.05:3", "--q-noise", "1e-4",
                 "--out", str(out)]) == 0
    m = strict_json.loads((out / "metrics.json").read_text())
    p = m["perturbations"]
    assert p["active"] == ["saturation", "friction", "payload", "disturbances", "encoder"]  # the torque limits too
    assert p["disturbances"][0]["joints"] == ["shoulder", "elbow"]


@pytest.mark.parametrize("argv, message", [
    (["--config", "nowhere.toml"], "config file 'nowhere.toml' cannot be read"),
    (["--law", "mpc-qp", "--solver", "gurobi-9"], "not an installed qpsolvers backend"),
    (["--law", "pd", "--solver", "proxqp"], "--solver does not apply to --law pd"),
    (["--payload", "-1"], "--payload -1: payload=-1.0 must be finite and >= 0"),
    (["--disturbance", "kick:all:0:1:1"], "disturbance kind='kick'"),
])
def test_cli_bad_input_exits_2_with_one_line(tmp_path, capsys, argv, message):
    assert main(["simulate", "--duration", "0.1", "--out", str(tmp_path / "o"), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
