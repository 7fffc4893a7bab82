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
import dataclasses
import os
import sys
from pathlib import Path

import numpy as np

from armlaws.core import exits, stops
from armlaws.core.errors import ConfigError, OutputError
from armlaws.core.fields import field_info
from armlaws.core.io.atomic import make_folder
from armlaws.ctrl.commands.registry import COMMAND_KINDS
from armlaws.ctrl.commands.registry import kind as command_kind
from armlaws.ctrl.estimators.registry import ESTIMATORS
from armlaws.emu.twin import RECORD, TwinSettings
from armlaws.hw import runtime
from armlaws.hw.calibration import Calibration
from armlaws.hw.device import NOTHING_STARTED
from armlaws.hw.realtime import raise_priority
from armlaws.hw.supervisor import Supervisor, SupervisorSettings
from armlaws.lab import plausibility
from armlaws.lab.cli import options, views
from armlaws.lab.cli import simulate as simulate_command
from armlaws.lab.device import registry as devices
from armlaws.lab.device.contact_record import ContactRecord
from armlaws.lab.device.logs import device_result, write_device_run
from armlaws.lab.experiment import Experiment, build_reference, check_per_joint, controller_stack, load_robot, start_of
from armlaws.lab.folder_lock import folder_lock
from armlaws.lab.outputs import prepare_file, prepare_folder
from armlaws.sim.actuators.build import actuator
from armlaws.sim.contact import gripper, pick_place
from armlaws.sim.perturbations import scale_effort
from armlaws.sim.references.registry import REFERENCES

REGISTRIES = simulate_command.REGISTRIES
add_plugin_arguments = simulate_command.add_plugin_arguments  # the plug-in laws run names, as simulate's
law_named = simulate_command.law_named


def _device_type(text: str) -> tuple:
    try:
        return devices.parse(text)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_device_arguments(p, defaults=True) -> list:
    """The twin's options (shared with ``armlaws twin``)."""
    p.add_argument("--calibration", default=None, metavar="FILE.toml",
                   help="joint zero, direction and counts per radian per joint (docs/hardware.md)")
    return options.add_settings(p.add_argument_group("twin (its line and faults)"), TwinSettings, ("twin",),
                                dest_prefix="twin_")


def add_arguments(p) -> None:
    p.add_argument("--device", required=True, type=_device_type, metavar=devices.usage(),
                   help="where the law runs: a twin started for this run, a bridge speaking the wire protocol "
                        "on a serial port, or an ED-MK4 controller on one")
    p.add_argument("--bridge-commands", type=bridge_kinds, default=None, metavar="KIND[,KIND...]",
                   help="serial:PORT: the command kinds the bridge's firmware takes, the first the default "
                        "(torque, voltage, position; default torque)")
    p.add_argument("--home", action="store_true",
                   help="serial:PORT on the bridge firmware (protocol version 2): home every joint to its limit "
                        "switch first; each count is then 0 at its switch, at the calibration file's switch "
                        "angle where it gives one (else its zero is the count at q = 0 from there; "
                        "docs/firmware.md)")
    p.add_argument("--dry-run", action="store_true",
                   help="connect, read for 1 s, report the state and the rate achieved; command nothing")
    simulate_command.add_arguments(p)
    twin_opts = add_device_arguments(p)
    sup = options.add_settings(p.add_argument_group("supervisor"), SupervisorSettings, ("supervisor",),
                               dest_prefix="supervisor_")
    rt = options.add_settings(p.add_argument_group("runtime"), runtime.RuntimeSettings, ("runtime",),
                              dest_prefix="runtime_")
    p.set_defaults(device_options=twin_opts + sup + rt)


def device_settings(args, cls, key):
    data = options.typed(args, args.device_options).get(key, {})
    return cls(**data)


def home_first(device, period: float, priority: int) -> None:
    """``--home``: connect, enable, home every joint (``SerialDevice.home``), disable and close, so the
    run that follows finds each count zeroed at its switch; DeviceError if the device cannot. The
    homing's polls feed the device's watchdog, so they run at the run loop's ``priority``
    (``SCHED_FIFO``, if granted), as the run does."""
    _, restore = raise_priority(priority)
    device.connect()
    try:
        device.enable(period)
        sample = device.home((1 << device.nv) - 1)
        device.disable()
    finally:
        device.close()
        restore()
    print(f"{device.name}: homed every joint to its switch; counts {[int(c) for c in sample.counts]}")


