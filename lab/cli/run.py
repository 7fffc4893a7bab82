"""``armlaws run --device twin|serial:PORT|mk4:PORT``: a law on a device, in wall-clock time.

The law, reference, loop, plant and duration options are ``simulate``'s (generated from the same
settings: ``armlaws.lab.cli.simulate``); the device, its command kind, the calibration, the
supervisor's limits and the twin's line are this command's. ``--device twin`` starts a twin
(``armlaws.emu.twin``) in a child process and ends it, whatever happens; the plant
options describe the twin's arm. ``--dry-run`` connects, reads for a second and reports the
state and the rate achieved, commanding nothing. Exit statuses: ``armlaws.hw.runtime
.EXIT_STATUSES`` (docs/hardware.md).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.core.fields import field_names
from armlaws.ctrl.commands.registry import COMMANDS
from armlaws.ctrl.estimators.registry import ESTIMATORS
from armlaws.ctrl.estimators.registry import make as make_estimator
from armlaws.emu.process import DeviceProcess
from armlaws.emu.twin import TwinSettings
from armlaws.hw import runtime
from armlaws.hw.calibration import Calibration
from armlaws.hw.device import KINDS
from armlaws.hw.mk4 import MK4Device, motors_of
from armlaws.hw.serial_device import SerialDevice
from armlaws.hw.supervisor import Supervisor, SupervisorSettings
from armlaws.lab.cli import options, views
from armlaws.lab.cli import simulate as simulate_command
from armlaws.lab.device.law import controller_for
from armlaws.lab.device.logs import result_of, write_device_run
from armlaws.lab.device.twin_of import twin_for
from armlaws.lab.experiment import build_reference, check_per_joint, load_robot
from armlaws.lab.outputs import prepare_file, prepare_folder
from armlaws.sim.actuators.build import actuator
from armlaws.sim.perturbations import scale_effort

REGISTRIES = simulate_command.REGISTRIES
DEVICES = ("twin", "serial:PORT", "mk4:PORT")


def device_spec(text: str) -> tuple:
    """``--device``: ("twin", None), ("serial", PORT) or ("mk4", PORT)."""
    if text == "twin":
        return "twin", None
    kind, sep, port = text.partition(":")
    if sep and kind in ("serial", "mk4") and port.strip():
        return kind, port
    raise ConfigError(f"--device {text!r}: expected one of {', '.join(DEVICES)}")


def _device_type(text: str) -> tuple:
    try:
        return device_spec(text)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_device_arguments(p, defaults=True) -> list:
    """The twin's options (shared with ``armlaws twin``)."""
    p.add_argument("--calibration", default=None, metavar="FILE.toml",
                   help="joint zero, direction and counts per radian per joint (docs/hardware.md)")
    return options.add_settings(p.add_argument_group("twin (its line and faults)"), TwinSettings, ("twin",))


def add_arguments(p) -> None:
    p.add_argument("--device", required=True, type=_device_type, metavar="|".join(DEVICES),
                   help="where the law runs: a twin started for this run, a bridge speaking the wire protocol "
                        "on a serial port, or an ED-MK4 controller on one")
    p.add_argument("--bridge-commands", type=bridge_kinds, default=None, metavar="KIND[,KIND...]",
                   help="serial:PORT: the command kinds the bridge's firmware takes, the first the default "
                        "(torque, voltage, position; default torque)")
    p.add_argument("--dry-run", action="store_true",
                   help="connect, read for 1 s, report the state and the rate achieved; command nothing")
    simulate_command.add_arguments(p)
    twin_opts = add_device_arguments(p)
    sup = options.add_settings(p.add_argument_group("supervisor"), SupervisorSettings, ("supervisor",))
    rt = options.add_settings(p.add_argument_group("runtime"), runtime.RuntimeSettings, ("runtime",))
    p.set_defaults(device_options=twin_opts + sup + rt)


def _settings(args, cls, key):
    data = options.typed(args, args.device_options).get(key, {})
    return cls(**data)


def bridge_kinds(text: str) -> tuple:
    """``--bridge-commands``: command kinds, comma-separated (``armlaws.hw.device.KINDS``)."""
    kinds = tuple(k.strip() for k in text.split(","))
    bad = [k for k in kinds if k not in KINDS]
    if bad or not kinds:
        raise argparse.ArgumentTypeError(f"--bridge-commands {text!r}: expected one or more of {', '.join(KINDS)}, "
                                         "comma-separated")
    return tuple(dict.fromkeys(kinds))


def build_device(spec, joint_names, twin_settings: TwinSettings, bridge=("torque",)):
    nv = len(joint_names)
    kind, port = spec
    if kind != "twin" and not os.path.exists(port):
        raise ConfigError(f"--device {kind}:{port}: no such port")
    if kind == "mk4":
        return MK4Device(port, nv, motors_of(joint_names))
    if kind == "serial":
        return SerialDevice(port, nv, kinds=bridge)
    return None  # the twin's port is known once it started


