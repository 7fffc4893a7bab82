"""``armlaws reproduce``: the paper's experiments on the nonlinear ED7220C, beside the paper.

Writes into one folder: Table III (``table3.md``, ``table3.csv``, bars in
``table3.png``) with H-infinity and several readings of the MPC side by side,
the study of those readings (``mpc_reading.md``, ``mpc_readings.csv``,
``mpc_reading.png``: ``armlaws.lab.studies.mpc_reading``), Figures 2-5
(``fig2.png`` ... ``fig5.png``), the r_w search, the horizon and W_u studies,
the held-torque comparison and ``summary.md``, which states what matched the
paper and what did not, with numbers. Every number is computed by this run.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from armlaws.lab.experiment import Experiment, run
from armlaws.lab.studies import mpc_reading as reading
from armlaws.lab.studies import physical_arm
from armlaws.lab.studies import sensing as sensing_study
from armlaws.lab.studies.claims import STUDY_KEYS, held_torque_comparison, horizon_study, wu_study
from armlaws.lab.studies.mpc_reading import TABLE3_READINGS as MPC_READINGS
from armlaws.lab.studies.mpc_reading_report import conclusion, mpc_reading_study, write_mpc_reading
from armlaws.lab.studies.paper import LABELS, TABLE3, table3_rows
from armlaws.sim.io import strict_json
from armlaws.sim.io.atomic import write_text
from armlaws.sim.perturbations import PlantSettings
from armlaws.viz.bars import mpc_reading_series, table3_bar_chart
from armlaws.viz.physical_arm_plot import save_physical_arm
from armlaws.viz.plots import save_lines, save_response
from armlaws.viz.tables import fmt, markdown, write_csv

LAW_TITLES = {"mpc": "MPC", "hinf": "H-infinity"}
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
TOLERANCE_PCT = 5.0  # [%] issue target for the H-infinity row
OVERSHOOT_TOLERANCE_PP = 0.5  # [percentage points]
SEVERAL = 2.0  # [1] "several times shorter": at least this ratio
IDENTICAL_RAD = 1e-9  # [rad] joints whose responses differ by less are "identical"


# The paper's plant: its Simulink model has no joint stops and no contacts (section IV). The
# physical arm's answer to the same experiment is physical_arm.md's.
PAPER_PLANT = PlantSettings.idealized()


def _step(law: str, **changes) -> Experiment:
    return Experiment(law=law, reference="step", amplitude=1.0, duration=STEP_DURATION[law], plant=PAPER_PLANT,
                      **changes)


def reproduce(out) -> dict:
    """Run everything and write the files; returns the summary figures as a dict."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()

    # Readings of the MPC (issue 12): each r_w from the documented search on the linear loop.
    tried = reading.readings_tried()
    scan = reading.control_horizon_scan()
    readings = reading.table3_readings(tried, scan)

    # Table III: step on every joint; all joints respond identically (checked below).
    # The MPC readings run on the arm with the r_w their search found.
    steps = {"hinf": run(_step("hinf"))}
    for key, (name, _) in MPC_READINGS.items():
        result = readings[key]
        steps[name] = run(_step("mpc", law_params=result.reading.law_params(result.best.r_w)))
    spread = {law: float(np.max(np.abs(r.trajectory.q - r.trajectory.q[:, :1]))) for law, r in steps.items()}
    ours = {law: r.metrics["joints"]["shoulder"] for law, r in steps.items()}
    rows = table3_rows(ours)
    _write_table3(out, rows, ours, readings, steps)
    study = mpc_reading_study(tried, scan, readings, ours)
    write_mpc_reading(out, tried, scan, readings, study)

    # Figures 2-5.
    figures = {}
    for name, (law, reference, duration) in FIGURES.items():
        result = steps[law] if reference == "step" else run(
            Experiment(law=law, reference=reference, duration=duration, plant=PAPER_PLANT))
        traj = result.trajectory if reference != "step" else result.trajectory.truncated(
            int(round(duration / result.experiment.loop.control_period)) + 1)
        save_response(traj, out / f"{name}.png", f"{LAW_TITLES[law]}, {reference} (paper Fig. {name[3:]})")
        figures[name] = _figure_facts(traj, law, reference)

    # The r_w search behind the MPC default (reading (1)'s).
    candidates = tried["paper"].candidates
    _write_rw_search(out, candidates)

    # Studies of the paper's claims.
    horizons = horizon_study(_step("mpc"))
    _write_horizons(out, horizons)
    wu_rows = wu_study(_step("hinf"))
    _write_wu(out, wu_rows)
    held = held_torque_comparison({law: _step(law) for law in ("hinf", "mpc")})
    _write_held(out, held)
    physical = physical_arm.study()
    _write_physical_arm(out, physical)
    sensing_study.write(out)  # sensing.md, .csv, .png: counts, estimators, delays, the MK4 route

    summary = _summary(rows, ours, spread, candidates, horizons, wu_rows, held, steps)
    summary["mpc_readings"] = study["readings"]
    summary["mpc_reading"] = {k: v for k, v in study.items() if k != "readings"}
    summary["figures"] = figures
    summary["physical_arm"] = _physical_facts(physical)
    summary["wall_time_s"] = time.perf_counter() - start
    write_text(out / "summary.md", _summary_markdown(summary))
    write_text(out / "summary.json", strict_json.dumps(summary, indent=2) + "\n")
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


