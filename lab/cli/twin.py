"""``armlaws twin``: start a twin (``armlaws.emu.twin``) in the foreground, print its port.

Another process (``armlaws run --device serial:PORT``, a test, a firmware author's own host
code) then opens the port. It runs until Ctrl-C, SIGTERM or ``--for`` seconds. ``--command``
says which kind of COMMAND it takes (torque by default; voltage drives its motors, position
set-points its own servo, with the ``--servo-*`` settings), as ``simulate --command`` would.
``--firmware ELF`` runs the bridge firmware on an emulated ATmega2560 behind the port instead
(``armlaws.emu.firmware``): it takes voltage and position commands, as the real bridge does.
"""

from __future__ import annotations

import sys

from armlaws.core import exits
from armlaws.core.fields import Number, field_info, require
from armlaws.emu.process import serve
from armlaws.emu.twin import TwinSettings
from armlaws.hw.calibration import Calibration
from armlaws.lab.cli import options
from armlaws.lab.cli.run import add_device_arguments, device_settings
from armlaws.lab.cli.simulate import add_perturbation_options
from armlaws.lab.device.firmware_of import firmware_twin_for
from armlaws.lab.device.twin_of import twin_for
from armlaws.lab.experiment import Experiment, load_robot
from armlaws.lab.experiment_file import experiment_from_dict
from armlaws.lab.outputs import prepare_file
from armlaws.lab.sensing import SensingSettings
from armlaws.sim.perturbations import PlantSettings
from armlaws.sim.perturbations.registry import PERTURBATIONS

REGISTRIES = (PERTURBATIONS,)  # plug-ins whose failures this command reports (those it imported)
PLANT_GROUP = "plant perturbations (all off by default)"
ARM_FIELDS = ("robot", "locked", "q0", "actuators", "effort_scale")  # the experiment's fields a twin takes
SENSING_FIELDS = ("interface", "servo_bandwidth", "servo_damping", "servo_integral", "servo_period")


def add_plugin_arguments(p, argv=None) -> None:
    """The options of the plug-in perturbations ``argv`` names (all when None), as ``simulate``'s."""
    added = add_perturbation_options(p, argv, PLANT_GROUP)
    if added:
        p.set_defaults(options=p.get_default("options") + added)


def add_arguments(p) -> None:
    p.add_argument("--for", dest="seconds", type=float, default=None, metavar="S",
                   help="end after this many seconds (default: at Ctrl-C or SIGTERM)")
    p.add_argument("--log", default=None, metavar="FILE", help="the twin's log (default: none)")
    p.add_argument("--firmware", default=None, metavar="ELF",
                   help="the bridge firmware's ELF (make -C firmware: firmware/build/bridge.elf) on an emulated "
                        "ATmega2560 in place of the twin's protocol, driving the arm's motors (voltage and "
                        "position commands)")
    skip = [n for n, _, _ in field_info(Experiment) if n not in ARM_FIELDS]
    opts = options.add_settings(p.add_argument_group("the arm"), Experiment, skip=skip)
    opts += options.add_settings(p.add_argument_group(PLANT_GROUP), PlantSettings, ("plant",))
    skip = [n for n, _, _ in field_info(SensingSettings) if n not in SENSING_FIELDS]
    opts += options.add_settings(p.add_argument_group("the command it takes"), SensingSettings, ("sensing",),
                                 skip=skip)
    twin_opts = add_device_arguments(p)
    p.set_defaults(options=opts, device_options=twin_opts)


def run(args) -> int:
    if args.seconds is not None:
        require("--for", args.seconds, Number(lo=0.0, lo_open=True), "s")
    exp = experiment_from_dict(options.typed(args, args.options))
    settings = device_settings(args, TwinSettings, "twin")
    robot = load_robot(exp.robot, exp.locked)
    calibration = Calibration.of_robot(robot, args.calibration)
    if args.log is not None:  # the same output checks as every other output (links, folders, names)
        args.log = prepare_file(args.log, "--log")
    if args.firmware is not None:
        twin = firmware_twin_for(exp, args.firmware, settings, calibration, log=args.log)
        what = f"firmware {args.firmware} on an emulated ATmega2560, voltage and position"
    else:
        twin = twin_for(exp, settings, calibration, log=args.log)
        what = twin.kind
    status = serve(twin, lambda port: print(f"twin: {port} ({settings.baud} bit/s, {twin.nv} joints, {what} "
                                               "commands); Ctrl-C to stop", flush=True), args.seconds)
    if status is None:
        return 0
    if status == exits.BAD_INPUT:  # its log could not be written; it said so in one line and served on
        return status
    log = "its log complete" if twin.log_error is None else "its log cut short (the line above)"
    print(f"armlaws twin: stopped by {exits.MEANINGS[status]}; its outputs are off and {log}", file=sys.stderr)
    return status
