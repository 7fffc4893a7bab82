"""What users see must not change when the code moves: snapshots recorded before a refactor.

Each snapshot in ``tests/snapshots/`` was written by this module from the code as it was
before the architecture change (issue 10) and is compared with what the code produces now:

- the option set and defaults of every command (``--help``), not the help text;
- the keys of ``metrics.json`` (every law, a task reference, perturbations) and ``summary.json``;
- the columns of ``trajectory.csv`` and of the sweep table;
- the keys experiment files and sweep specs accept, read from the errors that list them;
- the exact one-line error of each bad command line the tests assert.

A deliberate change re-records them: ``ARMLAWS_RECORD_SNAPSHOTS=1 pytest tests/contracts/test_snapshots.py``,
then the diff of ``tests/snapshots/`` is reviewed and committed with the reason.
"""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from helpers import CountingExecutor

from armlaws.core.errors import ConfigError
from armlaws.core.io import strict_json
from armlaws.lab.cli import build_parser, main
from armlaws.lab.experiment_file import experiment_from_dict
from armlaws.lab.sweep.run import load_spec, parse_spec, read_table, run_sweep

SNAPSHOTS = Path(__file__).resolve().parents[1] / "snapshots"
DATA = Path(__file__).resolve().parents[1] / "data"
RECORD = os.environ.get("ARMLAWS_RECORD_SNAPSHOTS") == "1"


def _check(name: str, value) -> None:
    path = SNAPSHOTS / f"{name}.json"
    if RECORD:
        SNAPSHOTS.mkdir(exist_ok=True)
        path.write_text(json.dumps(value, indent=1, sort_keys=True) + "\n")
    expected = strict_json.loads(path.read_text())
    assert strict_json.loads(json.dumps(value, sort_keys=True)) == expected


def _shape(obj):
    """The key structure of a JSON value: dicts keep their keys, leaves become None."""
    if isinstance(obj, dict):
        return {k: _shape(v) for k, v in obj.items()}
    return None


# -- options of every command ------------------------------------------------------


def _options(parser) -> dict:
    """flags (or a positional's name) -> repr of the default: what users type and get."""
    out = {}
    for action in parser._actions:
        if action.dest in ("help", "command") or action.__class__.__name__ == "_SubParsersAction":
            continue
        out[" ".join(sorted(action.option_strings)) or action.dest] = repr(action.default)
    return out


def test_command_options_and_defaults():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    _check("cli_options", {name: _options(p) for name, p in sub.choices.items()})


# -- metrics.json, trajectory.csv -----------------------------------------------------

RUNS = {
    "pd": ["--law", "pd"],
    "mpc": ["--law", "mpc"],
    "hinf": ["--law", "hinf"],
    "mpc-qp": ["--law", "mpc-qp"],
    "line": ["--law", "mpc", "--reference", "line", "--feedforward"],
    "perturbed": ["--law", "pd", "--saturate", "--payload", "0.2", "--disturbance", "pulse:all:0.05:0.05:1",
                  "--q-noise", "1e-4"],
}


@pytest.mark.parametrize("name", list(RUNS))
def test_metrics_keys_and_trajectory_columns(tmp_path, name):
    out = tmp_path / name
    assert main(["simulate", *RUNS[name], "--duration", "0.2", "--out", str(out)]) == 0
    metrics = strict_json.loads((out / "metrics.json").read_text())
    with open(out / "trajectory.csv") as f:
        columns = next(csv.reader(f))
    _check(f"run_{name}", {"metrics": _shape(metrics), "trajectory_columns": columns})


def test_summary_json_keys(reproduced):
    text = (reproduced / "summary.json").read_text()
    summary = strict_json.loads(text)
    assert "object at 0x" not in text and "Result(" not in text  # numbers and names, no object's repr
    _check("summary_keys", _shape(summary))


# -- sweep table, and a sweep folder written before the change ----------------------

SWEEP = {"name": "snap", "base": {"law": "pd", "duration": 0.1},
         "grid": {"law_params.kp": [4.0, 24.0]}, "random": {"draws": 1, "seed": 1,
                                                           "amplitude": {"uniform": [0.1, 0.2]}}}


def test_sweep_table_columns(tmp_path):
    with ThreadPoolExecutor(1) as ex:
        run_sweep(parse_spec(SWEEP), tmp_path / "sw", ex)
    columns, _ = read_table(tmp_path / "sw" / "table.csv")
    _check("sweep_columns", columns)


def test_a_sweep_folder_written_before_the_change_resumes(tmp_path):
    """tests/data/sweep_v0 was written by the code before issue 10; resuming it reruns nothing."""
    folder = tmp_path / "sweep"
    shutil.copytree(DATA / "sweep_v0", folder)
    with CountingExecutor(1) as ex:
        records = run_sweep(load_spec(folder / "spec.toml"), folder / "written", ex, resume=True)
    assert ex.submitted == 0
    assert [r["status"] for r in records] == ["ok", "ok"]
    _, rows = read_table(folder / "written" / "table.csv")
    assert len(rows) == 2


