"""The ``armlaws`` command line: parse, call the packages, write files.

Every ``ArmlawsError`` (bad input, a refused design, a diverged run) becomes
one line on stderr and exit status 2; a diverged run still writes what it
logged.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from armlaws.sim.errors import ArmlawsError, ConfigError

EXIT_BAD_INPUT = 2


def _floats(text: str):
    """'1.0' -> 1.0, '1,0.5,0,0' -> [1.0, 0.5, 0.0, 0.0] (per joint)."""
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number or a comma-separated list") from None
    return values[0] if len(values) == 1 else values


def comma_names(text: str) -> tuple:
    """'a, b,' -> ('a', 'b'); '' -> () (e.g. --lock '' locks nothing)."""
    return tuple(x.strip() for x in text.split(",") if x.strip())


def add_simulation_arguments(p: argparse.ArgumentParser) -> None:
    """Options shared by every command that runs an experiment."""
    p.add_argument("--robot", default=None, metavar="URDF|NAME[@TIP]",
                   help="URDF path or robot name, e.g. ur5, panda, kinova (`armlaws robots` "
                        "lists them; default: the bundled ED7220C)")
    p.add_argument("--lock", type=comma_names, default=None, metavar="JOINT,...",
                   help="joints to lock, replacing the automatic choice (default: ED7220C "
                        "wrist_roll, as the paper; another arm's fingers and off-chain joints; "
                        "'' locks none)")
    p.add_argument("--control-period", type=float, default=0.005, metavar="S",
                   help="control period [s] (default 0.005, the paper's)")
    p.add_argument("--physics-dt", type=float, default=0.001, metavar="S",
                   help="physics step [s], must divide the control period (default 0.001)")
    p.add_argument("--linearize-at", choices=("physics", "control"), default="physics",
                   help="where eq. (10) is evaluated (default physics: exact between samples)")


def add_law_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--law", default="pd", help="auxiliary law: pd, mpc, hinf (default pd)")
    p.add_argument("--kp", type=_floats, default=None, help="PD: kp [1/s^2] (default 24)")
    p.add_argument("--kd", type=_floats, default=None, help="PD: kd [s] (default 7)")
    p.add_argument("--np", dest="n_p", type=int, default=None,
                   help="MPC: prediction horizon Np [samples] (default 100)")
    p.add_argument("--nc", dest="n_c", type=int, default=None,
                   help="MPC: control horizon Nc [samples] (default 20)")
    p.add_argument("--rw", dest="r_w", type=float, default=None, help="MPC: weight r_w of R_bar = r_w I")
    p.add_argument("--wu", type=float, default=None, help="H-infinity: W_u (default 0.01, eq. 17)")


LAW_OPTIONS = {"pd": ("kp", "kd"), "mpc": ("n_p", "n_c", "r_w"), "hinf": ("wu",)}


def law_params(args) -> dict:
    """The law parameters given on the command line; ConfigError for another law's."""
    given = {k: getattr(args, k) for opts in LAW_OPTIONS.values() for k in opts
             if getattr(args, k, None) is not None}
    own = set(LAW_OPTIONS.get(args.law, ()))
    foreign = sorted(set(given) - own)
    if foreign and args.law in LAW_OPTIONS:
        flags = ", ".join("--" + {"n_p": "np", "n_c": "nc", "r_w": "rw"}.get(k, k) for k in foreign)
        verb = "does" if len(foreign) == 1 else "do"
        raise ConfigError(f"{flags} {verb} not apply to --law {args.law}")
    return given


def experiment_from_args(args):
    from armlaws.lab.experiment import Experiment
    from armlaws.sim.loop import LoopSettings

    loop = LoopSettings(control_period=args.control_period, physics_dt=args.physics_dt,
                        linearize_at=args.linearize_at)
    extra = {}
    for fields in EXPERIMENT_FIELDS:
        extra.update(fields(args))
    return Experiment(
        law=args.law, law_params=law_params(args), reference=args.reference,
        amplitude=args.amplitude, slope=args.slope, frequency=args.frequency,
        duration=args.duration, robot=args.robot,
        locked=args.lock, loop=loop, **extra,
    )


