"""The simulated arms of a batch: one shared model, each column's own perturbations, stops and monitors.

``BatchPlant(plants)`` takes the single ``Plant`` of every column (``armlaws.sim.perturbations.build_plant``;
their models must be equal: the caller groups runs by plant model) and steps them as one:

- the rigid-body dynamics of all columns in one ``pinocchio.abaInParallel`` call over a
  ``ModelPool`` of the shared model, after the columns' torque hooks (``perturbations``);
- joint stops: a column past a limit is found by one comparison over the batch, then handed to
  its own ``JointStops.apply`` (the single plant's, so the same clamp, impulse and records);
- collision monitors: every column keeps its own ``CollisionMonitor`` (they may share one
  ``CollisionModel``). Under ``warn`` the trajectory is the contact-free one, so a column's
  records are made after the run from its logged samples: ``computeCollisionsInParallel`` over
  all of them finds the samples with any contact, and the monitor sees those (the others would
  not have touched either). Under ``stop`` the samples are checked as they come and a column's
  run ends at its first contact.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from armlaws.core.errors import RunStopped
from armlaws.sim.batch.perturbations import NotBatchable, batch_hooks
from armlaws.sim.batch.threads import usable
from armlaws.sim.plant import ABA_CONVENTION


class BatchPlant:
    """The plants of a batch (module docstring).

    Parameters
    ----------
    plants : sequence of armlaws.sim.plant.Plant
        One per column, with equal models; not yet reset.
    threads : int
        Threads of Pinocchio's parallel algorithms.
    """

    def __init__(self, plants, threads: int):
        self.plants = list(plants)
        if not self.plants:
            raise NotBatchable("a batch needs at least one run")
        self.robot = self.plants[0].robot
        self.model = self.robot.model
        self.nv, self.n = self.model.nv, len(self.plants)
        self.threads = usable(threads)
        self.pool = pin.ModelPool(self.model, self.threads)
        if ABA_CONVENTION != pin.Convention.WORLD:  # abaInParallel's convention
            raise NotBatchable("the batch's ABA is Pinocchio's WORLD convention, the single plant's is not")
        modes = {None if p.stops is None else p.stops.mode for p in self.plants}
        if len(modes) > 1:
            raise NotBatchable("the runs of a batch must all have joint stops, or none")
        self.stops = [p.stops for p in self.plants] if modes != {None} else None
        if self.stops is not None:
            self.lower = self.robot.limits.lower[:, None]
            self.upper = self.robot.limits.upper[:, None]
        self.monitors = [p.monitors for p in self.plants]
        self.stop_mode = any(m.mode == "stop" for ms in self.monitors for m in ms)
        self.torque_hooks, self.measure_hooks = (), ()
        self._geometry_pools = {}  # id(CollisionModel) -> GeometryPool

    def reset(self, duration: float, samples: int) -> None:
        """Start every column (each plant's ``reset``: its seeded hooks, stops and monitors), and draw
        the columns' random streams ahead for ``samples`` samples over ``duration`` [s]."""
        for p in self.plants:
            p.reset()
        self.torque_hooks, self.measure_hooks = batch_hooks([p.perturbations for p in self.plants], self.nv,
                                                            duration, samples)

    def measure(self, k: int, q, v):
        """What the columns' encoders report at sample k, ``(q, v)`` each (nv, N)."""
        for hook in self.measure_hooks:
            q, v = hook.measure(k, q, v)
        return q, v

    def acceleration(self, t: float, q, v, tau, out) -> np.ndarray:
        """Joint accelerations [rad/s^2] of every column under commanded torques ``tau``, into ``out``."""
        for hook in self.torque_hooks:
            tau = hook.torque(t, q, v, tau)
        pin.abaInParallel(self.threads, self.pool, q, v, tau, out)
        return out

    def apply_stops(self, t: float, q, v, active) -> None:
        """After a physics step ending at time t [s]: each active column past a limit through its
        own ``JointStops.apply`` (in place on its columns of q and v)."""
        past = ((q > self.upper) | (q < self.lower)).any(axis=0)
        for c in np.flatnonzero(past & active):
            self.stops[c].apply(t, q[:, c], v[:, c])

    def check_sample(self, k: int, t: float, q, v, active) -> list:
        """Stop-mode monitors at sample k: ``[(column, RunStopped), ...]`` of the columns whose run ends
        there. The active columns sharing a collision model are checked in one parallel call."""
        by_model = {}
        for c in np.flatnonzero(active):
            for monitor in self.monitors[c]:
                if monitor.mode == "stop" and not k % monitor.stride:
                    by_model.setdefault(id(monitor.collisions), []).append((c, monitor))
        ended = []
        for members in by_model.values():
            cols = [c for c, _ in members]
            hits = self._any_contact(members[0][1].collisions, q[:, cols].T)
            for (c, monitor), hit in zip(members, hits, strict=True):
                if not hit:
                    monitor.checks += 1
                    continue
                try:
                    monitor.sample(k, t, q[:, c], v[:, c])  # no pair of this column is off yet
                except RunStopped as exc:
                    ended.append((c, exc))
                finally:
                    monitor.collisions.activate_all()  # the model is shared: undo what this column turned off
        return ended

    def replay_monitors(self, logs_q, lengths, times) -> None:
        """Warn-mode monitors: each column's records from its logged samples (module docstring)."""
        for c, monitors in enumerate(self.monitors):
            for monitor in monitors:
                if monitor.mode == "stop":
                    continue
                monitor.reset()
                ks = np.arange(0, lengths[c], monitor.stride)
                if ks.size == 0:
                    continue
                hits = self._any_contact(monitor.collisions, logs_q[c][ks])
                for k in ks[hits]:
                    monitor.sample(int(k), times[k], logs_q[c][k], None)
                monitor.checks = int(ks.size)

    def _any_contact(self, collisions, qs) -> np.ndarray:
        """Whether any checked pair of ``collisions`` touches at each configuration, qs (n, nq)."""
        pool = self._geometry_pools.get(id(collisions))
        if pool is None:
            pool = self._geometry_pools[id(collisions)] = pin.GeometryPool(collisions.model, collisions.geom,
                                                                            self.threads)
        return np.asarray(pin.computeCollisionsInParallel(self.threads, pool, np.asfortranarray(qs.T)), dtype=bool)
