"""metrics.json records the whole resolved experiment and what made the run (armlaws.lab.provenance);
the twin's log ends saying how the run ended."""

from __future__ import annotations

import hashlib
import json
from importlib import metadata

import pytest
from helpers import cli, run_on_twin_pty

from armlaws.ctrl.laws import LAWS, parameters
from armlaws.ident import parameters_file
from armlaws.ident.regressor import standard_parameters
from armlaws.lab.cli.app import build_parser
from armlaws.lab.experiment import Experiment
from armlaws.lab.provenance import experiment_record
from armlaws.sim import compiled
from armlaws.sim.model.robot import Robot

QUIET = ["--joint-limits", "off", "--collisions", "off"]
V_S = 0.05  # [rad/s] Coulomb smoothing written in the model file


def _options(command: str = "simulate") -> list:
    """The generated options (``armlaws.lab.cli.options.Option``) of ``command``: every shared one."""
    parser = build_parser(only=command)
    sub = next(a for a in parser._actions if a.dest == "command")  # argparse keeps its subparsers here
    return sub.choices[command].get_default("options")


def _at(record: dict, path: tuple):
    for key in path:
        assert isinstance(record, dict) and key in record, path
        record = record[key]
    return record


def _sha(path) -> str:
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def test_every_shared_option_is_recorded_in_metrics_json(tmp_path, capsys):
    """Walk every option simulate (and run) generate from the settings fields: its experiment-file
    key is in metrics.json's ``experiment``, for the law options under the law that takes them."""
    out = tmp_path / "o"
    code, _, err = cli(capsys, "simulate", "--duration", "0.05", *QUIET, "--out", str(out))
    assert code == 0, err
    recorded = json.loads((out / "metrics.json").read_text())["experiment"]
    options = _options()
    law_options = [o for o in options if o.path[0] == "law_params"]
    assert len(options) > 40 and law_options
    for option in options:
        if option.path[0] != "law_params":
            _at(recorded, option.path)
    for law in LAWS.names(loadable=True):
        record = json.loads(json.dumps(experiment_record(Experiment(law=law))))
        assert set(record["law_params"]) == set(parameters(law))  # every field of the law, defaults included
        for option in law_options:
            if option.dest in parameters(law):
                _at(record, option.path)
    assert {o.flag for o in _options("run")} >= {o.flag for o in options}  # run's are simulate's


def test_typed_values_are_recorded_as_the_run_used_them(tmp_path, capsys):
    out = tmp_path / "o"
    code, _, err = cli(capsys, "simulate", "--duration", "0.05", *QUIET, "--kp", "30", "--payload", "0.5",
                       "--control-period", "4ms", "--estimator", "backward-difference", "--linearize-at", "control",
                       "--amplitude", "0.2,0.1,0,0",
                       "--out", str(out))
    assert code == 0, err
    recorded = json.loads((out / "metrics.json").read_text())["experiment"]
    assert recorded["law"] == "pd" and recorded["law_params"] == {"kp": 30.0, "kd": 7.0}  # kd: the law's default
    # limits and contacts off, the physical plant's torque limits kept: not the paper's plant
    assert recorded["plant"]["payload"] == 0.5 and recorded["plant"]["saturation"] is True
    assert recorded["plant"]["preset"] == "custom (collisions=off, joint_limits=off)"
    assert recorded["plant"]["joint_limits"] == "off" and recorded["plant"]["collisions"] == "off"
    assert recorded["loop"]["control_period"] == 0.004 and recorded["loop"]["linearize_at"] == "control"
    assert recorded["sensing"]["estimator"] == "backward-difference"
    assert recorded["amplitude"] == [0.2, 0.1, 0.0, 0.0]


def test_the_files_version_and_stepper_are_recorded(tmp_path, capsys):
    robot = Robot.from_urdf()
    model = parameters_file.write(parameters_file.from_standard(standard_parameters(robot.model), robot.joint_names,
                                                                robot.name, "itself", V_S), tmp_path / "self.toml")
    out = tmp_path / "o"
    code, _, err = cli(capsys, "simulate", "--duration", "0.05", *QUIET, "--model", str(model), "--out", str(out))
    assert code == 0, err
    metrics = json.loads((out / "metrics.json").read_text())
    made = metrics["provenance"]
    assert made["model_file"] == {"path": str(model.resolve()), "sha256": _sha(model)}
    assert metrics["experiment"]["model"] == str(model)
    assert made["robot_file"] == metrics["urdf"] and made["robot_file_sha256"] == _sha(metrics["urdf"])
    assert made["armlaws_version"] == metadata.version("armlaws")
    assert made["stepper"] == compiled.status() and made["stepper_choice"].startswith("ARMLAWS_COMPILED_STEP=")
    code, _, err = cli(capsys, "simulate", "--duration", "0.05", *QUIET, "--out", str(tmp_path / "plain"))
    assert json.loads((tmp_path / "plain" / "metrics.json").read_text())["provenance"]["model_file"] is None


@pytest.mark.slow
def test_a_twin_run_records_the_experiment_and_its_log_says_how_it_ended(tmp_path, capsys):
    out = tmp_path / "o"
    code, _, err = run_on_twin_pty(capsys, out, "--duration", "0.2", "--kp", "20")
    assert code == 0, err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["experiment"]["law_params"] == {"kp": 20.0, "kd": 7.0}
    assert metrics["provenance"]["robot_file_sha256"] == _sha(metrics["urdf"])
    last = (out / "twin.log").read_text().splitlines()[-1]
    assert " end: the host ended its run with DISABLE (outputs off); requests=" in last
