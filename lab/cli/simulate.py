"""``armlaws simulate``: one closed loop, its log, metrics and plot, optionally its 3D replay.

The options are generated from the settings fields (``armlaws.lab.cli.options``): the
experiment's (``armlaws.lab.experiment.Experiment``), the loop's, the plant's perturbations'
and every law's (a plug-in law's or perturbation's only when the command line names it, or
``--help``: ``add_plugin_arguments``), so ``--help``, experiment-file keys and error messages
agree with what the code accepts. ``--config EXP.toml`` reads an experiment file
(``armlaws.lab.experiment_file``); options typed on the command line override it, even at their
default value; options not typed do not.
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
from armlaws.sim.perturbations.registry import PERTURBATIONS, owner, plugin, plugin_names
from armlaws.sim.plant_choice import DEFAULT_PLANT, PRESET_FIELD, PRESET_KEY
from armlaws.sim.references.registry import REFERENCES

REGISTRIES = (LAWS, PERTURBATIONS)  # plug-ins whose failures this command reports
LAW_GROUP = "law settings (default: the law's own)"
PLANT_GROUP = ("plant (armlaws.sim.plant_choice) and its perturbations (all off by default but the physical "
               "plant's torque limits, --saturate)")


def _epilog(plugins=()) -> str:
    """The laws and references; a plug-in law not loaded (``plugins``: those loaded) is listed from
    its entry point, without importing it."""
    def line(name):
        entry = LAWS.entry(name)
        if entry.distribution == "armlaws" or name in plugins:
            return f"{name}: {summary(name)}"
        return f"{name}: plug-in law from {entry.distribution} (its options: --law {name} --help)"

    laws = "; ".join(line(n) for n in LAWS.names() if n not in LAWS.broken)
    refs = "; ".join(f"{e.name}: {e.help}" for e in REFERENCES.entries())
    return f"laws: {laws}. references: {refs}."


def add_law_options(group, laws=None, taken=()) -> list:
    """One option per flagged field of the laws ``laws`` (default: the built-in ones); a flag
    several built-in laws share is one option. Defaults are None: a law option not typed leaves
    the law's own default. A plug-in law whose flag is one of ``taken`` (the options already there:
    flag -> whose, a built-in law's, the experiment's) or another plug-in's is refused (``PluginError`` recorded in
    ``LAWS.broken``, naming both; reported in one line) and adds no option."""
    laws = [n for n in LAWS.names() if LAWS.entry(n).distribution == "armlaws"] if laws is None else laws
    shared, owner = {}, dict(taken)
    for law in laws:
        try:
            fields = [(name, meta) for name, _, meta in field_info(settings_class(law)) if meta.get("flag")]
        except PluginError:
            continue  # reported in one line by the app; the built-in laws stay usable
        plugin = LAWS.entry(law).distribution != "armlaws"
        clash = next(((meta["flag"], owner[meta["flag"]]) for _, meta in fields if meta["flag"] in owner), None) \
            if plugin else None
        if clash is not None:
            LAWS.broken[law] = (f"plug-in law {law!r} from {LAWS.entry(law).distribution} is refused: its flag "
                                f"{clash[0]} is already {clash[1]}; rename it in its settings class")
            continue
        for name, meta in fields:
            shared.setdefault(meta["flag"], [name, meta, []])[2].append(law)
            owner.setdefault(meta["flag"], f"the built-in law {law!r}'s" if not plugin else
                             f"plug-in law {law!r}'s (from {LAWS.entry(law).distribution})")
    return [options.add_field(group, name, None, meta, ("law_params", name), default_none=True,
                              help_prefix=f"{', '.join(laws)}: ")
            for name, meta, laws in shared.values()]


def named_plugins(argv) -> list:
    """The plug-in laws a command line names: ``--law NAME`` (or ``--config``'s ``law``); every one
    with ``--help``. Only these are imported (a plug-in's import may cost seconds)."""
    plugins = [n for n in LAWS.names() if LAWS.entry(n).distribution != "armlaws"]
    if "-h" in argv or "--help" in argv:
        return plugins
    law = law_named(argv)
    return [law] if law in plugins else []


def law_named(argv) -> str | None:
    """The law ``argv`` runs: ``--law NAME``, else ``--config``'s ``law`` (None: the default, or unreadable)."""
    law = options.typed_text(argv, "--law")
    config = options.typed_text(argv, "--config")
    if law is None and config is not None:
        try:
            law = read(config).get("law")
        except ConfigError:
            law = None  # the command reads the file again and says what is wrong with it
    return law


def _short(text) -> str:
    text = " ".join(str(text or "").split())
    return text if len(text) <= 60 else text[:57] + "..."


def _listing(argv) -> bool:
    """Whether the command line lists every option (``--help``; ``argv`` None: a parser for all)."""
    return argv is None or "-h" in argv or "--help" in argv


def named_perturbations(argv, taken=()) -> list:
    """The plug-in perturbations a command line names: an option in a plug-in's room
    (``armlaws.sim.perturbations.registry.owner``: ``--bias``, ``--bias-hold``) that is none of the
    options ``taken``; every one with ``--help``. Nothing is imported."""
    installed = plugin_names()
    if _listing(argv):
        return list(installed)
    named = {owner(token.split("=", 1)[0]) for token in argv
             if token.startswith("--") and token.split("=", 1)[0] not in taken}
    return [n for n in installed if n in named]


def _group(p, title: str):
    return next((g for g in p._action_groups if g.title == title), None) or p.add_argument_group(title)


def add_perturbation_options(p, argv=None, title: str = PLANT_GROUP) -> list:
    """The options of the plug-in perturbations ``argv`` names (``named_perturbations``), imported now,
    in the group ``title``; their values go under ``[plant]``. A named plug-in that cannot be loaded,
    breaks the contract or has a flag another option has is refused (``PluginError``, naming both
    for a clash, recorded in ``PERTURBATIONS.broken``): one line when the command line names it, a
    warning (the app's) under ``--help``. A misspelled option's "did you mean" (the app's) offers
    the plug-ins not imported by name (``flag_hints``)."""
    p.set_defaults(flag_hints=[f"--{n.replace('_', '-')}" for n in plugin_names()])
    added = []
    for name in named_perturbations(argv, p._option_string_actions):
        try:
            fields = [(n, d, meta) for n, d, meta in field_info(plugin(name).settings_class) if meta.get("flag")]
            clash = next((meta["flag"] for _, _, meta in fields if meta["flag"] in p._option_string_actions), None)
            if clash is not None:
                message = (f"plug-in perturbation {name!r} from {PERTURBATIONS.entry(name).distribution} is refused: "
                           f"its flag {clash} is already {_owner_of(p, clash)}; rename it in its settings class")
                PERTURBATIONS.broken[name] = message
                raise PluginError(message)
        except PluginError:
            if _listing(argv):
                continue
            raise
        group, owners = _group(p, title), dict(p.get_default("flag_owners") or {})
        for n, default, meta in fields:
            added.append(options.add_field(group, n, default, meta, ("plant", n)))
            owners[meta["flag"]] = f"plug-in perturbation {name!r}'s (from {PERTURBATIONS.entry(name).distribution})"
        p.set_defaults(flag_owners=owners)
    return added


def _owner_of(p, flag: str) -> str:
    """Whose option ``flag`` of ``p`` is, for a refusal: a plug-in perturbation's, else the built-in option."""
    owners = p.get_default("flag_owners") or {}
    return owners.get(flag) or f"the built-in option {flag} ({_short(p._option_string_actions[flag].help)})"


def add_plugin_arguments(p, argv=None) -> None:
    """The options of the plug-in perturbations and laws ``argv`` names (every one when ``argv`` is
    None), after the built-in ones (``add_arguments``): called by the app before it parses."""
    added = add_perturbation_options(p, argv)
    if added:
        p.set_defaults(options=p.get_default("options") + added)
    plugins = named_plugins(argv) if argv is not None else \
        [n for n in LAWS.names() if LAWS.entry(n).distribution != "armlaws"]
    if not plugins:
        return
    group = _group(p, LAW_GROUP)
    taken = {flag: _owner_of(p, flag) for flag in p._option_string_actions if flag.startswith("--")}
    added = add_law_options(group, plugins, taken)
    p.epilog = _epilog(plugins)
    p.set_defaults(options=p.get_default("options") + added, law_options=p.get_default("law_options") + added)


def add_arguments(p) -> None:
    p.epilog = _epilog()
    p.add_argument("--config", default=None, metavar="EXP.toml",
                   help="experiment file (TOML, see docs/guide/physical-arm.md); command-line options override it")
    options.add_out(p, "out")
    opts = options.add_settings(p.add_argument_group("experiment"), Experiment)
    opts += options.add_settings(p.add_argument_group("loop"), LoopSettings, ("loop",))
    plant = p.add_argument_group(PLANT_GROUP)
    opts.append(options.add_field(plant, "plant_preset", DEFAULT_PLANT, PRESET_FIELD.metadata, ("plant", PRESET_KEY)))
    opts += options.add_settings(plant, PlantSettings, ("plant",))
    opts += options.add_settings(p.add_argument_group("sensing: estimator, computation delay, command "
                                                      "(default: today's controller)"), SensingSettings, ("sensing",))
    law_opts = add_law_options(p.add_argument_group(LAW_GROUP))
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


def experiment_of(args, data=None):
    """The experiment the command line describes: ``--config`` with the typed options on top (``data``:
    those tables, when the caller read them already)."""
    data = given_data(args) if data is None else data
    _check_law_options(args, data)
    return experiment_from_dict(data, source=args.config)


def pace(factor) -> str:
    """`` (N x real time)`` for the last line of a run: whole above 10, two digits below (0.22x);
    empty when the run took no measurable time (factor None)."""
    if factor is None:
        return ""
    return f" ({factor:.0f}x real time)" if factor >= 10 else f" ({factor:.2g}x real time)"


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
    print(f"wrote {out}/trajectory.csv, metrics.json, response.png{source}{pace(result.metrics['real_time_factor'])}")
    for line in result.events:  # the physical arm's first events: one line each
        print(f"armlaws simulate: {line}", file=sys.stderr)
    with stops.stage(f"showing the run (its files in {out} are written)"):
        views.after_simulate(args, result)
    if result.error is not None:
        raise result.error
    # armlaws.lab.plausibility's lines (in metrics.json either way), once the command succeeded: a run
    # that diverged or was stopped, or a view that failed, says so in its one line
    for line in result.metrics["warnings"]:
        print(f"armlaws simulate: warning: {line}", file=sys.stderr)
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
