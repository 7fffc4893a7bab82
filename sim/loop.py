"""The closed loop: a digital controller at the control period over a finer physics step.

Every control period (default 5 ms, the paper's section IV) the controller
measures the state and its auxiliary law produces u_c, held (zero-order hold)
until the next sample. Between samples the plant is integrated with the
physics step (default 1 ms). Where eq. (10) is evaluated is a setting:

- ``linearize_at="physics"`` (default): u_c is held, eq. (10) is evaluated at
  every physics step, so the linearization stays exact between samples and
  every joint obeys ``q'' + q' + q = u_c``. This is what the paper's
  identical joint responses need (its Simulink plant and linearization run in
  continuous time; only the auxiliary law is sampled).
- ``linearize_at="control"``: the torque of eq. (10) is computed at the sample
  and held, as a digital torque controller would. Inertia and gravity change
  within a period, so the joints couple and light distal joints respond
  differently from the waist.

One loop serves one run and many: ``simulate_columns`` steps N runs as the columns of (nv, N)
arrays (their plants through ``armlaws.sim.plant.PlantColumns``, their controllers stacked, the
period by ``armlaws.sim.stepping``); ``simulate`` is its N = 1 case. Each law and plant effect
computes a column with the operations of its single run, so column c of N is its single run bit
for bit (``tests/lab/test_batch.py``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from armlaws.core.caps import MAX_COUNT, check_physics_steps, check_samples
from armlaws.core.errors import ConfigError, NotBatchable, RunStopped, SimulationDiverged
from armlaws.core.fields import POSITIVE, Number, OneOf, Settings, expect, require, setting
from armlaws.sim import integrators, plant_choice
from armlaws.sim.model.robot import Robot
from armlaws.sim.plant import Plant, PlantColumns
from armlaws.sim.stepping import period_stepper, sample_stepper
from armlaws.sim.trajectory import Trajectory

LINEARIZE_AT = ("physics", "control")


def steps_per_period(control_period: float, physics_dt: float) -> int:
    """Physics steps per control period; ConfigError unless it divides exactly."""
    control_period = require("control_period", control_period, POSITIVE, "s")
    physics_dt = require("physics_dt", physics_dt, POSITIVE, "s")
    ratio = control_period / physics_dt
    # Not ARMLAWS_MAX_PHYSICS_STEPS: that bounds a run's steps (check_physics_steps), and a default
    # LoopSettings() must not read the environment. Above 2^53 a float ratio is no whole number.
    if not ratio <= MAX_COUNT:  # physics_dt = 5e-324 s makes it inf
        raise ConfigError(f"physics_dt={physics_dt!r} s is too small for control_period={control_period} s "
                          f"({ratio:.3g} steps per period)")
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ConfigError(
            f"physics_dt={physics_dt} s must divide control_period={control_period} s "
            "into a whole number of steps"
        )
    return n


@dataclass(frozen=True)
class LoopSettings(Settings):
    """How the closed loop is sampled and integrated."""

    control_period: float = setting(0.005, unit="s", check=Number(lo=0.0, lo_open=True), flag="--control-period",
                                    metavar="S", help="control period (default 0.005, the paper's section IV)")
    physics_dt: float = setting(0.001, unit="s", check=Number(lo=0.0, lo_open=True), flag="--physics-dt",
                                metavar="S", help="physics step, must divide the control period (default 0.001)")
    linearize_at: str = setting("physics", check=OneOf(LINEARIZE_AT), flag="--linearize-at",
                                help="where eq. (10) is evaluated (default physics: exact between samples)")
    integrator: str = setting("semi-implicit", check=OneOf(integrators.INTEGRATORS),
                              help="plant stepper (armlaws.sim.integrators)")
    max_speed: float = setting(1.0e3, unit="rad/s", check=Number(lo=0.0, lo_open=True),
                               help="a faster joint counts as divergence")

    def validate(self):
        steps_per_period(self.control_period, self.physics_dt)

    @property
    def substeps(self) -> int:
        return steps_per_period(self.control_period, self.physics_dt)


@dataclass
class Run:
    """A finished run: the log and how long it took."""

    trajectory: Trajectory
    wall_time: float  # [s]
    duration: float  # [s] of simulated time
    plant: str | None = None  # which plant ran (armlaws.sim.plant_choice; None: a Plant built by hand)
    start: tuple | None = None  # (q0 [rad] shape (nq,), where it came from)

    @property
    def real_time_factor(self) -> float:
        return self.duration / self.wall_time if self.wall_time > 0 else float("inf")


@dataclass
class BatchRun:
    """A finished batch: one trajectory and one error (None, or why it ended early) per column."""

    trajectories: list
    errors: list
    wall_time: float  # [s] of the whole batch
    duration: float  # [s] simulated per column

    @property
    def arm_seconds_per_second(self) -> float:
        """Simulated seconds of all columns per wall-clock second."""
        return len(self.trajectories) * self.duration / self.wall_time if self.wall_time > 0 else float("inf")


def simulate(arm, controller, reference, duration: float, settings: LoopSettings = LoopSettings(),
             q0=None, v0=None, *, plant=None) -> Run:
    """Simulate the closed loop for ``duration`` [s].

    Parameters
    ----------
    arm : armlaws.sim.model.robot.Robot or armlaws.sim.plant.Plant
        The arm being simulated: a Robot becomes the plant ``plant`` names, a Plant runs as it is.
    controller : ctrl.FeedbackLinearization
        Has ``reset(q0, v0)``, ``update(t, q, v, q_ref) -> u_c`` and
        ``torque_for(q, v, u_c) -> tau``; optionally ``inline_rnea`` (``armlaws.sim.stepping``)
        and ``stack`` (how several step as columns).
    reference : armlaws.sim.references.base.Reference
        Sampled at the control instants, starting from ``q0``.
    duration : float
        Simulated time [s]; the log has ``round(duration / control_period) + 1``
        rows, from t = 0 to t = duration.
    q0, v0 : array, shape (nv,), optional
        Initial state (default: the robot's default start ``Robot.start``, at rest).
    plant : str or dict or PlantSettings, optional
        Which plant a Robot becomes (``armlaws.sim.plant_choice``): ``"physical"`` (default: joint
        stops enforced, collisions reported) or ``"paper"`` (the paper's idealized plant), or
        ``PlantSettings`` / a table of its fields. ``Run.plant`` and ``Run.start`` record it.

    The plant's joint stops (``plant.stops``) act after every physics step; its
    monitors (``plant.monitors``) see every logged sample. The law and the monitors are handed the
    logged rows of q and v (or the plant's measurement of them), which never change afterwards.

    Raises
    ------
    SimulationDiverged
        A state became non-finite or a joint faster than ``max_speed``; the
        exception carries the log up to that point.
    RunStopped
        A monitor ended the run (e.g. a collision under ``--collisions stop``); the exception
        carries the log up to and including the sample that stopped it.
    ConfigError
        The start is outside the joint limits while they are enforced.
    """
    expect("arm", arm, (Robot, Plant), "an armlaws.Robot or an armlaws.Plant")
    expect("settings", settings, LoopSettings, "an armlaws.LoopSettings")
    for name, value, method in (("controller", controller, "torque_for"), ("reference", reference, "sample")):
        if not callable(getattr(value, method, None)):
            raise ConfigError(f"{name}={value!r:.60} ({type(value).__name__}): expected an object with {method}() "
                              f"(a {'FeedbackLinearization' if name == 'controller' else 'Reference'})")
    plant, q0, start_source = plant_choice.arm_and_start(arm, plant, q0, settings.physics_dt)
    duration = require("duration", duration, POSITIVE, "s")
    robot = plant.robot
    q = np.array(q0, dtype=float)
    v = np.zeros(robot.nv) if v0 is None else np.array(v0, dtype=float)
    if q.shape != (robot.nq,) or v.shape != (robot.nv,):
        raise ConfigError(f"q0 and v0 must have shapes ({robot.nq},) and ({robot.nv},)")
    n = check_samples(duration, settings.control_period, nv=robot.nv)  # refused before allocating the log
    q_ref = reference.sample(np.arange(n) * settings.control_period, q)
    batch = simulate_columns([plant], [controller], np.asarray(q_ref, float)[:, :, None], duration, settings,
                             q[:, None], v[:, None])
    if batch.errors[0] is not None:
        raise batch.errors[0]
    return Run(batch.trajectories[0], batch.wall_time, batch.duration, getattr(plant, "name", None),
               (q0, start_source))


def simulate_columns(plants, controllers, q_ref, duration: float, settings: LoopSettings | None = None,
                     q0=None, v0=None, threads: int = 1) -> BatchRun:
    """Simulate N closed loops, one per column of (nv, N) arrays, in lock-step for ``duration`` [s].

    Parameters
    ----------
    plants : sequence of armlaws.sim.plant.Plant
        One per column, sharing one model (``NotBatchable`` otherwise).
    controllers : sequence
        One per column (``simulate``'s ``controller``); stacked with their class's ``stack``
        (``NotBatchable`` where they cannot be), one column runs as it is.
    q_ref : array, shape (n_steps, nv, N)
        Each column's reference at the control samples, ``n_steps = round(duration /
        control_period) + 1``.
    settings : LoopSettings, optional
        The loop's sampling (default ``LoopSettings()``); every column has the same.
    q0, v0 : array, shape (nv, N), optional
        Initial states (default: zero configuration, at rest).
    threads : int
        Threads of Pinocchio's parallel algorithms and of the compiled step (N > 1).

    Returns
    -------
    BatchRun
        Each column's trajectory (cut where it diverged or was stopped) and error, as
        ``simulate`` would return or raise them. A column that ends early is stepped no further
        (the compiled step skips it; the Python steppers step it from rest, unused).
    """
    duration = require("duration", duration, POSITIVE, "s")
    settings = LoopSettings() if settings is None else settings
    plant = PlantColumns(plants, threads)
    controller = _stack_controllers(list(controllers), threads)
    nv, N = plant.nv, plant.n
    Tc = settings.control_period
    n = check_samples(duration, Tc, nv=nv, runs=N)  # refused before allocating the log (armlaws.core.caps)
    check_physics_steps(duration, settings.physics_dt)
    q_ref = np.asarray(q_ref, dtype=float)
    if q_ref.shape != (n, nv, N):
        raise ConfigError(f"q_ref has shape {q_ref.shape}; expected ({n}, {nv}, {N})")
    ref_rows = np.ascontiguousarray(q_ref.transpose(0, 2, 1))  # (n, N, nv): ref_rows[k].T is (nv, N)
    # the state: (N, nv) row-major buffers, seen as (nv, N) columns (Pinocchio's batch layout)
    q_rows = np.zeros((N, plant.model.nq)) if q0 is None else np.array(np.asarray(q0, float).T, order="C")
    v_rows = np.zeros((N, nv)) if v0 is None else np.array(np.asarray(v0, float).T, order="C")
    if q_rows.shape != (N, plant.model.nq) or v_rows.shape != (N, nv):
        raise ConfigError(f"q0 and v0 must have shapes ({plant.model.nq}, {N}) and ({nv}, {N})")
    q, v = q_rows.T, v_rows.T
    rest_q = q_rows.copy()
    t_log = np.arange(n) * Tc
    times = t_log.tolist()
    # the log: one (N, nv) block per sample (a sample's rows contiguous, as the state's)
    log_q = np.empty((n, N, plant.model.nq))
    log_v, log_tau, log_u = (np.empty((n, N, nv)) for _ in range(3))
    errors, lengths, active = [None] * N, np.full(N, n), np.ones(N, dtype=bool)
    running = [N]  # columns still running (active.sum(), kept without a reduction per sample)

    plant.reset(n, duration)
    if plant.stops is not None:
        plant.stops.check_start(q)
    controller.reset(q, v)
    advance = period_stepper(plant, controller, settings, q_rows, v_rows, active)
    update, torque_for = controller.update, controller.torque_for
    sensors = plant.measure if plant.sensor_hooks else None  # none: the ideal sensor, the state itself
    delivered = plant.delivered if plant.limiting_hooks else None  # none: ideal torque sources
    stop_mode = plant.stop_mode
    max_speed = settings.max_speed
    bound = max_speed * max_speed
    v_flat = v_rows.reshape(-1)

    def end(c, k, error):
        errors[c], lengths[c], active[c] = error, k, False
        running[0] -= 1
        plant.end_column(c)
        q_rows[c], v_rows[c] = rest_q[c], 0.0

    # whole samples in one compiled call where the law and the hooks allow (armlaws.sim.stepping)
    samples = sample_stepper(plant, controller, settings, q_rows, v_rows, active, (log_q, log_v, log_tau, log_u),
                             ref_rows, t_log)

    start = time.perf_counter()
    k = 0
    # an overflow in the loop is a diverging column, which the screen below finds (an infinite
    # |v|^2 fails its comparison) and ends in one line: not a RuntimeWarning besides
    with np.errstate(over="ignore"):
        while True:
            if samples is not None:  # samples k, k + 1, ... to the last, or to one the screen must see
                k = samples(k)
                if k == n - 1:
                    break
                t = times[k]
            else:
                t = times[k]
                rows_q, rows_v = log_q[k], log_v[k]
                rows_q[:] = q_rows
                rows_v[:] = v_rows
                qk, vk = rows_q.T, rows_v.T
                qm, vm = (qk, vk) if sensors is None else sensors(k, t, qk, vk)
                u = update(t, qm, vm, ref_rows[k].T)
                tau = torque_for(qm, vm, u)
                # logged: the torque the actuators deliver (clipped at the saturation's or the motors'
                # limits: the first physics step's), not the one commanded
                log_tau[k], log_u[k] = (tau if delivered is None else delivered(t, qk, vk, tau)).T, u.T
                if stop_mode:
                    for c, exc in plant.check_sample(k, t, qk, vk, active):
                        end(c, k + 1, RunStopped(float(t), exc.reason))
                if k == n - 1 or not running[0]:
                    break
                advance(t, tau, u)
            # a screen, not a result: |v|^2 summed over every column bounds each joint's speed, and
            # only past it (or at a NaN, which fails the comparison) is the exact check made, on
            # which alone a column's end depends
            if not v_flat.dot(v_flat) <= bound:
                fastest = np.abs(v_rows).max(axis=1)
                for c in np.flatnonzero(~(fastest <= max_speed) & active):
                    reason = ("non-finite state" if not np.isfinite(fastest[c]) else
                              f"joint speed {fastest[c]:.3g} rad/s exceeds max_speed={max_speed} rad/s")
                    end(c, k + 1, SimulationDiverged(t + Tc, reason, None))
                if not running[0]:
                    break
            k += 1
    plant.replay_monitors([log_q[:, c] for c in range(N)], lengths, times)  # inside the wall time
    wall = time.perf_counter() - start
    plant.finish(active)
    trajectories = []
    for c in range(N):
        m = int(lengths[c])
        column = (np.ascontiguousarray(log[:m, c]) for log in (log_q, log_v, log_tau, log_u))
        traj = Trajectory(list(plant.robot.joint_names), t_log[:m], q_ref[:m, :, c].copy(), *column,
                          events=_event_columns(controllers[c], m),
                          contact={} if plant.contact_steps is None else plant.contact_steps[c].columns(m))
        trajectories.append(traj)
        if errors[c] is not None:
            errors[c].trajectory = traj
    return BatchRun(trajectories, errors, wall, float(t_log[-1]))


class _OneColumnController:
    """A controller that has no column form, on the one column of an N = 1 run ((nv,) views)."""

    inline_rnea = None

    def __init__(self, controller):
        self.controller = controller

    def reset(self, q0, v0) -> None:
        self.controller.reset(q0[:, 0], v0[:, 0])

    def update(self, t, q, v, q_ref):
        return np.asarray(self.controller.update(t, q[:, 0], v[:, 0], q_ref[:, 0]), dtype=float).reshape(-1, 1)

    def torque_for(self, q, v, u):
        return np.asarray(self.controller.torque_for(q[:, 0], v[:, 0], u[:, 0]), dtype=float).reshape(-1, 1)


def _stack_controllers(controllers, threads: int):
    """The controllers of the columns as one (their class's ``stack``); a single controller
    without one runs as it is (``_OneColumnController``)."""
    stack = getattr(type(controllers[0]), "stack", None)
    if stack is not None:
        try:
            return stack(controllers, threads)
        except NotBatchable:
            if len(controllers) > 1:
                raise
    if len(controllers) > 1:
        raise NotBatchable(f"controllers of type {type(controllers[0]).__name__} do not step as columns")
    return _OneColumnController(controllers[0])


def _event_columns(controller, n) -> dict:
    """Per-sample event columns a controller records (e.g. QP failures), length n."""
    law = getattr(controller, "law", None)
    columns = getattr(law, "event_log", None)
    if not columns:
        return {}
    return {k: np.asarray(col[:n], dtype=float) for k, col in columns.items()}
