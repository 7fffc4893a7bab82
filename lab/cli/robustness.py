"""``armlaws robustness --out DIR``: PD, MPC, mpc-qp and H-infinity under the
perturbations of ``sim.robustness.SCENARIOS``, as a table and plots.

Writes ``DIR/robustness.md`` and ``.csv`` (one row per scenario and law:
status, RMS / max / final tracking error, settling time, max |tau| and its
ratio to the limit, samples with a torque or position limit violated, QP
failures), ``DIR/summary.png`` (RMS error per scenario and law) and one
``DIR/<scenario>.png`` per scenario (every joint's angle against the
reference, and |tau| / limit, for every law).
"""

from __future__ import annotations

from pathlib import Path

from armlaws.lab.cli import core as cli


def extend(subparsers, parsers) -> None:
    p = subparsers.add_parser("robustness", help="every law under payload, mass error, friction, "
                              "a torque pulse, encoder noise and tight effort limits")
    p.add_argument("--out", default="robustness", help="output folder (default ./robustness)")
    p.add_argument("--duration", type=float, default=None, help="simulated time [s] (default 6)")
    p.add_argument("--laws", default=None, metavar="LAW,...", help="default pd,mpc,mpc-qp,hinf")
    p.add_argument("--scenarios", default=None, metavar="NAME,...",
                   help="default nominal,payload,links+30,links-30,friction,pulse,encoder,tight")
    p.add_argument("--seed", type=int, default=0, help="seed of the plants' random effects")
    p.add_argument("--no-plots", action="store_true", help="write the table only")
    p.set_defaults(func=cmd_robustness)


def _names(text, default):
    return default if text is None else cli.comma_names(text)


def cmd_robustness(args) -> int:
    from armlaws.ctrl.laws import LAWS as KNOWN
    from armlaws.lab.studies.robustness import DURATION, LAWS, SCENARIOS, scenario, study
    from armlaws.sim.errors import ConfigError

    laws = _names(args.laws, LAWS)
    for law in laws:
        if law not in KNOWN:
            raise ConfigError(f"--laws names {law!r}; expected some of {', '.join(KNOWN)}")
    cases = tuple(scenario(n) for n in _names(args.scenarios, tuple(s.name for s in SCENARIOS)))
    duration = DURATION if args.duration is None else args.duration
    if not duration > 0:
        raise ConfigError(f"--duration {duration} must be positive [s]")
    rows, results = study(laws, cases, duration, seed=args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_table(rows, cases, out)
    names = ["robustness.md", "robustness.csv"]
    if not args.no_plots:
        save_plots(rows, results, cases, laws, out)
        names += ["summary.png"] + [f"{c.name}.png" for c in cases]
    failing = [r for r in rows if r["status"] != "tracks"]
    print(f"wrote {out}/" + ", ".join(names))
    print(f"{len(rows) - len(failing)} of {len(rows)} cases track; "
          + ("; ".join(f"{r['law']} under {r['scenario']}: {r['status']}" for r in failing) or
             "none fails"))
    return 0


def write_table(rows, cases, out: Path) -> None:
    from armlaws.lab.studies.robustness import COLUMNS, STEP
    from armlaws.viz.tables import markdown, write_csv

    write_csv(rows, COLUMNS, out / "robustness.csv")
    keys = ("scenario", "law", "status", "rms_error_rad", "max_error_rad", "final_error_rad",
            "settling_time_s", "max_abs_torque_Nm", "max_torque_ratio", "torque_violations",
            "position_violations", "qp_failures")
    heads = ("scenario", "law", "status", "RMS error [rad]", "max error [rad]", "final error [rad]",
             "settling 5 % [s]", "max abs tau [N m]", "max abs tau / limit", "torque violations",
             "position violations", "QP failures")
    lines = [
        "# Robustness: the laws under plant perturbations",
        "",
        f"ED7220C (wrist roll locked), step {STEP} rad from q = 0, controller on the nominal "
        "model. Violations count control samples where some joint's commanded |tau| exceeds its "
        "(scaled) effort limit, or its angle leaves the URDF limits. `tracks`: every joint ends "
        "within 5 % of its step; `offset`: finite but outside; `failed`: refused or diverged.",
        "",
        "Scenarios: " + "; ".join(f"`{c.name}`: {c.description}" for c in cases) + ".",
        "",
        markdown(rows, list(keys), list(heads), digits=3),
    ]
    (out / "robustness.md").write_text("\n".join(lines))


def save_plots(rows, results, cases, laws, out: Path) -> None:
    import numpy as np
    from armlaws.viz.plots import _pyplot

    plt = _pyplot()

    colors = dict(zip(laws, plt.rcParams["axes.prop_cycle"].by_key()["color"], strict=False))
    fig, ax = plt.subplots(figsize=(10, 4))
    width = 0.8 / max(1, len(laws))
    for i, law in enumerate(laws):
        values = [next(r["rms_error_rad"] for r in rows if r["scenario"] == c.name and r["law"] == law)
                  for c in cases]
        x = np.arange(len(cases)) + i * width
        ax.bar(x, [np.nan if v is None else v for v in values], width, label=law, color=colors[law])
        for xi, v, c in zip(x, values, cases, strict=True):
            status = next(r["status"] for r in rows if r["scenario"] == c.name and r["law"] == law)
            if status != "tracks":
                ax.text(xi, 0 if v is None else v, "x" if status.startswith("failed") else "o",
                        ha="center", va="bottom", fontsize=8)
    ax.set_xticks(np.arange(len(cases)) + 0.4 - width / 2, [c.name for c in cases])
    ax.set_ylabel("RMS tracking error [rad]")
    ax.set_title("RMS error per scenario (o: offset at the end, x: failed)")
    ax.legend(ncol=len(laws))
    fig.tight_layout()
    fig.savefig(out / "summary.png", dpi=110)
    plt.close(fig)

    for case in cases:
        runs = {law: results.get((case.name, law)) for law in laws}
        any_run = next((r for r in runs.values() if r is not None), None)
        if any_run is None:
            continue
        names = any_run.trajectory.joint_names
        fig, axes = plt.subplots(len(names) + 1, 1, figsize=(8, 2.0 * (len(names) + 1)), sharex=True)
        for j, name in enumerate(names):
            axes[j].plot(any_run.trajectory.t, any_run.trajectory.q_ref[:, j], "k--", lw=1, label="q_ref")
            for law, res in runs.items():
                if res is not None and len(res.trajectory):
                    axes[j].plot(res.trajectory.t, res.trajectory.q[:, j], color=colors[law], label=law)
            axes[j].set_ylabel(f"{name} [rad]")
        for law, res in runs.items():
            if res is not None and len(res.trajectory):
                ratio = np.max(np.abs(res.trajectory.tau) / res.robot.limits.effort, axis=1)
                axes[-1].plot(res.trajectory.t, ratio, color=colors[law])
        axes[-1].axhline(1.0, color="r", lw=0.8)
        axes[-1].set_ylabel("max |tau| / limit")
        axes[-1].set_xlabel("t [s]")
        axes[0].legend(ncol=len(laws) + 1, fontsize=7)
        axes[0].set_title(f"{case.name}: {case.description}")
        fig.tight_layout()
        fig.savefig(out / f"{case.name}.png", dpi=90)
        plt.close(fig)


cli.PARSER_EXTENSIONS.append(extend)
