"""``armlaws reproduce``: the paper's experiments on the nonlinear ED7220C, beside the paper.

Writes into one folder: Table III (``table3.md``, ``table3.csv``, bars in
``table3.png``) with H-infinity and several readings of the MPC side by side,
the study of those readings (``mpc_reading.md``, ``mpc_readings.csv``,
``mpc_reading.png``: ``armlaws.lab.studies.mpc_reading``), Figures 2-5
(``fig2.png`` ... ``fig5.png``), the r_w search, the horizon and W_u studies,
the held-torque comparison and ``summary.md``, which states what matched the
paper and what did not, with numbers. Every number is computed by this run.

After Table III, the MPC readings and Figures 2-5 it runs the registered studies
(``armlaws.lab.studies.registry.STUDIES``: horizons, W_u, the physical arm, the held torque),
whose files, facts and lines it composes (``summary.json`` ``studies`` lists each one's files);
``armlaws reproduce`` prints every file the run wrote.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from armlaws.core.io import strict_json
from armlaws.core.io.atomic import make_folder, write_text
from armlaws.core.progress import QUIET
from armlaws.lab.experiment import Experiment, run
from armlaws.lab.studies import mpc_reading as reading
from armlaws.lab.studies.claims import STUDY_KEYS
from armlaws.lab.studies.mpc_reading import TABLE3_READINGS as MPC_READINGS
from armlaws.lab.studies.mpc_reading_report import conclusion, mpc_reading_study, write_mpc_reading
from armlaws.lab.studies.paper import LABELS, TABLE3, table3_rows
from armlaws.lab.studies.registry import STUDIES
from armlaws.lab.studies.sensing import one_blas_thread
from armlaws.lab.studies.study import CLAIMS, LAW_TITLES, Context
from armlaws.sim.perturbations import PlantSettings
from armlaws.viz.bars import mpc_reading_series, table3_bar_chart
from armlaws.viz.plots import save_lines, save_response
from armlaws.viz.tables import fmt, markdown, write_csv

# Simulated time per experiment [s]: long enough for each law to settle
# (H-infinity's step peaks after about 5 s).
STEP_DURATION = {"mpc": 8.0, "hinf": 15.0}
# The paper's Figures 2-5 (section IV): law, reference, duration [s].
FIGURES = {
    "fig2": ("mpc", "ramp", 10.0),
    "fig3": ("mpc", "step", 8.0),
    "fig4": ("hinf", "ramp", 15.0),
    "fig5": ("hinf", "sine", 20.0),
}
TOLERANCE_PCT = 5.0  # [%] the target for the H-infinity row
OVERSHOOT_TOLERANCE_PP = 0.5  # [percentage points]
SEVERAL = 2.0  # [1] "several times shorter": at least this ratio
IDENTICAL_RAD = 1e-9  # [rad] joints whose responses differ by less are "identical"


# The paper's plant: its Simulink model has no joint stops and no contacts (section IV). The
# physical arm's answer to the same experiment is physical_arm.md's.
PAPER_PLANT = PlantSettings.idealized()


def _step(law: str, **changes) -> Experiment:
    return Experiment(law=law, reference="step", amplitude=1.0, duration=STEP_DURATION[law], plant=PAPER_PLANT,
                      **changes)


def _signatures(out: Path) -> dict:
    """name -> (inode, mtime [ns]) of the files in ``out``: a file written anew changes both or one."""
    return {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in out.iterdir() if p.is_file()}


def files_written(out: Path, before: dict) -> list:
    """The files of ``out`` created or rewritten since ``before`` (``_signatures``), sorted."""
    return sorted(name for name, sig in _signatures(out).items() if before.get(name) != sig)


def run_studies(context: Context, names=None, progress=QUIET) -> dict:
    """name -> ``Written`` of the registered studies (``STUDIES``, in order; ``names``: those only),
    each a stage of ``progress`` (``armlaws.core.progress``)."""
    names = STUDIES.names(loadable=True) if names is None else names
    out = {}
    for name in names:
        progress.stage(f"study {name}")
        out[name] = STUDIES.load(name)(context)
        progress.advance()
    return out


# the stages of reproduce before the registered studies, for its progress bar
STAGES = ("the MPC's readings", "Table III's steps", "Figures 2-5", "the r_w search")


def stage_count() -> int:
    """How many stages ``reproduce`` reports to its ``progress``: ``STAGES`` and one per study."""
    return len(STAGES) + len(STUDIES.names(loadable=True))


def study_lines(written: dict) -> list:
    """The studies' lines of ``summary.md``: those of the claims' section first (they follow its
    bullets), then one section per heading, in the order the studies ran."""
    sections = {CLAIMS: []}
    for result in written.values():
        sections.setdefault(result.section, []).extend(result.lines)
    lines = sections.pop(CLAIMS)
    for title, body in sections.items():
        lines += ["", f"## {title}", "", *body]
    return lines


def reproduce(out, progress=QUIET) -> dict:
    """Run everything and write the files; returns the summary figures as a dict, with
    ``files``: every file the run wrote (not in ``summary.json``). ``progress``
    (``armlaws.core.progress.Progress`` over ``stage_count()`` stages) is told each stage.
    numpy's BLAS runs on one thread throughout (``one_blas_thread``), as the command and the
    tests run it: on two, the r_w searches of the LQ readings took 7 times the CPU."""
    with one_blas_thread():
        return _reproduce(out, progress)


def _reproduce(out, progress) -> dict:
    out = Path(out)
    make_folder(out)
    before = _signatures(out)
    start = time.perf_counter()
    # what the runs share, only read: the robot and one design per law setting (``Context.cache``)
    context = Context(out, _step, progress)

    # Readings of the MPC: each r_w from the documented search on the linear loop.
    progress.stage(STAGES[0])
    tried = reading.readings_tried()
    scan = reading.control_horizon_scan(tried=tried)
    readings = reading.table3_readings(tried, scan)
    progress.advance()

    # Table III: step on every joint; all joints respond identically (checked below).
    # The MPC readings run on the arm with the r_w their search found.
    progress.stage(STAGES[1])
    steps = {"hinf": run(_step("hinf"), cache=context.cache)}
    for key, (name, _) in MPC_READINGS.items():
        result = readings[key]
        steps[name] = run(_step("mpc", law_params=result.reading.law_params(result.best.r_w)), cache=context.cache)
    spread = {law: float(np.max(np.abs(r.trajectory.q - r.trajectory.q[:, :1]))) for law, r in steps.items()}
    ours = {law: r.metrics["joints"]["shoulder"] for law, r in steps.items()}
    rows = table3_rows(ours)
    _write_table3(out, rows, ours, readings, steps)
    study = mpc_reading_study(tried, scan, readings, ours)
    write_mpc_reading(out, tried, scan, readings, study)
    progress.advance()

    # Figures 2-5.
    progress.stage(STAGES[2])
    figures = {}
    for name, (law, reference, duration) in FIGURES.items():
        result = steps[law] if reference == "step" else run(
            Experiment(law=law, reference=reference, duration=duration, plant=PAPER_PLANT), cache=context.cache)
        traj = result.trajectory if reference != "step" else result.trajectory.truncated(
            int(round(duration / result.experiment.loop.control_period)) + 1)
        save_response(traj, out / f"{name}.png", f"{LAW_TITLES[law]}, {reference} (paper Fig. {name[3:]})")
        figures[name] = _figure_facts(traj, law, reference)

    progress.advance()

    # The r_w search behind the MPC default (reading (1)'s).
    progress.stage(STAGES[3])
    candidates = tried["paper"].candidates
    _write_rw_search(out, candidates)
    progress.advance()

    # The registered studies (armlaws.lab.studies.registry), in order.
    written = run_studies(context, progress=progress)

    summary = _summary(rows, ours, spread, candidates, steps)
    summary["mpc_readings"] = study["readings"]
    summary["mpc_reading"] = {k: v for k, v in study.items() if k != "readings"}
    summary["figures"] = figures
    for result in written.values():
        summary.update(result.facts)
    summary["studies"] = {name: result.files for name, result in written.items()}
    summary["wall_time_s"] = time.perf_counter() - start
    write_text(out / "summary.md", _summary_markdown(summary, written))
    write_text(out / "summary.json", strict_json.dumps(summary, indent=2) + "\n")
    summary["files"] = files_written(out, before)
    return summary


def _reading_names():
    return [name for name, _ in MPC_READINGS.values()]


def _write_table3(out, rows, ours, readings, steps):
    names = _reading_names()
    table = []
    for key in TABLE3["hinf"]:
        row = {"parameter": LABELS[key]}
        for r in rows:
            if r["parameter"] == key:
                name = r["reading"]
                if name == "hinf" or name == "mpc":
                    row[f"paper_{r['law']}"] = r["paper"]
                row[f"ours_{name}"] = r["ours"]
                if r["relative_pct"] is None:
                    row[f"rel_{name}"] = None
                elif key == "overshoot_pct":
                    row[f"rel_{name}"] = f"{r['difference']:+.2f} pp"
                else:
                    row[f"rel_{name}"] = f"{r['relative_pct']:+.1f} %"
        table.append(row)
    extra = [("Rise time 10-90 % [s] (not Table III's definition)", "rise_time_10_90_s"),
             ("Settling time +-2 % [s]", "settling_time_2pct_s"),
             ("Steady-state error [rad] (1 rad step, at 8 s; H-inf at 15 s)", "steady_state_error_rad")]
    for label, metric in extra:
        table.append({"parameter": label, **{f"ours_{n}": ours[n][metric] for n in ["hinf", *names]}})
    design = {"parameter": "MPC design (r_w from its search)"}
    for name, _ in MPC_READINGS.values():
        s = steps[name].metrics["law_design"]
        design[f"ours_{name}"] = f"{s['form']}, Np {s['n_p']}, Nc {s['n_c']}, r_w {s['r_w']:g}"
    table.append(design)
    units = {"rise_time_s": "s", "peak_time_s": "s", "settling_time_s": "s", "overshoot_pct": "%"}
    bands = mpc_reading_series([(f"ours_{name}", title, title[:3]) for name, title in MPC_READINGS.values()])
    table3_bar_chart([{**row, "parameter": row["parameter"].split(" [")[0].split(" (")[0], "unit": units[key]}
                      for key, row in zip(TABLE3["hinf"], table[:4], strict=True)], out / "table3.png",
                     bands=bands, title="Table III: step response, paper vs. this reproduction "
                                        "(H-infinity above, MPC readings (1)-(4) below)")
    cols = ["parameter", "paper_hinf", "ours_hinf", "rel_hinf", "paper_mpc"]
    heads = ["Parameter", "H∞ paper", "H∞ ours", "H∞ diff", "MPC paper"]
    for name, title in MPC_READINGS.values():
        cols += [f"ours_{name}", f"rel_{name}"]
        heads += [f"MPC {title[:3]}", f"{title[:3]} diff"]
    legend = "\n".join(f"- **{title}**: {readings[key].reading.title}."
                        for key, (_, title) in MPC_READINGS.items())
    text = ("# Table III: comparative performance, step input (1 rad on every joint)\n\n"
            + markdown(table, cols, heads)
            + "\nMPC readings (`mpc_reading.md`; each r_w found by the same documented search, "
              "`armlaws.lab.studies.paper.search`):\n\n" + legend + "\n"
            + "\nOurs: the nonlinear ED7220C (wrist roll locked), eq. (10) at every 1 ms physics step, "
              "auxiliary law at 5 ms. Definitions: see README (rise 0-100 %, settling +-5 % of the "
              "desired angle, overshoot in % of the step). Differences: relative for times, "
              "percentage points (pp) for overshoot.\n")
    write_text(out / "table3.md", text)
    write_csv(rows, ["parameter", "law", "reading", "paper", "ours", "difference", "relative_pct"],
              out / "table3.csv")


def _write_rw_search(out, candidates):
    by_rw = sorted(candidates, key=lambda c: c.r_w)
    rows = [{"r_w": c.r_w, "fit_error": c.error, **(c.metrics or {})} for c in by_rw]
    write_csv(rows, ["r_w", "fit_error", *STUDY_KEYS], out / "rw_search.csv")
    save_lines([c.r_w for c in by_rw], {"RMS log-ratio to Table III (MPC row)": [
        c.error if np.isfinite(c.error) else None for c in by_rw]}, out / "rw_search.png",
        "r_w", "fit error", "MPC weight search (Np = 100, Nc = 20)", logx=True, marker="")


def _figure_facts(traj, law, reference) -> dict:
    """What a figure shows, in numbers: the joint needing the most torque, the RMS tracking
    error, and for a ramp the final lag behind the reference [s]."""
    peak = np.max(np.abs(traj.tau), axis=0)
    facts = {
        "law": law, "reference": reference,
        "largest_torque_joint": traj.joint_names[int(np.argmax(peak))],
        "max_abs_torque_Nm": dict(zip(traj.joint_names, peak.tolist(), strict=True)),
        "rms_error_rad": float(np.sqrt(np.mean((traj.q_ref - traj.q) ** 2))),
    }
    if reference == "ramp":
        slope = (traj.q_ref[-1, 0] - traj.q_ref[-2, 0]) / (traj.t[-1] - traj.t[-2])
        facts["final_lag_s"] = float((traj.q_ref[-1, 0] - traj.q[-1, 0]) / slope)
    return facts


def _summary(rows, ours, spread, candidates, steps) -> dict:
    hinf_rows = [r for r in rows if r["law"] == "hinf"]
    hinf_ok = all(
        r["ours"] is not None and (abs(r["difference"]) <= OVERSHOOT_TOLERANCE_PP if r["parameter"] == "overshoot_pct"
                                   else abs(r["relative_pct"]) <= TOLERANCE_PCT)
        for r in hinf_rows)
    best = candidates[0]
    return {
        "table3": rows,
        "hinf_within_target": hinf_ok,
        "joint_spread_rad": spread,
        "mpc_r_w": steps["mpc"].metrics["law_design"]["r_w"],
        "r_w_search_best": best.r_w,
        "r_w_search_error": best.error,
        "hinf_gamma": steps["hinf"].metrics["law_design"]["gamma"],
        "rise_ratio_hinf_over_mpc": ours["hinf"]["rise_time_0_100_s"] / ours["mpc"]["rise_time_0_100_s"],
        "settling_ratio_hinf_over_mpc": ours["hinf"]["settling_time_5pct_s"] / ours["mpc"]["settling_time_5pct_s"],
        "mpc_overshoot_above_hinf": ours["mpc"]["overshoot_pct"] > ours["hinf"]["overshoot_pct"],
    }


def _summary_markdown(s, written: dict) -> str:
    lines = ["# Reproduction of Iqbal (2019) on the nonlinear ED7220C: summary", ""]
    lines += ["Every number below was computed by this run (`armlaws reproduce`); "
              f"it took {s['wall_time_s']:.1f} s.", ""]
    lines += ["## Table III", ""]
    titles = {"hinf": LAW_TITLES["hinf"], **{name: f"MPC {title}" for name, title in MPC_READINGS.values()}}
    for name, title in titles.items():
        parts = []
        for r in s["table3"]:
            if r["reading"] != name or r["ours"] is None:
                continue
            if r["parameter"] == "overshoot_pct":
                parts.append(f"overshoot {fmt(r['ours'])} % vs {r['paper']} % ({r['difference']:+.2f} pp)")
            else:
                parts.append(f"{r['parameter'].replace('_s', '').replace('_', ' ')} {fmt(r['ours'])} s vs "
                             f"{r['paper']} s ({r['relative_pct']:+.1f} %)")
        lines.append(f"- **{title}**: " + "; ".join(parts) + ".")
    verdict = "match" if s["hinf_within_target"] else "do NOT all match"
    lines += ["", f"H-infinity (weights of eq. 17, gamma = {s['hinf_gamma']:.4f}): the four figures {verdict} "
              f"the paper within {TOLERANCE_PCT:.0f} % (overshoot within {OVERSHOOT_TOLERANCE_PP} pp).", ""]
    mpc = {r["parameter"]: r for r in s["table3"] if r["reading"] == "mpc"}
    grid = s["mpc_reading"]["r_w_grid"]
    lines += [f"MPC (1), the paper's equations (Np = 100, Nc = 20, r_w = {s['mpc_r_w']}): the paper does not "
              f"publish R_bar. r_w was chosen by a search over {grid[2]} values in [{grid[0]:g}, {grid[1]:g}] for "
              f"the least RMS log-ratio to the MPC row (`rw_search.csv`; best {s['r_w_search_best']}, RMS "
              f"log-ratio {s['r_w_search_error']:.3f}). No r_w reproduces the row: the best is "
              f"{abs(mpc['rise_time_s']['relative_pct']):.0f} % faster in rise time, "
              f"{abs(mpc['peak_time_s']['relative_pct']):.0f} % earlier at the peak, "
              f"{mpc['settling_time_s']['relative_pct']:+.0f} % in settling time and "
              f"{mpc['overshoot_pct']['difference']:+.1f} pp in overshoot. With more than 5 % overshoot our "
              "settling time comes after the rise time, unlike the paper's.", ""]
    lines += ["Readings (2)-(4) and the others tried are in `mpc_reading.md`. In short: "
              + conclusion(s["mpc_reading"] | {"readings": s["mpc_readings"]}), ""]
    lines += [f"## {CLAIMS}", ""]
    several = min(s["rise_ratio_hinf_over_mpc"], s["settling_ratio_hinf_over_mpc"]) >= SEVERAL
    lines.append(f"- MPC rise time is {s['rise_ratio_hinf_over_mpc']:.1f}x and settling time "
                 f"{s['settling_ratio_hinf_over_mpc']:.1f}x shorter than H-infinity's "
                 f"(paper: 5.6x and 5.4x): **{'holds' if several else 'does not hold'}** "
                 f"(\"several times\" read as at least {SEVERAL:g}x).")
    lines.append("- MPC overshoot is higher than H-infinity's: "
                 f"**{'holds' if s['mpc_overshoot_above_hinf'] else 'does not hold'}**.")
    identical = max(s["joint_spread_rad"].values()) < IDENTICAL_RAD
    lines.append(f"- All joints respond identically (max spread across joints: "
                 f"H-infinity {s['joint_spread_rad']['hinf']:.1e} rad, MPC {s['joint_spread_rad']['mpc']:.1e} rad): "
                 f"**{'holds' if identical else 'does not hold'}** with eq. (10) evaluated at every physics step "
                 f"(threshold {IDENTICAL_RAD:g} rad).")
    lines += study_lines(written)
    lines += ["", "## Figures", "",
              "The paper's figures are missing from its text, so only what it says of them can be checked. "
              "Ramp slope 0.2 rad/s and sine 1 rad at 0.1 Hz are our choices.", ""]
    for name, f in s["figures"].items():
        lag = f" lag behind the ramp at the end {f['final_lag_s']:.2f} s;" if "final_lag_s" in f else ""
        torques = ", ".join(f"{j} {v:.2f}" for j, v in f["max_abs_torque_Nm"].items())
        lines.append(f"- `{name}.png` ({LAW_TITLES[f['law']]}, {f['reference']}): RMS error "
                     f"{f['rms_error_rad']:.3g} rad;{lag} max |tau| [N m] {torques}: largest at the "
                     f"**{f['largest_torque_joint']}**.")
    shoulder = all(f["largest_torque_joint"] == "shoulder" for f in s["figures"].values())
    lines += ["", "The paper: \"shoulder joint exhibited relatively higher torque requirements\": "
              f"**{'holds in every figure' if shoulder else 'does not hold in every figure'}**. "
              "\"A delay is also observed in the controller's response\" (H-infinity): see the ramp lag "
              "above.", ""]
    return "\n".join(lines) + "\n"
