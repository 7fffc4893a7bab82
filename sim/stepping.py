"""How the loop advances its columns over one control period: the steppers of ``armlaws.sim.loop``.

``period_stepper`` returns ``advance(t, tau, u)``, which moves the state rows ``q_rows``,
``v_rows`` (N, nv) (seen by the laws as (nv, N) columns) over one control period in place;
``tau`` is the torque computed at the sample and ``u`` the held u_c, both (nv, N). Three kinds:

- **compiled** (``armlaws.sim.compiled``): one call per period runs every column's physics
  steps (eq. 10 by RNEA, or the sample's torque held; the torque hooks in the plant's order:
  the jitter-free actuation delay, the disturbances, the saturation's clip, the DC motors'
  envelope, with their records; the plant by ABA; semi-implicit Euler; the joint stops and their
  impulse), when every torque hook of the plant has a compiled form (``compiled_hooks``), the
  controller is plain eq. (10) (``inline_rnea``) or the torque is held, and the integrator is the
  registry's inline one (semi-implicit Euler) on nq == nv;
- **inline** (Python): the same operations written out, with the plant's torque hooks;
- **generic**: any registered integrator through its stepper function;
- **contact** (``--collisions resolve``): the plant's contact step (``armlaws.sim.contact.step``:
  semi-implicit Euler at the velocity level, the arm's contacts with the table, itself and
  the objects resolved by Pinocchio's constraint solver) on every column, after eq. (10) and the torque hooks; it is
  its own integrator, so it takes the registry's inline one only.

``sample_stepper`` returns ``run(k0) -> k``, which runs whole samples in one compiled call
(``armlaws.sim._advance.samples``: the loop's body, the law's update and eq. (10) at the sample
included) when the laws are linear systems (the controller's ``inline_laws``) and every torque and
sensor hook has a compiled form; None otherwise, and the loop steps each sample in Python.

The state update is elementwise numpy (``v += dt a`` as ``dt * a`` then an add: two roundings,
IEEE-754's), never a BLAS call, and the compiled step performs the same operations in the same
order (built with ``-ffp-contract=off``): the steppers agree bit for bit on any machine, and
column c of N is its single run (``tests/sim/test_compiled_step.py``, ``tests/lab/test_batch.py``).
"""

from __future__ import annotations

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.sim import compiled, integrators


def period_stepper(plant, controller, settings, q_rows, v_rows, active):
    """``advance(t, tau, u)`` for a ``PlantColumns`` and a column controller (module docstring).

    ``active`` (N,) bool marks the columns still running: the compiled step skips the others,
    and their stops act no more (the Python steppers step them from rest, unused).
    """
    dt, sub = settings.physics_dt, settings.substeps
    model = plant.model
    at_physics = settings.linearize_at == "physics"
    compiled_step = compiled.advance_function()  # checks ARMLAWS_COMPILED_STEP (ConfigError) on every path
    entry = integrators.INTEGRATORS.entry(settings.integrator)
    inline = entry.data.get("inline") and model.nq == model.nv
    if plant.contact_steps is not None:
        if not entry.data.get("inline"):
            raise ConfigError(f"integrator={settings.integrator!r}: collisions='resolve' steps the plant by "
                              "its contact step (semi-implicit Euler); choose the inline integrator")
        return _contact(plant, controller, dt, sub, at_physics, q_rows, v_rows, active)
    rnea = getattr(controller, "inline_rnea", None) if at_physics else None
    if inline and compiled_step is not None and (rnea is not None or not at_physics):
        # the compiled step applies the torque hooks itself when every one has a compiled form
        hooks = compiled_hooks(plant)
        if hooks is not None:
            return _compiled(compiled_step, plant, controller, dt, sub, q_rows, v_rows, active, hold=not at_physics,
                             hooks=hooks)
    if inline:
        return _inline(plant, controller, dt, sub, at_physics, q_rows, v_rows, active)
    return _generic(plant, controller, integrators.INTEGRATORS.load(settings.integrator), dt, sub, at_physics,
                    q_rows, v_rows, active)