def _write_horizons(out, horizons):
    cols = ["n_p", "n_c", *STUDY_KEYS, "status"]
    for axis in ("np", "nc"):
        write_csv(horizons[axis], cols, out / f"horizon_{axis}.csv")
    text = "# MPC horizons (shoulder step, r_w fixed)\n\n## Np at Nc = 20\n\n" + markdown(
        horizons["np"], cols) + "\n## Nc at Np = 100\n\n" + markdown(horizons["nc"], cols)
    write_text(out / "horizons.md", text)
    for axis, label in (("np", "Np (Nc = 20)"), ("nc", "Nc (Np = 100)")):
        rows = horizons[axis]
        save_lines([r["n_p" if axis == "np" else "n_c"] for r in rows], {
            "overshoot [%]": [r.get("overshoot_pct") for r in rows],
            "settling time 5 % [s] x10": [None if r.get("settling_time_5pct_s") is None
                                          else 10 * r["settling_time_5pct_s"] for r in rows],
        }, out / f"horizon_{axis}.png", label, "value", f"MPC step against {label}")


def _write_wu(out, rows):
    cols = ["wu", "gamma", *STUDY_KEYS, "status"]
    write_csv(rows, cols, out / "wu_study.csv")
    write_text(out / "wu_study.md", "# H-infinity: W_u study (W_p of eq. 17)\n\n" + markdown(rows, cols))
    save_lines([r["wu"] for r in rows], {
        "rise time 0-100 % [s]": [r.get("rise_time_0_100_s") for r in rows],
        "overshoot [%]": [r.get("overshoot_pct") for r in rows],
    }, out / "wu_study.png", "W_u", "value", "H-infinity step against W_u", logx=True)


def _write_held(out, held):
    rows = []
    for law, modes in held.items():
        for joint in modes["physics"]:
            row = {"law": law, "joint": joint}
            for mode in ("physics", "control"):
                m = modes[mode].get(joint, {})
                for key in ("rise_time_0_100_s", "settling_time_5pct_s", "overshoot_pct", "max_abs_torque_Nm"):
                    row[f"{key}_{mode}"] = m.get(key)
            rows.append(row)
    cols = ["law", "joint"] + [f"{k}_{m}" for m in ("physics", "control")
                               for k in ("rise_time_0_100_s", "settling_time_5pct_s", "overshoot_pct",
                                         "max_abs_torque_Nm")]
    write_csv(rows, cols, out / "held_torque.csv")
    heads = ["law", "joint", "t_r exact", "t_s exact", "OS exact", "max tau exact",
             "t_r held", "t_s held", "OS held", "max tau held"]
    write_text(out / "held_torque.md",
        "# Step per joint: eq. (10) exact between samples vs torque held over 5 ms\n\n"
        + markdown(rows, cols, heads))
    return rows


