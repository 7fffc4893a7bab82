"""One experiment, end to end: robot, law, reference, loop, metrics.

This is what ``armlaws simulate`` runs, and it is as short from Python::

    import armlaws
    result = armlaws.run(armlaws.Experiment(law="mpc", plant="paper"))
    result.metrics["joints"]["shoulder"]["overshoot_pct"]   # 7.8 on the paper's plant

``plant`` names the plant (``armlaws.sim.plant_choice``: ``"physical"``, the default, or
``"paper"``); ``metrics["plant"]`` and ``metrics["start"]`` record which plant and start ran.
"""

from __future__ import annotations

import dataclasses
import json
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
    expect,
    setting,
)
from armlaws.core.io.toml_file import read_toml
from armlaws.core.parsers import actuators_option, comma_names, yes_no
from armlaws.ctrl.computed_torque import FeedbackLinearization
from armlaws.ctrl.feedforward import with_reference
from armlaws.ctrl.friction_compensation import FrictionCompensation
from armlaws.ctrl.laws import LAWS, check_params, law_class, resolved_params
from armlaws.ctrl.laws import make as make_law
from armlaws.ident import parameters_file
from armlaws.lab import plausibility, provenance, result_tables, sensing
from armlaws.lab.sensing import SensingSettings
from armlaws.sim import plant_choice
from armlaws.sim.actuators.actuator import Actuator
from armlaws.sim.actuators.build import actuator
from armlaws.sim.contact import pick_place
from armlaws.sim.contact.gripper import OpeningSchedule, parse_opening
from armlaws.sim.contact.gripper import equip as equip_gripper
from armlaws.sim.kinematics import tool as tool_tracking
from armlaws.sim.loop import LoopSettings, Run, simulate
from armlaws.sim.metrics import step_metrics
from armlaws.sim.model.resolve import resolve
from armlaws.sim.model.robot import Robot
from armlaws.sim.perturbations import PlantSettings, scale_effort
from armlaws.sim.perturbations.saturation import Saturation
from armlaws.sim.plant import Plant
from armlaws.sim.plant_choice import PlantChoice
from armlaws.sim.references.joint import Step
from armlaws.sim.references.pick_place import PickPlace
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
    model: str | None = setting(None, check=Optional(Text()), flag="--model", metavar="FILE",
                                help="eq. (10)'s model from an identified parameter file (armlaws identify; its "
                                     "friction is compensated); default: the robot's own estimates")
    gripper: object = setting(None, unit="mm", check=Optional(OpeningSchedule()), flag="--gripper",
                              metavar="MM|T:MM,...", parse=parse_opening,
                              help="the ED7220C's jaws free, commanded to this opening (held), or to "
                                   "(t [s], opening [mm]) pairs, e.g. 0:50,1.5:20; needs --collisions resolve "
                                   "(default: locked, the paper's rigid gripper)")
    sensing: SensingSettings = setting(default_factory=SensingSettings, check=Nested(SensingSettings),
                                       help="estimator, computation delay and command interface, defaults "
                                            "today's controller ([sensing], armlaws.lab.sensing)")

    def validate(self):
        plausibility.check_period(self.duration, self.loop.control_period)
        check_samples(self.duration, self.loop.control_period)
        check_physics_steps(self.duration, self.loop.physics_dt)
        check_params(self.law, self.law_params)
        if self.q0 is not None and self.reference in task_references():
            raise ConfigError(f"q0 does not apply to reference={self.reference!r}: a task reference "
                              "starts at rest on its path")
        if self.gripper is not None and REFERENCES.entry(self.reference).data.get("contact"):
            raise ConfigError(f"gripper does not apply to reference={self.reference!r}: the task opens and closes "
                              "the jaws itself (its [task] open_mm, grip_mm)")
        if self.task is not None and not isinstance(self.task, (dict, str, Path)):
            raise ConfigError(f"task={self.task!r} must be a table of task settings or a TOML file")
        sensing.check_experiment(self)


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
    objects: tuple = ()  # the scene's objects under collisions="resolve" (their shapes, for the 3D replay)

    def to_frame(self):
        """The trajectory as a pandas DataFrame, one row per control sample: ``t [s]``, per joint
        ``q_<j> [rad]``, ``dq_<j> [rad/s]``, ``q_ref_<j> [rad]``, ``tau_<j> [N m]``, ``u_c_<j> [rad]``
        (``armlaws.lab.result_tables``; needs pandas, the ``frames`` extra)."""
        return result_tables.trajectory_frame(self.trajectory)

    def metrics_frame(self):
        """This run's per-joint metrics as a DataFrame, each None metric with its reason
        (``armlaws.lab.result_tables.metrics_table``)."""
        return result_tables.metrics_table([self])

    def plot(self, path=None):
        """Each joint against its reference, and its torque: a matplotlib Figure (PNG at
        ``path`` if given; ``armlaws.lab.result_tables.plot``)."""
        return result_tables.plot(self, path)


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


