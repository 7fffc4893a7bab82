"""The robustness study: every case tracks, is offset, or is reported failed; never a silent NaN."""

from __future__ import annotations

import csv
import math

import pytest

from armlaws.lab.cli import main
from armlaws.lab.studies.robustness import SCENARIOS, Scenario, run_case, scenario, study
from armlaws.sim.actuators.registry import ACTUATORS
from armlaws.sim.perturbations import PlantSettings, TorqueDisturbance
from armlaws.sim.perturbations.registry import effects as registered_effects

STATUSES = ("tracks", "offset", "failed")
NUMBERS = ("rms_error_rad", "max_error_rad", "final_error_rad", "max_abs_torque_Nm",
           "max_torque_ratio")


def _check_reported(row):
    assert row["status"].split(" ")[0].rstrip(":") in STATUSES
    for key in NUMBERS:
        value = row[key]
        assert value is None or math.isfinite(value), (key, value)


@pytest.fixture(scope="module")
def tight_rows():
    rows, _ = study(("mpc", "mpc-qp"), (scenario("nominal"), scenario("tight")), duration=2.0)
    return {(r["scenario"], r["law"]): r for r in rows}


def test_constrained_mpc_keeps_the_tight_limits_the_paper_mpc_breaks(tight_rows):
    for row in tight_rows.values():
        _check_reported(row)
    qp, mpc = tight_rows[("tight", "mpc-qp")], tight_rows[("tight", "mpc")]
    assert qp["status"] == "tracks" and qp["qp_failures"] == 0
    # the QP bounds the torque at its samples: none reaches the limit there; the ratio is of the
    # largest torque commanded at any physics step (the saturation's record), where eq. (10),
    # recomputed between samples, passes the limit by 0.02 % (within 0.1 %)
    assert qp["torque_violations"] == 0 and qp["max_torque_ratio"] <= 1.001
    assert mpc["torque_violations"] > 0 and mpc["max_torque_ratio"] > 1.2
    assert qp["rms_error_rad"] < 0.8 * mpc["rms_error_rad"]
    # nominal: both track, no limit touched
    for law in ("mpc", "mpc-qp"):
        assert tight_rows[("nominal", law)]["status"] == "tracks"
        assert tight_rows[("nominal", law)]["torque_violations"] == 0


def test_a_diverging_run_is_reported_failed_with_finite_figures():
    # on the idealized plant: the wrist's stop would otherwise catch the kick
    kick = Scenario("kick", "1e4 N m on the wrist", plant=PlantSettings.idealized(disturbances=(
        TorqueDisturbance("pulse", ("wrist_pitch",), start=0.1, duration=0.2, magnitude=1e4),)))
    row, result = run_case("pd", kick, duration=1.0)
    assert row["status"].startswith("failed: simulation diverged at t=")
    assert result.error is not None
    _check_reported(row)


def test_every_scenario_is_named_distinct_and_perturbs_something():
    """The nominal plant, then each registered perturbation's scenarios, then the actuator models',
    in registry order (a new perturbation joins the study by itself: tests/contracts/test_extending.py
    adds one); every scenario but the nominal one changes the plant, the effort limits or the arm."""
    effects = [c.name for e in registered_effects() for c in e.scenarios]
    actuators = [c.name for e in ACTUATORS.entries() for c in e.data.get("scenarios", ())]
    names = [s.name for s in SCENARIOS]
    assert names == ["nominal", *effects, *actuators] and len(set(names)) == len(names)
    assert effects and actuators  # both registries contribute (today: saturation ... encoder; the DC motors)
    nominal = SCENARIOS[0]
    assert nominal.plant == () and nominal.effort_scale == 1.0 and nominal.experiment == ()
    for s in SCENARIOS[1:]:
        assert s.description and (s.plant != () or s.effort_scale != 1.0 or s.experiment != ()), s.name
    assert len({(s.plant, s.effort_scale, s.experiment) for s in SCENARIOS}) == len(SCENARIOS)


def test_cli_writes_table_and_plots(tmp_path, capsys):
    out = tmp_path / "rob"
    argv = ["robustness", "--out", str(out), "--laws", "pd,mpc-qp", "--scenarios",
            "nominal,encoder", "--duration", "1.0"]
    assert main(argv) == 0
    for name in ("robustness.md", "robustness.csv", "summary.png", "nominal.png", "encoder.png"):
        assert (out / name).stat().st_size > 0
    with open(out / "robustness.csv") as f:
        rows = list(csv.DictReader(f))
    assert [(r["scenario"], r["law"]) for r in rows] == [
        ("nominal", "pd"), ("nominal", "mpc-qp"), ("encoder", "pd"), ("encoder", "mpc-qp")]
    assert "cases track" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["--laws", "pd,lqr"], "--laws names 'lqr'"),
    (["--scenarios", "earthquake"], "scenario='earthquake'"),
])
def test_cli_bad_input_exits_2(tmp_path, capsys, argv, message):
    assert main(["robustness", "--out", str(tmp_path / "o"), *argv]) == 2
    assert message in capsys.readouterr().err


def test_the_batched_study_gives_the_same_table():
    """Cases sharing a plant model in batches (mpc-qp on the single loop): the same rows, every
    figure equal, as the study run case by case."""
    from armlaws.lab.studies.robustness import batched_study

    laws = ("pd", "mpc", "mpc-qp")
    cases = (scenario("nominal"), scenario("payload"), scenario("encoder"), scenario("tight"))
    rows, _ = study(laws, cases, duration=1.0)
    batched, _, plan = batched_study(laws, cases, duration=1.0, batch=8, threads=1)
    for a, b in zip(batched, rows, strict=True):
        if a["law"] == "mpc-qp":  # the single loop in both; its QP solves differ at round-off between runs
            assert a["status"].split()[0] == b["status"].split()[0]
            assert a["rms_error_rad"] == pytest.approx(b["rms_error_rad"], rel=1e-6)
        else:
            assert a == b
    assert "on the single loop" in plan and "mpc-qp" in plan
