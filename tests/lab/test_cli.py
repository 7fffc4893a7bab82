"""The armlaws CLI: files and schema written, and bad input as one line with exit status 2."""

from __future__ import annotations

import csv
import shutil
import subprocess

import pytest
from helpers import run_on_twin_pty

from armlaws.core.io import strict_json
from armlaws.lab.cli import main

JOINTS = ["waist", "shoulder", "elbow", "wrist_pitch"]
JOINT_KEYS = {
    "rise_time_10_90_s", "rise_time_0_100_s", "peak_time_s", "settling_time_5pct_s",
    "settling_time_2pct_s", "overshoot_pct", "steady_state_error_rad", "max_abs_torque_Nm",
    "effort_limit_Nm",
}
TOP_KEYS = {"robot", "law", "reference", "control_period_s", "physics_dt_s", "duration_s",
            "wall_time_s", "real_time_factor", "joints"}


def test_simulate_writes_schema(tmp_path):
    out = tmp_path / "run"
    # the paper's idealized plant: the 1 rad step passes the shoulder's +35 deg stop
    assert main(["simulate", "--law", "pd", "--reference", "step", "--amplitude", "1.0",
                 "--duration", "8", "--joint-limits", "off", "--out", str(out)]) == 0
    with open(out / "trajectory.csv") as f:
        header = next(csv.reader(f))
        rows = sum(1 for _ in f)
    expected = ["t"] + [f"{k}_{j}" for j in JOINTS for k in ("q_ref", "q", "v", "tau", "u_c")]
    assert header == expected
    assert rows == 1601
    metrics = strict_json.loads((out / "metrics.json").read_text())
    assert TOP_KEYS <= set(metrics)
    assert metrics["robot"] == "ed7220c" and metrics["law"] == "pd"
    assert metrics["control_period_s"] == 0.005 and metrics["physics_dt_s"] == 0.001
    assert list(metrics["joints"]) == JOINTS
    for joint in JOINTS:
        row = metrics["joints"][joint]
        assert JOINT_KEYS <= set(row)
        assert row["settling_time_5pct_s"] < 1.0  # PD settles every joint
        assert row["steady_state_error_rad"] < 1e-4
    assert (out / "response.png").stat().st_size > 10_000


def test_the_last_line_gives_the_pace_of_a_slow_run_too():
    """A run slower than real time read "(0x real time)"; the pace has two digits below 10."""
    from armlaws.lab.cli.simulate import pace

    assert pace(0.2184) == " (0.22x real time)" and pace(3.0) == " (3x real time)"
    assert pace(503.4) == " (503x real time)" and pace(None) == ""


def test_lock_nothing_gives_five_joints(tmp_path):
    assert main(["simulate", "--lock", "", "--duration", "0.5", "--out", str(tmp_path)]) == 0
    metrics = strict_json.loads((tmp_path / "metrics.json").read_text())
    assert list(metrics["joints"]) == JOINTS + ["wrist_roll"]


BAD = [
    (["--law", "lqr"], r"law='lqr'; expected one of"),
    (["--reference", "square"], r"reference='square'; expected one of step, ramp, sine"),
    (["--control-period", "0"], r"control_period=0.0 must be positive"),
    (["--physics-dt", "0.003"], r"physics_dt=0.003 s must divide control_period=0.005 s"),
    (["--duration", "-1"], r"duration=-1.0 must be positive"),
    (["--robot", "/nonexistent/arm.urdf"], r"/nonexistent/arm.urdf: file not found"),
    (["--lock", "wrist_yaw"], r"unknown joint 'wrist_yaw'"),
    (["--law", "pd", "--np", "50"], r"--np does not apply to --law pd"),
]


