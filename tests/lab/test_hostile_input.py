"""Hostile input (issue 14): every bad value refused up front in one line, nothing misread, nothing half-written.

One regression test per example of the issue (wrong TOML types, wrong lengths, non-physical
values, sizes nobody can afford, output paths, a full disk, non-finite numbers in outputs), and
a hypothesis-driven fuzz test over experiment-file values: exit status 2 and one error line, or
success, never a traceback.
"""

from __future__ import annotations

import errno
import math
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from armlaws.core.errors import ArmlawsError, ConfigError, OutputError
from armlaws.core.io import atomic, strict_json
from armlaws.lab.cli import main
from armlaws.lab.experiment import Experiment
from armlaws.lab.experiment_file import experiment_from_dict

# the paper's plant's settings (no stops, no contacts, ideal torque sources): no event lines, stderr is
# the error alone, and a huge gain diverges
QUIET = ["--joint-limits", "off", "--collisions", "off", "--no-saturate"]


def _cli(capsys, *argv):
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def _one_error(err: str, command: str = "simulate") -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"armlaws {command}: error: "), err
    assert "Traceback" not in err
    return lines[0]


# -- wrong TOML types: refused, never misread ---------------------------------------------

TOML_CASES = [
    ('feedforward = "no"\n', "feedforward='no' must be true or false (a boolean, not a string or a number)"),
    ('[plant]\nsaturation = "no"\n', "[plant] saturation='no' must be true or false"),
    ('[loop]\ncontrol_period = "x"\n', "[loop] control_period='x' must be a number, positive [s]"),
    ('law = "pd"\n[law_params]\nkp = "abc"\n', "[law_params] kp='abc' must be a number"),
    ("amplitude = { a = 1.0 }\n", "amplitude={'a': 1.0} must be a number (one value, or a list of one per joint)"),
    ("locked = 5\n", "locked=5 must be a list of names"),
    ('law = ["pd"]\n', "law=['pd']; expected one of pd, mpc, hinf, mpc-qp"),
    ("duration = true\n", "duration=True must be a number, positive [s]"),
    ("[plant]\nseed = 1.5\n", "[plant] seed=1.5 must be an integer >= 0"),
    ('[plant]\nviscous = [0.1, "x", 0.1, 0.1]\n',
     "[plant] viscous=[0.1, 'x', 0.1, 0.1] must be a number, finite and >= 0 (one value"),
    ("[[plant.disturbances]]\nkind = 3\n", "[plant] disturbance kind=3; expected one of step, pulse, noise"),
]


@pytest.mark.parametrize("text, message", TOML_CASES, ids=[c[0].strip() for c in TOML_CASES])
def test_wrong_toml_types_are_one_line(tmp_path, capsys, text, message):
    exp = tmp_path / "exp.toml"
    exp.write_text(text)
    code, _, err = _cli(capsys, "simulate", "--config", str(exp), "--out", str(tmp_path / "o"))
    assert code == 2
    assert message in _one_error(err), err
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())  # nothing run, nothing written


def test_a_binary_file_is_one_line(tmp_path, capsys):
    exp = tmp_path / "exp.toml"
    exp.write_bytes(bytes(range(256)) * 4)
    code, _, err = _cli(capsys, "simulate", "--config", str(exp), "--out", str(tmp_path / "o"))
    assert code == 2
    assert "is not a text file (not UTF-8)" in _one_error(err)


def test_the_python_api_raises_the_projects_errors():
    for data in ({"feedforward": "no"}, {"plant": {"saturation": "no"}}, {"loop": {"control_period": "x"}},
                 {"locked": 5}, {"law": ["pd"]}, {"amplitude": {"a": 1}}):
        with pytest.raises(ConfigError):
            experiment_from_dict(data, source="api")
    with pytest.raises(ConfigError):
        Experiment(feedforward="no")


# -- lengths, non-physical values, sizes ------------------------------------------------------

