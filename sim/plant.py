"""The simulated arm: a model of its own, and what acts on it besides the controller.

The plant's model may differ from the controller's (model error). Plant-side
effects are ``Perturbation`` hooks (``armlaws.sim.perturbations``) applied in order: each may change the
torque that reaches the joints (saturation, friction, disturbances) and the
state the controller measures (encoder noise). With none, the plant is the
rigid-body model integrated by ABA.

``Plant`` describes one run. The loop (``armlaws.sim.loop``) steps runs as (nv, N) columns
through ``PlantColumns``, built from the ``Plant`` of every column (N = 1: a single run): one
shared model, the columns' hooks stacked kind by kind (each hook class's own ``stack``), their
joint stops stacked (``JointStops.stack``), and their collision monitors kept per column. Under
``warn`` a monitor does not change the trajectory, so its records are made after the run from
the logged samples (``computeCollisionsInParallel`` finds the samples with any contact, and the
monitor sees those); under ``stop`` the samples are checked as they come.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from armlaws.core.errors import NotBatchable, RunStopped
from armlaws.core.threads import usable
from armlaws.sim.joint_stops import JointStops
from armlaws.sim.plant_effect import ON_SENSOR, ON_TORQUE

# ABA's convention for the plant: WORLD, the one pinocchio.abaInParallel uses, so that one
# column and N columns step their plant with the same operations.
ABA_CONVENTION = pin.Convention.WORLD


def same_dynamics(a, b) -> bool:
    """Whether two Pinocchio models have the same rigid-body dynamics (joints, placements,
    inertias, armature, gravity), whatever their limits: the columns of one batch share one."""
    if a is b:
        return True
    return (a.nq == b.nq and a.nv == b.nv and list(a.joints) == list(b.joints)
            and list(a.jointPlacements) == list(b.jointPlacements) and list(a.inertias) == list(b.inertias)
            and np.array_equal(a.armature, b.armature) and a.gravity == b.gravity)


class Plant:
    """The arm being simulated.

    Parameters
    ----------
    robot : armlaws.sim.model.robot.Robot
        The plant's model (copy it before changing masses: ``robot.copy()``).
    perturbations : sequence of Perturbation
        Applied in order to the torque, and to the measurement.
    seed : int
        Seed of the generator handed to random perturbations at ``reset``.
    stops : armlaws.sim.joint_stops.JointStops, optional
        Joint limits as stops (or watched), applied after every physics step; None: the paper's
        idealized plant, whose joints pass their limits.
    monitors : sequence
        Checks of every logged sample (``reset()``, ``sample(k, t, q, v)``), e.g. collisions
        (``armlaws.sim.collision_monitor``); one may end the run by raising ``RunStopped``.
    contact : armlaws.sim.contact.arm_contact.ArmContact, optional
        Resolves the arm's contacts (table, itself, objects) at every physics step
        (``--collisions resolve``); None: no contact forces.
    name : str, optional
        Which plant this is (``armlaws.sim.plant_choice``: ``"physical"``, ``"paper"``, ...), for
        the records; None: built by hand.
    """

    def __init__(self, robot, perturbations=(), seed: int = 0, stops=None, monitors=(), name=None, contact=None):
        self.robot = robot
        self.contact = contact
        self.name = name
        self.perturbations = tuple(perturbations)
        self.seed = seed
        self.stops = stops
        self.monitors = tuple(monitors)
        self._model = robot.model
        self._data = robot.model.createData()

    @property
    def nv(self) -> int:
        return self._model.nv

    def reset(self) -> None:
        rng = np.random.default_rng(self.seed)
        for p in self.perturbations:
            p.reset(rng)
        if self.stops is not None:
            self.stops.reset()
        if self.contact is not None:
            self.contact.reset()
        for m in self.monitors:
            m.reset()

    def applied_torque(self, t, q, v, tau) -> np.ndarray:
        """Torque [N m] that reaches the joints, shape (nv,)."""
        for p in self.perturbations:
            tau = p.torque(t, q, v, tau)
        return tau

    def acceleration(self, t, q, v, tau) -> np.ndarray:
        """Joint accelerations [rad/s^2] under commanded torque ``tau``, shape (nv,)."""
        if self.perturbations:
            tau = self.applied_torque(t, q, v, tau)
        return pin.aba(self._model, self._data, q, v, tau, ABA_CONVENTION)

    def measure(self, k, t, q, v):
        """The measured ``(q, v)`` the controller sees at sample k (time t [s])."""
        for p in self.perturbations:
            q, v = p.measure(k, t, q, v)
        return q, v


class _OneColumnHook:
    """A hook without a column form, on the one column of an N = 1 run ((nv,) views)."""

    def __init__(self, hook):
        self.hook = hook
        self.acts_on = getattr(hook, "acts_on", ON_TORQUE)

    def torque(self, t, q, v, tau):
        return np.asarray(self.hook.torque(t, q[:, 0], v[:, 0], tau[:, 0]), dtype=float).reshape(-1, 1)

    def measure(self, k, t, q, v):
        qm, vm = self.hook.measure(k, t, q[:, 0], v[:, 0])
        return np.asarray(qm, dtype=float).reshape(-1, 1), np.asarray(vm, dtype=float).reshape(-1, 1)

    def scatter(self, columns):
        pass


def stack_hooks(hook_lists, nv: int, samples: int, duration: float) -> list:
    """The hooks of N columns as one hook per kind, in the order every column applies them (a
    column without a kind: the identity there). A run of its own may have hooks without a column
    form (``_OneColumnHook``); for N > 1 those raise ``NotBatchable``, as do columns that order
    their hooks differently or have a kind twice."""
    seen, after = [], {}  # the kinds in order of first appearance; kind -> kinds a column applies after it
    for hooks in hook_lists:
        kinds_here = [type(h) for h in hooks]
        if len(set(kinds_here)) != len(kinds_here):
            raise NotBatchable("a run applies one kind of plant hook twice")
        for kind in kinds_here:
            if kind not in seen:
                seen.append(kind)
            after.setdefault(kind, set())
        for a, b in zip(kinds_here, kinds_here[1:], strict=False):
            after[a].add(b)
    kinds, placed = [], set()  # every column's order kept (a topological order, ties by first appearance)
    while len(kinds) < len(seen):
        ready = [k for k in seen if k not in placed and not any(k in after[o] for o in seen if o not in placed)]
        if not ready:
            raise NotBatchable("the runs apply their plant hooks in different orders")
        kinds.append(ready[0])
        placed.add(ready[0])
    out = []
    for kind in kinds:
        per_column = [next((h for h in hooks if type(h) is kind), None) for hooks in hook_lists]
        if getattr(kind, "columns", False):
            out.append(kind.stack(per_column, nv, samples, duration))
        elif len(hook_lists) == 1:
            out.append(_OneColumnHook(per_column[0]))
        else:
            raise NotBatchable(f"the plant hook {kind.__name__} steps one run at a time")
    return out


class PlantColumns:
    """The plants of N columns stepped as one (module docstring).

    Parameters
    ----------
    plants : sequence of Plant
        One per column, with equal models (``NotBatchable`` otherwise); not yet reset.
    threads : int
        Threads of Pinocchio's parallel algorithms (N > 1).
    """

    def __init__(self, plants, threads: int = 1):
        self.plants = list(plants)
        if not self.plants:
            raise NotBatchable("a batch needs at least one run")
        self.robot = self.plants[0].robot
        self.model = self.robot.model
        self.data = self.model.createData()
        self.nv, self.n = self.model.nv, len(self.plants)
        for p in self.plants[1:]:
            if not same_dynamics(p.robot.model, self.model):
                raise NotBatchable("the runs of a batch must share one plant model")
        self.threads = usable(threads) if self.n > 1 else 1
        self.pool = pin.ModelPool(self.model, self.threads) if self.n > 1 else None
        has_stops = {p.stops is not None for p in self.plants}
        if len(has_stops) > 1:
            raise NotBatchable("the runs of a batch must all have joint stops, or none")
        self.stops = None
        self.monitors = [p.monitors for p in self.plants]
        if len({p.contact is None for p in self.plants}) > 1:
            raise NotBatchable("the runs of a batch must all resolve contacts, or none")
        # one contact step per column (each keeps its own scratch data and last contacts); None: none
        self.contact_steps = None if self.plants[0].contact is None else [p.contact for p in self.plants]
        self.stop_mode = any(m.mode == "stop" for ms in self.monitors for m in ms)
        self.torque_hooks, self.sensor_hooks, self.limiting_hooks = [], [], []
        self._geometry_pools = {}  # id(CollisionModel) -> GeometryPool

    def reset(self, samples: int, duration: float) -> None:
        """Start every column (each plant's ``reset``: its seeded hooks, stops and monitors) and
        stack their hooks and stops for a run of ``samples`` samples over ``duration`` [s]."""
        for p in self.plants:
            p.reset()
        hooks = stack_hooks([p.perturbations for p in self.plants], self.nv, samples, duration)
        self.torque_hooks = [h for h in hooks if getattr(h, "acts_on", ON_TORQUE) == ON_TORQUE]
        self.limiting_hooks = [h for h in self.torque_hooks if callable(getattr(h, "limited", None))]
        self.sensor_hooks = [h for h in hooks if getattr(h, "acts_on", ON_TORQUE) == ON_SENSOR]
        if self.plants[0].stops is not None:
            self.stops = JointStops.stack([p.stops for p in self.plants])

    def end_column(self, c: int) -> None:
        """Column c ended early: its records back in its own hooks and stops now (it is stepped
        no further, or from rest by the Python steppers, unused)."""
        self._scatter([c])

    def finish(self, active) -> None:
        """After the run: the records of the columns still running back in their hooks and stops."""
        self._scatter(np.flatnonzero(active).tolist())

    def _scatter(self, columns) -> None:
        for hook in self.torque_hooks + self.sensor_hooks:
            hook.scatter(columns)
        if self.stops is not None:
            self.stops.scatter(columns)

    def measure(self, k: int, t: float, q, v):
        """What the columns' sensors report at sample k, ``(q, v)`` each (nv, N)."""
        for hook in self.sensor_hooks:
            q, v = hook.measure(k, t, q, v)
        return q, v

    def delivered(self, t: float, q, v, tau) -> np.ndarray:
        """The torque [N m] the actuators deliver for the commanded ``tau`` (nv, N) at the state
        ``(q, v)``: each torque hook that limits it (``limited``: the saturation, the motors'
        envelope), without their records; what the loop logs as ``tau``. The first physics step
        of the period applies these same values (the hooks' ``torque`` computes ``limited``)."""
        for hook in self.limiting_hooks:
            tau = hook.limited(t, q, v, tau)
        return tau

    def acceleration(self, t: float, q, v, tau, out) -> np.ndarray:
        """Joint accelerations [rad/s^2] of every column under commanded torques ``tau``, into
        ``out`` (nv, N), columns contiguous."""
        for hook in self.torque_hooks:
            tau = hook.torque(t, q, v, tau)
        if self.n == 1:
            out[:, 0] = pin.aba(self.model, self.data, q[:, 0], v[:, 0], tau[:, 0], ABA_CONVENTION)
        else:
            pin.abaInParallel(self.threads, self.pool, q, v, tau, out)
        return out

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
        """Warn-mode monitors: each column's records from its logged samples (module docstring).

        A monitor sees only the samples where one of its still active pairs touches: the
        earliest such sample is found among the logged ones by one parallel check, the monitor
        records it (and stops checking the pairs that touched there), and the search goes on
        after it with the pairs left, so a pair resting in contact is not checked again, as in
        a run that checks its samples as they come."""
        for c, monitors in enumerate(self.monitors):
            for monitor in monitors:
                if monitor.mode == "stop":
                    continue
                monitor.reset()
                ks = np.arange(0, lengths[c], monitor.stride)
                checked = ks.size  # every stride-th sample, as a run checking them as they come
                while ks.size:
                    touching = self._any_contact(monitor.collisions, logs_q[c][ks], refresh=True, first=True)
                    hits = np.flatnonzero(touching)
                    if hits.size == 0:
                        break
                    k = int(ks[hits[0]])
                    monitor.sample(k, times[k], logs_q[c][k], None)
                    ks = ks[hits[0] + 1:]
                monitor.checks = checked

    def _any_contact(self, collisions, qs, refresh: bool = False, first: bool = False) -> np.ndarray:
        """Whether any checked pair of ``collisions`` touches at each configuration, qs (n, nq);
        refresh: check only the pairs active now (the pool holds the activation it was last
        given; the stop-mode checks keep every pair active); first: on one thread, stop at the
        first configuration in contact (those after it read False)."""
        pool = self._geometry_pools.get(id(collisions))
        if pool is None:
            pool = self._geometry_pools[id(collisions)] = pin.GeometryPool(collisions.model, collisions.geom,
                                                                            self.threads)
        if refresh:
            pool.update(collisions.geom_data)
        return np.asarray(pin.computeCollisionsInParallel(self.threads, pool, np.asfortranarray(qs.T), True,
                                                          first and self.threads == 1), dtype=bool)