@pytest.mark.parametrize(("argv", "pattern"), BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_one_line_exit_2(tmp_path, capsys, argv, pattern):
    import re

    assert main(["simulate", "--out", str(tmp_path), "--duration", "0.2", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert re.search(pattern, err), err
    assert "Traceback" not in err


def test_invalid_urdf_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    assert main(["simulate", "--robot", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.urdf: XML line" in err


def test_diverged_run_writes_its_log_and_exits_2(tmp_path, capsys):
    out = tmp_path / "div"
    assert main(["simulate", "--kp", "4e5", "--kd", "0", "--duration", "5", "--joint-limits", "off",
                 "--collisions", "off", "--no-saturate", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "simulation diverged at t=" in err and err.count("\n") == 1
    metrics = strict_json.loads((out / "metrics.json").read_text())
    assert metrics["diverged"].startswith("simulation diverged")
    with open(out / "trajectory.csv") as f:
        assert 1 < sum(1 for _ in f) < 1002


@pytest.mark.skipif(shutil.which("armlaws") is None, reason="console script not on PATH")
def test_console_script_exit_status(tmp_path):
    proc = subprocess.run(["armlaws", "simulate", "--law", "nope", "--out", str(tmp_path)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.startswith("armlaws simulate: error: law='nope'; expected one of pd, mpc, hinf")
    assert proc.stderr.count("\n") == 1


@pytest.mark.parametrize("argv", [
    ["simulate", "--amplitude", "one"],
    ["simulate", "--linearize-at", "sample"],
    ["simulate", "--no-such-option"],
    ["no-such-command"],
])
def test_usage_errors_are_one_line_too(capsys, argv):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("armlaws") and "error:" in err, err


def test_mpc_form_from_the_cli_an_experiment_file_and_a_sweep(tmp_path, capsys):
    """--mpc-form (generated from MPCSettings.form) on the command line, law_params.form in an
    experiment file, and a law_params.form axis of a sweep all reach the law."""
    from armlaws.lab.sweep.run import load_spec, read_table, run_sweep

    out = tmp_path / "cli"
    assert main(["simulate", "--law", "mpc", "--mpc-form", "positional", "--rw", "0.003", "--np", "400",
                 "--nc", "400", "--duration", "1.0", "--out", str(out)]) == 0
    design = strict_json.loads((out / "metrics.json").read_text())["law_design"]
    assert design["form"] == "positional" and design["n_p"] == 400 and len(design["K_mpc"]) == 2
    assert 0.99 < design["steady_state_gain"] < 1.0
    # the same law from a file, and mpc-qp accepts the form too
    for law in ("mpc", "mpc-qp"):
        exp = tmp_path / f"{law}.toml"
        exp.write_text(f'law = "{law}"\nduration = 0.3\n[law_params]\nform = "positional"\nr_w = 0.003\n'
                       'beyond_nc = "zero"\n')
        assert main(["simulate", "--config", str(exp), "--out", str(tmp_path / law)]) == 0
        m = strict_json.loads((tmp_path / law / "metrics.json").read_text())
        assert m["law_design"]["form"] == "positional" and m["law_design"]["beyond_nc"] == "zero"
    # a sweep over the form
    spec = tmp_path / "spec.toml"
    spec.write_text('name = "forms"\n[base]\nlaw = "mpc"\nduration = 0.3\n[base.law_params]\nr_w = 0.05\n'
                    '[grid]\n"law_params.form" = ["incremental", "positional"]\n')
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(1) as ex:
        records = run_sweep(load_spec(spec), tmp_path / "sw", ex)
    assert [r["status"] for r in records] == ["ok", "ok"]
    columns, rows = read_table(tmp_path / "sw" / "table.csv")
    assert sorted(r["law_params.form"] for r in rows) == ["incremental", "positional"]
    # a wrong form is one line naming the choices (argparse: a fixed set)
    assert main(["simulate", "--law", "pd", "--mpc-form", "positional", "--out", str(tmp_path / "x")]) == 2
    assert "--mpc-form does not apply to --law pd" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["simulate", "--law", "mpc", "--mpc-form", "velocity", "--out", str(tmp_path / "y")])
    assert "invalid choice: 'velocity'" in capsys.readouterr().err


def _commands_and_laws():
    from armlaws.ctrl.laws import LAWS
    from armlaws.lab.cli.commands import CLI_COMMANDS

    cases = [[name, "--help"] for name in CLI_COMMANDS.names()]
    return cases + [["simulate", "--law", law, "--help"] for law in LAWS.names()]


@pytest.mark.parametrize("argv", _commands_and_laws(), ids=" ".join)
def test_every_help_prints(argv, capsys):
    """Each command's --help (and simulate's with each law) prints its options and exits 0: argparse
    formats help text with %, so a unit such as [%] in a setting's help must reach it escaped."""
    with pytest.raises(SystemExit) as stop:
        main(argv)
    out = capsys.readouterr()
    assert stop.value.code == 0, out.err
    assert out.out.startswith("usage: armlaws " + argv[0]) and "--help" in out.out


@pytest.mark.parametrize("argv", _commands_and_laws(), ids=" ".join)
def test_no_two_options_of_a_command_share_where_their_value_goes(argv):
    """argparse keeps one value per dest: two options with one dest (``--twin-seed`` and ``--seed``
    had both ``seed``) would each silently set the other's value."""
    from armlaws.lab.cli.app import build_parser

    parser = build_parser(only=argv[0], argv=argv[:-1])
    command = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction").choices[argv[0]]
    dests = [a.dest for a in command._actions if a.option_strings and a.dest != "help"]
    assert sorted({d for d in dests if dests.count(d) > 1}) == []


def test_the_twins_seed_and_the_plants_are_two_settings(tmp_path, capsys):
    out = tmp_path / "o"
    code, _, err = run_on_twin_pty(capsys, out, "--law", "pd", "--duration", "0.05", "--twin-seed", "7", "--seed", "3")
    assert code == 0, err
    metrics = strict_json.loads((out / "metrics.json").read_text())
    assert (metrics["device"]["twin"]["seed"], metrics["experiment"]["plant"]["seed"]) == (7, 3)
    assert main(["run", "--device", "twin", "--law", "pd", "--twin-seed", "-1", "--seed", "0",
                 "--out", str(tmp_path / "p")]) == 2
    assert capsys.readouterr().err.strip().splitlines()[-1] == (
        "armlaws run: error: --twin-seed -1: seed=-1 must be an integer >= 0")


@pytest.mark.parametrize("given, threads", [(None, 1), ("2", 2)])
def test_a_command_runs_blas_on_one_thread_unless_the_user_set_a_count(given, threads):
    """armlaws.lab.cli sets OPENBLAS_NUM_THREADS=1 before numpy loads (its matrices are small, where
    BLAS threads cost more than they save); a count the user set stands."""
    import os
    import sys

    from armlaws.lab.cli import BLAS_VARIABLES

    env = {k: v for k, v in os.environ.items() if k not in BLAS_VARIABLES}
    if given is not None:
        env["OPENBLAS_NUM_THREADS"] = given
    code = ("import armlaws.lab.cli, numpy\nfrom threadpoolctl import threadpool_info\n"
            "print([i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas'])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout
    assert out.strip() == f"[{threads}]"


@pytest.mark.parametrize("argv, line", [
    (["--twin-jitter", "-1"], "--twin-jitter -1: jitter=-1.0 must be in [0, 1] [s]"),
    (["--twin-delay", "nan"], "--twin-delay nan: delay=nan must be finite and in [0, 1] [s]"),
    (["--limit-margin", "-1"], "--limit-margin -1: limit_margin=-1.0 must be in [0, 1] [rad]"),
    (["--priority", "200"], "--priority 200: priority=200 must be an integer in [0, 99]"),
])
def test_a_devices_setting_error_names_the_flag_typed(argv, line, tmp_path, capsys):
    """The twin's, the supervisor's and the runtime's options are named as the experiment's are."""
    assert main(["run", "--device", "twin", "--law", "pd", *argv, "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [f"armlaws run: error: {line}"]