def bridge_kinds(text: str) -> tuple:
    """``--bridge-commands``: command kinds, comma-separated (``COMMAND_KINDS``)."""
    kinds = tuple(k.strip() for k in text.split(","))
    bad = [k for k in kinds if k not in COMMAND_KINDS]
    if bad or not kinds:
        raise argparse.ArgumentTypeError(f"--bridge-commands {text!r}: expected one or more of "
                                         f"{COMMAND_KINDS.expected()}, comma-separated")
    return tuple(dict.fromkeys(kinds))


def device_sensor(exp, calibration) -> tuple:
    """The device's sensor for the controller stack: its encoders' counts per radian (the
    calibration's) and the experiment's estimator (``with_device_defaults``: the backward
    difference unless the options or file name one)."""
    return 1.0 / np.asarray(calibration.resolution(), dtype=float), exp.sensing.estimator


DEVICE_ESTIMATOR = "backward-difference"  # a device reports counts: the velocity is estimated


def with_device_defaults(given: dict) -> dict:
    """The experiment's tables (``given``: what the options and file set) with a device's own
    defaults where they set none: the estimator (a device reports counts, not velocities) and
    eq. (10) at the samples (a device is commanded once per control period)."""
    sensing, loop = dict(given.get("sensing", {})), dict(given.get("loop", {}))
    sensing.setdefault("estimator", DEVICE_ESTIMATOR)
    loop.setdefault("linearize_at", "control")
    return {**given, "sensing": sensing, "loop": loop}


def _nonzero(value) -> bool:
    return bool(np.any(np.asarray(value, dtype=float) != 0.0))


def refuse_what_a_device_cannot_do(given: dict) -> None:
    """The options ``run`` shares with ``simulate`` that a device cannot honour, refused in one
    line when given (option or file) rather than ignored: eq. (10) between the samples (a device is
    commanded once per period), the contact report (the twin's plant checks no collisions), a
    measured velocity and its noise (a device reports encoder counts only), a simulated computation
    delay (a device's delay is its own). ``--collisions resolve`` (with a table and objects) passes
    here: the twin's plant resolves contacts (``refuse_contacts_off_the_twin``)."""
    loop, plant, sensing = given.get("loop", {}), given.get("plant", {}), given.get("sensing", {})
    if loop.get("linearize_at") == "physics":
        raise ConfigError("--linearize-at physics evaluates eq. (10) between the samples; a device is commanded "
                          "once per control period, with eq. (10) at each sample (--linearize-at control)")
    collisions = plant.get("collisions", "off")
    if collisions not in ("off", "resolve") or "collision_stride" in plant or (
            collisions != "resolve" and {"table_height", "objects"} & set(plant)):
        raise ConfigError("--collisions, --table-height, --object: the contact report is simulate's, and so are the "
                          "objects on the table; a device's plant checks no contacts (drop them, or --collisions off; "
                          "the twin's plant resolves them: --device twin --collisions resolve)")
    if given.get("gripper") is not None:
        raise ConfigError("--gripper: the jaws on any reference are simulate's (--collisions resolve); a device's "
                          "plant has no jaws outside --reference pick-place on the twin, which drives them itself "
                          "(drop it)")
    velocity = [flag for flag, key, set_ in (("--v-noise", "v_noise", _nonzero), ("--v-resolution", "v_resolution",
                                             _nonzero), ("--measure-velocity", "measure_velocity", bool))
                if key in plant and set_(plant[key])]
    if velocity:
        raise ConfigError(f"{', '.join(velocity)}: a device reports encoder counts only, no velocity (its estimator "
                          "makes one from the counts): drop them")
    if sensing.get("estimator") == "true":
        raise ConfigError("--estimator true reads a measured velocity, and a device reports encoder counts only: "
                          f"choose one of {', '.join(n for n in ESTIMATORS.names() if n != 'true')} "
                          f"(default on a device: {DEVICE_ESTIMATOR})")
    if sensing.get("computation_delay"):
        raise ConfigError(f"--computation-delay {sensing['computation_delay']:g} s simulates a delay; on a device "
                          "the delay is the real one (drop the option)")


