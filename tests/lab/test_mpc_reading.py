"""Which reading of the MPC produces Table III's MPC row (issue 12): the claims, as tests.

Every r_w here comes from the documented search (armlaws.lab.studies.paper.search over
r_w_grid()); none is typed in.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from armlaws.core.errors import DesignError
from armlaws.ctrl.mpc import MPCSettings
from armlaws.lab.experiment import Experiment, run
from armlaws.lab.studies.mpc_reading import (
    READINGS,
    ROW,
    Reading,
    compare,
    control_horizon_reading,
    curve,
    overshoot_at_rise_time,
    search_reading,
    second_order_figures,
    second_order_fit,
    table3_readings,
)
from armlaws.lab.studies.paper import DEFINITIONS, TABLE3, r_w_grid
from armlaws.sim.metrics import second_order_step
from armlaws.sim.perturbations import PlantSettings

BY_KEY = {r.key: r for r in READINGS}
TIME_TOL, OS_TOL = 0.05, 0.5  # issue 12's targets: 5 % on each time, 0.5 pp on overshoot


def _meets(metrics) -> bool:
    return compare(metrics)["within_target"]


def test_the_row_is_one_second_order_step():
    """Table III's MPC row: zeta about 0.70, omega_n about 4.3 rad/s; one second-order step
    fits its four figures within 2 % (peak/rise 1.305 vs 1.337, settle/rise 0.883 vs 0.881)."""
    fit = second_order_fit(TABLE3["mpc"])
    assert fit["zeta"] == pytest.approx(0.70, abs=0.01)
    assert fit["omega_n_rad_s"] == pytest.approx(4.3, abs=0.05)
    assert fit["worst_pct"] < 2.0
    assert abs(fit["overshoot_pp"]) < 0.05
    assert fit["row_ratios"]["peak_over_rise"] == pytest.approx(1.305, abs=1e-3)
    assert fit["fit_ratios"]["settle_over_rise"] == pytest.approx(0.881, abs=2e-3)
    # the H-infinity row is further from second order (its peak comes early for its overshoot)
    assert second_order_fit(TABLE3["hinf"])["worst_pct"] > 3 * fit["worst_pct"]


def test_second_order_figures_against_the_closed_forms():
    fig = second_order_figures(0.7, 4.3)
    exact = second_order_step(0.7, 4.3)
    for key in ("rise_time_s", "peak_time_s", "overshoot_pct"):
        assert fig[key] == pytest.approx(exact[DEFINITIONS[key]], rel=1e-9)
    # settling (+-5 %, overshoot under 5 %): the first time y reaches 0.95
    t = np.linspace(0, 2, 200001)
    y = 1 - np.exp(-0.7 * 4.3 * t) * (np.cos(4.3 * np.sqrt(0.51) * t)
                                     + 0.7 / np.sqrt(0.51) * np.sin(4.3 * np.sqrt(0.51) * t))
    assert fig["settling_time_s"] == pytest.approx(t[np.argmax(y >= 0.95)], abs=1e-4)


def test_incremental_lq_limit_overshoots_more_than_8_pct_at_every_r_w_of_the_search():
    """The paper's equations with an infinite horizon: for every r_w of the search the step
    overshoots by more than 8 %, and the rise times cover the row's 0.77 s, so at the row's rise
    time the overshoot is above 8 % (the row: 4.5 %)."""
    result = search_reading(BY_KEY["incremental-lq"])
    assert len(result.candidates) == len(r_w_grid())
    assert all(c.metrics is not None for c in result.candidates)  # every r_w has its limit
    overshoot = [c.metrics["overshoot_pct"] for c in result.candidates]
    assert min(overshoot) > 8.0, min(overshoot)
    tr, _, _ = curve(result)
    assert tr.min() < ROW["rise_time_s"] < tr.max()
    at_row = overshoot_at_rise_time(result)
    assert at_row and min(at_row) > 8.0


@pytest.mark.parametrize("n", [100, 200, 400])
def test_full_control_horizon_overshoots_more_than_8_pct_at_the_rows_rise_time(n):
    """Np = Nc = N (the horizons the LQ limit is the limit of): every r_w of the search whose rise
    time is within 5 % of the row's overshoots by more than 8 % (N = 100 never gets that slow)."""
    result = search_reading(Reading(f"np=nc={n}", "test", f"Np = Nc = {n}", MPCSettings(n_p=n, n_c=n)))
    for c in result.candidates:
        if c.metrics is None or c.metrics["rise_time_0_100_s"] is None:
            continue
        if abs(c.metrics["rise_time_0_100_s"] / ROW["rise_time_s"] - 1.0) <= TIME_TOL:
            assert c.metrics["overshoot_pct"] > 8.0, (c.r_w, c.metrics["overshoot_pct"])