CLI_CASES = [
    (["--amplitude", "1,2"], "amplitude has 2 values; expected 1 or 4 (waist, shoulder, elbow, wrist_pitch) [rad]"),
    (["--kd", "1,2"], "law_params.kd has 2 values; expected 1 or 4"),
    (["--q-noise", "-0.01"], "q_noise=-0.01 must be finite and >= 0 [rad]"),
    (["--q-noise", "nan"], "q_noise=nan must be finite and >= 0 [rad]"),
    (["--q-resolution", "-1"], "q_resolution=-1.0 must be finite and >= 0 [rad]"),
    (["--duration", "1e6"], "duration=1e+06 s at control_period=0.005 s is 200,000,001 samples; the limit is "
                            "2,000,000 (ARMLAWS_MAX_SAMPLES raises it)"),
    (["--duration", "1e12"], "is 200,000,000,000,001 samples"),
    (["--duration", "inf"], "duration=inf must be finite and positive [s]"),
    (["--disturbance", "noise:all:0:1:0.1:1e9"], "disturbance bandwidth=1e+09 Hz must not exceed 500 Hz"),
    (["--q0", "1,2"], "q0 has 2 values; expected 1 or 4"),
    # found by the fuzz test below: the steps-per-period ratio overflowed, or would have hung
    (["--physics-dt", "5e-324"], "physics_dt=5e-324 s is too small for control_period=0.005 s"),
    (["--physics-dt", "1e-10"], "is 1,000,000,000 physics steps; the limit is 200,000,000"),
]


@pytest.mark.parametrize("argv, message", CLI_CASES, ids=[" ".join(a) for a, _ in CLI_CASES])
def test_bad_values_are_refused_before_running(tmp_path, capsys, argv, message):
    code, _, err = _cli(capsys, "simulate", "--duration", "0.1", *argv, "--out", str(tmp_path / "o"))
    assert code == 2
    assert message in _one_error(err), err


