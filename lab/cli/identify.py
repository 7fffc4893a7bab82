"""``armlaws identify LOG --out DIR``: the arm's parameters from one of its runs.

LOG is a run folder of ``armlaws simulate --out`` or its ``trajectory.csv`` (or any CSV with
``t``, ``q_<joint>`` or ``counts_<joint>``, and ``tau_<joint>``: ``armlaws.sim.identification.log``).
Writes ``DIR/parameters.toml`` (the identified parameter file ``--model`` reads) and
``DIR/identification.json`` (the base parameters, their standard deviations, each joint's
torque NRMSE). A log that cannot identify the model is one line and exit status 2; a fit that
fails writes nothing. ``armlaws identify --study --out DIR`` runs the identification study
(``armlaws.lab.studies.identification``) instead.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from armlaws.lab.cli import options
from armlaws.lab.experiment import comma_names, load_robot
from armlaws.lab.outputs import prepare_folder
from armlaws.sim.errors import ConfigError
from armlaws.sim.identification import parameters_file
from armlaws.sim.identification.filtering import FilterSettings
from armlaws.sim.identification.fit import FitSettings
from armlaws.sim.identification.log import read_log
from armlaws.sim.identification.regressor import RegressorSettings
from armlaws.sim.identification.workflow import identify
from armlaws.sim.io import strict_json
from armlaws.sim.io.atomic import write_text


def add_arguments(p) -> None:
    p.add_argument("log", nargs="?", default=None, metavar="LOG",
                   help="a run folder (armlaws simulate --out) or its trajectory.csv")
    p.add_argument("--out", default="identified", help="output folder (default ./identified)")
    p.add_argument("--robot", default=None, metavar="URDF|NAME", help="the arm of the log (default the ED7220C)")
    p.add_argument("--lock", default=None, metavar="JOINT,...", type=comma_names,
                   help="joints locked in the model (default: as simulate)")
    p.add_argument("--counts-per-rad", default=None, type=options.floats, metavar="C[,C...]",
                   help="encoder counts per radian, for counts_<joint> columns [counts/rad]")
    p.add_argument("--coulomb-speed", default=RegressorSettings().coulomb_speed, type=float, metavar="RAD_S",
                   help="v_s of the Coulomb column sat(q'/v_s) (0: sign) [rad/s]")
    p.add_argument("--study", action="store_true",
                   help="run the identification study on the simulated ED7220C instead (writes identification.md)")
    p.add_argument("--quick", action="store_true", help="--study: shorter runs (a check, not the figures)")
    opts = options.add_settings(p.add_argument_group("filter"), FilterSettings, ("filter",))
    opts += options.add_settings(p.add_argument_group("fit"), FitSettings, ("fit",))
    p.set_defaults(options=opts)


def _settings(args):
    typed = options.typed(args, args.options)
    return FilterSettings(**typed.get("filter", {})), FitSettings(**typed.get("fit", {})), \
        RegressorSettings(coulomb_speed=args.coulomb_speed)


def summary(fit) -> dict:
    """JSON-ready figures of a fit."""
    base = fit.base
    return {
        "joints": fit.joint_names,
        "samples": fit.samples,
        "torque_nrmse": dict(zip(fit.joint_names, fit.nrmse.tolist(), strict=True)),
        "residual_std_Nm": dict(zip(fit.joint_names, fit.sigma.tolist(), strict=True)),
        "realizable": fit.realizable,
        "consistency_cuts": fit.cuts,
        "base_parameters": [{"name": n, "value": float(v), "std": float(s), "consistent": float(c),
                             "unit": base.unit(k), "combination": comb}
                            for k, (n, v, s, c, comb) in enumerate(zip(base.base_names(), fit.values, fit.std,
                                                                       fit.consistent_values, base.combinations(),
                                                                       strict=True))],
    }


def run(args) -> int:
    filter_settings, fit_settings, regressor_settings = _settings(args)
    out = prepare_folder(args.out)
    if args.study:
        if args.log is not None:
            raise ConfigError("--study runs on the simulated arm; it takes no LOG")
        from armlaws.lab.studies import identification  # the study's runs: only when asked for

        for line in identification.write_study(out, quick=args.quick):
            print(line)
        return 0
    if args.log is None:
        raise ConfigError("LOG is missing: a run folder or its trajectory.csv (or --study)")
    robot = load_robot(args.robot, args.lock)
    log = read_log(args.log, robot.joint_names, args.counts_per_rad)
    if log.kind != "torque":
        raise ConfigError(f"{log.path}: a voltage log (voltage_<joint> columns); identify reads torque logs "
                          "(tau_<joint>) for now")
    fit = identify(robot, log.t, log.q, log.command, filter_settings, fit_settings, regressor_settings)
    if not np.all(np.isfinite(fit.standard)):
        raise ConfigError("the fit produced non-finite parameters; nothing written")
    params = parameters_file.from_standard(fit.standard, robot.joint_names, robot.name, f"armlaws identify {log.path}",
                                           fit.coulomb_speed,
                                           {"fit": {"torque_nrmse": fit.nrmse.tolist(), "samples": fit.samples,
                                                    "realizable": fit.realizable}})
    out.mkdir(parents=True, exist_ok=True)
    files = [parameters_file.write(params, Path(out) / "parameters.toml"),
             write_text(Path(out) / "identification.json", strict_json.dumps(summary(fit), indent=2) + "\n")]
    print(f"identified {fit.base.size} base parameters of {robot.name} from {fit.samples} samples of {log.path}")
    print("torque NRMSE per joint: " + ", ".join(f"{j} {100 * e:.2f} %"
                                                 for j, e in zip(fit.joint_names, fit.nrmse, strict=True)))
    print("wrote " + ", ".join(str(f) for f in files))
    return 0