# -- keys accepted by experiment files and sweep specs ---------------------------------


def _listed(data, where="exp.toml") -> list:
    with pytest.raises(ConfigError) as info:
        experiment_from_dict(data, source=where)
    text = str(info.value)
    return sorted(x.strip() for x in re.split(r"expected(?: one of)? ", text, maxsplit=1)[1].split(","))


TASK_TABLES = ("line", "circle", "waypoints", "quintic")


def test_experiment_file_keys():
    keys = {"top": _listed({"zzz": 1}), "loop": _listed({"loop": {"zzz": 1}}),
            "plant": _listed({"plant": {"zzz": 1}}),
            "plant.disturbances": _listed({"plant": {"disturbances": [{"zzz": 1}]}})}
    for law in ("pd", "mpc", "hinf", "mpc-qp"):
        keys[f"law_params[{law}]"] = _listed({"law": law, "law_params": {"zzz": 1}})
    _check("experiment_keys", keys)


def _task_listed(task, reference="line") -> list:
    from armlaws.lab.experiment import Experiment, run

    with pytest.raises(ConfigError) as info:
        run(Experiment(reference=reference, task=task, duration=0.1))
    text = str(info.value)
    return sorted(x.strip() for x in re.split(r"expected(?: one of)? ", text, maxsplit=1)[1].split(","))


def test_task_keys():
    keys = {"task": _task_listed({"task": {"zzz": 1}})}
    for kind in TASK_TABLES:
        keys[kind] = _task_listed({kind: {"zzz": 1}}, reference=kind)
    _check("task_keys", keys)


def _spec_listed(data) -> list:
    with pytest.raises(ConfigError) as info:
        parse_spec(data, where="spec.toml")
    text = str(info.value)
    return sorted(x.strip() for x in re.split(r"expected(?: one of)? ", text, maxsplit=1)[1].split(","))


def test_sweep_spec_keys():
    keys = {"top": _spec_listed({"zzz": {}}),
            "base": _spec_listed({"base": {"zzz": 1}}),
            "base.loop": _spec_listed({"base": {"loop": {"zzz": 1}}}),
            "base.plant": _spec_listed({"base": {"plant": {"zzz": 1}}})}
    with pytest.raises(ConfigError) as info:
        parse_spec({"random": {"draws": 1, "law": {"zzz": [1]}}}, where="spec.toml")
    keys["distributions"] = sorted(re.findall(r"\{ (\w+) = \[", str(info.value)))
    _check("sweep_spec_keys", keys)


# -- the exact one-line errors --------------------------------------------------------

ERRORS = [
    ["simulate", "--law", "lqr"],
    ["simulate", "--reference", "square"],
    ["simulate", "--control-period", "0"],
    ["simulate", "--physics-dt", "0.003"],
    ["simulate", "--duration", "-1"],
    ["simulate", "--robot", "/nonexistent/arm.urdf"],
    ["simulate", "--lock", "wrist_yaw"],
    ["simulate", "--law", "pd", "--np", "50"],
    ["simulate", "--law", "pd", "--rate-limit", "5"],
    ["simulate", "--law", "pd", "--solver", "proxqp"],
    ["simulate", "--law", "mpc-qp", "--solver", "gurobi-9"],
    ["simulate", "--payload", "-1"],
    ["simulate", "--disturbance", "kick:all:0:1:1"],
    ["simulate", "--config", "nowhere.toml"],
    ["simulate", "--law", "mpc", "--np", "10", "--nc", "20"],
    ["simulate", "--law", "hinf", "--wu", "0"],
    ["simulate", "--law", "pd", "--kp", "-1"],
    ["view", "--q", "1,2", "--html", "x.html"],
    ["robustness", "--laws", "lqr"],
    ["robustness", "--scenarios", "storm"],
    ["robots", "no_such_robot"],
    ["sweep", "nowhere.toml", "--out", "sw"],
]


def test_one_line_errors(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    lines = {}
    for argv in ERRORS:
        extra = ["--out", "o", "--duration", "0.1"] if argv[0] == "simulate" else []
        code = main([argv[0], *extra, *argv[1:]])
        err = capsys.readouterr().err
        assert code == 2, (argv, err)
        assert err.count("\n") == 1, (argv, err)
        # what is installed (robot descriptions, QP backends) is the environment's, not ours
        lines[" ".join(argv)] = re.sub(r"(known|installed): .*", r"\1: ...", err.rstrip("\n"))
    _check("error_lines", lines)