def _inline(plant, controller, dt, sub, at_physics, q_rows, v_rows, active):
    """Semi-implicit Euler written out: per physics step eq. (10) (after the first), the torque
    hooks and ABA (``PlantColumns.acceleration``), ``v += dt a``, ``q += dt v``, the stops."""
    q, v = q_rows.T, v_rows.T
    n, nv = q_rows.shape
    acc, step = np.empty((n, nv)).T, np.empty((nv, n))
    torque_for, acceleration = controller.torque_for, plant.acceleration
    stops = plant.stops.apply if plant.stops is not None else None
    multiply, add = np.multiply, np.add

    def advance(t, tau, u):
        for i in range(sub):
            if at_physics and i:
                tau = torque_for(q, v, u)  # eq. (10) at every physics step
            a = acceleration(t + i * dt, q, v, tau, acc)
            add(v, multiply(dt, a, out=step), out=v)  # semi-implicit Euler: v += dt a,
            add(q, multiply(dt, v, out=step), out=q)  # then q += dt v
            if stops is not None:
                stops(t + (i + 1) * dt, q, v, active)

    return advance


def _contact(plant, controller, dt, sub, at_physics, q_rows, v_rows, active):
    """Per physics step: eq. (10) (after the first), the torque hooks, every active column's
    contact step (``ContactStep.step``: v and q advanced together), the stops."""
    q, v = q_rows.T, v_rows.T
    torque_for, steps, hooks = controller.torque_for, plant.contact_steps, plant.torque_hooks
    stops = plant.stops.apply if plant.stops is not None else None

    def advance(t, tau, u):
        for i in range(sub):
            if at_physics and i:
                tau = torque_for(q, v, u)  # eq. (10) at every physics step
            ts = t + i * dt
            applied = tau
            for hook in hooks:
                applied = hook.torque(ts, q, v, applied)
            for c in np.flatnonzero(active):
                q[:, c], v[:, c] = steps[c].step(q[:, c], v[:, c], applied[:, c], dt)
            if stops is not None:
                stops(ts + dt, q, v, active)
        for c in np.flatnonzero(active):
            steps[c].sample()  # the objects' poses and the forces at the next sample

    return advance


def _generic(plant, controller, step, dt, sub, at_physics, q_rows, v_rows, active):
    """Any registered integrator ``step(model, accel, q, v, dt)`` on the (nv, N) columns."""
    q, v = q_rows.T, v_rows.T
    n, nv = q_rows.shape
    model = plant.model
    torque_for, acceleration = controller.torque_for, plant.acceleration
    stops = plant.stops.apply if plant.stops is not None else None
    if model.nq != model.nv and n != 1:
        raise ValueError("the loop steps several columns of 1-DoF joints only (nq == nv)")

    def advance(t, tau, u):
        for i in range(sub):
            ts = t + i * dt
            if at_physics:
                def accel(qq, vv, ts=ts):
                    return acceleration(ts, qq, vv, torque_for(qq, vv, u), np.empty((n, nv)).T)
            else:
                def accel(qq, vv, ts=ts):
                    return acceleration(ts, qq, vv, tau, np.empty((n, nv)).T)
            if model.nq == model.nv:
                q[:], v[:] = step(model, accel, q, v, dt)
            else:  # Pinocchio's integrate on one column: the stepper sees (nq,) and (nv,) vectors
                def accel_1(qq, vv, accel=accel):
                    return accel(qq[:, None], vv[:, None])[:, 0]
                q[:, 0], v[:, 0] = step(model, accel_1, q[:, 0], v[:, 0], dt)
            if stops is not None:
                stops(ts + dt, q, v, active)

    return advance


def compiled_hooks(plant) -> tuple | None:
    """The plant's torque hooks in a compiled call, in its order (each hook's ``compiled_hook()``:
    ``armlaws.sim.compiled``), or None when one has no compiled form (then the run steps in Python)."""
    hooks = tuple(getattr(h, "compiled_hook", lambda: None)() for h in plant.torque_hooks)
    return None if any(h is None for h in hooks) else hooks


