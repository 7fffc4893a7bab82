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
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg.blas import daxpy

from armlaws.core.caps import check_physics_steps, check_samples, limit
from armlaws.core.errors import ConfigError, RunStopped, SimulationDiverged
from armlaws.core.fields import POSITIVE, Number, OneOf, Settings, require, setting
from armlaws.sim import compiled, integrators, plant_choice
from armlaws.sim.plant import ABA_CONVENTION
from armlaws.sim.trajectory import Trajectory

LINEARIZE_AT = ("physics", "control")


def steps_per_period(control_period: float, physics_dt: float) -> int:
    """Physics steps per control period; ConfigError unless it divides exactly."""
    control_period = require("control_period", control_period, POSITIVE, "s")
    physics_dt = require("physics_dt", physics_dt, POSITIVE, "s")
    ratio = control_period / physics_dt
    if not ratio <= limit("max_physics_steps"):  # physics_dt = 5e-324 s makes it inf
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


def simulate(arm, controller, reference, duration: float, settings: LoopSettings = LoopSettings(),
             q0=None, v0=None, *, plant=None) -> Run:
    """Simulate the closed loop for ``duration`` [s].

    Parameters
    ----------
    arm : armlaws.sim.model.robot.Robot or armlaws.sim.plant.Plant
        The arm being simulated: a Robot becomes the plant ``plant`` names, a Plant runs as it is.
    controller : ctrl.FeedbackLinearization
        Has ``reset(q0, v0)``, ``update(t, q, v, q_ref) -> u_c`` and
        ``torque_for(q, v, u_c) -> tau``; optionally ``inline_rnea`` (see ``_period_stepper``).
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
    plant, q0, start_source = plant_choice.arm_and_start(arm, plant, q0, settings.physics_dt)
    duration = require("duration", duration, POSITIVE, "s")
    robot = plant.robot
    nv = robot.nv
    # the state: two buffers the stepper advances in place
    q = np.array(q0, dtype=float)
    v = np.zeros(nv) if v0 is None else np.array(v0, dtype=float)
    if q.shape != (robot.nq,) or v.shape != (nv,):
        raise ConfigError(f"q0 and v0 must have shapes ({robot.nq},) and ({nv},)")

    Tc = settings.control_period
    n = check_samples(duration, Tc)  # refused before allocating the log (armlaws.core.caps)
    check_physics_steps(duration, settings.physics_dt)
    t_log = np.arange(n) * Tc
    q_ref = reference.sample(t_log, q)
    log_q, log_v = np.empty((n, nv)), np.empty((n, nv))
    log_tau, log_u = np.empty((n, nv)), np.empty((n, nv))

    def partial(k):
        traj = Trajectory(robot.joint_names, t_log, q_ref, log_q, log_v, log_tau, log_u,
                          events=_event_columns(controller, n))
        return traj.truncated(k)

    plant.reset()
    if plant.stops is not None:
        plant.stops.check_start(q)
    controller.reset(q, v)
    advance = _period_stepper(plant, controller, settings, q, v)
    torque_for, update = controller.torque_for, controller.update
    measure = plant.measure if plant.perturbations else None  # the ideal sensor: the state itself
    monitors = plant.monitors
    max_speed = settings.max_speed
    bound = max_speed * max_speed
    times = t_log.tolist()
    start = time.perf_counter()
    for k in range(n):
        t = times[k]
        qk, vk = log_q[k], log_v[k]
        qk[:] = q
        vk[:] = v
        qm, vm = (qk, vk) if measure is None else measure(t, qk, vk)
        u = update(t, qm, vm, q_ref[k])
        tau = torque_for(qm, vm, u)
        log_tau[k], log_u[k] = tau, u
        for monitor in monitors:
            try:
                monitor.sample(k, t, qk, vk)
            except RunStopped as exc:
                raise RunStopped(float(t), exc.reason, partial(k + 1)) from None
        if k == n - 1:
            break
        advance(t, tau, u)
        # |v|^2 <= max_speed^2 bounds every joint; only past it is the exact check needed. A NaN
        # fails the comparison too; q stays finite while v is.
        if not v.dot(v) <= bound:
            fastest = np.abs(v).max()
            if not fastest <= max_speed:
                reason = ("non-finite state" if not np.isfinite(fastest) else
                          f"joint speed {fastest:.3g} rad/s exceeds max_speed={max_speed} rad/s")
                raise SimulationDiverged(t + Tc, reason, partial(k + 1))
    wall = time.perf_counter() - start
    return Run(Trajectory(robot.joint_names, t_log, q_ref, log_q, log_v, log_tau, log_u,
                          events=_event_columns(controller, n)), wall, float(t_log[-1]),
               plant.name, (q0, start_source))


def _period_stepper(plant, controller, settings, q, v):
    """``advance(t, tau, u)``: the state buffers ``q``, ``v`` over one control period, in place.

    ``tau`` is the torque computed at the sample, ``u`` the held u_c. The registry's inline
    integrator (semi-implicit Euler) is written out: the hot path, one RNEA (eq. 10), one ABA
    (the plant) and two in-place vector updates per physics step (one BLAS call each), the operations of
    ``integrators.semi_implicit_euler`` in the same order (the tests check the two agree bit
    for bit). On the nominal plant the ABA is called directly, skipping the perturbation hooks,
    and on a controller with ``inline_rnea`` (``ctrl.computed_torque``) eq. (10) is written out
    too, into a preallocated buffer. On the nominal plant, with eq. (10) written out or the
    sample's torque held (``linearize_at="control"``), joint stops or not, the period runs in
    one call of the compiled step when it is built (``armlaws.sim.compiled``: the same RNEA, ABA
    and updates, bit for bit). Any other integrator goes through its stepper function.
    """
    dt, sub = settings.physics_dt, settings.substeps
    model = plant.robot.model
    at_physics = settings.linearize_at == "physics"
    torque_for = controller.torque_for
    stops = plant.stops.apply if plant.stops is not None else None
    compiled_step = compiled.advance_function()  # checks ARMLAWS_COMPILED_STEP (ConfigError) on every path
    entry = integrators.INTEGRATORS.entry(settings.integrator)
    if entry.data.get("inline") and model.nq == model.nv:
        return _inline_stepper(plant, controller, dt, sub, at_physics, stops, q, v, compiled_step)

    accel_of = plant.acceleration
    step = integrators.INTEGRATORS.load(settings.integrator)

    def advance(t, tau, u):
        for i in range(sub):
            ts = t + i * dt
            if at_physics:
                def accel(qq, vv, ts=ts):
                    return accel_of(ts, qq, vv, torque_for(qq, vv, u))
            else:
                def accel(qq, vv, ts=ts):
                    return accel_of(ts, qq, vv, tau)
            q[:], v[:] = step(model, accel, q, v, dt)
            if stops is not None:
                stops(ts + dt, q, v)

    return advance


def _inline_stepper(plant, controller, dt, sub, at_physics, stops, q, v, compiled_step):
    """The written-out semi-implicit Euler of ``_period_stepper`` (revolute and prismatic
    joints: the position update is a plain vector add), or ``compiled_step`` (None: not used)."""
    nv = q.shape[0]
    a_des = np.empty(nv)
    subtract = np.subtract
    for buffer in (q, v):  # updated in place by BLAS (integrators.add_scaled) or by _advance
        integrators.add_scaled(np.zeros(nv), buffer, 0.0)
    axpy = daxpy  # y += a x: add_scaled's call, without its per-call check (done above)
    inline = getattr(controller, "inline_rnea", None) if at_physics else None
    if plant.perturbations:
        accel_of = plant.acceleration
    else:  # the nominal plant: ABA on the plant's own model, skipping the perturbation hooks
        pm, pd, aba, world = plant.robot.model, plant.robot.model.createData(), pin.aba, ABA_CONVENTION

        def accel_of(ts, q, v, tau):
            return aba(pm, pd, q, v, tau, world)

        if compiled_step is not None and (inline is not None or not at_physics):
            cm, cd = inline if inline is not None else (pm, pd)  # a held torque needs no RNEA
            return _compiled_stepper(compiled_step, cm, cd, pm, pd, dt, sub, q, v, a_des, plant.stops,
                                     hold=not at_physics)

    if inline is not None and not plant.perturbations:
        cm, cd = inline
        rnea = pin.rnea

        def advance(t, tau, u):  # the hot path: eq. (10), the plant, semi-implicit Euler
            for i in range(sub):
                if i:
                    subtract(u, v, out=a_des)
                    subtract(a_des, q, out=a_des)  # eq. (10): a = u_c - v - q
                    tau = rnea(cm, cd, q, v, a_des)
                axpy(aba(pm, pd, q, v, tau, world), v, a=dt)  # semi-implicit Euler: v += dt a,
                axpy(v, q, a=dt)  # then q += dt v
                if stops is not None:
                    stops(t + (i + 1) * dt, q, v)

        return advance

    torque_for = controller.torque_for

    def advance(t, tau, u):
        for i in range(sub):
            if at_physics and i:
                tau = torque_for(q, v, u)  # eq. (10) at every physics step
            axpy(accel_of(t + i * dt, q, v, tau), v, a=dt)
            axpy(v, q, a=dt)
            if stops is not None:
                stops(t + (i + 1) * dt, q, v)

    return advance


def _compiled_stepper(step, cm, cd, pm, pd, dt, sub, q, v, a_des, stops, hold=False):
    """The hot path of ``_inline_stepper`` in one compiled call per control period
    (``armlaws.sim.compiled``): the same RNEA, ABA and Euler updates (``hold``: the sample's
    torque for every step, no RNEA: ``linearize_at="control"``). With joint stops the call
    returns after a step that ends past a limit (its number, from 1; 0 if none did), the stops
    act there, and the period resumes at the next step."""
    contiguous = np.ascontiguousarray
    if stops is None:
        lower = upper = apply = None
    else:
        lower, upper, apply = contiguous(stops.lower, dtype=float), contiguous(stops.upper, dtype=float), stops.apply
    fused = compiled.blas_fuses(q.shape[0])  # round the Euler update as the Python stepper's daxpy

    def advance(t, tau, u):
        try:
            hit = step(cm, cd, pm, pd, q, v, u, tau, a_des, dt, sub, 0, lower, upper, fused, hold)
        except (TypeError, ValueError):  # a law's u_c not a float64 vector: checked before stepping
            u, tau = contiguous(u, dtype=float), contiguous(tau, dtype=float)
            hit = step(cm, cd, pm, pd, q, v, u, tau, a_des, dt, sub, 0, lower, upper, fused, hold)
        while hit:
            apply(t + hit * dt, q, v)
            if hit == sub:
                break
            hit = step(cm, cd, pm, pd, q, v, u, tau, a_des, dt, sub, hit, lower, upper, fused, hold)

    return advance


def _event_columns(controller, n) -> dict:
    """Per-sample event columns a controller records (e.g. QP failures), length n."""
    law = getattr(controller, "law", None)
    columns = getattr(law, "event_log", None)
    if not columns:
        return {}
    return {k: np.asarray(col[:n], dtype=float) for k, col in columns.items()}
