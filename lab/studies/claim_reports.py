"""The studies of the paper's claims as ``armlaws reproduce`` writes them: the Np / Nc horizons,
W_u, and eq. (10) with the torque held (``armlaws.lab.studies.claims`` runs them; each function
here is a registered study, ``armlaws.lab.studies.registry``)."""

from __future__ import annotations

import numpy as np

from armlaws.core.io.atomic import write_text
from armlaws.lab.studies.claims import STUDY_KEYS, held_torque_comparison, horizon_study, wu_study
from armlaws.lab.studies.study import CLAIMS, LAW_TITLES, Context, Written
from armlaws.viz.plots import save_lines
from armlaws.viz.tables import fmt, markdown, write_csv


def horizons(ctx: Context) -> Written:
    """MPC step against Np at Nc = 20 and against Nc at Np = 100 (r_w fixed)."""
    out = ctx.out
    result = horizon_study(ctx.step("mpc"), cache=ctx.cache)
    cols = ["n_p", "n_c", *STUDY_KEYS, "status"]
    for axis in ("np", "nc"):
        write_csv(result[axis], cols, out / f"horizon_{axis}.csv")
    text = "# MPC horizons (shoulder step, r_w fixed)\n\n## Np at Nc = 20\n\n" + markdown(
        result["np"], cols) + "\n## Nc at Np = 100\n\n" + markdown(result["nc"], cols)
    write_text(out / "horizons.md", text)
    for axis, label in (("np", "Np (Nc = 20)"), ("nc", "Nc (Np = 100)")):
        rows = result[axis]
        save_lines([r["n_p" if axis == "np" else "n_c"] for r in rows], {
            "overshoot [%]": [r.get("overshoot_pct") for r in rows],
            "settling time 5 % [s] x10": [None if r.get("settling_time_5pct_s") is None
                                          else 10 * r["settling_time_5pct_s"] for r in rows],
        }, out / f"horizon_{axis}.png", label, "value", f"MPC step against {label}")
    np_rows = [r for r in result["np"] if r["status"] == "ok"]
    os_np = [r["overshoot_pct"] for r in np_rows]
    facts = {
        "overshoot_vs_np": [(r["n_p"], r["overshoot_pct"]) for r in np_rows],
        "overshoot_falls_with_np": bool(np.all(np.diff(os_np) <= 0)) if len(os_np) > 1 else None,
        "refused_np": [r["n_p"] for r in result["np"] if r["status"] != "ok"],
    }
    shown = ", ".join(f"Np={n}: {fmt(v, 3)} %" for n, v in facts["overshoot_vs_np"])
    falls = {True: "holds", False: "does not hold monotonically", None: "untested"}[facts["overshoot_falls_with_np"]]
    line = (f"- A larger prediction window reduces MPC overshoot (Nc = 20, r_w fixed): {shown}: **{falls}**."
            + (f" Np = {', '.join(map(str, facts['refused_np']))} gave unstable designs and were refused."
               if facts["refused_np"] else ""))
    files = ["horizon_np.csv", "horizon_nc.csv", "horizons.md", "horizon_np.png", "horizon_nc.png"]
    return Written(files, facts, CLAIMS, [line])


def wu(ctx: Context) -> Written:
    """H-infinity step and gamma against W_u (W_p of eq. 17 kept)."""
    out = ctx.out
    rows = wu_study(ctx.step("hinf"), cache=ctx.cache)
    cols = ["wu", "gamma", *STUDY_KEYS, "status"]
    write_csv(rows, cols, out / "wu_study.csv")
    write_text(out / "wu_study.md", "# H-infinity: W_u study (W_p of eq. 17)\n\n" + markdown(rows, cols))
    save_lines([r["wu"] for r in rows], {
        "rise time 0-100 % [s]": [r.get("rise_time_0_100_s") for r in rows],
        "overshoot [%]": [r.get("overshoot_pct") for r in rows],
    }, out / "wu_study.png", "W_u", "value", "H-infinity step against W_u", logx=True)
    facts = {"wu": [(r["wu"], r.get("rise_time_0_100_s"), r.get("overshoot_pct"), r.get("steady_state_error_rad"),
                     r.get("gamma")) for r in rows]}
    shown = "; ".join(f"W_u={w}: t_r {fmt(tr, 3)} s, OS {fmt(os_, 3)} %, e_ss {fmt(e, 2)} rad"
                      for w, tr, os_, e, _ in facts["wu"])
    gammas = sorted({round(g, 4) for *_, g in facts["wu"] if g is not None})
    line = (f"- \"W_u = 0.01 is a good choice\" (a judgement, not a testable claim): {shown} "
            f"(t_r '—': the step never reaches the reference). gamma is {', '.join(map(str, gammas))} "
            "throughout: W_p(inf) = 0.95 and S -> 1 at high frequency bound it from below. "
            "See `wu_study.md`.")
    return Written(["wu_study.csv", "wu_study.md", "wu_study.png"], facts, CLAIMS, [line])


def held_torque(ctx: Context) -> Written:
    """Table III's step per joint with eq. (10) at every physics step and held at the control period."""
    out = ctx.out
    held = held_torque_comparison({law: ctx.step(law) for law in ("hinf", "mpc")}, cache=ctx.cache)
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
    spread = {}
    for law, modes in held.items():
        rise = [m["rise_time_0_100_s"] for m in modes["control"].values() if m["rise_time_0_100_s"] is not None]
        spread[law] = (max(rise) - min(rise)) if rise else None
    facts = {"held_rise_spread_s": spread, "held_metrics": {law: modes["control"] for law, modes in held.items()}}
    line = ("With the torque of eq. (10) held over each 5 ms period, as a digital torque controller "
            "would, the joints no longer respond alike: the 0-100 % rise times spread over "
            + ", ".join(f"{fmt(v, 3)} s for {LAW_TITLES[k]}" for k, v in spread.items() if v is not None)
            + " (`held_torque.md`).")
    return Written(["held_torque.csv", "held_torque.md"], facts, "What the idealized setting hides", [line])
