"""The interface every auxiliary law shares, and how laws step many runs at once.

After feedback linearization (eq. 10 / 15) each joint obeys
``q'' + q' + q = u_c``; an auxiliary law chooses ``u_c`` [rad] for all joints
at once from the measured state and the reference, once per control period.

The closed loop (``armlaws.sim.loop``) steps N runs as the columns of (nv, N) arrays, N = 1
being a single run. A law whose ``update`` is elementwise in such arrays declares
``columns = True`` and says in ``stack`` how the settings of several instances become one
instance over their columns (its parameters then have a trailing axis of length N); the loop
calls that same ``update`` for one run and for many, so a column is computed by the same
operations as its single run. Any other law runs one column at a time (``OneColumn``), with
its ``update`` on (nv,) arrays as written.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from types import MappingProxyType

import numpy as np

from armlaws.core.errors import NotBatchable


class AuxiliaryLaw(ABC):
    """A law producing the auxiliary signal u_c, shape (nv,) [rad].

    Subclasses keep their design in frozen settings and their memory
    (integrators, filter states) in attributes that ``reset`` clears.
    """

    name = "auxiliary"
    #: ``update`` is elementwise on (nv, N) columns and ``stack`` merges instances (module docstring)
    columns = False
    #: the settings it takes by default when its u_c is a set-point to the arm's own servo (a command
    #: kind that ``servoes``, ``--command position``): the plant its defaults are designed on, eq. (10)'s
    #: ``q'' + q' + q = u_c``, is then the servo's closed loop (``armlaws.lab.experiment.law_params_of``)
    servo_defaults = MappingProxyType({})

    @abstractmethod
    def reset(self, q0: np.ndarray, v0: np.ndarray) -> None:
        """Start a new run from state ``(q0, v0)``, shapes (nv,) (or (nv, N) for a stacked law)."""

    @abstractmethod
    def update(self, t: float, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
        """u_c [rad], shape (nv,), at time t [s] from q [rad], v [rad/s], q_ref [rad]."""

    def describe(self) -> dict:
        """The law's design figures (gains, gamma, ...), JSON-serialisable."""
        return {}

    def stack_key(self):
        """Laws of one class whose keys are equal can be stacked into one (``stack``)."""
        return None

    @classmethod
    def stack(cls, laws: list) -> AuxiliaryLaw:
        """One law of this class stepping the columns of ``laws`` (instances of it, equal
        ``stack_key``) at once; only for ``columns = True``."""
        raise NotBatchable(f"law {cls.name!r} runs one column at a time")


def per_column(values, shape) -> np.ndarray:
    """Per-law parameters (each broadcastable to ``shape``) side by side: shape ``(*shape, N)``."""
    return np.stack([np.broadcast_to(np.asarray(x, float), shape) for x in values], axis=-1)


class OneColumn:
    """A law that is not written for columns, stepped on the one column of an N = 1 run.

    ``update`` hands the law its (nv,) views of the column and returns u_c as a float64 column
    (nv, 1) (a law may return a list).
    """

    columns = True

    def __init__(self, law: AuxiliaryLaw):
        self.law = law
        self.name = law.name

    def reset(self, q0, v0) -> None:
        self.law.reset(q0[:, 0], v0[:, 0])

    def update(self, t, q, v, q_ref):
        u = np.asarray(self.law.update(t, q[:, 0], v[:, 0], q_ref[:, 0]), dtype=float)
        return u.reshape(-1, 1)


class LawGroups:
    """The columns of a batch whose laws stack into several groups (one stacked law per group,
    its columns taken from and written back to the batch's arrays)."""

    columns = True
    name = "groups"

    def __init__(self, groups, n: int):
        self.groups = groups  # [(column indices, stacked law)]
        self.n = n

    def reset(self, q0, v0) -> None:
        for index, law in self.groups:
            law.reset(q0[:, index], v0[:, index])

    def update(self, t, q, v, q_ref):
        u = np.empty((self.n, q.shape[0])).T
        for index, law in self.groups:
            u[:, index] = law.update(t, q[:, index], v[:, index], q_ref[:, index])
        return u


def stackable(law) -> bool:
    """Whether ``law`` steps columns (``AuxiliaryLaw.columns``)."""
    return bool(getattr(law, "columns", False))


def stack_laws(laws):
    """One object stepping the columns of ``laws`` (``reset`` and ``update`` on (nv, N)).

    A single law that does not step columns runs as ``OneColumn``; several laws must all step
    columns (``NotBatchable`` otherwise: the caller runs those columns on their own). Laws of one
    class and ``stack_key`` share one stacked instance.
    """
    laws = list(laws)
    if len(laws) == 1 and not stackable(laws[0]):
        return OneColumn(laws[0])
    groups = {}
    for c, law in enumerate(laws):
        if not stackable(law):
            raise NotBatchable(f"law {getattr(law, 'name', type(law).__name__)!r} runs one column at a time")
        groups.setdefault((type(law), law.stack_key()), []).append(c)
    stacked = [(cols, cls.stack([laws[c] for c in cols])) for (cls, _), cols in groups.items()]
    if len(stacked) == 1:
        return stacked[0][1]
    return LawGroups([(np.asarray(cols), law) for cols, law in stacked], len(laws))
