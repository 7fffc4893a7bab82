"""``armlaws simulate`` options for constraints, perturbations and experiment files.

- ``--config EXP.toml``: the experiment as a TOML file (``sim.config``); options
  given on the command line override it, even when typed with its default
  value (an option not typed does not);
- mpc-qp: ``--solver`` (any installed qpsolvers backend), ``--rate-limit``;
- ``--effort-scale``: factor on the URDF effort limits (the constraint of
  mpc-qp, ``--saturate`` and ``effort_limit_Nm`` in metrics.json);
- plant perturbations (``sim.perturbations``, all off by default): ``--saturate``,
  ``--viscous``, ``--coulomb``, ``--payload``, ``--link-mass-scale``,
  ``--disturbance``, ``--q-noise``, ``--v-noise``, ``--q-resolution``,
  ``--v-resolution``, ``--seed``.
"""

from __future__ import annotations

import argparse

from armlaws.lab.cli import core as cli

# simulate option -> experiment-file key (a dotted key lives in a table)
CORE_KEYS = {
    "law": "law", "reference": "reference", "amplitude": "amplitude", "slope": "slope",
    "frequency": "frequency", "duration": "duration", "robot": "robot", "lock": "locked",
    "control_period": "loop.control_period", "physics_dt": "loop.physics_dt",
    "linearize_at": "loop.linearize_at", "effort_scale": "effort_scale",
}
PLANT_OPTIONS = ("saturation", "viscous", "coulomb", "payload", "payload_frame", "link_mass_scale",
                 "disturbances", "q_noise", "v_noise", "q_resolution", "v_resolution", "seed")
MPC_QP_OPTIONS = ("n_p", "n_c", "r_w", "solver", "rate_limit")


def _disturbance(text: str) -> dict:
    """KIND:JOINTS:START:DURATION:MAGNITUDE[:BANDWIDTH], JOINTS 'all' or names joined by '+'."""
    parts = text.split(":")
    if len(parts) not in (5, 6):
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected KIND:JOINTS:START:DURATION:MAGNITUDE[:BANDWIDTH], "
            "e.g. pulse:shoulder:1.0:0.1:5 or noise:all:0:8:0.2:5")
    kind, joints = parts[0], parts[1]
    try:
        numbers = [float(x) for x in parts[2:]]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: START, DURATION, MAGNITUDE and BANDWIDTH "
                                         "must be numbers") from None
    out = {"kind": kind, "joints": () if joints in ("", "all") else tuple(joints.split("+")),
           "start": numbers[0], "duration": numbers[1], "magnitude": numbers[2]}
    if len(numbers) == 4:
        out["bandwidth"] = numbers[3]
    return out