def law_params_of(exp: Experiment) -> dict:
    """The law's settings the run uses: ``exp.law_params``, and through the arm's own servo
    (``--command position``) the law's ``servo_defaults`` for those left unset
    (``armlaws.ctrl.laws.resolved_params``)."""
    return resolved_params(exp.law, exp.law_params, exp.sensing.interface)


def build_controller(exp: Experiment, model: Robot, reference=None, identified=None):
    """Feedback linearization (eq. 10) around the experiment's auxiliary law (with its
    feedforward or MPC preview of ``reference`` if the experiment asks for them); with
    ``identified`` parameters that have friction, eq. (10) compensates it."""
    law = make_law(exp.law, control_period=exp.loop.control_period, model=model, **law_params_of(exp))
    if exp.feedforward or exp.preview:
        law = with_reference(law, reference, exp.loop.control_period, exp.feedforward, exp.preview)
    if identified is not None and identified.has_friction:
        return FrictionCompensation(model, law, *identified.friction(model.joint_names), identified.coulomb_speed)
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


def model_key(exp: Experiment) -> dict:
    """What makes the plant's model: the robot, its locks, the model-changing perturbations and
    the motors (their armature)."""
    p = exp.plant
    changes = {f.name: getattr(p, f.name) for effect in p.effects() if effect.stage == "model"
               for f in dataclasses.fields(effect.settings_class)}
    return {"robot": exp.robot, "locked": exp.locked, "model": changes, "actuators": exp.actuators}


@dataclass
class Prepared:
    """One run of an experiment before the loop: everything ``run`` builds for it."""

    experiment: Experiment
    robot: Robot  # the plant's nominal robot (effort limits scaled)
    reference: object
    controller: FeedbackLinearization
    plant: object  # armlaws.sim.plant.Plant
    q0: np.ndarray  # [rad], shape (nq,)
    q0_source: str
    warnings: list = field(default_factory=list)  # armlaws.lab.plausibility: one line each
    beyond_limits: set = field(default_factory=set)  # joints the reference takes beyond a limit


def controller_stack(exp: Experiment, robot: Robot, reference, motors, laws: dict | None = None, sensor=None):
    """The experiment's controller stack, built one way for ``simulate`` and for a device: eq. (10)
    around the law on its own copy of the nominal model (with the motors' armature when it knows
    them, or the identified model of ``exp.model``), then the estimator, computation delay and
    command kind (``armlaws.lab.sensing.controller_stack``; ``sensor``: a device's encoders and
    estimator). ``laws`` (a dict the caller keeps) shares the designs of laws that step columns."""
    model = robot.copy()
    if motors is not None and exp.armature_in_controller:
        model.model.armature = motors.armature()  # eq. (10) with N^2 J_m on M's diagonal
    identified = None if exp.model is None else parameters_file.read(exp.model)
    if identified is not None:  # eq. (10)'s model from the identified file, the plant unchanged
        model = identified.applied_to(model)
    if laws is None or exp.feedforward or exp.preview or not law_class(exp.law).columns or identified is not None:
        controller = build_controller(exp, model, reference, identified)
    else:  # a design that is only read: one per distinct setting
        params = law_params_of(exp)
        law_key = (exp.law, exp.loop.control_period, json.dumps(params, sort_keys=True, default=str))
        if law_key not in laws:
            laws[law_key] = make_law(exp.law, control_period=exp.loop.control_period, model=model, **params)
        controller = FeedbackLinearization(model, laws[law_key])
    return sensing.controller_stack(exp, controller, robot, motors, sensor)  # itself with the default sensing


def prepare(exp: Experiment, plant=None, cache: dict | None = None) -> Prepared:
    """Everything a run of ``exp`` needs, built and checked before the loop: the robot, the
    reference, the controller (eq. 10 around the law, on its own copy of the nominal model, with
    the motors' armature when it knows them), the start and the plant (default: built from
    ``exp.plant`` by ``armlaws.sim.perturbations.build_plant``). Per-joint settings are checked
    first (one line naming the setting). ``run`` and the batches (``armlaws.lab.batch``) prepare
    their runs here; ``cache`` (a dict the caller keeps) lets runs share what is only read: the
    loaded robots, the designs of laws that step columns, and collision models.
    """
    expect("exp", exp, Experiment, "an armlaws.Experiment")
    if plant is not None:
        expect("plant", plant, Plant, "an armlaws.Plant, or None (the plant exp.plant names)")
    cache = {} if cache is None else cache
    robots, laws, collisions = (cache.setdefault(name, {}) for name in ("robots", "laws", "collisions"))
    key = (exp.robot, None if exp.locked is None else tuple(exp.locked))
    if key not in robots:
        robots[key] = load_robot(exp.robot, exp.locked)
    robot = robots[key]
    check_samples(exp.duration, exp.loop.control_period, nv=robot.nv)  # the log's memory, now nv is known
    if np.any(np.asarray(exp.effort_scale, dtype=float) != 1.0):
        robot = scale_effort(robot, exp.effort_scale)
    check_per_joint(exp, robot)
    reference = build_reference(exp, robot)
    motors = actuator(exp.actuators, robot, exp.loop.physics_dt)
    controller = controller_stack(exp, robot, reference, motors, laws)
    q0, q0_source = start_of(exp, robot, reference)
    if plant is None:
        shared = None
        if exp.plant.collisions != "off":
            table = None if exp.plant.table_height == "none" else exp.plant.table_height
            ckey = (json.dumps(model_key(exp), sort_keys=True, default=str), str(table),
                    np.asarray(q0, float).tobytes())
            shared = collisions.get(ckey)
        plant = plant_choice.build(robot, sensing.plant_settings(exp), exp.loop.physics_dt, q0,
                                   actuator=sensing.plant_input(exp, robot, motors, q0), collisions=shared)
        if exp.plant.collisions != "off" and shared is None:
            collisions[ckey] = plant.monitors[0].collisions
        if isinstance(reference, PickPlace):  # the task's block on the table, the gripper's jaws attached
            pick_place.equip(plant, robot, reference)
        elif exp.gripper is not None:  # the jaws on any other reference, at the user's opening
            equip_gripper(plant, exp.gripper, q0)
    if plant.stops is not None:
        plant.stops.check_start(q0)
    notes, beyond = plausibility.before_run(exp, robot, reference, q0, enforced=plant.stops is not None)
    return Prepared(exp, robot, reference, controller, plant, q0, q0_source, notes, beyond)


