"""The physical-arm study as ``armlaws reproduce`` writes it: ``physical_arm.md``, ``.csv`` and
``.png`` and its facts (``armlaws.lab.studies.physical_arm`` runs it; ``physical_arm`` here is a
registered study, ``armlaws.lab.studies.registry``)."""

from __future__ import annotations

from armlaws.core.io.atomic import write_text
from armlaws.lab.studies import physical_arm as arm
from armlaws.lab.studies.study import LAW_TITLES, Context, Written
from armlaws.viz.physical_arm_plot import save_physical_arm
from armlaws.viz.tables import markdown, write_csv


def physical_arm(ctx: Context) -> Written:
    """Table III's step with stops, collisions and motors, alone and together."""
    out = ctx.out
    physical = arm.study(ctx.cache)
    keys = ["law", "config", "joint", *arm.FIGURES, "first_event"]
    write_csv(physical["rows"], keys, out / "physical_arm.csv")
    heads = ["law", "model of the arm", "joint", "t_r [s]", "t_p [s]", "t_s [s]", "OS [%]", "first event"]
    configs = "; ".join(f"`{name}`" for name in arm.CONFIGS)
    lines = ["# Table III's step on the physical arm", "",
             "The paper's plant (`paper`) has no joint stops, no contacts and ideal torque sources. The same "
             f"step (1 rad on every joint) with each part of the ED7220C as modelled, alone and together ({configs}; "
             "`collisions` reports contacts, the trajectory after one is the contact-free one: no contact forces "
             "are modelled; `torque`: each joint's torque clipped at its URDF effort limit; `motors`: the "
             "parameter file's estimated DC motors, eq. (10) aware of their armature, their envelope in place "
             "of the effort limits; `all`: stops, collisions and motors). Figures as Table III's (README); '—' "
             "where a joint never reaches its reference.", ""]
    for law in arm.LAWS:
        lines += [f"## {LAW_TITLES[law]}", "", markdown([r for r in physical["rows"] if r["law"] == law], keys,
                                                        heads, digits=4)]
    lines += ["## First events", ""]
    for (law, config), event in physical["events"].items():
        lines.append(f"- {LAW_TITLES[law]}, `{config}`: {'none' if event is None else event.text()}")
    lines += ["", "## Largest feasible step", "",
              "The largest step on all joints at once that runs on the whole model (`all`) with no event, by "
              f"bisection on (0, 1] rad ({arm.SEARCH_ITERATIONS} steps):", ""]
    for law, s in physical["search"].items():
        limit = f"; at {s['infeasible_rad']:.4f} rad: {s['limiting_event']}" if s["infeasible_rad"] else ""
        lines.append(f"- {LAW_TITLES[law]}: {s['feasible_rad']:.4f} rad{limit}")
    write_text(out / "physical_arm.md", "\n".join(lines) + "\n")
    save_physical_arm(physical["results"], physical["events"], out / "physical_arm.png", LAW_TITLES)
    p = {
        "paper_step_feasible": physical["paper_step_feasible"],
        "first_events": {f"{law}/{config}": None if e is None else {"kind": e.kind, "time_s": e.time, "where": e.where}
                         for (law, config), e in physical["events"].items()},
        "largest_feasible_step_rad": {law: s["feasible_rad"] for law, s in physical["search"].items()},
        "limiting_event": {law: s["limiting_event"] for law, s in physical["search"].items()},
    }
    feasible = [LAW_TITLES[law] for law, ok in p["paper_step_feasible"].items() if ok]
    line = ("Table III and Figures 2-5 above run the paper's idealized plant: joint limits off (the 1 rad "
            "step holds the shoulder 0.39 rad past its +35 deg travel, 0.47 rad at the MPC's peak), no contacts, "
            "ideal torque sources. "
            + (f"The paper's step is feasible on the ED7220C as modelled for {', '.join(feasible)} only. " if feasible
               else "The paper's step is not feasible on the ED7220C as modelled, for either law: ")
            + "; ".join(f"{LAW_TITLES[law]} first meets a {e['kind']} ({e['where']}) at t = {e['time_s']:.3f} s"
                        for law in LAW_TITLES if (e := p["first_events"][f"{law}/all"]) is not None)
            + ". The largest step on all joints at once that is: "
            + "; ".join(f"{LAW_TITLES[law]} {p['largest_feasible_step_rad'][law]:.3f} rad (limited by "
                        f"{p['limiting_event'][law]})" for law in LAW_TITLES if p["limiting_event"][law])
            + " (`physical_arm.md`).")
    return Written(["physical_arm.csv", "physical_arm.md", "physical_arm.png"], {"physical_arm": p},
                   "The paper's plant and the physical arm", [line])