# Functions (args) -> dict of further Experiment fields, set by the options an
# extension adds (e.g. viz.cmd_task: task, feedforward, preview).
EXPERIMENT_FIELDS = []


def write_run(result, out: Path, title: str = "") -> None:
    """trajectory.csv, metrics.json and response.png of a result, in out/."""
    from armlaws.sim.references.joint import TASK_REFERENCES
    from armlaws.viz.plots import save_response

    out.mkdir(parents=True, exist_ok=True)
    result.trajectory.to_csv(out / "trajectory.csv")
    (out / "metrics.json").write_text(json.dumps(result.metrics, indent=2) + "\n")
    if len(result.trajectory):
        # a task-space reference adds the tool-path panel (c)
        task = result.experiment.reference in TASK_REFERENCES
        save_response(result.trajectory, out / "response.png", title,
                      tool_path=result.tool_path if task else None)


def cmd_simulate(args) -> int:
    return run_and_write(args, experiment_from_args(args))


def run_and_write(args, exp, source: str = "") -> int:
    """Run ``exp``, write its files into ``args.out``, run the hooks; re-raise a divergence
    after the files are written. ``source`` names where the experiment came from."""
    from armlaws.lab.experiment import run

    result = run(exp)
    out = Path(args.out)
    write_run(result, out, f"{exp.law}, {exp.reference}")
    print(f"wrote {out}/trajectory.csv, metrics.json, response.png{source} "
          f"({result.metrics['real_time_factor'] or 0:.0f}x real time)")
    for hook in SIMULATE_HOOKS:
        hook(args, result)
    if result.error is not None:
        raise result.error
    return 0


# Functions (args, result) run after ``simulate`` wrote its files, e.g. the
# meshcat view; registered by the modules that provide them.
SIMULATE_HOOKS = []


def build_parser() -> argparse.ArgumentParser:
    # No abbreviations: ``given_on_command_line`` matches option strings exactly.
    parser = OneLineErrors(prog="armlaws", description="Control laws on articulated arms",
                           allow_abbrev=False)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser = _no_abbrev(sub.add_parser)

    sim = sub.add_parser("simulate", help="simulate one closed loop and write its log, metrics and plot")
    add_law_arguments(sim)
    sim.add_argument("--reference", default="step", help="step, ramp or sine (default step)")
    sim.add_argument("--amplitude", type=_floats, default=1.0,
                     help="step height / sine amplitude [rad], one value or one per joint (default 1.0)")
    sim.add_argument("--slope", type=_floats, default=0.2, help="ramp slope [rad/s] (default 0.2)")
    sim.add_argument("--frequency", type=float, default=0.1, help="sine frequency [Hz] (default 0.1)")
    sim.add_argument("--duration", type=float, default=8.0, help="simulated time [s] (default 8)")
    sim.add_argument("--out", default="out", help="output folder (default ./out)")
    add_simulation_arguments(sim)
    sim.set_defaults(func=cmd_simulate)
    for extend in PARSER_EXTENSIONS:
        extend(sub, {"simulate": sim})
    return parser


# Functions (subparsers, parsers) adding commands or options; see viz/commands.py.
PARSER_EXTENSIONS = []


class OneLineErrors(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (and exit status 2), like ours."""

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def _no_abbrev(add_parser):
    def add(*args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        return add_parser(*args, **kwargs)

    return add


def given_on_command_line(args, parser, dest: str) -> bool:
    """Whether option ``dest`` of ``parser`` was typed on the command line (even with its
    default value), as opposed to left at its default. Needs ``args.argv`` (set by ``main``)."""
    argv = getattr(args, "argv", None)
    if argv is None:  # parsed elsewhere: fall back to comparing with the default
        value = getattr(args, dest, None)
        return value is not None and value != parser.get_default(dest)
    for action in parser._actions:
        if action.dest == dest and action.option_strings:
            return any(tok == opt or tok.startswith(opt + "=") for tok in argv for opt in action.option_strings)
    return False


def main(argv=None) -> int:
    import armlaws.lab.cli.commands  # noqa: F401  (registers the other commands)

    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    args.argv = argv
    try:
        return args.func(args)
    except ArmlawsError as exc:
        print(f"armlaws {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"armlaws {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