def test_the_sample_limit_is_overridable(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("ARMLAWS_MAX_SAMPLES", "50")
    code, _, err = _cli(capsys, "simulate", "--duration", "1.0", *QUIET, "--out", str(tmp_path / "o"))
    assert code == 2 and "the limit is 50 (ARMLAWS_MAX_SAMPLES raises it)" in _one_error(err)
    monkeypatch.setenv("ARMLAWS_MAX_SAMPLES", "lots")
    code, _, err = _cli(capsys, "simulate", "--duration", "0.1", *QUIET, "--out", str(tmp_path / "o"))
    assert code == 2 and "ARMLAWS_MAX_SAMPLES='lots' must be an integer" in _one_error(err)


def test_a_huge_sweep_is_refused_before_enumerating(tmp_path, capsys):
    spec = tmp_path / "big.toml"
    spec.write_text("[base]\nduration = 0.1\n[random]\ndraws = 100000000\namplitude = { uniform = [0, 1] }\n")
    code, _, err = _cli(capsys, "sweep", str(spec), "--out", str(tmp_path / "sw"))
    assert code == 2
    assert "has 100,000,000 points; the limit is 1,000,000" in _one_error(err, "sweep")


# -- output paths ---------------------------------------------------------------------------


def _paths(tmp_path):
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    return {
        "a file": (str(a_file), "exists and is not a folder"),
        "under a file": (str(a_file / "sub"), "is a file, not a folder"),
        "/proc": ("/proc/armlaws-out", "cannot write there"),
        "/dev/null": ("/dev/null", "exists and is not a folder"),
        "a long name": (str(tmp_path / ("x" * 300)), "the name is too long"),
        "empty": ("", "--out is empty; expected a folder"),
    }


@pytest.mark.parametrize("case", ["a file", "under a file", "/proc", "/dev/null", "a long name", "empty"])
@pytest.mark.parametrize("command", [["simulate", "--duration", "0.1"], ["reproduce"],
                                     ["robustness", "--laws", "pd", "--scenarios", "nominal"]])
def test_bad_output_folders_are_refused_before_any_run(tmp_path, capsys, case, command):
    path, message = _paths(tmp_path)[case]
    code, out, err = _cli(capsys, *command, "--out", path)
    assert code == 2
    assert message in _one_error(err, command[0]), err
    assert out == ""  # refused before anything ran


def test_bad_sweep_output_is_refused(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text("[base]\nduration = 0.1\n")
    path, message = _paths(tmp_path)["under a file"]
    code, _, err = _cli(capsys, "sweep", str(spec), "--out", path)
    assert code == 2 and message in _one_error(err, "sweep")


@pytest.mark.parametrize("command", ["simulate", "view"])
@pytest.mark.parametrize("html, message", [("", "--html is empty; expected a file name"),
                                           (".", "is a folder; expected a file name")])
def test_bad_html_files_are_refused(tmp_path, capsys, monkeypatch, command, html, message):
    monkeypatch.chdir(tmp_path)
    argv = [command, "--html", html] + (["--duration", "0.1", "--out", "o"] if command == "simulate" else [])
    code, out, err = _cli(capsys, *argv)
    assert code == 2 and message in _one_error(err, command), err


def test_a_full_disk_leaves_no_truncated_file_and_says_which(tmp_path, capsys, monkeypatch):
    """The disk fills up while metrics.json is written: one line naming it, exit 2; the
    trajectory written before it stays whole; no file under the final name is truncated."""
    out = tmp_path / "o"
    real = atomic.os.fsync

    def full(fd):
        if os.readlink(f"/proc/self/fd/{fd}").endswith(".metrics.json." + str(os.getpid()) + ".tmp"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd)

    monkeypatch.setattr(atomic.os, "fsync", full)
    code, _, err = _cli(capsys, "simulate", "--duration", "0.5", *QUIET, "--out", str(out))
    assert code == 2
    assert _one_error(err) == f"armlaws simulate: error: cannot write {out / 'metrics.json'}: No space left on device"
    assert not (out / "metrics.json").exists()
    assert sorted(p.name for p in out.iterdir()) == ["trajectory.csv"]  # whole, and no temporary left
    assert len((out / "trajectory.csv").read_text().splitlines()) == 102


def test_atomic_writes_keep_the_previous_file_on_failure(tmp_path, monkeypatch):
    path = tmp_path / "f.txt"
    atomic.write_text(path, "old")
    monkeypatch.setattr(atomic.os, "replace", lambda a, b: (_ for _ in ()).throw(OSError(errno.EROFS, "Read-only")))
    with pytest.raises(OutputError, match="cannot write .*f.txt: Read-only"):
        atomic.write_text(path, "new")
    assert path.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["f.txt"]


# -- numbers in outputs -------------------------------------------------------------------


def test_a_run_diverging_to_infinity_writes_strict_json(tmp_path, capsys):
    out = tmp_path / "inf"
    # a gain so large that the first torques overflow to inf (json.dumps would write Infinity)
    code, _, err = _cli(capsys, "simulate", "--kp", "1.7e308", "--duration", "1", *QUIET, "--out", str(out))
    assert code == 2 and "simulation diverged at t=" in _one_error(err)
    m = strict_json.loads((out / "metrics.json").read_text())
    assert m["diverged"].startswith("simulation diverged")
    assert m["non_finite"], "an infinite torque became null and is listed"
    for path in m["non_finite"]:
        node = m
        for part in path.split("."):
            node = node[part]
        assert node is None


def test_strict_json_refuses_infinity():
    assert strict_json.loads(strict_json.dumps({"a": math.inf, "b": [1.0, math.nan]})) == {
        "a": None, "b": [1.0, None], "non_finite": ["a", "b[1]"]}
    with pytest.raises(ValueError, match="Infinity is not JSON"):
        strict_json.loads('{"a": Infinity}')


def test_strict_json_writes_a_path_as_its_text_and_refuses_any_other_object():
    from pathlib import PurePosixPath

    assert strict_json.loads(strict_json.dumps({"out": PurePosixPath("/tmp/run")})) == {"out": "/tmp/run"}

    class Result:
        pass

    with pytest.raises(TypeError, match=r"^runs\[1\]\.result: a Result is not JSON \(numbers, text, lists, dicts and "
                                        r"paths are; never an object's repr\)$"):
        strict_json.dumps({"runs": [{}, {"result": Result()}]})  # not its repr in a file


def test_a_diverging_run_with_html_ends_in_the_promised_line(tmp_path, capsys):
    out, html = tmp_path / "div", tmp_path / "div.html"
    code, stdout, err = _cli(capsys, "simulate", "--kp", "4e5", "--kd", "0", "--duration", "1", *QUIET,
                             "--out", str(out), "--html", str(html))
    assert code == 2
    assert "simulation diverged at t=" in _one_error(err)
    assert html.is_file()  # the replay of what was logged
    assert (out / "metrics.json").is_file()


# -- fuzz: experiment-file values -----------------------------------------------------------

KEYS = [("", "law"), ("", "reference"), ("", "amplitude"), ("", "slope"), ("", "frequency"), ("", "duration"),
        ("", "robot"), ("", "locked"), ("", "effort_scale"), ("", "feedforward"), ("", "preview"), ("", "q0"),
        ("", "armature_in_controller"), ("law_params", "kp"), ("law_params", "kd"), ("loop", "control_period"),
        ("loop", "physics_dt"), ("loop", "linearize_at"), ("loop", "integrator"), ("loop", "max_speed"),
        ("plant", "seed"), ("plant", "saturation"), ("plant", "viscous"), ("plant", "payload"),
        ("plant", "link_mass_scale"), ("plant", "q_noise"), ("plant", "joint_limits"), ("plant", "collisions"),
        ("plant", "table_height"), ("plant", "restitution")]

scalars = st.one_of(st.booleans(), st.integers(-10**6, 10**6),
                    st.floats(allow_nan=True, allow_infinity=True, width=64),
                    st.sampled_from(["", "no", "yes", "pd", "mpc", "step", "rk4", "enforce", "base", "x" * 50]),
                    st.text(max_size=8))
values = st.one_of(scalars, st.lists(scalars, max_size=6), st.dictionaries(st.sampled_from(["a", "b"]), scalars,
                                                                           max_size=2))


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return strict_json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return "{ " + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + " }"


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(entries=st.lists(st.tuples(st.sampled_from(KEYS), values), min_size=1, max_size=3))
def test_fuzz_experiment_files_fail_in_one_line_or_run(tmp_path, capsys, entries):
    tables = {"": {"duration": 0.05}}
    for (table, key), value in entries:
        tables.setdefault(table, {})[key] = value
    if tables[""].get("duration", 0) is not None and isinstance(tables[""].get("duration"), (int, float)) \
            and not isinstance(tables[""].get("duration"), bool) and tables[""]["duration"] > 0.2:
        tables[""]["duration"] = 0.05  # keep each example short; sizes have their own tests
    text = "".join(f"{k} = {_toml(v)}\n" for k, v in tables.pop("").items())
    for table, items in tables.items():
        text += f"[{table}]\n" + "".join(f"{k} = {_toml(v)}\n" for k, v in items.items())
    exp = tmp_path / "fuzz.toml"
    exp.write_text(text)
    code, _, err = _cli(capsys, "simulate", "--config", str(exp), "--out", str(tmp_path / "o"))
    assert "Traceback" not in err, (text, err)
    assert code in (0, 2, 3), (text, err)
    lines = err.strip().splitlines()
    assert all(line.startswith("armlaws") for line in lines), (text, err)
    if code == 2:
        assert sum("error:" in line for line in lines) == 1, (text, err)


def test_armlaws_errors_are_value_or_runtime_errors():
    """Callers may catch the builtin an error refines (the exception tree's promise)."""
    for cls in (ConfigError, OutputError):
        assert issubclass(cls, ArmlawsError)
    assert issubclass(OutputError, OSError) and issubclass(ConfigError, ValueError)
