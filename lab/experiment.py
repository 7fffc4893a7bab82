"""One experiment, end to end: robot, law, reference, loop, metrics.

This is what ``armlaws simulate`` runs, and it is as short from Python::

    import armlaws
    result = armlaws.run(armlaws.Experiment(law="mpc", plant="paper"))
    result.metrics["joints"]["shoulder"]["overshoot_pct"]   # 7.8 on the paper's plant

``plant`` names the plant (``armlaws.sim.plant_choice``: ``"physical"``, the default, or
``"paper"``); ``metrics["plant"]`` and ``metrics["start"]`` record which plant and start ran.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from armlaws.core.caps import check_physics_steps, check_samples
from armlaws.core.errors import ConfigError, RunStopped, SimulationDiverged
from armlaws.core.fields import (
    Boolean,
    Check,
    Names,
    Nested,
    Number,
    OneOf,
    Optional,
    PerJoint,
    SettingError,
    Settings,
    Table,
    Text,
    check_lengths,
    setting,
)
from armlaws.core.io.toml_file import read_toml
from armlaws.core.parsers import actuators_option, comma_names, yes_no
from armlaws.ctrl.computed_torque import FeedbackLinearization
from armlaws.ctrl.feedforward import with_reference
from armlaws.ctrl.laws import LAWS, check_params
from armlaws.ctrl.laws import make as make_law
from armlaws.sim import plant_choice
from armlaws.sim.actuators.actuator import Actuator
from armlaws.sim.actuators.build import actuator
from armlaws.sim.kinematics import tool as tool_tracking
from armlaws.sim.loop import LoopSettings, Run, simulate
from armlaws.sim.metrics import step_metrics
from armlaws.sim.model.resolve import resolve
from armlaws.sim.model.robot import Robot
from armlaws.sim.perturbations import PlantSettings, scale_effort
from armlaws.sim.plant_choice import PlantChoice
from armlaws.sim.references.joint import Step
from armlaws.sim.references.registry import REFERENCES, ReferenceSpec, task_references
from armlaws.sim.references.registry import make as make_reference
from armlaws.sim.trajectory import Trajectory

METRIC_KEYS = (
    "rise_time_10_90_s", "rise_time_0_100_s", "peak_time_s", "settling_time_5pct_s",
    "settling_time_2pct_s", "overshoot_pct", "steady_state_error_rad", "max_abs_torque_Nm",
)


class _ActuatorSpec(Check):
    expected = 'none, "robot" (the robot parameter file\'s [actuators]) or an [actuators] table'

    def __call__(self, value):
        if value is None or value == "robot" or isinstance(value, dict):
            return value
        if value == "none":
            return None
        raise SettingError(self.expected)


@dataclass(frozen=True)
class Experiment(Settings):
    """Everything that defines a run: one field per experiment-file key and ``simulate`` option."""

    law: str = setting("pd", check=OneOf(LAWS), flag="--law", help="auxiliary law (default pd)")
    law_params: dict = setting(default_factory=dict, check=Table(),
                               help="settings of the law ([law_params]; units in its class)")
    reference: str = setting("step", check=OneOf(REFERENCES), flag="--reference", help="reference (default step)")
    amplitude: object = setting(1.0, unit="rad", check=PerJoint(Number()), flag="--amplitude",
                                help="step height / sine amplitude, one value or one per joint (default 1.0)")
    slope: object = setting(0.2, unit="rad/s", check=PerJoint(Number()), flag="--slope",
                            help="ramp slope, one value or one per joint (default 0.2: ours, the "
                                 "paper's figures are missing)")
    frequency: float = setting(0.1, unit="Hz", check=Number(lo=0.0, lo_open=True), flag="--frequency",
                               help="sine frequency (default 0.1: ours)")
    duration: float = setting(8.0, unit="s", check=Number(lo=0.0, lo_open=True), flag="--duration",
                              help="simulated time (default 8)")
    robot: str | None = setting(None, check=Optional(Text()), flag="--robot", metavar="URDF|NAME[@TIP]",
                                help="URDF path or robot name, e.g. ur5, panda, kinova (`armlaws robots` "
                                     "lists them; default: the bundled ED7220C)")
    locked: tuple | None = setting(None, check=Optional(Names()), flag="--lock", metavar="JOINT,...",
                                   parse=comma_names,
                                   help="joints to lock, replacing the automatic choice (default: ED7220C "
                                        "wrist_roll, as the paper; another arm's fingers and off-chain "
                                        "joints; '' locks none)")
    loop: LoopSettings = setting(default_factory=LoopSettings, check=Nested(LoopSettings),
                                 help="how the loop is sampled and integrated ([loop])")
    effort_scale: object = setting(1.0, unit="1", check=PerJoint(Number(lo=0.0, lo_open=True)),
                                   flag="--effort-scale", metavar="F[,F...]",
                                   help="factor on the URDF effort limits, one or per joint: the limits of "
                                        "mpc-qp's torque constraint, of --saturate and of effort_limit_Nm")
    plant: PlantSettings = setting(default_factory=PlantSettings, check=PlantChoice(),
                                   help="which plant: a name of armlaws.sim.plant_choice.PLANTS (physical, "
                                        "the default, or paper), or a table of PlantSettings fields on top "
                                        "of its preset ([plant], on the command line --plant)")
    task: object = setting(None, help="task description of a task reference: a dict of its tables, or a "
                                      "TOML file (armlaws.sim.references.tasks)")
    q0: object = setting(None, unit="rad", check=Optional(PerJoint(Number())), flag="--q0", metavar="Q[,Q...]",
                         help="start configuration, one value or one per joint (default: the robot's "
                              "default start, inside its limits; a task reference starts on its path)")
    actuators: object = setting(None, check=_ActuatorSpec(), flag="--actuators", metavar="none|robot|FILE.toml",
                                parse=actuators_option,
                                help="joint actuators: ideal torque sources (none, default), the robot "
                                     "parameter file's motors (robot), or an [actuators] block")
    armature_in_controller: bool = setting(True, check=Boolean(), flag="--armature-in-controller",
                                           metavar="yes|no", parse=yes_no,
                                           help="eq. (10) includes the motors' reflected inertia N^2 J_m "
                                                "(default yes)")
    feedforward: bool = setting(False, check=Boolean(), flag="--feedforward",
                                help="add the reference feedforward r'' + r' + r; the law acts on the error")
    preview: bool = setting(False, check=Boolean(), flag="--preview",
                            help="--law mpc: fill eq. (9)'s R_s with the future reference")

    def validate(self):
        check_samples(self.duration, self.loop.control_period)
        check_physics_steps(self.duration, self.loop.physics_dt)
        check_params(self.law, self.law_params)
        if self.q0 is not None and self.reference in task_references():
            raise ConfigError(f"q0 does not apply to reference={self.reference!r}: a task reference "
                              "starts at rest on its path")
        if self.task is not None and not isinstance(self.task, (dict, str, Path)):
            raise ConfigError(f"task={self.task!r} must be a table of task settings or a TOML file")


@dataclass
class Result:
    """A finished (or diverged) experiment."""

    experiment: Experiment
    robot: Robot
    controller: object
    trajectory: Trajectory
    wall_time: float  # [s]
    metrics: dict
    error: SimulationDiverged | None = None
    tool_path: dict | None = None  # reference and actual tool positions (armlaws.sim.kinematics.tool.track)
    events: list = field(default_factory=list)  # one line per first event (a joint at its stop, a contact)


def load_robot(robot=None, locked=None) -> Robot:
    """The robot of an experiment: a URDF path or robot name (``armlaws.sim.model.resolve``),
    None for the ED7220C; ``locked=None`` locks automatically (the ED7220C's wrist roll,
    another arm's fingers and off-chain joints)."""
    return resolve(robot, lock=None if locked is None else tuple(locked)).robot


def check_per_joint(exp: Experiment, robot: Robot) -> None:
    """Every per-joint setting of ``exp`` (its own, the plant's, the law's) has one value or
    one per joint of ``robot``: one line naming the setting otherwise, before anything runs."""
    for settings, prefix in ((exp, ""), (exp.plant, "plant."), (check_params(exp.law, exp.law_params), "law_params.")):
        check_lengths(settings, robot.joint_names, prefix)


def build_controller(exp: Experiment, model: Robot, reference=None):
    """Feedback linearization (eq. 10) around the experiment's auxiliary law (with its
    feedforward or MPC preview of ``reference`` if the experiment asks for them)."""
    law = make_law(exp.law, control_period=exp.loop.control_period, model=model, **exp.law_params)
    if exp.feedforward or exp.preview:
        law = with_reference(law, reference, exp.loop.control_period, exp.feedforward, exp.preview)
    return FeedbackLinearization(model, law)


def task_description(task) -> dict | None:
    """A task description as a dict: ``task`` itself, or the task keys of a TOML file (a task
    file, or an experiment file whose other keys are the experiment's)."""
    if task is None or isinstance(task, dict):
        return task
    data = read_toml(task, "task file")
    experiment_keys = {f.name for f in fields(Experiment)} - {"task", "reference"}
    return {k: v for k, v in data.items() if k not in experiment_keys}


def build_reference(exp: Experiment, robot: Robot):
    """The experiment's reference; task references are solved by IK on ``robot``."""
    tasks = task_references()
    if exp.task is not None and exp.reference not in tasks:
        raise ConfigError(f"a task description applies to {', '.join(tasks)}, "
                          f"not reference={exp.reference!r}")
    spec = ReferenceSpec(exp.reference, exp.amplitude, exp.slope, exp.frequency,
                         task_description(exp.task), exp.loop.control_period)
    return make_reference(spec, robot)


def joint_metrics(trajectory: Trajectory, reference, effort_limit) -> dict:
    """Per-joint metrics: step metrics for a step reference (None otherwise), max |tau|,
    RMS and max tracking error [rad], and the effort limit [N m]."""
    out = {}
    q0 = trajectory.q[0] if len(trajectory) else None
    for j, name in enumerate(trajectory.joint_names):
        row = dict.fromkeys(METRIC_KEYS)
        if len(trajectory):
            tau = trajectory.tau[:, j]
            row["max_abs_torque_Nm"] = float(np.max(np.abs(tau)))
            target = trajectory.q_ref[-1, j]
            if isinstance(reference, Step) and target != q0[j]:
                row.update(step_metrics(trajectory.t, trajectory.q[:, j], target, q0[j],
                                        reference.t_step, tau))
            e = trajectory.q_ref[:, j] - trajectory.q[:, j]
            row["rms_error_rad"] = float(np.sqrt(np.mean(e * e)))
            row["max_error_rad"] = float(np.max(np.abs(e)))
        row["effort_limit_Nm"] = float(effort_limit[j])
        out[name] = row
    return out


def start_of(exp: Experiment, robot: Robot, reference) -> tuple:
    """(q0 [rad] shape (nq,), where it came from) of a run."""
    if getattr(reference, "q_start", None) is not None:
        return np.asarray(reference.q_start, float), f"the start of the {exp.reference} path (at rest on it)"
    if exp.q0 is None:
        return robot.start
    q0 = np.asarray(exp.q0, dtype=float)
    if q0.ndim == 0:
        q0 = np.full(robot.nq, float(q0))
    if q0.shape != (robot.nq,):
        raise ConfigError(f"q0 has {q0.size} values; expected 1 or {robot.nq} ({', '.join(robot.joint_names)}) [rad]")
    return q0, "q0 of the experiment (--q0)"


def run(exp: Experiment, plant=None) -> Result:
    """Run an experiment.

    Parameters
    ----------
    exp : Experiment
    plant : armlaws.sim.plant.Plant, optional
        The simulated arm (default: built from ``exp.plant`` by
        ``armlaws.sim.perturbations.build_plant``). The controller always uses its own
        copy of the nominal model; both see the limits scaled by ``exp.effort_scale``.

    A diverging run, or one a monitor stopped (``--collisions stop``), does not raise: the
    result carries the log up to that point and ``error`` says when and why.
    """
    robot = load_robot(exp.robot, exp.locked)
    if np.any(np.asarray(exp.effort_scale, dtype=float) != 1.0):
        robot = scale_effort(robot, exp.effort_scale)
    check_per_joint(exp, robot)
    reference = build_reference(exp, robot)
    motors = actuator(exp.actuators, robot, exp.loop.physics_dt)
    model = robot.copy()
    if motors is not None and exp.armature_in_controller:
        model.model.armature = motors.armature()  # eq. (10) with N^2 J_m on M's diagonal
    controller = build_controller(exp, model, reference)
    q0, q0_source = start_of(exp, robot, reference)
    if plant is None:
        plant = plant_choice.build(robot, exp.plant, exp.loop.physics_dt, q0, actuator=motors)
    start = time.perf_counter()
    error = None
    try:
        result: Run = simulate(plant, controller, reference, exp.duration, exp.loop, q0=q0)
        trajectory, wall = result.trajectory, result.wall_time
    except (SimulationDiverged, RunStopped) as exc:
        error, trajectory, wall = exc, exc.trajectory, time.perf_counter() - start
    return result_of(exp, robot, controller, plant, reference, trajectory, wall, error, q0, q0_source)


def result_of(exp: Experiment, robot: Robot, controller, plant, reference, trajectory: Trajectory, wall: float,
              error, q0, q0_source: str) -> Result:
    """The ``Result`` of a finished (or diverged, or stopped) run of ``exp``: its metrics, tool path
    and first events (also for the runs of a batch, ``armlaws.lab.batch``)."""
    simulated = float(trajectory.t[-1]) if len(trajectory) else 0.0
    metrics = {
        "robot": robot.name,
        "urdf": str(robot.urdf_path),
        "joints_locked": list(robot.locked),
        "law": exp.law,
        "law_design": controller.law.describe(),
        "reference": exp.reference,
        "control_period_s": exp.loop.control_period,
        "physics_dt_s": exp.loop.physics_dt,
        "linearize_at": exp.loop.linearize_at,
        "duration_s": exp.duration,
        "simulated_s": simulated,
        "wall_time_s": wall,
        "real_time_factor": simulated / wall if wall > 0 else None,
        "diverged": str(error) if isinstance(error, SimulationDiverged) else None,
        "stopped": str(error) if isinstance(error, RunStopped) else None,
        "plant": plant_choice.name_of(exp.plant) if getattr(plant, "name", None) is None else plant.name,
        "start": {"q0_rad": np.asarray(q0, float).tolist(), "source": q0_source},
        "effort_scale": np.asarray(exp.effort_scale, dtype=float).tolist(),
        "perturbations": exp.plant.describe(),
        "joints": joint_metrics(trajectory, reference, robot.limits.effort),
    }
    tool_path = tool_tracking.track(robot, trajectory, reference)
    metrics["tool"] = tool_tracking.metrics(tool_path)
    metrics["feedforward"], metrics["preview"] = exp.feedforward, exp.preview
    for name, column in trajectory.events.items():
        metrics[f"{name}s"] = int(np.sum(column))
    events = []
    motors = next((p for p in plant.perturbations if isinstance(p, Actuator)), None)  # the joints' motors, if any
    if motors is not None:
        metrics["actuators"] = {**motors.summary(), "armature_in_controller": exp.armature_in_controller}
        events.append(motors.first_event_line())
    if plant.stops is not None:
        metrics["joint_limits"] = plant.stops.summary()
        events.append(plant.stops.first_event_line())
    for monitor in plant.monitors:
        metrics["collisions"] = monitor.summary()
        events.append(monitor.first_event_line())
    return Result(exp, robot, controller, trajectory, wall, metrics, error, tool_path,
                  [e for e in events if e is not None])