def refuse_an_unlimited_plant(exp, given: dict) -> None:
    """A plant without torque limits or joint stops (``--plant paper``, ``--no-saturate``,
    ``--joint-limits off|warn``) refused in one line: a device's supervisor clips every command at
    the arm's (scaled) effort limits and stops the run ``--limit-margin`` inside its joints'
    limits, so the plant's own limits are what the run gets whatever it says."""
    plant = given.get("plant", {})
    if not {"preset", "saturation", "joint_limits"} & set(plant):
        return
    if exp.plant.saturation and exp.plant.joint_limits == "enforce":
        return
    typed = [f"--plant {plant['preset']}" if "preset" in plant else None,
             ("--saturate" if plant["saturation"] else "--no-saturate") if "saturation" in plant else None,
             f"--joint-limits {plant['joint_limits']}" if "joint_limits" in plant else None]
    raise ConfigError(f"{', '.join(t for t in typed if t)}: a device's supervisor clips every command at the arm's "
                      "effort limits (--effort-scale) and stops the run --limit-margin inside its joints' limits, "
                      "so a device runs with torque limits and joint stops (saturation on, joint limits enforce)")


def _what_only_an_emulated_arm_has(exp, given: dict) -> list:
    """The experiment-file paths ``given`` sets that describe an emulated arm only, at values other
    than their defaults: its plant effects (friction, payload, disturbances, sensor effects, their
    seed), its start, its physics step and its position servo's settings."""
    effects = exp.plant.effects()  # the built-in ones and the plug-ins exp names
    plant_fields = {name for effect in effects for name, _, _ in field_info(effect.settings_class)} - {"saturation"}
    default_plant, default_exp = type(exp.plant)(), Experiment()  # the default preset (physical: no changes)
    paths = [("plant", k) for k in given.get("plant", {}) if k in plant_fields | {"seed"}
             and getattr(exp.plant, k) != getattr(default_plant, k)]
    if exp.q0 is not None:
        paths.append(("q0",))
    if exp.loop.physics_dt != default_exp.loop.physics_dt:
        paths.append(("loop", "physics_dt"))
    paths += [("sensing", k) for k in given.get("sensing", {}) if k.startswith("servo_")
              and getattr(exp.sensing, k) != getattr(default_exp.sensing, k)]
    return paths


def refuse_what_a_real_arm_ignores(args, exp, given: dict, kind_of_device, shown: str) -> None:
    """On a device that is not an emulation of the experiment's arm (``serial:PORT``, ``mk4:PORT``),
    the options describing an emulated arm (``_what_only_an_emulated_arm_has``) would act on nothing:
    refused in one line, naming them as typed."""
    if kind_of_device.emulated:
        return
    paths = _what_only_an_emulated_arm_has(exp, given)
    if not paths:
        return
    flags = {o.path: o.flag for o in getattr(args, "options", ()) if options.given(args, o)}
    named = [flags.get(p, f"[{p[0]}] {p[1]}" if len(p) == 2 else p[0]) for p in paths]
    one = len(named) == 1
    raise ConfigError(f"{', '.join(named)}: {'describes' if one else 'describe'} the twin's arm (--device twin); "
                      f"on --device {shown} the arm is the real one (drop {'it' if one else 'them'})")


def refuse_contacts_off_the_twin(exp, needs_contact, kind_of_device, shown: str) -> None:
    """``--collisions resolve`` and a task held by contact forces on a device that is not the twin,
    refused in one line: a real arm's contacts are its own, and a bridge or the ED-MK4 has no
    gripper channel (the protocol's GRIP, version 3, is the twin's)."""
    if kind_of_device.emulated:
        return
    if needs_contact:
        raise ConfigError(f"--reference {exp.reference} drives the gripper's jaws on the protocol's GRIP channel, "
                          f"which --device {shown} does not have (the twin has it: --device twin --collisions resolve)")
    if exp.plant.collisions == "resolve":
        raise ConfigError(f"--collisions resolve describes the twin's plant (--device twin); on --device {shown} the "
                          "arm's contacts are the real ones (drop it)")


