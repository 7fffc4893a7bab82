"""Hostile environment variables (issue 21): every ARMLAWS_* variable checked once, when the
command line starts, in one line naming it (exit status 2), whatever the command; sizes that
would not fit in memory refused before allocating, whatever the limits are raised to.

Includes a hypothesis fuzz over variables and values (one line and exit 2, or a run; never a
traceback).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest
from helpers import cli as _cli
from helpers import one_error as _one_error
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from armlaws.core import caps as limits
from armlaws.core import environment
from armlaws.core.errors import ConfigError
from armlaws.lab.cli.app import build_parser
from armlaws.sim.loop import LoopSettings, steps_per_period

ROOT = Path(__file__).resolve().parents[2]
QUIET = ["--joint-limits", "off", "--collisions", "off"]
COUNTS = [name for name in limits.DEFAULTS]


def _commands(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text("[base]\nduration = 0.05\n")
    return {"simulate": ["simulate", "--duration", "0.05", *QUIET, "--out", str(tmp_path / "o")],
            "sweep": ["sweep", str(spec), "--out", str(tmp_path / "o")],
            "robustness": ["robustness", "--laws", "pd", "--scenarios", "nominal", "--out", str(tmp_path / "o")],
            "view": ["view", "--html", str(tmp_path / "o" / "v.html")]}


BAD_VALUES = [("abc", "must be an integer"), ("0", "must be an integer"), ("-5", "must be an integer"),
              ("1e6", "must be an integer"), ("", "must be an integer"), (str(2 ** 80), "must be an integer")]


@pytest.mark.parametrize("command", ["simulate", "sweep", "robustness", "view"])
@pytest.mark.parametrize("name", COUNTS)
def test_a_bad_limit_variable_is_one_line_before_anything_runs(tmp_path, capsys, monkeypatch, command, name):
    variable = limits.variable(name)
    argv = _commands(tmp_path)[command]
    for text, message in BAD_VALUES[:2] if command != "simulate" else BAD_VALUES:
        monkeypatch.setenv(variable, text)
        code, out, err = _cli(capsys, *argv)
        assert code == 2, err
        line = _one_error(err, command)
        assert f"{variable}={text!r} {message}" in line, line
        assert out == "" and not (tmp_path / "o").exists()  # nothing ran, nothing written


@pytest.mark.parametrize("text", ["x", "AUTO", "on", ""])
def test_a_bad_stepper_choice_is_one_line(tmp_path, capsys, monkeypatch, text):
    monkeypatch.setenv("ARMLAWS_COMPILED_STEP", text)
    for command, argv in _commands(tmp_path).items():
        code, _, err = _cli(capsys, *argv)
        assert code == 2
        assert f"ARMLAWS_COMPILED_STEP={text!r} must be one of auto, off, require" in _one_error(err, command)


def test_the_parser_and_default_settings_read_no_variable(monkeypatch):
    """A default LoopSettings() is built while the parser is (its fields' defaults): it read
    ARMLAWS_MAX_PHYSICS_STEPS there, before main's error handling, and a bad value was a traceback."""
    for name in COUNTS:
        monkeypatch.setenv(limits.variable(name), "abc")
    monkeypatch.setenv("ARMLAWS_COMPILED_STEP", "bogus")
    for command in ("simulate", "sweep", "robustness", "view", None):
        build_parser(only=command)
    assert LoopSettings().substeps == 5
    with pytest.raises(ConfigError, match="ARMLAWS_MAX_SAMPLES='abc'"):
        environment.check()


@pytest.mark.slow
def test_the_physics_step_limit_bounds_the_run_not_the_period(tmp_path, capsys, monkeypatch):
    """ARMLAWS_MAX_PHYSICS_STEPS=3 was refused as "physics_dt too small" (5 steps per period)."""
    assert steps_per_period(0.005, 0.001) == 5
    monkeypatch.setenv("ARMLAWS_MAX_PHYSICS_STEPS", "3")
    code, _, err = _cli(capsys, "simulate", "--duration", "0.05", *QUIET, "--out", str(tmp_path / "a"))
    line = _one_error(err, "simulate")
    assert code == 2 and "is 50 physics steps; the limit is 3 (ARMLAWS_MAX_PHYSICS_STEPS raises it)" in line
    assert "physics_dt=0.001 s is too small" not in line
    monkeypatch.setenv("ARMLAWS_MAX_PHYSICS_STEPS", "50")  # 0.05 s at 1 ms: exactly allowed
    code, _, err = _cli(capsys, "simulate", "--duration", "0.05", *QUIET, "--out", str(tmp_path / "b"))
    assert code == 0, err
    assert len((tmp_path / "b" / "trajectory.csv").read_text().splitlines()) == 1 + 11  # header, t = 0..0.05


@pytest.mark.parametrize("duration", ["1e9", "4e9"])
def test_raised_limits_do_not_reach_the_allocator(tmp_path, capsys, monkeypatch, duration):
    """Both limits raised to 10^12 and a long run: refused by the memory it would need (numpy's
    _ArrayMemoryError traceback before), nothing written."""
    monkeypatch.setenv("ARMLAWS_MAX_SAMPLES", str(10 ** 12))
    monkeypatch.setenv("ARMLAWS_MAX_PHYSICS_STEPS", str(10 ** 15))
    code, out, err = _cli(capsys, "simulate", "--duration", duration, *QUIET, "--out", str(tmp_path / "o"))
    assert code == 2
    line = _one_error(err, "simulate")
    assert re.search(r"samples\) needs [\d.,]+ [TG]iB of memory; [\d.,]+ [TGM]iB is available", line), line
    assert not (tmp_path / "o").exists()


def test_the_memory_check_counts_joints_and_runs(monkeypatch):
    monkeypatch.setattr(limits, "available_memory", lambda: 10 ** 6)  # 1 MB free
    # 10 s at 5 ms = 2,001 samples x (8 + 40 x 4) B = 336 kB for 4 joints: fits
    assert limits.check_samples(10.0, 0.005, nv=4) == 2001
    # the same for 7 joints and 4 runs of a batch: 2,001 x 4 x 288 B = 2.3 MB: refused
    with pytest.raises(ConfigError, match=r"\(2,001 samples of 7 joints, 4 runs\) needs 2.2 MiB of memory"):
        limits.check_samples(10.0, 0.005, nv=7, runs=4)
    monkeypatch.setattr(limits, "available_memory", lambda: None)  # unknown: not refused
    assert limits.check_samples(10.0, 0.005, nv=7, runs=4) == 2001


def test_a_sample_count_beyond_any_float_is_refused_not_overflowed():
    for duration, period in ((1e300, 1e-300), (1.0, 5e-324)):
        with pytest.raises(ConfigError, match="samples; the most any run can log is"):
            limits.samples(duration, period)


def test_every_variable_the_code_reads_is_checked_and_documented():
    """The ARMLAWS_* names in the package's code are exactly those ``environment.variables()``
    checks, and docs/limits.md lists each with its default."""
    used = set()
    for path in [p for folder in ("core", "urdf", "sim", "ctrl", "viz", "lab") for p in (ROOT / folder).rglob("*.py")]:
        used |= set(re.findall(r"ARMLAWS_[A-Z_]+[A-Z]", path.read_text()))
        assert "getenv(" not in path.read_text(), path
    known = set(environment.variables())
    used.discard("ARMLAWS_")  # the prefix, in core/caps.py
    assert used <= known, used - known
    doc = (ROOT / "docs" / "limits.md").read_text()
    for variable, (default, _) in environment.variables().items():
        row = next((ln for ln in doc.splitlines() if ln.startswith(f"| `{variable}`")), None)
        assert row is not None, variable
        shown = f"{default:,}" if isinstance(default, int) else default
        assert f"| {shown} |" in row.replace("`", ""), (variable, row)


# -- fuzz: variables and values -----------------------------------------------------------

VARIABLES = [limits.variable(n) for n in COUNTS] + ["ARMLAWS_COMPILED_STEP"]
texts = st.one_of(st.integers(-10 ** 20, 10 ** 20).map(str), st.floats(allow_nan=True).map(repr),
                  st.sampled_from(["", " ", "auto", "off", "require", "1_000", "0x10", "  7  ", "1e3", "∞"]),
                  st.text(st.characters(blacklist_categories=("Cs",)), max_size=6))


@pytest.mark.slow
@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(entries=st.lists(st.tuples(st.sampled_from(VARIABLES), texts), min_size=1, max_size=3))
def test_fuzz_environment_fails_in_one_line_or_runs(tmp_path, capsys, monkeypatch, entries):
    for variable, text in entries:
        if "\x00" in text or not text.isprintable() and text.strip():
            continue  # an environment cannot hold NUL; control characters are not what this fuzzes
        monkeypatch.setenv(variable, text)
    try:
        code, _, err = _cli(capsys, "simulate", "--duration", "0.02", *QUIET, "--out", str(tmp_path / "o"))
    finally:
        for variable, _ in entries:
            monkeypatch.delenv(variable, raising=False)
    assert "Traceback" not in err, (entries, err)
    assert code in (0, 2), (entries, err)
    lines = err.strip().splitlines()
    assert all(line.startswith("armlaws simulate") for line in lines), (entries, err)
    if code == 2:
        assert len(lines) == 1, (entries, err)
    assert os.environ.get("ARMLAWS_MAX_SAMPLES") is None