def extend(subparsers, parsers) -> None:
    p = parsers["simulate"]
    g = p.add_argument_group("constraints, perturbations and experiment files")
    try:
        g.add_argument("--config", default=None, metavar="EXP.toml",
                       help="experiment file (TOML, see README); command-line options override it")
    except argparse.ArgumentError:
        pass  # defined by another extension: the same file, read as an experiment here
    g.add_argument("--solver", default=None, help="mpc-qp: qpsolvers backend (default proxqp)")
    g.add_argument("--rate-limit", dest="rate_limit", type=float, default=None, metavar="RAD_S",
                   help="mpc-qp: bound on |du_c| / T [rad/s] (default none)")
    g.add_argument("--effort-scale", dest="effort_scale", type=cli._floats, default=1.0,
                   metavar="F[,F...]", help="factor on the URDF effort limits, one or per joint")
    g.add_argument("--saturate", dest="saturation", action="store_true",
                   help="plant: clip torque at the (scaled) effort limits")
    g.add_argument("--viscous", type=cli._floats, default=0.0, metavar="B[,B...]",
                   help="plant: viscous friction [N m s/rad]")
    g.add_argument("--coulomb", type=cli._floats, default=0.0, metavar="F[,F...]",
                   help="plant: Coulomb friction [N m]")
    g.add_argument("--payload", type=float, default=0.0, metavar="KG",
                   help="plant: point mass at --payload-frame [kg]")
    g.add_argument("--payload-frame", dest="payload_frame", default="tool", metavar="FRAME",
                   help="frame carrying the payload (default tool)")
    g.add_argument("--link-mass-scale", dest="link_mass_scale", type=cli._floats, default=1.0,
                   metavar="S[,S...]", help="plant: factor on link masses and inertias")
    g.add_argument("--disturbance", dest="disturbances", type=_disturbance, action="append",
                   default=None, metavar="KIND:JOINTS:START:DUR:MAG[:BW]",
                   help="plant: torque step|pulse|noise [s, s, N m, Hz]; repeatable")
    g.add_argument("--q-noise", dest="q_noise", type=cli._floats, default=0.0, metavar="RAD",
                   help="encoder position noise (std) [rad]")
    g.add_argument("--v-noise", dest="v_noise", type=cli._floats, default=0.0, metavar="RAD_S",
                   help="velocity noise (std) [rad/s]")
    g.add_argument("--q-resolution", dest="q_resolution", type=float, default=0.0, metavar="RAD",
                   help="encoder quantum [rad] (default none)")
    g.add_argument("--v-resolution", dest="v_resolution", type=float, default=0.0, metavar="RAD_S",
                   help="velocity quantum [rad/s] (default none)")
    g.add_argument("--seed", type=int, default=0, help="seed of the plant's random effects (default 0)")
    _run_config_files(p)


def _plant_options(args, parser=None) -> dict:
    """The PlantSettings fields given on the command line (with ``parser``: typed, whatever
    the value; without: set away from their defaults)."""
    from armlaws.sim.perturbations import PlantSettings

    defaults = PlantSettings()
    out = {}
    for k in PLANT_OPTIONS:
        value = getattr(args, k, None)
        given = (cli.given_on_command_line(args, parser, k) if parser is not None
                 else value is not None and value != getattr(defaults, k))
        if given and value is not None:
            out[k] = tuple(value) if k == "disturbances" else value
    return out


def fields(args) -> dict:
    """Experiment fields of these options (``cli.EXPERIMENT_FIELDS``; runs without --config)."""
    from armlaws.sim.perturbations import PlantSettings

    return {"effort_scale": getattr(args, "effort_scale", 1.0),
            "plant": PlantSettings(**_plant_options(args))}


def overrides(args, parser) -> dict:
    """The experiment-file keys set on the command line, as a nested dict."""
    from armlaws.lab.experiment import Experiment

    out: dict = {}
    for dest, key in CORE_KEYS.items():
        if cli.given_on_command_line(args, parser, dest):
            table, _, name = key.rpartition(".")
            (out.setdefault(table, {}) if table else out)[name] = getattr(args, dest)
    law_options = {k for opts in cli.LAW_OPTIONS.values() for k in opts}
    params = {k: getattr(args, k) for k in sorted(law_options) if getattr(args, k, None) is not None}
    if params:
        out["law_params"] = params
    plant = _plant_options(args, parser)
    if plant:
        out["plant"] = plant
    defaults = Experiment()
    for other in cli.EXPERIMENT_FIELDS:
        if other is fields:
            continue
        for name, value in other(args).items():
            if value != getattr(defaults, name, None):
                out[name] = value
    return out


def _run_config_files(parser) -> None:
    """simulate with --config: the file, then the command line, then as ``cli.cmd_simulate``."""
    previous = parser.get_default("func")

    def func(args):
        if getattr(args, "config", None) is None:
            return previous(args)
        from armlaws.lab.experiment_file import load_experiment

        exp = load_experiment(args.config, overrides(args, parser))
        args.law, args.reference = exp.law, exp.reference  # what the hooks read
        return cli.run_and_write(args, exp, f" from {args.config}")

    parser.set_defaults(func=func)


cli.LAW_OPTIONS.setdefault("mpc-qp", MPC_QP_OPTIONS)
cli.PARSER_EXTENSIONS.append(extend)
cli.EXPERIMENT_FIELDS.append(fields)