def gripper_channel(robot, reference) -> tuple:
    """The gripper's opening over time (``opening(t)`` [m], the task's schedule) and its travel [m]
    (both jaws' URDF travel, ``gripper.mechanism``: ConfigError for an arm without the jaws)."""
    jaws = gripper.mechanism(robot).model
    travel = float(sum(jaws.upperPositionLimit[jaws.joints[jaws.getJointId(j)].idx_q] for j in gripper.JAWS))
    return gripper.Opening.from_mm(reference.opening_schedule()).at, travel


def twin_contact(out, result):
    """The twin's contact record at the run's periods (``ContactRecord``), or None when the twin
    left none (it stopped before its outputs went off: its log says why) or an unreadable one
    (one warning line: the run's own files are written all the same)."""
    path = Path(out) / RECORD
    if not path.exists() or not len(result.trajectory):
        return None
    try:
        return ContactRecord.of_run(path, result)
    except ConfigError as exc:
        print(f"armlaws run: warning: {exc}; the run's files have no contact columns", file=sys.stderr)
        return None


def writes_out(args) -> bool:
    """``--dry-run`` writes nothing into ``--out`` (its folder is not claimed)."""
    return not args.dry_run


def run(args) -> int:
    given_all = simulate_command.given_data(args)  # what the options and --config set (read once)
    refuse_what_a_device_cannot_do(given_all)
    exp = simulate_command.experiment_of(args, with_device_defaults(given_all))
    refuse_an_unlimited_plant(exp, given_all)
    needs_contact = REFERENCES.entry(exp.reference).data.get("contact")  # a task held by contact forces
    if needs_contact:  # simulate's own refusal, before the device is looked at
        pick_place.require_resolve(exp.reference, exp.plant.collisions == "resolve")
    # the twin's physics step is the experiment's, as simulate's is
    twin_settings = dataclasses.replace(device_settings(args, TwinSettings, "twin"), physics_dt=exp.loop.physics_dt)
    sup_settings = device_settings(args, SupervisorSettings, "supervisor")
    rt_settings = device_settings(args, runtime.RuntimeSettings, "runtime")
    robot = load_robot(exp.robot, exp.locked)
    if np.any(np.asarray(exp.effort_scale, dtype=float) != 1.0):
        robot = scale_effort(robot, exp.effort_scale)
    check_per_joint(exp, robot)
    calibration = Calibration.of_robot(robot, args.calibration)
    if args.home:  # HOME zeroes each count at its switch: the file's switch angles give the zeros
        calibration = calibration.homed()
    name, port = args.device
    kind_of_device = devices.device_kind(name)
    period = exp.loop.control_period
    if args.bridge_commands is not None and not kind_of_device.declares_kinds:
        shown = name if port is None else f"{name}:{port}"
        bridges = " or ".join(f"{n}:PORT" for n in devices.DEVICES.names() if devices.device_kind(n).declares_kinds)
        raise ConfigError(f"--bridge-commands is for a bridge on {bridges}, not --device {shown}")
    if port is not None and not os.path.exists(port):
        raise ConfigError(f"--device {name}:{port}: no such port")
    refuse_what_a_real_arm_ignores(args, exp, given_all, kind_of_device, name if port is None else f"{name}:{port}")
    refuse_contacts_off_the_twin(exp, needs_contact, kind_of_device, name if port is None else f"{name}:{port}")
    if args.home and not kind_of_device.homes:
        homing = " or ".join(f"{n}:PORT" for n in devices.DEVICES.names() if devices.device_kind(n).homes)
        raise ConfigError(f"--home is for the bridge firmware on {homing}, not --device {name}")
    out = Path(args.out)
    request = devices.DeviceRequest(tuple(robot.joint_names), port, args.bridge_commands, exp, twin_settings,
                                    calibration, out)
    probe = kind_of_device.probe(request)
    # the command kind is simulate's --command ([sensing] interface) when it is given (option or
    # file), else the device's first (torque on a twin and a bridge, position on the MK4)
    given = given_all.get("sensing", {})
    kind = exp.sensing.interface if "interface" in given else probe.kinds[0]
    probe.check_serves(kind, period)
    exp = dataclasses.replace(exp, sensing=dataclasses.replace(exp.sensing, interface=kind))
    request = dataclasses.replace(request, experiment=exp)
    sensor = device_sensor(exp, calibration)
    reference = build_reference(exp, robot)
    # a reference beyond a joint's limit by more than its whole range (an angle meant in degrees) is
    # refused before the device moves, from the arm's nominal start (the arm has stops); the
    # warnings come from the device's own first reading, after the run (lab.device.logs)
    plausibility.before_run(exp, robot, reference, start_of(exp, robot, reference)[0], enforced=True)
    motors = actuator(exp.actuators, robot, exp.loop.physics_dt)
    # the stack simulate steps: eq. (10) around the law, the estimator, the command kind
    stack = controller_stack(exp, robot, reference, motors, sensor=sensor)
    limit = command_kind(kind).command_limit(motors)
    # a task with the gripper's jaws: their opening schedule on the GRIP channel, inside their travel
    opening, travel = gripper_channel(robot, reference) if needs_contact else (None, None)
    supervisor = Supervisor(robot, kind, period, sup_settings, command_limit=limit, calibration=calibration,
                            gripper_travel=travel)
    prepare_folder(out)
    if args.html is not None:
        args.html = prepare_file(args.html)  # symbolic links resolved: written where they lead, as simulate's
    make_folder(out)
    with folder_lock(out, print, owner="run"):  # one run at a time in a folder, as one sweep
        stop, record, ended = (lambda: NOTHING_STARTED), {}, NOTHING_STARTED
        try:
            device, stop, record = kind_of_device.open(request)
            if args.home:
                home_first(device, period, rt_settings.priority)
            if args.dry_run:
                report = runtime.dry_run(device, calibration, 1.0, period)
                q = ", ".join(f"{j}={x:.4f}" for j, x in zip(robot.joint_names, report["q_rad"], strict=True))
                print(f"{device.name}: q = [{q}] rad, status {report['status']}, {report['reads']} reads at "
                      f"{report['rate_hz']:.0f} Hz (p99 read {report['read_us']['p99'] or 0:.0f} us); "
                      "nothing commanded")
                return 0
            result = runtime.run(device, stack, reference, exp.duration, period, supervisor, calibration,
                                 kind=kind, settings=rt_settings, joint_names=robot.joint_names, gripper=opening)
        finally:
            ended = stop()  # an emulator's exit status: 2 when it could not write its log (and why)
        info = {"name": device.name, "command": kind, "estimator": stack.estimator.describe(),
                "calibration": calibration.describe(), **record}
        contact = twin_contact(out, result) if exp.plant.collisions == "resolve" else None
        res = device_result(exp, robot, stack, reference, result, info, contact)
        # a run on a device cannot be made again as a simulation can: a stop signal or Ctrl-C while its
        # files are written is acted on once they are complete (its status, its one line)
        with stops.stage(f"writing the run's files into {out} (they are complete)"), stops.held():
            try:
                write_device_run(res, result, out, f"{exp.law} ({kind} commands), {exp.reference} on {device.name}")
            except OutputError as exc:  # one line for both, when the emulator's log failed too (a full disk)
                if ended.problem is None:
                    raise
                raise OutputError(f"{exc}; and {ended.problem}") from None
        t = result.timing
        late = t["lateness_us"]
        print(f"wrote {out}/trajectory.csv, metrics.json, timing.json, response.png: {t['periods']} periods at "
              f"{t['achieved_rate_hz'] or 0:.1f} Hz, {t['deadline_misses']} deadline misses, wake-up lateness p50 "
              f"{late['p50'] or 0:.0f} us p99 {late['p99'] or 0:.0f} us")
        views.after_simulate(args, res)  # --html, --meshcat: the run's 3D replay, as simulate's
        for line in res.metrics["warnings"]:  # armlaws.lab.plausibility's, as simulate prints them
            print(f"armlaws run: warning: {line}", file=sys.stderr)
        if result.status != runtime.EXIT_DONE:
            print(f"armlaws run: stopped: {result.reason} (exit status {result.status}: "
                  f"{runtime.EXIT_STATUSES[result.status]})", file=sys.stderr)
        elif ended.status == exits.BAD_INPUT:  # the run's files are complete; the emulator's log is not
            if ended.problem is not None:
                print(f"armlaws run: error: {ended.problem}", file=sys.stderr)
            return exits.BAD_INPUT
        return result.status
