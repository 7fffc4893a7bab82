"""The twin of an experiment: its robot, plant and command interface built as ``simulate`` builds
them, behind the wire protocol (``armlaws.emu.twin.Twin``)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from armlaws.emu.process import DeviceProcess
from armlaws.emu.twin import RECORD, Twin, TwinSettings
from armlaws.hw.calibration import Calibration
from armlaws.hw.device import DeviceKind
from armlaws.hw.serial_device import SerialDevice
from armlaws.lab import experiment, sensing
from armlaws.sim import plant_choice
from armlaws.sim.actuators.build import actuator
from armlaws.sim.contact import pick_place
from armlaws.sim.perturbations import scale_effort
from armlaws.sim.perturbations.registry import PERTURBATIONS
from armlaws.sim.references.pick_place import PickPlace


def twin_for(exp, settings: TwinSettings | None = None, calibration=None, log=None, record=None) -> Twin:
    """The twin of experiment ``exp`` (``armlaws.lab.experiment.Experiment``): its robot, effort
    scale, plant settings (``exp.plant``: with ``collisions = "resolve"`` its contact step, table
    and objects), actuators, start and command interface (``[sensing] interface``: the kind of
    COMMAND it takes), as ``simulate`` would build them (``settings`` default: ``TwinSettings()``);
    a pick-and-place task's block and the gripper's jaws as ``armlaws.lab.experiment.prepare``
    adds them (``pick_place.equip``), the jaws on the protocol's GRIP channel. ``record``: the
    contact record's file (``armlaws.emu.twin``; default ``twin_contact.npz`` beside ``log``)."""
    settings = settings or TwinSettings()
    robot = experiment.load_robot(exp.robot, exp.locked)
    if np.any(np.asarray(exp.effort_scale, dtype=float) != 1.0):
        robot = scale_effort(robot, exp.effort_scale)
    motors = actuator(exp.actuators, robot, settings.physics_dt)
    reference = experiment.build_reference(exp, robot)
    q0, _ = experiment.start_of(exp, robot, reference)
    calibration = calibration or Calibration.of_robot(robot)
    # the arm's own servo (a position device) reads the encoders the twin reports
    servo_counts = 1.0 / calibration.resolution()
    plant_settings = exp.plant
    if not PERTURBATIONS.load("counts").active(plant_settings) and _count_effects(plant_settings):
        # a count's offset, noise or misses act on the twin's encoders: the calibration's counts
        plant_settings = dataclasses.replace(plant_settings, counts_per_rad=[float(c) for c in servo_counts])
    plant = plant_choice.build(robot, plant_settings, settings.physics_dt, q0,
                               actuator=sensing.plant_input(exp, robot, motors, q0, servo_counts))
    if isinstance(reference, PickPlace):  # the task's block on the table, the gripper's jaws attached
        pick_place.equip(plant, robot, reference)
    if record is None and log is not None and plant.contact is not None:
        record = Path(log).with_name(RECORD)
    return Twin(plant, q0, calibration, settings, log, kind=exp.sensing.interface, record=record)


def _count_effects(plant) -> bool:
    return any(bool(np.any(np.asarray(getattr(plant, k), float) != 0))
               for k in ("count_offset", "count_noise", "missed_counts"))


def _probe(request):
    twin = request.twin or TwinSettings()
    kind = request.experiment.sensing.interface
    return SerialDevice("twin", len(request.joint_names), twin.baud, (kind,), "twin")


def _open(request):
    """A twin of the run's experiment in a child process (its log ``twin.log`` in the output
    folder), and the serial device on its port."""
    exp, twin, out = request.experiment, request.twin or TwinSettings(), request.out
    log = out / "twin.log"
    out.mkdir(parents=True, exist_ok=True)
    child = DeviceProcess(lambda: twin_for(exp, twin, request.calibration, log=log), name="twin")
    device = SerialDevice(child.port, len(request.joint_names), twin.baud, (exp.sensing.interface,),
                          name=f"twin ({child.port})")
    return device, child.ending, {"twin": {**twin.__dict__, "log": str(log)}}


TWIN = DeviceKind("twin", open=_open, probe=_probe, takes_port=False, emulated=True)
