"""Table III of the paper against our nonlinear ED7220C, and the paper's qualitative claims.

Definitions (README, lab/studies/paper.py): rise 0-100 %, settling +-5 % of the desired angle,
overshoot in % of the step.
"""

from __future__ import annotations

import pytest

from armlaws.core.io import strict_json
from armlaws.lab.experiment import Experiment, run
from armlaws.lab.studies.paper import DEFINITIONS, TABLE3
from armlaws.sim.perturbations import PlantSettings


@pytest.fixture(scope="module")
def steps():
    """Table III's step on the paper's idealized plant (joints pass their limits, no contacts)."""
    paper = PlantSettings.idealized()
    return {
        "hinf": run(Experiment(law="hinf", reference="step", duration=15.0, plant=paper)),
        "mpc": run(Experiment(law="mpc", reference="step", duration=8.0, plant=paper)),
    }


@pytest.mark.parametrize("joint", ["waist", "shoulder", "elbow", "wrist_pitch"])
def test_hinf_row_of_table3(steps, joint):
    """Paper, Table III, H-infinity: t_r 4.305 s, t_p 5.06 s, t_s 3.68 s, 1.9 % OS."""
    ours = steps["hinf"].metrics["joints"][joint]
    for key, paper in TABLE3["hinf"].items():
        value = ours[DEFINITIONS[key]]
        if key == "overshoot_pct":
            assert value == pytest.approx(paper, abs=0.5)
        else:
            assert value == pytest.approx(paper, rel=0.05)


def test_mpc_qualitative_claims(steps):
    """MPC rise and settling several times shorter than H-infinity's, overshoot higher."""
    h = steps["hinf"].metrics["joints"]["shoulder"]
    m = steps["mpc"].metrics["joints"]["shoulder"]
    assert h["rise_time_0_100_s"] / m["rise_time_0_100_s"] > 3
    assert h["settling_time_5pct_s"] / m["settling_time_5pct_s"] > 3
    assert m["overshoot_pct"] > h["overshoot_pct"]


def test_mpc_row_differences_as_reported(steps):
    """The MPC row is not reproduced (R_bar unpublished); these are the differences the README
    and summary.md state, checked so the documentation cannot drift from the code."""
    m = steps["mpc"].metrics["joints"]["shoulder"]
    assert m["rise_time_0_100_s"] == pytest.approx(0.647, abs=0.005)  # paper 0.77
    assert m["peak_time_s"] == pytest.approx(0.855, abs=0.005)  # paper 1.005
    assert m["settling_time_5pct_s"] == pytest.approx(1.049, abs=0.005)  # paper 0.68
    assert m["overshoot_pct"] == pytest.approx(7.82, abs=0.05)  # paper 4.5


def test_table3_definitions_are_self_consistent():
    """Table III's settling time precedes its rise time for both laws: only possible with
    overshoot under the 5 % band, the reading lab/studies/paper.py adopts."""
    for law in ("hinf", "mpc"):
        row = TABLE3[law]
        assert row["settling_time_s"] < row["rise_time_s"] < row["peak_time_s"]
        assert row["overshoot_pct"] < 5.0


def test_reproduce_writes_every_file(reproduced):
    import csv

    tmp_path = reproduced
    summary = strict_json.loads((tmp_path / "summary.json").read_text())
    for name in ("table3.md", "table3.csv", "table3.png", "fig2.png", "fig3.png", "fig4.png", "fig5.png", "summary.md",
                 "rw_search.csv", "horizon_np.csv", "horizon_nc.csv", "wu_study.csv", "held_torque.md",
                 "physical_arm.md", "physical_arm.csv", "physical_arm.png", "mpc_reading.md", "mpc_reading.png",
                 "mpc_readings.csv"):
        assert (tmp_path / name).stat().st_size > 0, name
    with open(tmp_path / "table3.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4 * 5  # four figures: H-infinity and four MPC readings
    hinf = {r["parameter"]: float(r["relative_pct"]) for r in rows if r["law"] == "hinf"}
    assert all(abs(v) < 5 for k, v in hinf.items() if k != "overshoot_pct")
    assert summary["hinf_within_target"] is True
    assert summary["overshoot_falls_with_np"] is True
    assert "does NOT" not in (tmp_path / "summary.md").read_text()


def test_the_papers_step_on_the_physical_arm(reproduced):
    """physical_arm.md: Table III's step with stops, collisions, torque limits and motors; the summary says whether
    the step is feasible on the ED7220C as modelled and the largest step that is."""

    summary = strict_json.loads((reproduced / "summary.json").read_text())["physical_arm"]
    first = summary["first_events"]
    assert first["mpc/paper"] is None and first["hinf/paper"] is None
    assert first["mpc/stops"]["where"] == "shoulder (upper limit)"
    assert first["mpc/collisions"]["where"] == "base_link and gripper"
    assert summary["paper_step_feasible"] == {"mpc": False, "hinf": False}
    for law in ("mpc", "hinf"):
        step = summary["largest_feasible_step_rad"][law]
        assert 0.0 < step < 1.0
        assert summary["limiting_event"][law] is not None
    text = (reproduced / "summary.md").read_text()
    assert "The paper's step is not feasible on the ED7220C as modelled" in text
    assert "joint limits off" in text
    table = (reproduced / "physical_arm.csv").read_text().splitlines()
    assert len(table) == 1 + 2 * 6 * 4  # laws x models x joints
    # the URDF effort limits alone never act on the paper's step (8.6 N m of the shoulder's 30)
    assert first["mpc/torque"] is None and first["hinf/torque"] is None