def test_published_settings_give_no_r_w_with_the_rows_rise_time_and_overshoot():
    """At Np = 100, Nc = 20 no r_w of the search has both the row's rise time (5 %) and its
    overshoot (0.5 pp): the rise times within 5 % of 0.77 s belong to r_w at the edge of
    stability whose step barely overshoots; everywhere else the step is more than 5 % fast."""
    result = search_reading(BY_KEY["paper"])
    near = []
    for c in result.candidates:
        if c.metrics is None or c.metrics["rise_time_0_100_s"] is None:
            continue
        rise_ok = abs(c.metrics["rise_time_0_100_s"] / ROW["rise_time_s"] - 1.0) <= TIME_TOL
        assert not (rise_ok and abs(c.metrics["overshoot_pct"] - ROW["overshoot_pct"]) <= OS_TOL)
        if rise_ok:
            near.append(c.metrics["overshoot_pct"])
    assert near and max(near) < 0.1
    assert not _meets(result.best.metrics)


def test_a_short_control_horizon_lets_the_papers_equations_reproduce_the_row():
    """Not in issue 12's list of readings: the incremental form at the published Np = 100 with
    Nc <= 8 reproduces all four figures within 5 % / 0.5 pp on the linear loop; Nc >= 9 does not."""
    for n_c in range(1, 21):
        best = search_reading(control_horizon_reading(n_c)).best
        assert _meets(best.metrics) == (n_c <= 8), (n_c, compare(best.metrics))
        assert best.steady_state_gain == pytest.approx(1.0, abs=1e-9)  # integral action: no offset


def test_reading_3_reproduces_the_row_on_the_nonlinear_arm():
    """The positional form, Np = Nc = 400, with the r_w its search finds, on the nonlinear
    ED7220C: each time within 5 %, overshoot within 0.5 pp of Table III's MPC row."""
    reading = BY_KEY["positional-long"]
    best = search_reading(reading).best
    assert 1e-3 < best.r_w < 1e-2  # "a few times 1e-3"
    # Table III's step on the paper's idealized plant (its shoulder passes the +35 deg stop)
    result = run(Experiment(law="mpc", reference="step", duration=8.0, law_params=reading.law_params(best.r_w),
                            plant=PlantSettings.idealized()))
    m = result.metrics["joints"]["shoulder"]
    for key, paper in ROW.items():
        value = m[DEFINITIONS[key]]
        if key == "overshoot_pct":
            assert value == pytest.approx(paper, abs=OS_TOL)
        else:
            assert value == pytest.approx(paper, rel=TIME_TOL)
    # the price of a u-penalty: a steady-state offset, as the linear loop predicts
    assert m["steady_state_error_rad"] == pytest.approx(1.0 - best.steady_state_gain, abs=2e-4)
    assert m["steady_state_error_rad"] > 1e-3


def test_readings_that_are_not_law_settings_are_not_run_on_the_arm():
    with pytest.raises(DesignError, match="reading 'delay' is not a setting of law 'mpc'"):
        BY_KEY["delay"].law_params(0.5)
    with pytest.raises(DesignError, match="reading 'T=10ms' is not a setting"):
        BY_KEY["T=10ms"].law_params(0.5)