def _compiled(step, plant, controller, dt, sub, q_rows, v_rows, active, hold, hooks=()):
    """One compiled call per period for every active column (``armlaws.sim.compiled``); ``hooks``:
    the plant's torque hooks in their compiled form (``compiled_hooks``), applied and recorded there."""
    threads = plant.threads
    if hold:  # the sample's torque for every step: no RNEA, the controller's model is not used
        cm = plant.model
    else:
        cm = controller.inline_rnea[0]
    control_datas = [cm.createData() for _ in range(threads)]
    plant_datas = [plant.model.createData() for _ in range(threads)]
    stops = plant.stops
    stop_args = None if stops is None else (
        np.ascontiguousarray(stops.lower, dtype=float), np.ascontiguousarray(stops.upper, dtype=float),
        stops.enforced.astype(np.uint8), stops.restitutions, stops.first_time, stops.side, stops.worst_excess,
        stops.steps_at_stop, stops.impact_speed, stops.energy_removed)
    mask = active.view(np.uint8)
    contiguous = np.ascontiguousarray

    def advance(t, tau, u):
        step(cm, control_datas, plant.model, plant_datas, q_rows, v_rows, contiguous(u.T, dtype=float),
             contiguous(tau.T, dtype=float), dt, sub, t, hold, mask, stop_args, hooks)

    return advance


def sample_stepper(plant, controller, settings, q_rows, v_rows, active, logs, ref_rows, times):
    """``run(k0) -> k``: the loop's samples k0, k0 + 1, ... (``simulate_columns``' body) in one
    compiled call, up to the last sample or to one after whose period an active column fails the
    divergence test (the loop then makes its own check); or None when this run cannot (module
    docstring).

    ``logs``: the loop's (log_q, log_v, log_tau, log_u), each (samples, N, nv), written there;
    ``ref_rows`` (samples, N, nv) [rad]; ``times`` (samples,) [s]. The law's state is read when
    ``run`` is made and written back into the law after every call.
    """
    step = compiled.samples_function()
    model = plant.model
    entry = integrators.INTEGRATORS.entry(settings.integrator)
    laws = getattr(controller, "inline_laws", None)
    if (step is None or laws is None or plant.contact_steps is not None or plant.stop_mode
            or not (entry.data.get("inline") and model.nq == model.nv)):
        return None
    n, nv = q_rows.shape
    laws = [(np.arange(n) if columns is None else np.asarray(columns, dtype=np.int64), law) for columns, law in laws]
    terms = [law.compiled_terms(columns.size, nv) for columns, law in laws]
    hooks = compiled_hooks(plant)
    sensors = [getattr(h, "compiled_sensing", lambda: None)() for h in plant.sensor_hooks]
    if None in terms or hooks is None or len(sensors) > 1 or None in sensors:
        return None
    cm = controller.inline_rnea[0]
    threads = plant.threads
    control_datas = [cm.createData() for _ in range(threads)]
    plant_datas = [model.createData() for _ in range(threads)]
    stops = plant.stops
    stop_args = None if stops is None else (
        np.ascontiguousarray(stops.lower, dtype=float), np.ascontiguousarray(stops.upper, dtype=float),
        stops.enforced.astype(np.uint8), stops.restitutions, stops.first_time, stops.side, stops.worst_excess,
        stops.steps_at_stop, stops.impact_speed, stops.energy_removed)
    states = [law.compiled_state(columns.size, nv) for columns, law in laws]
    law_args = [(x.reshape(-1), law.realization.order, *t, np.ascontiguousarray(columns, dtype=np.int64))
                for x, (columns, law), t in zip(states, laws, terms, strict=True)]
    flat_logs = tuple(log.reshape(-1) for log in logs)  # views: the call writes the loop's logs
    ref = np.ascontiguousarray(ref_rows, dtype=float).reshape(-1)
    times = np.ascontiguousarray(times, dtype=float)
    mask = active.view(np.uint8)
    at_physics = settings.linearize_at == "physics"
    sensing = sensors[0] if sensors else None

    def run(k0: int) -> int:
        k = step(cm, control_datas, model, plant_datas, q_rows, v_rows, settings.physics_dt, settings.substeps,
                 not at_physics, mask, stop_args, hooks, law_args, sensing, flat_logs, ref, times, k0,
                 settings.max_speed)
        for x, (_, law) in zip(states, laws, strict=True):
            law.set_compiled_state(x)
        return k

    return run
