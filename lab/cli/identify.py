"""``armlaws identify LOG --out DIR``: the arm's parameters from one of its runs.

LOG is a run folder of ``armlaws simulate --out`` or its ``trajectory.csv`` (or any CSV with
``t``, ``q_<joint>`` or ``counts_<joint>``, and ``tau_<joint>``: ``armlaws.ident.log``;
with ``voltage_<joint>`` instead of ``tau_<joint>`` the motor gains are identified too,
``armlaws.ident.voltage``).
Writes ``DIR/parameters.toml`` (the identified parameter file ``--model`` reads) and
``DIR/identification.json`` (the base parameters, their standard deviations, each joint's
torque NRMSE). A log that cannot identify the model is one line and exit status 2; a fit that
fails writes nothing. ``armlaws identify --excite --out DIR`` designs an excitation trajectory
(``DIR/excitation.toml``, a reference file a run follows); ``armlaws identify --study --out DIR``
runs the identification study (``armlaws.lab.studies.identification``).
"""

from __future__ import annotations

from pathlib import Path

from armlaws.core.errors import ConfigError
from armlaws.core.fields import POSITIVE, Integer, require
from armlaws.core.io import strict_json
from armlaws.core.io.atomic import write_text
from armlaws.core.parsers import comma_names
from armlaws.core.progress import Progress
from armlaws.ident import excitation, parameters_file
from armlaws.ident.excitation import ExcitationSettings
from armlaws.ident.filtering import FilterSettings
from armlaws.ident.fit import FitSettings
from armlaws.ident.log import read_log
from armlaws.ident.regressor import RegressorSettings
from armlaws.ident.workflow import identify, identify_voltage
from armlaws.lab.cli import options, units
from armlaws.lab.experiment import load_robot
from armlaws.lab.outputs import prepare_folder
from armlaws.lab.studies import identification
from armlaws.sim.actuators.build import actuator


def add_arguments(p) -> None:
    p.add_argument("log", nargs="?", default=None, metavar="LOG",
                   help="a run folder (armlaws simulate --out) or its trajectory.csv")
    options.add_out(p, "identified")
    p.add_argument("--robot", default=None, metavar="URDF|NAME", help="the arm of the log (default the ED7220C)")
    p.add_argument("--lock", default=None, metavar="JOINT,...", type=comma_names,
                   help="joints locked in the model (default: as simulate)")
    p.add_argument("--counts-per-rad", default=None, type=options.floats, metavar="C[,C...]",
                   help="encoder counts per radian, for counts_<joint> columns [counts/rad]")
    p.add_argument("--coulomb-speed", default=RegressorSettings().coulomb_speed, type=units.parser_of("rad/s"),
                   metavar="RAD_S",
                   help="v_s of the Coulomb column sat(q'/v_s) (0: sign) [rad/s]")
    p.add_argument("--gain-reference", default=None, type=float, metavar="N_M_PER_V",
                   help="a voltage log: K = N eta k_t / R of the first joint, which fixes the scale (default: the "
                        "robot parameter file's motor) [N m/V]")
    p.add_argument("--study", action="store_true",
                   help="run the identification study on the simulated ED7220C instead (writes identification.md)")
    p.add_argument("--quick", action="store_true", help="--study: shorter step runs (a check, not the figures)")
    p.add_argument("--redesign", action="store_true",
                   help="--study: design the excitation and validation trajectories again (minutes) instead of "
                        "following the shipped ones")
    p.add_argument("--excite", action="store_true",
                   help="design an excitation trajectory for --robot and write DIR/excitation.toml (a reference "
                        "file: reference = \"excitation\", task = FILE)")
    p.add_argument("--iterations", type=int, default=ExcitationSettings().iterations, metavar="N",
                   help=f"--excite: optimizer iterations (default {ExcitationSettings().iterations})")
    opts = options.add_settings(p.add_argument_group("filter"), FilterSettings, ("filter",))
    opts += options.add_settings(p.add_argument_group("fit"), FitSettings, ("fit",))
    p.set_defaults(options=opts)