def _write_physical_arm(out, physical) -> None:
    """physical_arm.md, .csv and .png: Table III's step with stops, collisions and motors."""
    keys = ["law", "config", "joint", *physical_arm.FIGURES, "first_event"]
    write_csv(physical["rows"], keys, out / "physical_arm.csv")
    heads = ["law", "model of the arm", "joint", "t_r [s]", "t_p [s]", "t_s [s]", "OS [%]", "first event"]
    configs = "; ".join(f"`{name}`" for name in physical_arm.CONFIGS)
    lines = ["# Table III's step on the physical arm", "",
             "The paper's plant (`paper`) has no joint stops, no contacts and ideal torque sources. The same "
             f"step (1 rad on every joint) with each part of the ED7220C as modelled, alone and together ({configs}; "
             "`collisions` reports contacts, the trajectory after one is the contact-free one: no contact forces "
             "are modelled; `motors`: the parameter file's estimated DC motors, eq. (10) aware of their "
             "armature). Figures as Table III's (README); '—' where a joint never reaches its reference.", ""]
    for law in physical_arm.LAWS:
        lines += [f"## {LAW_TITLES[law]}", "", markdown([r for r in physical["rows"] if r["law"] == law], keys,
                                                        heads, digits=4)]
    lines += ["## First events", ""]
    for (law, config), event in physical["events"].items():
        lines.append(f"- {LAW_TITLES[law]}, `{config}`: {'none' if event is None else event.text()}")
    lines += ["", "## Largest feasible step", "",
              "The largest step on all joints at once that runs on the whole model (`all`) with no event, by "
              f"bisection on (0, 1] rad ({physical_arm.SEARCH_ITERATIONS} steps):", ""]
    for law, s in physical["search"].items():
        limit = f"; at {s['infeasible_rad']:.4f} rad: {s['limiting_event']}" if s["infeasible_rad"] else ""
        lines.append(f"- {LAW_TITLES[law]}: {s['feasible_rad']:.4f} rad{limit}")
    write_text(out / "physical_arm.md", "\n".join(lines) + "\n")
    save_physical_arm(physical["results"], physical["events"], out / "physical_arm.png", LAW_TITLES)


def _physical_facts(physical) -> dict:
    return {
        "paper_step_feasible": physical["paper_step_feasible"],
        "first_events": {f"{law}/{config}": None if e is None else {"kind": e.kind, "time_s": e.time, "where": e.where}
                         for (law, config), e in physical["events"].items()},
        "largest_feasible_step_rad": {law: s["feasible_rad"] for law, s in physical["search"].items()},
        "limiting_event": {law: s["limiting_event"] for law, s in physical["search"].items()},
    }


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


def _summary(rows, ours, spread, candidates, horizons, wu_rows, held, steps) -> dict:
    hinf_rows = [r for r in rows if r["law"] == "hinf"]
    hinf_ok = all(
        r["ours"] is not None and (abs(r["difference"]) <= OVERSHOOT_TOLERANCE_PP if r["parameter"] == "overshoot_pct"
                                   else abs(r["relative_pct"]) <= TOLERANCE_PCT)
        for r in hinf_rows)
    np_rows = [r for r in horizons["np"] if r["status"] == "ok"]
    os_np = [r["overshoot_pct"] for r in np_rows]
    held_spread = {}
    for law, modes in held.items():
        rise = [m["rise_time_0_100_s"] for m in modes["control"].values() if m["rise_time_0_100_s"] is not None]
        held_spread[law] = (max(rise) - min(rise)) if rise else None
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
        "overshoot_vs_np": [(r["n_p"], r["overshoot_pct"]) for r in np_rows],
        "overshoot_falls_with_np": bool(np.all(np.diff(os_np) <= 0)) if len(os_np) > 1 else None,
        "refused_np": [r["n_p"] for r in horizons["np"] if r["status"] != "ok"],
        "wu": [(r["wu"], r.get("rise_time_0_100_s"), r.get("overshoot_pct"), r.get("steady_state_error_rad"),
                r.get("gamma")) for r in wu_rows],
        "held_rise_spread_s": held_spread,
        "held_metrics": {law: modes["control"] for law, modes in held.items()},
    }


