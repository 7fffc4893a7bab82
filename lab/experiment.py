"""One experiment, end to end: robot, law, reference, loop, metrics.

This is what ``armlaws simulate`` runs, and it is as short from Python::

    from armlaws.lab.experiment import Experiment, run
    result = run(Experiment(law="mpc", reference="step", duration=8.0))
    result.metrics["joints"]["shoulder"]["overshoot_pct"]
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from armlaws.sim.errors import ConfigError, SimulationDiverged
from armlaws.sim.loop import LoopSettings, Run, simulate
from armlaws.sim.metrics import step_metrics
from armlaws.sim.model.robot import Robot
from armlaws.sim.perturbations import PlantSettings, build_plant, scale_effort
from armlaws.sim.references.joint import Step, make
from armlaws.sim.trajectory import Trajectory

METRIC_KEYS = (
    "rise_time_10_90_s", "rise_time_0_100_s", "peak_time_s", "settling_time_5pct_s",
    "settling_time_2pct_s", "overshoot_pct", "steady_state_error_rad", "max_abs_torque_Nm",
)


@dataclass(frozen=True)
class Experiment:
    """Everything that defines a run."""

    law: str = "pd"  # auxiliary law name, see ctrl.laws.LAWS
    law_params: dict = field(default_factory=dict)  # settings of the law (units in its class)
    reference: str = "step"  # "step", "ramp", "sine", or a task reference (sim.references.TASK_REFERENCES)
    amplitude: object = 1.0  # [rad] step height or sine amplitude, scalar or per joint
    slope: object = 0.2  # [rad/s] ramp slope
    frequency: float = 0.1  # [Hz] sine frequency
    duration: float = 8.0  # [s]
    robot: str | None = None  # URDF path or robot name (sim.robots); None = the bundled ED7220C
    locked: tuple | None = None  # joints locked; None = automatic (ED7220C: the paper's wrist roll)
    loop: LoopSettings = LoopSettings()
    # [1] factor on the URDF effort limits, scalar or per joint: the limits of mpc-qp's
    # torque constraint, of plant saturation and metrics' effort_limit_Nm (sim.perturbations)
    effort_scale: object = 1.0
    plant: PlantSettings = PlantSettings()  # plant-side perturbations, all off by default
    task: object = None  # line/circle/waypoints/quintic description: TOML path or dict (sim.cartesian)
    feedforward: bool = False  # add the reference feedforward r'' + r' + r (ctrl.feedforward)
    preview: bool = False  # law "mpc": eq. (9) with the future reference (ctrl.mpc_preview)

    def __post_init__(self):
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ConfigError(f"duration={self.duration!r} must be positive [s]")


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
    tool_path: dict | None = None  # reference and actual tool positions (sim.tool_tracking.track)


def load_robot(robot=None, locked=None) -> Robot:
    """The robot of an experiment: a URDF path or robot name (``sim.robots.resolve``),
    None for the ED7220C; ``locked=None`` locks automatically (the ED7220C's wrist roll,
    another arm's fingers and off-chain joints)."""
    from armlaws.sim.model.resolve import resolve

    return resolve(robot, lock=None if locked is None else tuple(locked)).robot


def build_controller(exp: Experiment, model: Robot, reference=None):
    """Feedback linearization (eq. 10) around the experiment's auxiliary law (with its
    feedforward or MPC preview of ``reference`` if the experiment asks for them)."""
    from armlaws.ctrl.computed_torque import FeedbackLinearization
    from armlaws.ctrl.laws import make as make_law

    law = make_law(exp.law, control_period=exp.loop.control_period, model=model, **exp.law_params)
    if exp.feedforward or exp.preview:
        from armlaws.ctrl.feedforward import with_reference

        law = with_reference(law, reference, exp.loop.control_period, exp.feedforward, exp.preview)
    return FeedbackLinearization(model, law)


def build_reference(exp: Experiment, robot: Robot):
    """The experiment's reference; task references are solved by IK on ``robot``."""
    from armlaws.sim.references.joint import TASK_REFERENCES

    if exp.reference in TASK_REFERENCES:
        from armlaws.sim.references.cartesian import make as make_task

        return make_task(exp.reference, robot, exp.task, exp.loop.control_period)
    if exp.task is not None:
        raise ConfigError(f"a task description applies to {', '.join(TASK_REFERENCES)}, "
                          f"not reference={exp.reference!r}")
    return make(exp.reference, exp.amplitude, exp.slope, exp.frequency)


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


def run(exp: Experiment, plant=None) -> Result:
    """Run an experiment.

    Parameters
    ----------
    exp : Experiment
    plant : sim.plant.Plant, optional
        The simulated arm (default: built from ``exp.plant`` by
        ``sim.perturbations.build_plant``). The controller always uses its own
        copy of the nominal model; both see the limits scaled by ``exp.effort_scale``.

    A diverging run does not raise: the result carries the log up to the
    divergence and ``error`` says when and why.
    """
    robot = load_robot(exp.robot, exp.locked)
    if np.any(np.asarray(exp.effort_scale, dtype=float) != 1.0):
        robot = scale_effort(robot, exp.effort_scale)
    reference = build_reference(exp, robot)
    controller = build_controller(exp, robot.copy(), reference)
    if plant is None:
        plant = build_plant(robot, exp.plant)
    start = time.perf_counter()
    error = None
    try:
        # a task reference starts the arm at rest on its path (q_start)
        result: Run = simulate(plant, controller, reference, exp.duration, exp.loop,
                               q0=getattr(reference, "q_start", None))
        trajectory, wall = result.trajectory, result.wall_time
    except SimulationDiverged as exc:
        error, trajectory, wall = exc, exc.trajectory, time.perf_counter() - start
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
        "diverged": None if error is None else str(error),
        "effort_scale": np.asarray(exp.effort_scale, dtype=float).tolist(),
        "perturbations": exp.plant.describe(),
        "joints": joint_metrics(trajectory, reference, robot.limits.effort),
    }
    from armlaws.sim.kinematics import tool as tool_tracking

    tool_path = tool_tracking.track(robot, trajectory, reference)
    metrics["tool"] = tool_tracking.metrics(tool_path)
    metrics["feedforward"], metrics["preview"] = exp.feedforward, exp.preview
    for name, column in trajectory.events.items():
        metrics[f"{name}s"] = int(np.sum(column))
    return Result(exp, robot, controller, trajectory, wall, metrics, error, tool_path)