def _settings(args):
    typed = options.typed(args, args.options)
    return FilterSettings(**typed.get("filter", {})), FitSettings(**typed.get("fit", {})), \
        RegressorSettings(coulomb_speed=args.coulomb_speed)


def _motor_gain(robot) -> float:
    """K = N eta k_t / R [N m/V] of the first joint's motor, from the robot parameter file's [actuators]."""
    motors = actuator("robot", robot, 0.001)
    if motors is None or not hasattr(motors, "motors"):
        raise ConfigError(f"{robot.name} has no DC motor data ([actuators]); give --gain-reference for a voltage log")
    m = motors.motors[0]
    return m.gear_ratio * m.efficiency * m.torque_constant / m.resistance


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
    if args.gain_reference is not None:
        require("--gain-reference", args.gain_reference, POSITIVE, "N m/V")
    require("--iterations", args.iterations, Integer(lo=0, hi=100000), "1")
    out = prepare_folder(args.out)
    if args.study or args.excite:
        if args.log is not None:
            raise ConfigError(f"{'--study' if args.study else '--excite'} takes no LOG")
        if args.study and args.excite:
            raise ConfigError("--study and --excite are two commands; give one")
    if args.study:
        with Progress(len(identification.STAGES), "identify --study") as progress:  # a bar on a terminal only
            lines = identification.write_study(out, quick=args.quick, redesign=args.redesign, progress=progress)
        for line in lines:
            print(line)
        return 0
    if args.excite:
        robot = load_robot(args.robot, args.lock)
        with Progress(args.iterations, "identify --excite", unit="iteration") as progress:
            design = excitation.design(robot, ExcitationSettings(iterations=args.iterations), regressor_settings,
                                       progress=progress)
        path = excitation.write(design, Path(out) / "excitation.toml", robot.name)
        print(f"excitation of {robot.name}: condition number {design.start_condition_number:.3g} -> "
              f"{design.condition_number:.3g} in {design.iterations} iteration{'' if design.iterations == 1 else 's'}"
              + (f", shrunk {design.shrunk} times to clear contacts" if design.shrunk else ""))
        print(f"wrote {path}")
        return 0
    if args.log is None:
        raise ConfigError("LOG is missing: a run folder or its trajectory.csv (or --study)")
    robot = load_robot(args.robot, args.lock)
    log = read_log(args.log, robot.joint_names, args.counts_per_rad)
    extra = {}
    if log.in_volts:
        gain = args.gain_reference if args.gain_reference is not None else _motor_gain(robot)
        vfit = identify_voltage(robot, log.t, log.q, log.command, gain, 0, filter_settings, fit_settings,
                                regressor_settings)
        fit = vfit.torque
        extra["motors"] = {"gain_N_m_per_V": vfit.gains.tolist(), "gain_std": vfit.gains_std.tolist(),
                           "reference_joint": robot.joint_names[0],
                           "note": "viscous = friction plus back-EMF damping K k_e N (one log cannot tell them apart)"}
    else:
        fit = identify(robot, log.t, log.q, log.command, filter_settings, fit_settings, regressor_settings)
    params = parameters_file.from_standard(fit.standard, robot.joint_names, robot.name, f"armlaws identify {log.path}",
                                           fit.coulomb_speed,
                                           {"fit": {"torque_nrmse": fit.nrmse.tolist(), "samples": fit.samples,
                                                    "realizable": fit.realizable}, **extra})
    out.mkdir(parents=True, exist_ok=True)
    files = [parameters_file.write(params, Path(out) / "parameters.toml"),
             write_text(Path(out) / "identification.json",
                        strict_json.dumps({**summary(fit), **extra}, indent=2) + "\n")]
    print(f"identified {fit.base.size} base parameters of {robot.name} from {fit.samples} samples of {log.path}")
    print("torque NRMSE per joint: " + ", ".join(f"{j} {100 * e:.2f} %"
                                                 for j, e in zip(fit.joint_names, fit.nrmse, strict=True)))
    if not fit.realizable:
        print("the least-squares base parameters are not physically consistent: the file has the nearest "
              "consistent ones (identification.json: value and consistent)")
    print("wrote " + ", ".join(str(f) for f in files))
    return 0
