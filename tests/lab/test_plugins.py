"""Plug-in laws through the CLI, installed as another package would be (an entry point on
PYTHONPATH): imported only when named, a clashing flag refused naming both, errors naming the
flag typed."""

from __future__ import annotations

from helpers import DEMO_LAW, armlaws_with, fake_distribution

from armlaws.core.io import strict_json


def _install(site, name: str, flag: str) -> None:
    module = f"{name.replace('-', '_')}_demo"
    fake_distribution(site, module, DEMO_LAW.format(name=name, flag=flag), "armlaws.laws", f"{name} = {module}:Demo")


RUN = ["--duration", "0.05", "--joint-limits", "off", "--collisions", "off"]


def test_a_plugin_is_imported_only_when_named(forked, tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    _install(site, "lqr", "--lqr-q")
    plain = armlaws_with(forked, ["simulate", "--law", "pd", *RUN, "--out", "a"], site, tmp_path)
    assert plain.returncode == 0, plain.stderr
    assert not (tmp_path / "imported-lqr").exists()  # --law pd never imported it
    listed = armlaws_with(forked, ["simulate", "--help"], site, tmp_path)  # --help lists its flag (and imports it)
    assert listed.returncode == 0 and "--lqr-q" in listed.stdout
    (tmp_path / "imported-lqr").unlink()
    used = armlaws_with(forked, ["simulate", "--law", "lqr", "--lqr-q", "8", *RUN, "--out", "b"], site, tmp_path)
    assert used.returncode == 0, used.stderr
    assert (tmp_path / "imported-lqr").exists()
    metrics = strict_json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert metrics["law"] == "lqr" and metrics["experiment"]["law_params"] == {"q_pos": 8.0}
    assert metrics["law_design"] == {"q_pos": 8.0}


def test_an_error_names_the_plugins_flag_as_typed(forked, tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    _install(site, "lqr", "--lqr-q")
    bad = armlaws_with(forked, ["simulate", "--law", "lqr", "--lqr-q", "-5", *RUN, "--out", "o"], site, tmp_path)
    assert bad.returncode == 2
    assert bad.stderr.strip().splitlines() == [
        "armlaws simulate: error: --lqr-q -5: q_pos=-5.0 must be finite and >= 0 [1/s^2]"]


def test_a_plugin_flag_clashing_with_a_builtin_is_refused_and_the_builtin_works(forked, tmp_path):
    """The issue's case: a plug-in's --kp used to be accepted and broke pd's --kp."""
    site = tmp_path / "site"
    site.mkdir()
    _install(site, "clash", "--kp")
    named = armlaws_with(forked, ["simulate", "--law", "clash", "--kp", "3", *RUN, "--out", "o"], site, tmp_path)
    assert named.returncode == 2
    line, = named.stderr.strip().splitlines()
    assert line.startswith("armlaws simulate: error: plug-in law 'clash' from clash_demo is refused: its flag --kp "
                           "is already the built-in option --kp (pd: proportional gain")
    assert line.endswith("; rename it in its settings class")
    builtin = armlaws_with(forked, ["simulate", "--law", "pd", "--kp", "30", *RUN, "--out", "p"], site, tmp_path)
    assert builtin.returncode == 0, builtin.stderr
    assert strict_json.loads((tmp_path / "p" / "metrics.json").read_text())["law_design"]["kp"] == 30.0


def test_two_plugins_with_one_flag_the_second_is_refused_naming_the_first(forked, tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    _install(site, "first", "--weight")
    _install(site, "second", "--weight")
    listed = armlaws_with(forked, ["simulate", "--help"], site, tmp_path)
    assert listed.returncode == 0
    assert listed.stderr.strip().splitlines() == [
        "armlaws: warning: plug-in law 'second' from second_demo is refused: its flag --weight is already plug-in "
        "law 'first''s (from first_demo); rename it in its settings class"]
    alone = armlaws_with(forked, ["simulate", "--law", "second", "--weight", "2", *RUN, "--out", "o"], site, tmp_path)
    assert alone.returncode == 0, alone.stderr  # named alone, nothing clashes


def test_did_you_mean_for_a_law_a_reference_a_robot_and_an_option(forked, tmp_path):
    cases = {("--law", "mcp"): "(did you mean 'mpc'?)", ("--reference", "stpe"): "(did you mean 'step'?)",
             ("--robot", "ur55"): "(did you mean 'ur5'?)", ("--kpp", "3"): "(did you mean '--kp'?)"}
    for argv, hint in cases.items():
        run = armlaws_with(forked, ["simulate", *argv, "--out", "o"], tmp_path, tmp_path)
        assert run.returncode == 2
        line, = run.stderr.strip().splitlines()
        assert hint in line, line
