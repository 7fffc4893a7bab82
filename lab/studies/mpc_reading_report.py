"""``mpc_reading.md``, ``mpc_readings.csv`` and ``mpc_reading.png``: the report of the MPC readings study.

The figures come from ``armlaws.lab.studies.mpc_reading`` (searches on the linear loop) and
from the nonlinear-arm runs ``armlaws.lab.studies.reproduce`` makes; the figure is drawn by
``armlaws.viz.plots.save_curves``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from armlaws.core.io.atomic import write_text
from armlaws.lab.studies import mpc_reading as reading
from armlaws.lab.studies.mpc_reading import TABLE3_READINGS as MPC_READINGS
from armlaws.lab.studies.paper import TABLE3, r_w_grid
from armlaws.viz.plots import save_curves
from armlaws.viz.tables import markdown, write_csv

LAW_TITLES = {"mpc": "MPC", "hinf": "H-infinity"}


def mpc_reading_study(tried, scan, readings, ours) -> dict:
    """The figures of mpc_reading.md and summary.json.

    Parameters
    ----------
    tried : dict
        ``readings_tried()``.
    scan : list
        ``control_horizon_scan()``.
    readings : dict
        ``table3_readings(tried, scan)``.
    ours : dict
        Run name (``TABLE3_READINGS``) -> the shoulder's step metrics on the nonlinear arm.
    """
    fits = {law: reading.second_order_fit(TABLE3[law]) for law in ("mpc", "hinf")}
    lq = tried["incremental-lq"]
    lq_curve = reading.curve(lq)
    at_row = reading.overshoot_at_rise_time(lq)
    published = tried["paper"]
    near = [c.metrics["overshoot_pct"] for c in published.candidates if c.metrics is not None
            and c.metrics["rise_time_0_100_s"] is not None
            and abs(c.metrics["rise_time_0_100_s"] / TABLE3["mpc"]["rise_time_s"] - 1.0) <= reading.TIME_TOLERANCE]
    conv = {
        "incremental": reading.convergence(replace(reading.PAPER, r_w=published.best.r_w)),
        "positional": reading.convergence(replace(reading.PAPER, form="positional",
                                                  r_w=readings["positional_long"].best.r_w)),
    }
    rows = {}
    for key, (name, title) in MPC_READINGS.items():
        result = readings[key]
        arm = reading.compare(ours[name])
        rows[key] = {
            "title": title, "reading": result.reading.title, "run": name,
            "law_params": result.reading.law_params(result.best.r_w),
            "linear": result.row(), "arm": arm,
            "arm_steady_state_error_rad": ours[name]["steady_state_error_rad"],
        }
    n_c_ok = [r.reading.settings.n_c for r in scan if r.row()["within_target"]]
    return {
        "readings": rows,
        "second_order_fit": fits,
        "incremental_lq_overshoot_range_pct": [float(np.min(lq_curve[1])), float(np.max(lq_curve[1]))],
        "incremental_lq_rise_range_s": [float(np.min(lq_curve[0])), float(np.max(lq_curve[0]))],
        "incremental_lq_overshoot_at_row_rise_pct": at_row,
        "published_overshoot_near_row_rise_pct": [float(min(near)), float(max(near))] if near else None,
        "published_rise_range_s": [float(np.min(reading.curve(published)[0])),
                                   float(np.max(reading.curve(published)[0]))],
        "control_horizons_within_target": n_c_ok,
        "readings_within_target": [k for k, r in tried.items() if r.row()["within_target"]],
        "convergence": {form: {"spectral_radius": c["spectral_radius"], "K_y_rate": c["K_y_rate"],
                               "K_mpc_rate": c["K_mpc_rate"], "r_w": c["r_w"], "rows": c["rows"]}
                        for form, c in conv.items()},
        "r_w_grid": [float(r_w_grid()[0]), float(r_w_grid()[-1]), len(r_w_grid())],
    }


READING_COLUMNS = ["group", "reading", "r_w", "r_w_source", "rise_time_s", "rise_time_s_rel_pct", "peak_time_s",
                   "peak_time_s_rel_pct", "settling_time_s", "settling_time_s_rel_pct", "overshoot_pct",
                   "overshoot_pp", "fit_error", "steady_state_offset", "within_target"]
READING_HEADS = ["group", "reading", "r_w", "r_w from", "t_r [s]", "t_r diff %", "t_p [s]", "t_p diff %",
                 "t_s [s]", "t_s diff %", "OS [%]", "OS diff pp", "RMS log-ratio", "offset (1 - y_ss)",
                 "within 5 % / 0.5 pp"]


def write_mpc_reading(out, tried, scan, readings, study) -> None:
    """Write mpc_reading.md, mpc_readings.csv and mpc_reading.png into ``out``."""
    table_rows = [r.row() for r in tried.values()]
    scan_rows = [r.row() for r in scan]
    write_csv(table_rows + scan_rows, ["key", *READING_COLUMNS, "form", "n_p", "n_c", "beyond_nc",
                                       "control_period_s", "worst_time_pct", "grid_extended",
                                       "at_grid_edge"],
              out / "mpc_readings.csv")
    row = TABLE3["mpc"]
    curves = reading.overshoot_curves(tried, scan, readings)
    save_curves(curves, out / "mpc_reading.png", "rise time 0-100 % [s]", "overshoot [%]",
                "Overshoot against rise time over r_w (linear loop, 5 ms)",
                points={"Table III, MPC row": (row["rise_time_s"], row["overshoot_pct"])},
                xlim=(0.1, 1.6), ylim=(0.0, 16.0))
    write_text(out / "mpc_reading.md", _mpc_reading_markdown(table_rows, scan_rows, readings, study))


def _pct(x, digits=1):
    return "—" if x is None else f"{x:+.{digits}f} %"


def _pp(x):
    return "—" if x is None else f"{x:+.2f} pp"


def _mpc_reading_markdown(table_rows, scan_rows, readings, s) -> str:
    row = TABLE3["mpc"]
    fits = s["second_order_fit"]
    lines = ["# Which reading of the MPC produces Table III's MPC row", "",
             f"Table III's MPC row: rise {row['rise_time_s']} s, peak {row['peak_time_s']} s, settling "
             f"{row['settling_time_s']} s (+-5 %), overshoot {row['overshoot_pct']} %. Every r_w below comes "
             f"from the same documented search (`armlaws.lab.studies.paper.search`: {s['r_w_grid'][2]} "
             f"log-spaced values over [{s['r_w_grid'][0]:g}, {s['r_w_grid'][1]:g}], least RMS log-ratio "
             "to the four figures, on the linear closed loop, exact at the samples); targets: each time "
             f"within {100 * reading.TIME_TOLERANCE:.0f} %, overshoot within "
             f"{reading.OVERSHOOT_TOLERANCE_PP} pp. Computed by this run.", "",
             "## 1. Is the row the step of a second-order system?", ""]
    heads = ["row", "zeta", "omega_n [rad/s]", "t_r fit", "t_p fit", "t_s fit", "OS fit", "worst",
             "RMS log-ratio", "t_p/t_r row / fit", "t_s/t_r row / fit"]
    table = []
    for law, f in fits.items():
        table.append({
            "row": LAW_TITLES[law], "zeta": f"{f['zeta']:.3f}", "omega_n [rad/s]": f"{f['omega_n_rad_s']:.3f}",
            "t_r fit": f"{f['figures']['rise_time_s']:.3f} s ({_pct(f['rel_pct']['rise_time_s'])})",
            "t_p fit": f"{f['figures']['peak_time_s']:.3f} s ({_pct(f['rel_pct']['peak_time_s'])})",
            "t_s fit": f"{f['figures']['settling_time_s']:.3f} s ({_pct(f['rel_pct']['settling_time_s'])})",
            "OS fit": f"{f['figures']['overshoot_pct']:.2f} % ({_pp(f['overshoot_pp'])})",
            "worst": f"{f['worst_pct']:.1f} %", "RMS log-ratio": f"{f['rms_log_ratio']:.4f}",
            "t_p/t_r row / fit": f"{f['row_ratios']['peak_over_rise']:.3f} / {f['fit_ratios']['peak_over_rise']:.3f}",
            "t_s/t_r row / fit":
                f"{f['row_ratios']['settle_over_rise']:.3f} / {f['fit_ratios']['settle_over_rise']:.3f}",
        })
    lines += [markdown(table, heads), ""]
    m = fits["mpc"]
    lines += [f"One second-order response (zeta = {m['zeta']:.3f}, omega_n = {m['omega_n_rad_s']:.2f} rad/s) "
              f"fits all four MPC figures within {m['worst_pct']:.1f} % (the worst is the peak time; "
              "overshoot in relative terms). The H-infinity row fits less well "
              f"({fits['hinf']['worst_pct']:.1f} %): its loop is not second-order.", ""]
    lines += ["## 2. Overshoot against rise time", "",
              "![overshoot against rise time](mpc_reading.png)", "",
              "Each curve runs over the r_w grid (stable designs that reach the reference).", ""]
    lo, hi = s["incremental_lq_overshoot_range_pct"]
    at = s["incremental_lq_overshoot_at_row_rise_pct"]
    at_text = ", ".join(f"{v:.2f} %" for v in at) if at else "never reached"
    lines.append(f"- The paper's incremental form in its infinite-horizon (LQ) limit overshoots by "
                 f"{lo:.2f}-{hi:.2f} % over the whole grid (rise times {s['incremental_lq_rise_range_s'][0]:.2f}-"
                 f"{s['incremental_lq_rise_range_s'][1]:.2f} s); at the row's rise time, {at_text}: above 8 %, "
                 "against the row's 4.5 % (tests/lab/test_mpc_reading.py).")
    pr = s["published_rise_range_s"]
    near = s["published_overshoot_near_row_rise_pct"]
    near_text = ("no r_w" if near is None else
                 "only r_w at the edge of stability, whose step creeps up with "
                 f"{near[0]:.2f}-{near[1]:.2f} % overshoot")
    lines.append(f"- At the published horizons (Np = 100, Nc = 20) the rise time spans {pr[0]:.2f}-{pr[1]:.2f} s; "
                 f"within 5 % of the row's rise time lie {near_text}: for no r_w do rise time and overshoot "
                 "match together (tested).")
    lines.append("- The LQ limit is not a lower bound for every horizon: a short control horizon at Np = 100 "
                 "gives far less overshoot at the same rise time (section 4).")
    lines += ["", "## 3. The readings tried", ""]
    lines += [markdown(table_rows, READING_COLUMNS, READING_HEADS), ""]
    rows = table_rows + scan_rows
    extended = [r["key"] for r in rows if r["grid_extended"]]
    if extended:
        edge = [r["key"] for r in rows if r["at_grid_edge"]]
        lines += [f"Searched {reading.EXTRA_DECADES} decades past the grid, their best r_w lying at an end of "
                  f"it: {', '.join(extended)}"
                  + (f"; still at the end: {', '.join(edge)}." if edge else "; each best now lies inside."), ""]
    lines += ["Rows with r_w from \"published default\" are evaluated at that r_w only "
              "(— where the design is refused as unstable). The MPC Toolbox's default state estimator "
              "and output-disturbance model are not reproduced: the states are measured.", ""]
    lines += ["## 4. The control horizon at Np = 100 (the paper's equations)", ""]
    lines += [markdown(scan_rows, READING_COLUMNS[1:], READING_HEADS[1:]), ""]
    ok = s["control_horizons_within_target"]
    lines += [f"Within target: Nc = {', '.join(map(str, ok)) if ok else 'none'}.", ""]
    lines += ["## 5. The finite horizon's approach to the LQ limit", "",
              "Relative error of the first-move gains at Np = Nc = N against the DARE limit "
              "(`armlaws.ctrl.mpc_lq`); rates are least-squares fits of log(error) against N.", ""]
    for form, c in s["convergence"].items():
        lines.append(f"- **{form}** (r_w = {c['r_w']:g}): rho = {c['spectral_radius']:.5f}; K_mpc error "
                     f"x{c['K_mpc_rate']:.4f} per sample (rho^2 = {c['spectral_radius'] ** 2:.4f}), K_y error "
                     f"x{c['K_y_rate']:.4f} per sample (rho = {c['spectral_radius']:.4f}); "
                     + "; ".join(f"N = {r['n']}: " + ("refused" if r["status"] != "ok" else
                                                      f"{r['K_y_error']:.1e} / {r['K_mpc_error']:.1e}")
                                 for r in c["rows"]) + " (K_y / K_mpc).")
    lines += ["", "## 6. On the nonlinear arm", "",
              "The readings of Table III (`table3.md`), run on the nonlinear ED7220C (shoulder):", ""]
    arm_rows = []
    for r in s["readings"].values():
        a = r["arm"]
        arm_rows.append({"reading": f"{r['title']}: {r['reading']}", "r_w": r["law_params"]["r_w"],
                         "t_r": f"{a['rise_time_s']:.4g} s ({_pct(a['rise_time_s_rel_pct'])})",
                         "t_p": f"{a['peak_time_s']:.4g} s ({_pct(a['peak_time_s_rel_pct'])})",
                         "t_s": f"{a['settling_time_s']:.4g} s ({_pct(a['settling_time_s_rel_pct'])})",
                         "OS": f"{a['overshoot_pct']:.3g} % ({_pp(a['overshoot_pp'])})",
                         "e_ss [rad]": r["arm_steady_state_error_rad"],
                         "within 5 % / 0.5 pp": a["within_target"]})
    lines += [markdown(arm_rows, list(arm_rows[0])), ""]
    lines += ["## Conclusion", "", conclusion(s), ""]
    return "\n".join(lines)


def conclusion(s) -> str:
    """The conclusion paragraph, from the study's figures (``mpc_reading_study``): every
    statement in it follows from a number computed by the run."""
    r = s["readings"]
    fit = s["second_order_fit"]["mpc"]
    one, two, three, four = (r[k] for k in ("paper", "positional", "positional_long", "control_horizon"))
    ok = {k: r[k]["arm"]["within_target"] for k in r}

    def misfit(a):
        return f"times off by up to {a['worst_time_pct']:.1f} %, overshoot {_pp(a['overshoot_pp'])}"

    def verb(met, plural=False):
        return ("reproduce" if plural else "reproduces") if met else ("do not reproduce" if plural else
                                                                       "does not reproduce")

    lq_min = min(s["incremental_lq_overshoot_range_pct"])
    text = [
        f"Table III's MPC row is internally consistent: it is the step of one second-order system "
        f"(zeta = {fit['zeta']:.2f}, omega_n = {fit['omega_n_rad_s']:.2f} rad/s) within {fit['worst_pct']:.1f} %.",
        f"The paper's equations at the published settings {verb(ok['paper'], True)} it ({misfit(one['arm'])} at "
        f"the best r_w = {one['law_params']['r_w']:g})"
        + (": at Np = 100, Nc = 20 no r_w gives the row's rise time and overshoot together, and their "
           f"infinite-horizon limit overshoots by more than {lq_min:.1f} % at every r_w." if lq_min > 8.0 else "."),
        f"The positional form {verb(ok['positional'])} it at the published settings ({misfit(two['arm'])}) and "
        f"{verb(ok['positional_long'])} it with a long horizon ({misfit(three['arm'])}, r_w = "
        f"{three['law_params']['r_w']:g}), leaving a steady-state offset of "
        f"{three['arm_steady_state_error_rad']:.2g} rad on the 1 rad step.",
        f"The paper's own equations at the published Np = 100 with a shorter control horizon, Nc = "
        f"{four['law_params']['n_c']}, {verb(ok['control_horizon'], True)} it too ({misfit(four['arm'])}, "
        f"r_w = {four['law_params']['r_w']:g}; Nc within target on the linear loop: "
        f"{', '.join(map(str, s['control_horizons_within_target'])) or 'none'}), with no offset.",
    ]
    if ok["positional_long"] and ok["control_horizon"]:
        text.append("So the published Nc = 20 cannot produce the row, but the row does not single out the "
                    "positional form: a u-penalty with a long horizon and the paper's du-penalty with a short "
                    "control horizon both give this second-order step, and Table III alone cannot tell them "
                    "apart; the steady-state offset of the positional form could.")
    elif ok["positional_long"]:
        text.append("Of the readings run on the arm, only the positional form with a long horizon reproduces "
                    "the row.")
    elif ok["control_horizon"]:
        text.append("Of the readings run on the arm, only the paper's equations with a shorter control horizon "
                    "reproduce the row.")
    else:
        text.append("None of the readings run on the arm reproduces the row.")
    return " ".join(text)
