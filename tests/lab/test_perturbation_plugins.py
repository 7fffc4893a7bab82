"""Plug-in perturbations installed as another package would be (an entry point on PYTHONPATH):
imported only when named (one of its flags, its ``[plant]`` keys, its name in the API, a
scenario of its own, ``--help``), acting when named, a clashing flag or key refused naming both,
errors naming the flag typed. The plug-in's module writes ``imported-NAME`` into the command's
folder when it is imported: the proof of the import."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest
from helpers import DEMO_LAW, armlaws_with, fake_distribution, site_env

from armlaws.core.io import strict_json

EFFECT = '''
"""A demo perturbation: a constant torque on every joint, growing at a rate."""
import pathlib
pathlib.Path("imported-{name}").write_text("imported")  # in the command's folder: proof of the import
from dataclasses import dataclass
import numpy as np
from armlaws.core.fields import Number, PerJoint, Settings, setting
from armlaws.sim.plant_effect import Perturbation, PlantEffect, Scenario


class Bias(Perturbation):
    name = "{name}"

    def __init__(self, bias):
        self.bias = bias

    def torque(self, t, q, v, tau):
        return tau + self.bias


@dataclass(frozen=True)
class BiasSettings(Settings):
    {key}: object = setting(0.0, unit="N m", check=PerJoint(Number()), flag="{flag}", help="plant: a constant torque")
    {key}_ramp: float = setting(0.0, unit="N m/s", check=Number(lo=0.0), flag="{flag}-ramp",
                                help="plant: its growth (unused by the demo)")


class BiasEffect(PlantEffect):
    name = "{name}"
    settings_class = BiasSettings
    stage = "joint"
    scenarios = (Scenario("{name}", "a constant 0.5 N m on every joint", {{"{key}": 0.5}}),)

    def active(self, s):
        return bool(np.any(np.asarray(s.{key}, float) != 0))

    def hooks(self, robot, s):
        return [Bias(np.broadcast_to(np.asarray(s.{key}, float), (robot.nv,)).copy())]


EFFECT = BiasEffect()
'''



def _distribution(site, module: str, source: str, group: str, entry: str) -> None:
    fake_distribution(site, module, source, group, f"{entry} = {module}:{'EFFECT' if 'pert' in group else 'Demo'}")


def _install(site, name: str = "bias", key: str | None = None, flag: str | None = None) -> None:
    key = name if key is None else key
    flag = "--" + key.replace("_", "-") if flag is None else flag
    _distribution(site, f"{name}_effect", EFFECT.format(name=name, key=key, flag=flag), "armlaws.perturbations", name)


def _python(forked, code, site, cwd):
    return forked.run(textwrap.dedent(code), cwd, timeout=300, env=site_env(site))


PAPER = ["--plant", "paper", "--duration", "0.3"]


def _metrics(folder):
    return strict_json.loads((folder / "metrics.json").read_text())


def _trajectory(folder):
    return np.loadtxt(folder / "trajectory.csv", delimiter=",", skiprows=1)


@pytest.fixture
def site(tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    _install(site)
    return site


def test_not_imported_unless_named_and_acting_when_its_flag_is_given(forked, site, tmp_path):
    marker = tmp_path / "imported-bias"
    plain = armlaws_with(forked, ["simulate", "--law", "pd", *PAPER, "--out", "plain"], site, tmp_path)
    assert plain.returncode == 0, plain.stderr
    assert not marker.exists()  # --law pd with no plug-in option never imported it
    assert _metrics(tmp_path / "plain")["perturbations"]["active"] == []

    biased = armlaws_with(forked, ["simulate", "--law", "pd", *PAPER, "--bias", "0.5", "--out", "biased"],
                          site, tmp_path)
    assert biased.returncode == 0, biased.stderr
    assert marker.exists()
    metrics = _metrics(tmp_path / "biased")
    assert metrics["perturbations"]["active"] == ["bias"] and metrics["perturbations"]["bias"] == 0.5
    assert metrics["experiment"]["plant"]["bias"] == 0.5  # recorded with the plant's settings

    # acting: 0.5 N m on every joint from t = 0 is the built-in step disturbance of 0.5 N m from t = 0,
    # the same addition tau + 0.5 on the same joints: the same trajectory, bit for bit
    step = armlaws_with(forked, ["simulate", "--law", "pd", *PAPER, "--disturbance", "step::0:1:0.5", "--out", "step"],
                    site, tmp_path)
    assert step.returncode == 0, step.stderr
    t_plain, t_biased, t_step = (_trajectory(tmp_path / n) for n in ("plain", "biased", "step"))
    assert np.array_equal(t_biased, t_step)
    assert not np.array_equal(t_biased, t_plain)


def test_its_second_flag_and_its_experiment_file_key_name_it(forked, site, tmp_path):
    marker = tmp_path / "imported-bias"
    ramp = armlaws_with(forked, ["simulate", "--law", "pd", *PAPER, "--bias-ramp", "1", "--out", "ramp"],
                        site, tmp_path)
    assert ramp.returncode == 0, ramp.stderr
    assert marker.exists() and _metrics(tmp_path / "ramp")["experiment"]["plant"]["bias_ramp"] == 1.0
    marker.unlink()

    (tmp_path / "exp.toml").write_text('law = "pd"\nduration = 0.3\n[plant]\npreset = "paper"\nbias = 0.5\n')
    filed = armlaws_with(forked, ["simulate", "--config", "exp.toml", "--out", "filed"], site, tmp_path)
    assert filed.returncode == 0, filed.stderr
    assert marker.exists()
    assert _metrics(tmp_path / "filed")["perturbations"]["active"] == ["bias"]
    marker.unlink()

    (tmp_path / "other.toml").write_text('law = "pd"\nduration = 0.3\n[plant]\npreset = "paper"\nviscous = 0.05\n')
    other = armlaws_with(forked, ["simulate", "--config", "other.toml", "--out", "other"], site, tmp_path)
    assert other.returncode == 0, other.stderr
    assert not marker.exists()  # a file that does not name it does not import it


def test_help_lists_its_flags_and_imports_it(forked, site, tmp_path):
    listed = armlaws_with(forked, ["simulate", "--help"], site, tmp_path)
    assert listed.returncode == 0, listed.stderr
    assert "--bias BIAS" in listed.stdout and "plant: a constant torque [N m]" in listed.stdout
    assert "--bias-ramp" in listed.stdout
    assert (tmp_path / "imported-bias").exists()


def test_an_error_names_its_flag_as_typed(forked, site, tmp_path):
    bad = armlaws_with(forked, ["simulate", "--law", "pd", *PAPER, "--bias-ramp", "-5", "--out", "o"], site, tmp_path)
    assert bad.returncode == 2
    assert bad.stderr.strip().splitlines() == [
        "armlaws simulate: error: --bias-ramp -5: bias_ramp=-5.0 must be finite and >= 0 [N m/s]"]


def test_the_api_imports_it_only_when_named(forked, site, tmp_path):
    proc = _python(forked, '''
        import pathlib
        import armlaws
        from armlaws.sim.perturbations import PlantSettings
        r = armlaws.run(armlaws.Experiment(law="pd", plant="paper", duration=0.2))
        print("before", pathlib.Path("imported-bias").exists(), r.metrics["perturbations"]["active"])
        s = PlantSettings(bias=0.5)
        print("named", pathlib.Path("imported-bias").exists(), s.active(), type(s).plugins,
              isinstance(s, PlantSettings))
        r = armlaws.run(armlaws.Experiment(law="pd", plant={"preset": "paper", "bias": 0.5}, duration=0.2))
        print("run", r.metrics["perturbations"]["active"])
    ''', site, tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines() == ["before False []", "named True ['saturation', 'bias'] ('bias',) True",
                                        "run ['bias']"]


def test_settings_with_its_fields_pickle_replace_and_compare(forked, site, tmp_path):
    """Sweep workers receive pickled settings; dataclasses.replace (sweeps, robustness) keeps the
    plug-in's fields; settings naming one plug-in are of one class."""
    proc = _python(forked, '''
        import dataclasses, pickle
        from armlaws.sim.perturbations import PlantSettings
        s = PlantSettings(bias=0.5, viscous=0.1)
        print(pickle.loads(pickle.dumps(s)) == s, dataclasses.replace(s, seed=3).bias,
              dataclasses.replace(PlantSettings(), bias=0.25).bias, PlantSettings(bias=0.5, viscous=0.1) == s,
              type(PlantSettings(bias_ramp=1.0)) is type(s))
    ''', site, tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["True", "0.5", "0.25", "True", "True"]


def test_robustness_imports_it_when_its_scenario_is_named(forked, site, tmp_path):
    marker = tmp_path / "imported-bias"
    base = ["robustness", "--laws", "pd", "--duration", "0.2", "--no-plots"]
    plain = armlaws_with(forked, [*base, "--scenarios", "nominal", "--out", "r1"], site, tmp_path)
    assert plain.returncode == 0, plain.stderr
    assert not marker.exists()
    named = armlaws_with(forked, [*base, "--scenarios", "nominal,bias", "--out", "r2"], site, tmp_path)
    assert named.returncode == 0, named.stderr
    assert marker.exists()
    rows = (tmp_path / "r2" / "robustness.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == ["nominal", "bias"]
    listed = armlaws_with(forked, ["robustness", "--help"], site, tmp_path)
    assert "plug-in perturbations' scenarios, by name: bias" in " ".join(listed.stdout.split())


def test_a_flag_clashing_with_a_builtin_option_is_refused_naming_both(forked, tmp_path):
    """A plug-in named ``duration`` whose flag is ``--duration`` (the experiment's): listed as refused
    under --help, one line when named by its other flag; the built-in option keeps working."""
    site = tmp_path / "site"
    site.mkdir()
    _install(site, "duration")
    listed = armlaws_with(forked, ["simulate", "--help"], site, tmp_path)
    assert listed.returncode == 0
    line, = listed.stderr.strip().splitlines()
    assert line.startswith("armlaws: warning: plug-in perturbation 'duration' from duration_effect is refused: its "
                           "flag --duration is already the built-in option --duration (")
    assert line.endswith("; rename it in its settings class")
    named = armlaws_with(forked, ["simulate", *PAPER, "--duration-ramp", "1", "--out", "o"], site, tmp_path)
    assert named.returncode == 2
    assert named.stderr.strip().splitlines() == [line.replace("armlaws: warning:", "armlaws simulate: error:")]
    builtin = armlaws_with(forked, ["simulate", *PAPER, "--out", "p"], site, tmp_path)
    assert builtin.returncode == 0, builtin.stderr
    assert _metrics(tmp_path / "p")["experiment"]["duration"] == 0.3


def test_a_key_of_a_builtin_effect_is_refused_naming_both(forked, tmp_path):
    """A plug-in named ``coulomb`` whose key is ``coulomb_speed`` (friction's)."""
    site = tmp_path / "site"
    site.mkdir()
    _install(site, "coulomb", key="coulomb_speed", flag="--coulomb-x")
    named = armlaws_with(forked, ["simulate", *PAPER, "--coulomb-x", "1", "--out", "o"], site, tmp_path)
    assert named.returncode == 2
    assert named.stderr.strip().splitlines() == [
        "armlaws simulate: error: plug-in perturbation 'coulomb' from coulomb_effect is refused: its key "
        "coulomb_speed is already the built-in perturbation 'friction''s"]
    builtin = armlaws_with(forked, ["simulate", *PAPER, "--coulomb", "0.1", "--out", "p"], site, tmp_path)
    assert builtin.returncode == 0, builtin.stderr


def test_keys_outside_its_name_are_refused(forked, tmp_path):
    """A key or flag that does not start with the plug-in's name could not name it: refused."""
    site = tmp_path / "site"
    site.mkdir()
    _install(site, "bias", key="offset", flag="--bias")
    proc = armlaws_with(forked, ["simulate", *PAPER, "--bias", "1", "--out", "o"], site, tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "armlaws simulate: error: plug-in perturbation 'bias' from bias_effect is refused: its key offset is not "
        "bias or bias_* (a plug-in's keys start with its name)"]


def test_two_plugins_whose_names_overlap_one_is_refused_naming_both(forked, tmp_path):
    """Their names alone clash: every command reading the plug-ins' names says so, importing neither."""
    site = tmp_path / "site"
    site.mkdir()
    _install(site, "bias")
    _install(site, "bias_extra")
    plain = armlaws_with(forked, ["simulate", *PAPER, "--out", "o"], site, tmp_path)
    assert plain.returncode == 0, plain.stderr
    assert not list(tmp_path.glob("imported-*"))
    line = plain.stderr.strip().splitlines()[0]
    listed = armlaws_with(forked, ["simulate", "--help"], site, tmp_path)
    assert listed.returncode == 0
    assert listed.stderr.strip().splitlines() == [line]
    first, second = ("bias", "bias_extra") if "'bias_extra' from bias_extra_effect is refused" in line else \
        ("bias_extra", "bias")
    assert line == (f"armlaws: warning: plug-in perturbation {second!r} from {second}_effect is refused: its keys "
                    f"({second}, {second}_*) overlap those of plug-in perturbation {first!r} (from {first}_effect); "
                    "rename it in its entry point")


def test_a_plugin_law_flag_clashing_with_a_plugin_perturbation_flag_is_refused_naming_both(forked, site, tmp_path):
    _distribution(site, "demo_law", DEMO_LAW.format(name="demo", flag="--bias"), "armlaws.laws", "demo")
    named = armlaws_with(forked, ["simulate", "--law", "demo", "--bias", "0.5", *PAPER, "--out", "o"], site, tmp_path)
    assert named.returncode == 2
    assert named.stderr.strip().splitlines() == [
        "armlaws simulate: error: plug-in law 'demo' from demo_law is refused: its flag --bias is already plug-in "
        "perturbation 'bias''s (from bias_effect); rename it in its settings class"]


def test_run_on_a_real_arm_refuses_its_flag_as_it_refuses_a_builtin_effect(forked, site, tmp_path):
    """A plug-in effect acts on the twin's arm only: on a real device it would act on nothing."""
    for flag, value in (("--viscous", "0.1"), ("--bias", "0.5")):
        proc = armlaws_with(forked, ["run", "--device", "serial:/dev/null", flag, value, "--out", "r"], site, tmp_path)
        assert proc.returncode == 2
        assert proc.stderr.strip().splitlines() == [
            f"armlaws run: error: {flag}: describes the twin's arm (--device twin); on --device serial:/dev/null "
            "the arm is the real one (drop it)"]


def test_a_sweep_over_its_key_imports_it_in_the_workers_and_it_acts(forked, site, tmp_path):
    (tmp_path / "sweep.toml").write_text('[base]\nlaw = "pd"\nduration = 0.3\nplant = "paper"\n\n'
                                         '[grid]\n"plant.bias" = [0.0, 0.5]\n')
    proc = armlaws_with(forked, ["sweep", "sweep.toml", "--out", "s", "--workers", "2", "--batch", "off"],
                        site, tmp_path)
    assert proc.returncode == 0, proc.stderr
    rows = (tmp_path / "s" / "table.csv").read_text().splitlines()
    head = rows[0].split(",")
    status, bias, overshoot = (head.index(k) for k in ("status", "plant.bias", "joints_max.overshoot_pct"))
    cells = [r.split(",") for r in rows[1:]]
    assert [(c[status], float(c[bias])) for c in cells] == [("ok", 0.0), ("ok", 0.5)]
    assert float(cells[0][overshoot]) == 0.0 < float(cells[1][overshoot])  # the bias pushes the joints past the step
    (tmp_path / "bad.toml").write_text('[base]\nlaw = "pd"\n\n[grid]\n"plant.bais" = [0.0, 0.5]\n')
    bad = armlaws_with(forked, ["sweep", "bad.toml", "--out", "b"], site, tmp_path)
    assert bad.returncode == 2 and "PlantSettings has no field 'bais'" in bad.stderr


def test_a_misspelled_key_of_a_plugin_gets_a_did_you_mean_and_imports_nothing(forked, site, tmp_path):
    (tmp_path / "typo.toml").write_text('law = "pd"\n[plant]\nbais = 0.5\n')
    typo = armlaws_with(forked, ["simulate", "--config", "typo.toml", "--out", "o"], site, tmp_path)
    assert typo.returncode == 2
    line, = typo.stderr.strip().splitlines()
    assert line.startswith("armlaws simulate: error: typo.toml: unknown key 'plant.bais' (did you mean 'bias'?); "
                           "expected one of actuation_delay, ")
    assert line.endswith(", viscous; or a plug-in perturbation's keys (bias, bias_*)")
    assert not (tmp_path / "imported-bias").exists()


def test_a_misspelled_flag_of_a_plugin_gets_a_did_you_mean_and_imports_nothing(forked, site, tmp_path):
    typo = armlaws_with(forked, ["simulate", "--bais", "0.5", "--out", "o"], site, tmp_path)
    assert typo.returncode == 2
    assert typo.stderr.strip().splitlines() == [
        "armlaws: error: unrecognized arguments: --bais 0.5 (did you mean '--bias'?)"]
    assert not (tmp_path / "imported-bias").exists()