def test_the_readings_cover_issue_12s_list():
    groups = {r.group for r in READINGS}
    for group in ("sampling time", "horizon units", "swapped horizons", "MATLAB MPC Toolbox",
                  "controller model", "computation delay", "terminal weight", "positional form", "LQ limit"):
        assert group in groups
    periods = {r.settings.control_period for r in READINGS if r.group == "sampling time"}
    assert min(periods) == 0.001 and max(periods) == 0.1


def test_reproduce_reports_the_readings(reproduced):
    """table3.md/csv and mpc_reading.md carry the four readings with the arm's figures;
    only (3) and (4) meet the target, and the summary says so."""
    import csv

    summary = json.loads((reproduced / "summary.json").read_text())
    readings = summary["mpc_readings"]
    assert [readings[k]["arm"]["within_target"] for k in ("paper", "positional", "positional_long",
                                                           "control_horizon")] == [False, False, True, True]
    assert readings["positional_long"]["law_params"]["form"] == "positional"
    assert readings["control_horizon"]["law_params"]["n_c"] == 5
    with open(reproduced / "table3.csv") as f:
        rows = list(csv.DictReader(f))
    assert {r["reading"] for r in rows} == {"hinf", "mpc", "mpc_positional", "mpc_positional_long",
                                            "mpc_control_horizon"}
    text = (reproduced / "mpc_reading.md").read_text()
    assert "## Conclusion" in text and "mpc_reading.png" in text
    assert (reproduced / "mpc_reading.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    study = summary["mpc_reading"]
    assert min(study["incremental_lq_overshoot_at_row_rise_pct"]) > 8.0
    assert study["control_horizons_within_target"] == list(range(1, 9))
    assert set(study["readings_within_target"]) == {"positional-long", "positional-lq"}


def test_table3_readings_pick_the_better_positional_tail():
    hold, zero = search_reading(BY_KEY["positional-hold"]), search_reading(BY_KEY["positional-zero"])
    picked = table3_readings({"paper": None, "positional-hold": hold, "positional-zero": zero,
                              "positional-long": None}, [hold])["positional"]
    assert picked is (zero if zero.best.error < hold.best.error else hold)


def test_readme_figures_of_the_readings(reproduced):
    """The README quotes these (Reproducing the paper): checked so it cannot drift from the code."""
    summary = json.loads((reproduced / "summary.json").read_text())
    quoted = {  # reading: (r_w, rise, peak, settling, overshoot, steady-state error) on the arm
        "positional": (0.00292864, 0.7141, 0.96, 0.6293, 4.588, 0.0036),
        "positional_long": (0.00292864, 0.7689, 1.02, 0.6768, 4.301, 0.0033),
        "control_horizon": (0.112202, 0.7743, 1.03, 0.6859, 4.581, 0.0),
    }
    for key, (r_w, *figures, e_ss) in quoted.items():
        r = summary["mpc_readings"][key]
        assert r["law_params"]["r_w"] == r_w
        arm = r["arm"]
        for name, value in zip(("rise_time_s", "peak_time_s", "settling_time_s", "overshoot_pct"), figures,
                               strict=True):
            assert arm[name] == pytest.approx(value, abs=0.005 if name != "overshoot_pct" else 0.05), (key, name)
        assert r["arm_steady_state_error_rad"] == pytest.approx(e_ss, abs=1e-4)
    assert summary["mpc_readings"]["control_horizon"]["law_params"]["n_c"] == 5
    study = summary["mpc_reading"]
    assert study["incremental_lq_overshoot_at_row_rise_pct"] == [pytest.approx(8.26, abs=0.01)]
    fit = study["second_order_fit"]["mpc"]
    assert (fit["zeta"], fit["omega_n_rad_s"], fit["worst_pct"]) == (
        pytest.approx(0.703, abs=5e-4), pytest.approx(4.32, abs=5e-3), pytest.approx(1.7, abs=0.05))
