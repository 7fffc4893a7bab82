"""``armlaws robustness --out DIR``: PD, MPC, mpc-qp and H-infinity under the
perturbations of ``armlaws.lab.studies.robustness.SCENARIOS``, as a table and plots.

Writes ``DIR/robustness.md`` and ``.csv`` (one row per scenario and law:
status, RMS / max / final tracking error, settling time, max |tau| and its
ratio to the limit, samples with a torque or position limit violated, QP
failures), ``DIR/summary.png`` (RMS error per scenario and law) and one
``DIR/<scenario>.png`` per scenario (every joint's angle against the
reference, and |tau| / limit, for every law).
"""

from __future__ import annotations

from pathlib import Path

from armlaws.core import stops
from armlaws.core.errors import ConfigError
from armlaws.core.fields import POSITIVE, require
from armlaws.core.io.atomic import write_text
from armlaws.core.parsers import comma_names
from armlaws.core.progress import Progress
from armlaws.core.registry import PluginError
from armlaws.core.threads import check_threads
from armlaws.ctrl.laws import LAWS as KNOWN
from armlaws.lab.batch import batch_size
from armlaws.lab.cli import options, units
from armlaws.lab.outputs import prepare_folder
from armlaws.lab.studies.robustness import (
    COLUMNS,
    DURATION,
    LAWS,
    STEP,
    batched_study,
    scenario,
    scenarios,
    study,
)
from armlaws.sim.perturbations.registry import PERTURBATIONS, plugin, plugin_names
from armlaws.viz.robustness_plots import save_plots
from armlaws.viz.tables import markdown, write_csv

REGISTRIES = (PERTURBATIONS,)  # plug-ins whose failures this command reports (those it imported)


def add_arguments(p) -> None:
    options.add_out(p, "robustness")
    p.add_argument("--duration", type=units.parser_of("s"), default=None, help="simulated time [s] (default 6)")
    # both lists read from the registries (laws; perturbations and actuators: their scenarios)
    p.add_argument("--laws", default=None, metavar="LAW,...",
                   help=f"default {','.join(LAWS)} (the built-in laws; known: {KNOWN.expected()})")
    p.add_argument("--scenarios", default=None, metavar="NAME,...",
                   help=f"default {','.join(s.name for s in scenarios())}")
    p.add_argument("--seed", type=int, default=0, help="seed of the plants' random effects")
    p.add_argument("--no-plots", action="store_true", help="write the table only")
    p.add_argument("--batch", default="auto", metavar="N|auto|off",
                   help="cases sharing a plant model run as batches of up to N in lock-step (auto: up to 256; "
                        "off: one after the other)")
    p.add_argument("--threads", type=int, default=None, metavar="N",
                   help="threads of a batch's parallel dynamics (default: the cores the process may use)")


def add_plugin_arguments(p, argv=None) -> None:
    """``--help`` lists the plug-in perturbations' scenarios too (importing them); a run imports
    only the plug-ins its ``--scenarios`` names."""
    if argv is not None and "-h" not in argv and "--help" not in argv:
        return
    extra = []
    for name in plugin_names():
        try:
            extra += [case.name for case in plugin(name).scenarios]
        except PluginError:
            continue  # listed in one line by the app (REGISTRIES)
    if extra:
        action = p._option_string_actions["--scenarios"]
        action.help += f"; plug-in perturbations' scenarios, by name: {','.join(extra)}"


def _names(option, text, default):
    """A comma-separated list of distinct names (``default`` when the option is not given)."""
    if text is None:
        return default
    names = comma_names(text)
    if not names:
        raise ConfigError(f"{option} is empty; expected one name or more, separated by commas")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ConfigError(f"{option} names {', '.join(map(repr, twice))} more than once")
    return names


def run(args) -> int:
    laws = _names("--laws", args.laws, LAWS)
    for law in laws:
        if law not in KNOWN:
            raise ConfigError(f"--laws names {law!r}; expected some of {KNOWN.expected()}")
    cases = tuple(scenario(n) for n in _names("--scenarios", args.scenarios, tuple(s.name for s in scenarios())))
    duration = require("--duration", DURATION if args.duration is None else args.duration, POSITIVE, "s")
    batch = batch_size(args.batch)
    threads = None if args.threads is None else check_threads(args.threads)
    out = prepare_folder(args.out)  # before any run: a bad folder is refused up front
    with stops.stage("running the cases (nothing written yet)"), \
            Progress(len(laws) * len(cases), "robustness", unit="run") as progress:  # on a terminal only
        if batch is None:
            rows, results = study(laws, cases, duration, seed=args.seed, progress=progress)
            how = "one case after the other"
        else:
            rows, results, how = batched_study(laws, cases, duration, seed=args.seed, batch=batch, threads=threads,
                                               progress=progress)
    print(f"{len(rows)} cases ({len(cases)} scenarios x {len(laws)} laws); {how}")
    with stops.stage(f"writing the table into {out}"):
        write_table(rows, cases, out)
    names = ["robustness.md", "robustness.csv"]
    if not args.no_plots:
        with stops.stage(f"plotting into {out} (the table is written)"):
            save_plots(rows, results, cases, laws, out)
        names += ["summary.png"] + [f"{c.name}.png" for c in cases]
    failing = [r for r in rows if r["status"] != "tracks"]
    print(f"wrote {out}/" + ", ".join(names))
    print(f"{len(rows) - len(failing)} of {len(rows)} cases track; "
          + ("; ".join(f"{r['law']} under {r['scenario']}: {r['status']}" for r in failing) or
             "none fails"))
    return 0


def write_table(rows, cases, out: Path) -> None:
    write_csv(rows, COLUMNS, out / "robustness.csv")
    keys = ("scenario", "law", "status", "rms_error_rad", "max_error_rad", "final_error_rad",
            "settling_time_s", "max_abs_torque_Nm", "max_torque_ratio", "torque_violations",
            "position_violations", "qp_failures", "first_event")
    heads = ("scenario", "law", "status", "RMS error [rad]", "max error [rad]", "final error [rad]",
             "settling 5 % [s]", "max abs tau [N m]", "max abs tau / limit", "torque violations",
             "position violations", "QP failures", "first event of the physical arm")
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
    write_text(out / "robustness.md", "\n".join(lines))
