"""``armlaws simulate``: one closed loop, its log, metrics and plot, optionally its 3D replay.

The options are generated from the settings fields (``armlaws.lab.cli.options``): the
experiment's (``armlaws.lab.experiment.Experiment``), the loop's, the plant's perturbations'
and every law's, so ``--help``, experiment-file keys and error messages agree with what the
code accepts. ``--config EXP.toml`` reads an experiment file (``armlaws.lab.experiment_file``);
options typed on the command line override it, even at their default value; options not typed
do not.
"""

from __future__ import annotations

import sys
from pathlib import Path

from armlaws.core import stops
from armlaws.core.errors import ConfigError
from armlaws.core.fields import field_info
from armlaws.core.registry import PluginError
from armlaws.ctrl.laws import LAWS, parameters, settings_class, summary
from armlaws.lab import experiment
from armlaws.lab.cli import options, views
from armlaws.lab.experiment import Experiment
from armlaws.lab.experiment_file import experiment_from_dict, merge, read
from armlaws.lab.outputs import prepare_file, prepare_folder, write_run
from armlaws.lab.sensing import SensingSettings
from armlaws.sim import plant_choice
from armlaws.sim.loop import LoopSettings
from armlaws.sim.model.resolve import resolve
from armlaws.sim.perturbations import PlantSettings
from armlaws.sim.perturbations.registry import PERTURBATIONS
from armlaws.sim.plant_choice import DEFAULT_PLANT, PRESET_FIELD, PRESET_KEY
from armlaws.sim.references.registry import REFERENCES

REGISTRIES = (LAWS, PERTURBATIONS)  # plug-ins whose failures this command reports


def _epilog() -> str:
    laws = "; ".join(f"{n}: {summary(n)}" for n in LAWS.names(loadable=True))
    refs = "; ".join(f"{e.name}: {e.help}" for e in REFERENCES.entries())
    return f"laws: {laws}. references: {refs}."


def add_law_options(group) -> list:
    """One option per flagged field of every law's settings; a flag several laws share is one
    option. Defaults are None: a law option not typed leaves the law's own default."""
    shared = {}
    for law in LAWS.names(loadable=True):
        try:
            fields = field_info(settings_class(law))
        except PluginError:
            continue  # reported in one line by the app; the built-in laws stay usable
        for name, _, meta in fields:
            if meta.get("flag"):
                shared.setdefault(meta["flag"], [name, meta, []])[2].append(law)
    return [options.add_field(group, name, None, meta, ("law_params", name), default_none=True,
                              help_prefix=f"{', '.join(laws)}: ")
            for name, meta, laws in shared.values()]


def add_arguments(p) -> None:
    p.epilog = _epilog()
    p.add_argument("--config", default=None, metavar="EXP.toml",
                   help="experiment file (TOML, see docs/guide/physical-arm.md); command-line options override it")
    p.add_argument("--out", default="out", help="output folder (default ./out)")
    opts = options.add_settings(p.add_argument_group("experiment"), Experiment)
    opts += options.add_settings(p.add_argument_group("loop"), LoopSettings, ("loop",))
    plant = p.add_argument_group("plant (armlaws.sim.plant_choice) and its perturbations (all off by default "
                                 "but the physical plant's torque limits, --saturate)")
    opts.append(options.add_field(plant, "plant_preset", DEFAULT_PLANT, PRESET_FIELD.metadata, ("plant", PRESET_KEY)))
    opts += options.add_settings(plant, PlantSettings, ("plant",))
    opts += options.add_settings(p.add_argument_group("sensing: estimator, computation delay, command "
                                                      "(default: today's controller)"), SensingSettings, ("sensing",))
    law_opts = add_law_options(p.add_argument_group("law settings (default: the law's own)"))
    views.add_simulate_arguments(p)
    p.set_defaults(options=opts + law_opts, law_options=law_opts)


def _check_law_options(args, data: dict) -> None:
    """ConfigError for law options the experiment's law does not take."""
    law = data.get("law", "pd")
    if not isinstance(law, str) or law not in LAWS:
        return  # the experiment refuses the name itself, listing the laws
    own = set(parameters(law))
    foreign = [o.flag for o in args.law_options if options.given(args, o) and o.dest not in own]
    if foreign:
        verb = "does" if len(foreign) == 1 else "do"
        where = f"--law {law}" if args.config is None or "law" in typed_top(args) else \
            f"law {law!r} of {args.config}"
        raise ConfigError(f"{', '.join(foreign)} {verb} not apply to {where}")


def typed_top(args) -> dict:
    return options.typed(args, [o for o in args.options if len(o.path) == 1])


def given_data(args) -> dict:
    """What the command line sets, as an experiment file's tables: ``--config`` with the typed options on top."""
    return merge(read(args.config) if args.config else {}, options.typed(args, args.options))


def experiment_of(args):
    """The experiment the command line describes: ``--config`` with the typed options on top."""
    data = given_data(args)
    _check_law_options(args, data)
    return experiment_from_dict(data, source=args.config)


def run_and_write(args, exp) -> int:
    """Run ``exp``, write its files into ``args.out``, show it if asked; re-raise a divergence
    after the files are written."""
    if exp.robot is not None:
        with stops.stage(f"loading the robot {exp.robot}"):
            for line in resolve(exp.robot, lock=exp.locked).notes():
                print(line)
    with stops.stage("running the experiment (nothing written yet)"):
        result = experiment.run(exp)
    start = result.metrics["start"]
    print(f"{plant_choice.describe(exp.plant)}; start {_rounded(start['q0_rad'])} rad ({start['source']})")
    out = Path(args.out)
    with stops.stage(f"writing the run's files into {out}"):
        write_run(result, out, f"{exp.law}, {exp.reference}")
    source = f" from {args.config}" if args.config else ""
    print(f"wrote {out}/trajectory.csv, metrics.json, response.png{source} "
          f"({result.metrics['real_time_factor'] or 0:.0f}x real time)")
    for line in result.events:  # the physical arm's first events: one line each
        print(f"armlaws simulate: {line}", file=sys.stderr)
    with stops.stage(f"showing the run (its files in {out} are written)"):
        views.after_simulate(args, result)
    if result.error is not None:
        raise result.error
    return 0


def _rounded(q) -> str:
    return "[" + ", ".join(f"{x:.4g}" for x in q) + "]"


def run(args) -> int:
    with stops.stage("reading the experiment"):
        exp = experiment_of(args)
    args.out = prepare_folder(args.out)  # before the run: a bad folder costs no simulation time
    if args.html is not None:
        args.html = prepare_file(args.html)  # symbolic links resolved: written where they lead
    return run_and_write(args, exp)