def device_estimator(exp, given: dict, calibration, period: float):
    """The run's estimator (``armlaws.ctrl.estimators``): the experiment's ``[sensing] estimator``
    when ``given`` (its options or file name one), else the backward difference, at the
    calibration's resolution. A device measures counts, not velocities (no ``true``), and its
    delays are its own (no ``computation_delay``): ConfigError in one line."""
    name = exp.sensing.estimator if "estimator" in given else "backward-difference"
    if name == "true":
        raise ConfigError("--estimator true reads a measured velocity, and a device reports encoder counts only: "
                          f"choose one of {', '.join(n for n in ESTIMATORS.names() if n != 'true')} "
                          "(default on a device: backward-difference)")
    if exp.sensing.computation_delay:
        raise ConfigError(f"--computation-delay {exp.sensing.computation_delay:g} s simulates a delay; on a device "
                          "the delay is the real one (drop the option)")
    params = {k: getattr(exp.sensing, k) for k in field_names(type(exp.sensing))}
    return make_estimator(name, period, calibration.resolution(), **params)


def run(args) -> int:
    exp = simulate_command.experiment_of(args)
    twin_settings = _settings(args, TwinSettings, "twin")
    sup_settings = _settings(args, SupervisorSettings, "supervisor")
    rt_settings = _settings(args, runtime.RuntimeSettings, "runtime")
    robot = load_robot(exp.robot, exp.locked)
    if np.any(np.asarray(exp.effort_scale, dtype=float) != 1.0):
        robot = scale_effort(robot, exp.effort_scale)
    check_per_joint(exp, robot)
    calibration = Calibration.of_robot(robot, args.calibration)
    spec = args.device
    period = exp.loop.control_period
    if args.bridge_commands is not None and spec[0] != "serial":
        shown = spec[0] if spec[1] is None else f"{spec[0]}:{spec[1]}"
        raise ConfigError(f"--bridge-commands is for a bridge on serial:PORT, not --device {shown}")
    device = build_device(spec, robot.joint_names, twin_settings, args.bridge_commands or ("torque",))
    # the twin takes the experiment's command interface (its plant's input is simulate's for it)
    twin_kinds = (exp.sensing.interface,)
    probe = device if device is not None else SerialDevice("twin", robot.nv, twin_settings.baud, twin_kinds, "twin")
    # the command kind is simulate's --command ([sensing] interface) when it is given (option or
    # file), else the device's first: torque on twin and serial, position on mk4
    given = simulate_command.given_data(args).get("sensing", {})
    kind = exp.sensing.interface if "interface" in given else probe.kinds[0]
    probe.check_serves(kind, period)
    estimator = device_estimator(exp, given, calibration, period)
    law_typed = "law" in simulate_command.typed_top(args)
    if kind == "position" and law_typed:
        raise ConfigError(f"--law {exp.law} computes a torque (eq. 10) and {probe.name} takes position set-points "
                          "only: drop --law to send the reference as set-points, or run the law on a torque device")
    reference = build_reference(exp, robot)
    controller = controller_for(exp, robot, reference, kind)
    command, limit = None, None
    if kind == "voltage":  # the law's torque through the inverse motor model, within the supply
        motors = actuator(exp.actuators, robot, exp.loop.physics_dt)
        command, limit = COMMANDS.load("voltage")(motors), motors.V
    supervisor = Supervisor(robot, kind, period, sup_settings, command_limit=limit, calibration=calibration)
    out = Path(args.out)
    prepare_folder(out)
    if args.html is not None:
        prepare_file(args.html)
    twin = None
    try:
        if device is None:
            out.mkdir(parents=True, exist_ok=True)
            twin = DeviceProcess(lambda: twin_for(exp, twin_settings, calibration, log=out / "twin.log"), name="twin")
            device = SerialDevice(twin.port, robot.nv, twin_settings.baud, twin_kinds, name=f"twin ({twin.port})")
        if args.dry_run:
            report = runtime.dry_run(device, calibration, 1.0, period)
            q = ", ".join(f"{j}={x:.4f}" for j, x in zip(robot.joint_names, report["q_rad"], strict=True))
            print(f"{device.name}: q = [{q}] rad, status {report['status']}, {report['reads']} reads at "
                  f"{report['rate_hz']:.0f} Hz (p99 read {report['read_us']['p99'] or 0:.0f} us); nothing commanded")
            return 0
        result = runtime.run(device, controller, reference, exp.duration, period, supervisor, calibration,
                             kind=kind, estimator=estimator, command=command, settings=rt_settings,
                             joint_names=robot.joint_names)
    finally:
        if twin is not None:
            twin.stop()
    info = {"name": device.name, "command": kind, "estimator": estimator.describe(),
            "calibration": calibration.describe()}
    if spec[0] == "twin":
        info["twin"] = {**twin_settings.__dict__, "log": str(out / "twin.log")}
    res = result_of(exp, robot, controller, reference, result, info)
    write_device_run(res, result, out, f"{exp.law if kind == 'torque' else 'set-points'}, {exp.reference} on "
                                       f"{device.name}")
    t = result.timing
    late = t["lateness_us"]
    print(f"wrote {out}/trajectory.csv, metrics.json, timing.json, response.png: {t['periods']} periods at "
          f"{t['achieved_rate_hz'] or 0:.1f} Hz, {t['deadline_misses']} deadline misses, wake-up lateness p50 "
          f"{late['p50'] or 0:.0f} us p99 {late['p99'] or 0:.0f} us")
    views.after_simulate(args, res)  # --html, --meshcat: the run's 3D replay, as simulate's
    if result.status != runtime.EXIT_DONE:
        print(f"armlaws run: stopped: {result.reason} (exit status {result.status}: "
              f"{runtime.EXIT_STATUSES[result.status]})", file=sys.stderr)
    return result.status
