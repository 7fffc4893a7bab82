"""Results as tables and plots: Result.to_frame(), armlaws.metrics_table(), Result.plot(), and
``armlaws compare``."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import armlaws
from armlaws.core.io import strict_json
from armlaws.lab.cli import main
from armlaws.lab.result_tables import metrics_rows, reasons

pd = pytest.importorskip("pandas")


@pytest.fixture(scope="module")
def paper_mpc():
    return armlaws.run(armlaws.Experiment(law="mpc", plant="paper", duration=2.0))


@pytest.fixture(scope="module")
def physical_mpc():
    return armlaws.run(armlaws.Experiment(law="mpc", duration=2.0))


def test_the_frame_is_the_trajectory_with_units_in_the_column_names(paper_mpc):
    frame = paper_mpc.to_frame()
    tr = paper_mpc.trajectory
    assert frame.shape == (401, 1 + 5 * 4)
    assert list(frame.columns[:6]) == ["t [s]", "q_waist [rad]", "dq_waist [rad/s]", "q_ref_waist [rad]",
                                       "tau_waist [N m]", "u_c_waist [rad]"]
    np.testing.assert_array_equal(frame["t [s]"].to_numpy(), tr.t)
    for j, joint in enumerate(tr.joint_names):  # the same numbers, bit for bit
        np.testing.assert_array_equal(frame[f"q_{joint} [rad]"].to_numpy(), tr.q[:, j])
        np.testing.assert_array_equal(frame[f"dq_{joint} [rad/s]"].to_numpy(), tr.v[:, j])
        np.testing.assert_array_equal(frame[f"tau_{joint} [N m]"].to_numpy(), tr.tau[:, j])


def test_the_metrics_table_has_one_row_per_run_and_joint_with_the_metrics_as_recorded(paper_mpc, physical_mpc):
    table = armlaws.metrics_table([paper_mpc, physical_mpc], names=["paper", "physical"])
    assert len(table) == 8 and list(table["run"].unique()) == ["paper", "physical"]
    row = table[(table["run"] == "paper") & (table["joint"] == "shoulder")].iloc[0]
    assert row["overshoot_pct"] == paper_mpc.metrics["joints"]["shoulder"]["overshoot_pct"]
    assert pd.isna(row["time_at_torque_limit_s"])  # the paper's plant has no torque limits
    assert pd.isna(row["why_none"])  # every figure defined on the paper's plant
    default = armlaws.metrics_table(paper_mpc)  # one result; the name says law and plant
    assert list(default["run"].unique()) == ["mpc on paper"] and len(default) == 4
    with pytest.raises(armlaws.ConfigError, match="names has 1 entries for 2 results"):
        armlaws.metrics_table([paper_mpc, physical_mpc], names=["one"])


def test_each_none_metric_says_why(physical_mpc):
    """On the physical arm the shoulder's 1 rad step ends at its +35 deg stop: its rise and peak
    are undefined because it stopped at its limit, its settling because it stays outside the band."""
    why = reasons(physical_mpc)
    shoulder = physical_mpc.metrics["joints"]["shoulder"]
    assert shoulder["rise_time_0_100_s"] is None and shoulder["peak_time_s"] is None
    assert set(why["shoulder"]) == {k for k, v in shoulder.items() if v is None}
    assert why["shoulder"]["rise_time_0_100_s"] == "stopped at its limit, never reached the reference"
    assert why["shoulder"]["settling_time_5pct_s"] == "stopped at its limit, outside the 5 % band at the end"
    assert why["waist"] == {}  # the waist tracks its step: nothing missing
    row = next(r for r in metrics_rows([physical_mpc]) if r["joint"] == "shoulder")
    assert row["why_none"].startswith("rise_time_10_90_s, rise_time_0_100_s, peak_time_s: stopped at its limit")


def test_a_joint_that_never_reaches_its_reference_without_a_stop_says_so():
    slow = armlaws.run(armlaws.Experiment(law="hinf", plant="paper", duration=1.0))  # H-infinity rises in 4 s
    why = reasons(slow)["shoulder"]
    assert why["rise_time_0_100_s"] == "never reached the reference"
    assert why["settling_time_2pct_s"] == "still outside the 2 % band at the end of the run"


def test_a_sine_has_no_step_figures_and_says_so():
    sine = armlaws.run(armlaws.Experiment(law="pd", reference="sine", plant="paper", duration=0.5))
    why = reasons(sine)["elbow"]
    assert why["overshoot_pct"].startswith("no step on this joint")
    assert "max_abs_torque_Nm" not in why  # defined for every reference


def test_plot_returns_the_figure_and_writes_it(paper_mpc, tmp_path):
    fig = paper_mpc.plot(tmp_path / "r.png")
    assert len(fig.axes) >= 2  # the joints against their references, and the torques
    assert (tmp_path / "r.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_without_pandas_the_error_is_one_line_saying_what_to_install():
    code = ("import sys; sys.modules['pandas'] = None\n"
            "import armlaws\n"
            "r = armlaws.run(armlaws.Experiment(law='pd', plant='paper', duration=0.05))\n"
            "r.to_frame()\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    last = proc.stderr.strip().splitlines()[-1]
    assert last == ("ModuleNotFoundError: tables of results need pandas: pip install 'armlaws[frames]' "
                    "(or pip install pandas)")


def test_compare_prints_the_runs_side_by_side(tmp_path, capsys):
    for name, extra in (("paper", ["--plant", "paper"]), ("physical", [])):
        assert main(["simulate", "--law", "mpc", "--duration", "2", *extra, "--out", str(tmp_path / name)]) == 0
    capsys.readouterr()
    assert main(["compare", str(tmp_path / "paper"), str(tmp_path / "physical")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split()[:2] == ["joint", "figure"] and "(mpc, paper)" in out[0] and "(mpc, physical)" in out[0]
    metrics = [strict_json.loads((tmp_path / n / "metrics.json").read_text()) for n in ("paper", "physical")]
    overshoot = next(line for line in out if line.startswith("shoulder") and "overshoot [%]" in line)
    assert overshoot.split()[-2:] == [f"{m['joints']['shoulder']['overshoot_pct']:.4g}" for m in metrics]
    at_limit = next(line for line in out if line.startswith("shoulder") and "at torque limit [s]" in line)
    assert at_limit.split()[-2:] == ["—", "0"]  # the paper's plant has none; the physical one's unreached
    rise = next(line for line in out if line.startswith("shoulder") and "rise 10-90 %" in line)
    assert rise.split()[-1] == "—"  # the physical shoulder stops at its limit
    assert f"{tmp_path / 'physical'}: shoulder stopped at its limit, never reached the reference" in out


@pytest.mark.parametrize("make, message", [
    (lambda p: p, "no metrics.json in it"),
    (lambda p: p / "nowhere", "no such run folder"),
    (lambda p: (p / "metrics.json").write_text("{not json") and p, "not readable as metrics.json"),
])
def test_compare_refuses_a_folder_that_is_no_run_in_one_line(tmp_path, capsys, make, message):
    folder = make(tmp_path)
    assert main(["compare", str(folder)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and str(folder) in err[0]