def _summary_markdown(s) -> str:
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
    lines += ["## The paper's qualitative claims", ""]
    several = min(s["rise_ratio_hinf_over_mpc"], s["settling_ratio_hinf_over_mpc"]) >= SEVERAL
    lines.append(f"- MPC rise time is {s['rise_ratio_hinf_over_mpc']:.1f}x and settling time "
                 f"{s['settling_ratio_hinf_over_mpc']:.1f}x shorter than H-infinity's "
                 f"(paper: 5.6x and 5.4x): **{'holds' if several else 'does not hold'}** "
                 f"(\"several times\" read as at least {SEVERAL:g}x).")
    lines.append("- MPC overshoot is higher than H-infinity's: "
                 f"**{'holds' if s['mpc_overshoot_above_hinf'] else 'does not hold'}**.")
    os_np = ", ".join(f"Np={n}: {fmt(v, 3)} %" for n, v in s["overshoot_vs_np"])
    falls = {True: "holds", False: "does not hold monotonically", None: "untested"}[s["overshoot_falls_with_np"]]
    lines.append(f"- A larger prediction window reduces MPC overshoot (Nc = 20, r_w fixed): {os_np}: **{falls}**."
                 + (f" Np = {', '.join(map(str, s['refused_np']))} gave unstable designs and were refused."
                    if s["refused_np"] else ""))
    wu = "; ".join(f"W_u={w}: t_r {fmt(tr, 3)} s, OS {fmt(os_, 3)} %, e_ss {fmt(e, 2)} rad"
                   for w, tr, os_, e, _ in s["wu"])
    gammas = sorted({round(g, 4) for *_, g in s["wu"] if g is not None})
    lines.append(f"- \"W_u = 0.01 is a good choice\" (a judgement, not a testable claim): {wu} "
                 f"(t_r '—': the step never reaches the reference). gamma is {', '.join(map(str, gammas))} "
                 "throughout: W_p(inf) = 0.95 and S -> 1 at high frequency bound it from below. "
                 "See `wu_study.md`.")
    identical = max(s["joint_spread_rad"].values()) < IDENTICAL_RAD
    lines.append(f"- All joints respond identically (max spread across joints: "
                 f"H-infinity {s['joint_spread_rad']['hinf']:.1e} rad, MPC {s['joint_spread_rad']['mpc']:.1e} rad): "
                 f"**{'holds' if identical else 'does not hold'}** with eq. (10) evaluated at every physics step "
                 f"(threshold {IDENTICAL_RAD:g} rad).")
    p = s["physical_arm"]
    feasible = [LAW_TITLES[law] for law, ok in p["paper_step_feasible"].items() if ok]
    lines += ["", "## The paper's plant and the physical arm", "",
              "Table III and Figures 2-5 above run the paper's idealized plant: joint limits off (the 1 rad "
              "step holds the shoulder 0.39 rad past its +35 deg travel, 0.47 rad at the MPC's peak), no contacts, "
              "ideal torque sources. "
              + (f"The paper's step is feasible on the ED7220C as modelled for {', '.join(feasible)} only. " if feasible
                 else "The paper's step is not feasible on the ED7220C as modelled, for either law: ")
              + "; ".join(f"{LAW_TITLES[law]} first meets a {e['kind']} ({e['where']}) at t = {e['time_s']:.3f} s"
                          for law in LAW_TITLES if (e := p["first_events"][f"{law}/all"]) is not None)
              + ". The largest step on all joints at once that is: "
              + "; ".join(f"{LAW_TITLES[law]} {p['largest_feasible_step_rad'][law]:.3f} rad (limited by "
                          f"{p['limiting_event'][law]})" for law in LAW_TITLES if p["limiting_event"][law])
              + " (`physical_arm.md`)."]
    lines += ["", "## What the idealized setting hides", ""]
    spread = s["held_rise_spread_s"]
    lines.append("With the torque of eq. (10) held over each 5 ms period, as a digital torque controller "
                 "would, the joints no longer respond alike: the 0-100 % rise times spread over "
                 + ", ".join(f"{fmt(v, 3)} s for {LAW_TITLES[k]}" for k, v in spread.items() if v is not None)
                 + " (`held_torque.md`).")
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
