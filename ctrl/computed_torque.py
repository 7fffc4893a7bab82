"""Feedback linearization, eq. (10) / (15) of the paper.

    tau = M(q) (u_c - q' - q) + g(q) + V(q, q')

With the controller's model equal to the plant, every joint then obeys
``q'' + q' + q = u_c`` exactly. The right-hand side is one RNEA call,
``rnea(q, v, a)`` with ``a = u_c - v - q``, since RNEA returns
``M a + V + g``. The model inside the controller is its own ``Robot`` and may
differ from the plant's (model error).

The closed loop steps N runs as (nv, N) columns: ``FeedbackLinearization.stack`` gives one
controller over the columns of several (their laws stacked, ``armlaws.ctrl.auxiliary``), whose
``torque_for`` computes eq. (10) column by column with the same RNEA (``rneaInParallel`` for
N > 1, the same algorithm per column).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from armlaws.core.errors import ConfigError, NotBatchable
from armlaws.core.threads import usable
from armlaws.ctrl.auxiliary import AuxiliaryLaw, LawGroups, stack_laws
from armlaws.sim.plant import same_dynamics


class FeedbackLinearization:
    """A controller: an auxiliary law wrapped by eq. (10).

    Parameters
    ----------
    model : armlaws.sim.model.robot.Robot
        The controller's model of the arm (its M, V, g).
    law : AuxiliaryLaw
        Produces u_c once per control period.
    """

    #: ``torque_for`` steps (nv, N) columns and ``stack`` merges controllers (a subclass that
    #: redefines ``torque_for`` for (nv,) vectors says False: its runs go one at a time)
    columns = True

    def __init__(self, model, law: AuxiliaryLaw):
        if model.nq != model.nv:
            raise ConfigError(
                f"feedback linearization needs nq == nv (1-DoF joints); {model.name} has "
                f"nq={model.nq}, nv={model.nv}"
            )
        self.model = model
        self.law = law
        self._pin_model = model.model
        self._pin_data = model.model.createData()
        self._pool = None  # ModelPool of a stacked controller (N > 1)
        self._threads = 1

    @property
    def name(self) -> str:
        return self.law.name

    def reset(self, q0, v0) -> None:
        """Start a new run from ``(q0, v0)``."""
        self.law.reset(np.asarray(q0, dtype=float), np.asarray(v0, dtype=float))

    def update(self, t, q, v, q_ref) -> np.ndarray:
        """Step the auxiliary law: u_c [rad], shape (nv,), held for one control period."""
        return self.law.update(t, q, v, q_ref)

    def torque_for(self, q, v, u_c) -> np.ndarray:
        """eq. (10): tau = M(q)(u_c - v - q) + g(q) + V(q, v) [N m], shape (nv,) or (nv, N)."""
        if q.ndim == 1:  # rnea returns a new array (Pinocchio copies data.tau out)
            return pin.rnea(self._pin_model, self._pin_data, q, v, u_c - v - q)
        a = u_c - v - q
        if q.shape[1] == 1:
            return pin.rnea(self._pin_model, self._pin_data, q[:, 0], v[:, 0], a[:, 0]).reshape(-1, 1)
        out = np.empty(q.shape[::-1]).T  # columns contiguous: Pinocchio's batch layout
        pin.rneaInParallel(self._threads, self._pool, q, v, a, out)
        return out

    @property
    def inline_rnea(self):
        """``(model, data)`` of eq. (10)'s one RNEA, for a caller that writes it out.

        The loop's hot path (``armlaws.sim.stepping``) evaluates eq. (10) at every physics step
        as ``rnea(model, data, q, v, (u_c - v) - q)`` into its own buffers (or in compiled code)
        instead of calling ``torque_for``: the same operations in the same order, so the same
        torque bit for bit (tests/sim/test_loop.py). None when a subclass redefines ``torque_for``:
        then it is called.
        """
        if type(self).torque_for is not FeedbackLinearization.torque_for:
            return None
        return self._pin_model, self._pin_data

    @property
    def inline_laws(self):
        """``[(columns, law), ...]``: the auxiliary law, or each stacked group of it with its
        column indices (None: every column), for a caller that steps their realizations itself
        (in compiled code, ``LinearLaw.compiled_terms``) in place of ``update``; None when this
        controller's ``update`` or ``torque_for`` is redefined or a law has no such form."""
        if self.inline_rnea is None or type(self).update is not FeedbackLinearization.update:
            return None
        parts = getattr(self.law, "groups", None) if isinstance(self.law, LawGroups) else [(None, self.law)]
        if all(callable(getattr(law, "compiled_terms", None)) for _, law in parts):
            return list(parts)
        return None

    def torque(self, t, q, v, q_ref) -> np.ndarray:
        """One control step: the auxiliary law, then eq. (10)."""
        return self.torque_for(q, v, self.update(t, q, v, q_ref))

    @classmethod
    def stack(cls, controllers, threads: int = 1) -> FeedbackLinearization:
        """One controller stepping the columns of ``controllers`` (their ``update`` and
        ``torque_for`` on (nv, N) arrays): their laws stacked (``stack_laws``), eq. (10) on the
        first one's model, which every column must share (``NotBatchable`` otherwise).

        Parameters
        ----------
        controllers : sequence of FeedbackLinearization
        threads : int
            Threads of Pinocchio's ``rneaInParallel`` when there is more than one column.
        """
        controllers = list(controllers)
        first = controllers[0]
        if not cls.columns:
            raise NotBatchable(f"{cls.__name__} steps one run at a time")
        for c in controllers:
            if type(c) is not cls or not same_dynamics(c.model.model, first.model.model):
                raise NotBatchable("the columns of a batch need one controller model and plain eq. (10)")
        out = cls(first.model, stack_laws([c.law for c in controllers]))
        if len(controllers) > 1:
            out._threads = usable(threads)
            out._pool = pin.ModelPool(first.model.model, out._threads)
        return out