def run(exp: Experiment, plant=None, cache: dict | None = None) -> Result:
    """Run an experiment.

    Parameters
    ----------
    exp : Experiment
    plant : armlaws.sim.plant.Plant, optional
        The simulated arm (default: built from ``exp.plant`` by
        ``armlaws.sim.perturbations.build_plant``). The controller always uses its own
        copy of the nominal model; both see the limits scaled by ``exp.effort_scale``.
    cache : dict, optional
        Kept by the caller over several runs: they share what is only read (``prepare``'s
        cache: the loaded robots, the designs of laws that step columns, collision models).

    A diverging run, or one a monitor stopped (``--collisions stop``), does not raise: the
    result carries the log up to that point and ``error`` says when and why.
    """
    p = prepare(exp, plant, cache)
    start = time.perf_counter()
    error = None
    try:
        result: Run = simulate(p.plant, p.controller, p.reference, exp.duration, exp.loop, q0=p.q0)
        trajectory, wall = result.trajectory, result.wall_time
    except (SimulationDiverged, RunStopped) as exc:
        error, trajectory, wall = exc, exc.trajectory, time.perf_counter() - start
    return result_of(p, trajectory, wall, error)


def result_of(prepared: Prepared, trajectory: Trajectory, wall: float, error) -> Result:
    """The ``Result`` of a finished (or diverged, or stopped) run: its metrics, tool path and
    first events (also for the runs of a batch, ``armlaws.lab.batch``)."""
    exp, robot, controller, plant = prepared.experiment, prepared.robot, prepared.controller, prepared.plant
    reference, q0, q0_source = prepared.reference, prepared.q0, prepared.q0_source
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
        **({} if exp.sensing.is_default() else {"sensing": dataclasses.asdict(exp.sensing)}),
        "joints": joint_metrics(trajectory, reference, robot.limits.effort),
        "experiment": provenance.experiment_record(exp),  # every setting, resolved
        "provenance": provenance.provenance(exp, robot),  # version, files and their SHA-256, stepper
    }
    metrics["warnings"] = prepared.warnings + plausibility.after_run(
        exp, trajectory, metrics["joints"], prepared.beyond_limits, isinstance(reference, Step) and error is None)
    tool_path = tool_tracking.track(robot, trajectory, reference)
    metrics["tool"] = tool_tracking.metrics(tool_path)
    if isinstance(reference, PickPlace) and len(trajectory) and getattr(plant.contact, "gripper", None) is not None:
        metrics["pick_place"] = pick_place.metrics(robot, reference, plant.contact, trajectory)
    metrics["feedforward"], metrics["preview"] = exp.feedforward, exp.preview
    for name, column in trajectory.events.items():
        metrics[f"{name}s"] = int(np.sum(column))
    events = []
    motors = next((p for p in plant.perturbations if isinstance(p, Actuator)), None)  # the joints' motors, if any
    if motors is not None:
        metrics["actuators"] = {**motors.summary(), "armature_in_controller": exp.armature_in_controller}
        events.append(motors.first_event_line())
    saturation = next((p for p in plant.perturbations if isinstance(p, Saturation)), None)
    if saturation is not None:  # the effort limits (the motors' envelope, if any, is under "actuators")
        metrics["torque_limits"] = saturation.summary(robot.joint_names, exp.loop.physics_dt)
        events.append(saturation.first_event_line(robot.joint_names, exp.loop.physics_dt))
    if plant.stops is not None:
        metrics["joint_limits"] = plant.stops.summary()
        events.append(plant.stops.first_event_line())
    for monitor in plant.monitors:
        metrics["collisions"] = monitor.summary()
        events.append(monitor.first_event_line())
    return Result(exp, robot, controller, trajectory, wall, metrics, error, tool_path,
                  [e for e in events if e is not None],
                  tuple(plant.contact.scene.objects) if plant.contact is not None else ())
