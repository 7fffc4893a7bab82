"""The closed loop of ``armlaws.sim.loop`` for a batch of runs in lock-step.

Every control period each column's measurement goes through its law (``controller.update``) and
eq. (10) (``controller.torque_for``) for all columns at once; between samples the physics steps
evaluate eq. (10) (``linearize_at="physics"``), the columns' plant hooks and the rigid-body
dynamics for all columns, then semi-implicit Euler as two in-place updates of the (nv, N) state.
The operations and their order are the single loop's inline path, so a column is its single
run: bit for bit where the law's update is elementwise (PD, MPC), to round-off where it is a
matrix product (H-infinity).

A column that diverges, or whose monitor stops it, ends there: its log is cut as the single
run's would be and its error recorded; it is stepped on from rest (its numbers are not used) so
that the batch stays finite.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from armlaws.core.errors import ConfigError, RunStopped, SimulationDiverged
from armlaws.core.fields import POSITIVE, require
from armlaws.sim import integrators
from armlaws.sim.batch.perturbations import NotBatchable
from armlaws.sim.integrators import add_scaled
from armlaws.sim.loop import LoopSettings
from armlaws.sim.trajectory import Trajectory

# Elements per BLAS call in the Euler update: OpenBLAS runs a daxpy of more than 10,000 on its
# own threads, which then compete with the batch's OpenMP threads (measured: N = 4096 on two
# threads fell to a quarter of its speed). Below that it runs on the calling thread.
BLAS_CHUNK = 8192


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


def simulate_batch(plant, controller, q_ref, duration: float, settings: LoopSettings | None = None,
                   q0=None, v0=None) -> BatchRun:
    """Simulate N closed loops in lock-step for ``duration`` [s].

    Parameters
    ----------
    plant : armlaws.sim.batch.plant.BatchPlant
        The columns' plants (one shared model).
    controller : armlaws.ctrl.batch.BatchLinearization
        ``reset(q0, v0)``, ``update(t, q, v, q_ref) -> u_c`` and ``torque_for(q, v, u_c, out)``
        on (nv, N) arrays.
    q_ref : array, shape (n_steps, nv, N)
        Each column's reference at the control samples, ``n_steps = round(duration /
        control_period) + 1``.
    settings : LoopSettings, optional
        The loop's sampling (default ``LoopSettings()``); every column has the same.
    q0, v0 : array, shape (nv, N), optional
        Initial states (default: zero configuration, at rest).

    Returns
    -------
    BatchRun
        Each column's trajectory (cut where it diverged or was stopped) and error, as the single
        loop's ``Run`` or exception would carry them.
    """
    duration = require("duration", duration, POSITIVE, "s")
    settings = LoopSettings() if settings is None else settings
    if not integrators.INTEGRATORS.entry(settings.integrator).data.get("inline"):
        raise NotBatchable(f"integrator {settings.integrator!r}: the batch steps semi-implicit Euler only")
    nv, N = plant.nv, plant.n
    if plant.model.nq != nv:
        raise NotBatchable("the batch's position update is a vector add: revolute and prismatic joints only")
    Tc, dt, sub = settings.control_period, settings.physics_dt, settings.substeps
    n = int(round(duration / Tc)) + 1
    q_ref = np.asarray(q_ref, dtype=float)
    if q_ref.shape != (n, nv, N):
        raise ConfigError(f"q_ref has shape {q_ref.shape}; expected ({n}, {nv}, {N})")
    # the state: (N, nv) row-major buffers, seen as (nv, N) columns (Pinocchio's batch layout)
    q_rows = np.zeros((N, nv)) if q0 is None else np.array(np.asarray(q0, float).T, order="C")
    v_rows = np.zeros((N, nv)) if v0 is None else np.array(np.asarray(v0, float).T, order="C")
    q, v = q_rows.T, v_rows.T
    if q.shape != (nv, N) or v.shape != (nv, N):
        raise ConfigError(f"q0 and v0 must have shapes ({nv}, {N})")
    rest_q = q.copy()
    t_log = np.arange(n) * Tc
    times = t_log.tolist()
    log_q, log_v, log_tau, log_u = (np.empty((N, n, nv)) for _ in range(4))
    errors, lengths, active = [None] * N, np.full(N, n), np.ones(N, dtype=bool)

    plant.reset(duration, n)
    if plant.stops is not None:
        for c, stops in enumerate(plant.stops):
            stops.check_start(q[:, c])
    controller.reset(q, v)
    at_physics = settings.linearize_at == "physics"
    tau, acc = (np.empty((N, nv)).T for _ in range(2))
    # flat views of the state for the semi-implicit Euler update in place by BLAS, as the single
    # loop does it (integrators.add_scaled: per element the same arithmetic, whatever N)
    q_flat, v_flat = q_rows.reshape(-1), v_rows.reshape(-1)
    spans = [slice(i, i + BLAS_CHUNK) for i in range(0, N * nv, BLAS_CHUNK)]
    max_speed = settings.max_speed

    def end(c, k, error):
        errors[c], lengths[c], active[c] = error, k, False
        q[:, c], v[:, c] = rest_q[:, c], 0.0

    start = time.perf_counter()
    for k in range(n):
        t = times[k]
        log_q[:, k], log_v[:, k] = q.T, v.T
        qm, vm = plant.measure(k, q, v) if plant.measure_hooks else (q, v)  # the laws copy what they keep
        u = controller.update(t, qm, vm, q_ref[k])
        torque = controller.torque_for(qm, vm, u, tau)
        log_tau[:, k], log_u[:, k] = torque.T, u.T
        if plant.stop_mode:
            for c, exc in plant.check_sample(k, t, q, v, active):
                end(c, k + 1, RunStopped(float(t), exc.reason))
        if k == n - 1:
            break
        for i in range(sub):
            if at_physics and i:
                torque = controller.torque_for(q, v, u, tau)  # eq. (10) at every physics step
            a = plant.acceleration(t + i * dt, q, v, torque, acc).T.reshape(-1)
            for s in spans:
                add_scaled(a[s], v_flat[s], dt)  # v += dt a
            for s in spans:
                add_scaled(v_flat[s], q_flat[s], dt)  # q += dt v
            if plant.stops is not None:
                plant.apply_stops(t + (i + 1) * dt, q, v, active)
        fastest = np.abs(v).max(axis=0)
        for c in np.flatnonzero(~(fastest <= max_speed) & active):  # NaN fails the comparison too
            reason = ("non-finite state" if not np.isfinite(fastest[c]) else
                      f"joint speed {fastest[c]:.3g} rad/s exceeds max_speed={max_speed} rad/s")
            end(c, k + 1, SimulationDiverged(t + Tc, reason, None))
    wall = time.perf_counter() - start
    plant.replay_monitors(log_q, lengths, times)
    names = plant.robot.joint_names
    trajectories = []
    for c in range(N):
        m = int(lengths[c])
        traj = Trajectory(list(names), t_log[:m], q_ref[:m, :, c].copy(), log_q[c, :m], log_v[c, :m],
                          log_tau[c, :m], log_u[c, :m])
        trajectories.append(traj)
        if errors[c] is not None:
            errors[c].trajectory = traj
    return BatchRun(trajectories, errors, wall, float(t_log[-1]))
