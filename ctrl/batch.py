"""Feedback linearization (eq. 10) and the paper's auxiliary laws over a batch of runs.

A batch (``armlaws.sim.batch``) holds N runs as the columns of (nv, N) arrays. Here:

- ``BatchLinearization``: eq. (10), ``tau = rnea(q, v, u_c - v - q)``, for every column in one
  ``pinocchio.rneaInParallel`` call, around the columns' auxiliary laws;
- the laws vectorized: PD, the paper's MPC (eq. 11) and H-infinity are linear maps of the
  measured state and the reference, so one update serves every column of a law, each with its
  own gains. PD and MPC are elementwise, the single law's operations in the same order (so a
  column is the single run bit for bit); H-infinity steps the controller states of all columns
  and joints as one matrix product per control step (to round-off).

Laws not in ``BATCH_LAWS`` (``mpc-qp``'s per-point QP, the MPC preview, the reference
feedforward, plug-ins) are refused with ``NotBatchable``: those points run on the single loop.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from armlaws.ctrl.hinf import Hinf
from armlaws.ctrl.mpc import MPC
from armlaws.ctrl.pd import PD
from armlaws.sim.batch.perturbations import NotBatchable
from armlaws.sim.batch.threads import usable


def _rows(values, nv: int) -> np.ndarray:
    """Per-column gains (a scalar or (nv,) each) as an (nv, len(values)) array."""
    return np.column_stack([np.broadcast_to(np.asarray(x, float), (nv,)) for x in values])


class BatchPD:
    """``u_c = q_ref + kp (q_ref - q) - kd q'`` per column (``armlaws.ctrl.pd.PD``)."""

    def __init__(self, laws, nv):
        self.kp = _rows([law.settings.kp for law in laws], nv)
        self.kd = _rows([law.settings.kd for law in laws], nv)

    def reset(self, q0, v0):
        pass  # memoryless

    def update(self, t, q, v, q_ref):
        return q_ref + self.kp * (q_ref - q) - self.kd * v


class BatchMPC:
    """The MPC per column (``armlaws.ctrl.mpc.MPC``), for columns of one form, each with the
    gains of its own design (horizons, r_w): incremental (the paper's eq. 11),
    ``x = [q - q_prev, v - v_prev, q]`` and ``u_c += K_y r - K_mpc x``; positional,
    ``x = [q, v]`` and ``u_c = K_y r - K_mpc x``. The single law's operations in the same order."""

    def __init__(self, laws, nv):
        forms = {law.settings.incremental for law in laws}
        if len(forms) != 1:
            raise ValueError("BatchMPC takes columns of one MPC form")  # BATCH_LAWS groups by form
        self.incremental = forms.pop()
        self.K_y = np.array([[law.design.K_y for law in laws]])
        gains = np.array([law.design.K_mpc for law in laws]).T[:, None, :]  # (n, 1, N)
        if self.incremental:
            self.K_dq, self.K_dv, self.K_q = gains
        else:
            self.K_q, self.K_v = gains
        self._q_prev = self._v_prev = self._u = None

    def reset(self, q0, v0):
        self._q_prev, self._v_prev, self._u = np.array(q0), np.array(v0), np.array(q0)

    def update(self, t, q, v, q_ref):
        if self.incremental:  # eq. (11): u_c accumulates the moves
            self._u = self._u + (self.K_y * q_ref - self.K_q * q
                                 - self.K_dq * (q - self._q_prev) - self.K_dv * (v - self._v_prev))
            self._q_prev, self._v_prev = q.copy(), v.copy()
        else:
            self._u = self.K_y * q_ref - self.K_q * q - self.K_v * v
        return self._u


class BatchHinf:
    """``u_c = q0 + K e`` per column and joint (``armlaws.ctrl.hinf.Hinf``), for columns sharing one
    design: the discrete K's states of all of them stepped as one matrix product."""

    def __init__(self, laws, nv):
        law = laws[0]
        self.At, self.B, self.Ct, self.D = law.row_form
        self.nv, self.n = nv, len(laws)
        self._x = self._u0 = None

    def reset(self, q0, v0):
        self._u0 = np.array(q0)
        self._x = np.zeros((self.n * self.nv, self.At.shape[0]))  # row c * nv + j: column c, joint j

    def update(self, t, q, v, q_ref):
        e = q_ref - q
        flat = e.T.reshape(-1)
        u = self._u0 + (self._x @ self.Ct).reshape(self.n, self.nv).T + self.D * e
        self._x = self._x @ self.At + np.outer(flat, self.B)
        return u


def _hinf_key(law):
    return id(law.design)  # columns with one design object share K


# The law classes a batch vectorizes (exactly these types: subclasses change the update), the
# vectorized form, and what makes columns share one instance of it.
BATCH_LAWS = {PD: (BatchPD, lambda law: None), MPC: (BatchMPC, lambda law: law.settings.incremental),
              Hinf: (BatchHinf, _hinf_key)}


def batchable_law(law) -> str | None:
    """None when ``law`` has a batched form, else why not (one line)."""
    if type(law) not in BATCH_LAWS:
        return f"law {getattr(law, 'name', type(law).__name__)!r} has no batched form"
    return None


class BatchLinearization:
    """A batch controller: eq. (10) for every column around the columns' auxiliary laws.

    Parameters
    ----------
    model : armlaws.sim.model.robot.Robot
        The controllers' model of the arm (shared by the columns).
    laws : sequence of AuxiliaryLaw
        One per column (columns may share an instance: its design is only read).
    threads : int
        Threads of ``pinocchio.rneaInParallel``.
    """

    def __init__(self, model, laws, threads: int):
        if model.nq != model.nv:
            raise NotBatchable(f"feedback linearization needs nq == nv; {model.name} has nq={model.nq}")
        self.model, self.laws, self.threads = model, list(laws), usable(threads)
        self.nv, self.n = model.nv, len(self.laws)
        self.pool = pin.ModelPool(model.model, self.threads)
        groups = {}
        for c, law in enumerate(self.laws):
            why = batchable_law(law)
            if why is not None:
                raise NotBatchable(why)
            cls, key = BATCH_LAWS[type(law)]
            groups.setdefault((cls, key(law)), []).append(c)
        self.groups = []
        for (cls, _), cols in groups.items():
            index = slice(None) if cols == list(range(self.n)) else np.asarray(cols)
            self.groups.append((index, cls([self.laws[c] for c in cols], self.nv)))
        self._a = np.empty((self.n, self.nv)).T

    def reset(self, q0, v0) -> None:
        """Start every column from its ``(q0, v0)``, shape (nv, N) each."""
        for index, group in self.groups:
            group.reset(q0[:, index], v0[:, index])

    def update(self, t, q, v, q_ref) -> np.ndarray:
        """u_c [rad] of every column, shape (nv, N), held for one control period."""
        if len(self.groups) == 1 and isinstance(self.groups[0][0], slice):
            return self.groups[0][1].update(t, q, v, q_ref)
        u = np.empty((self.n, self.nv)).T
        for index, group in self.groups:
            u[:, index] = group.update(t, q[:, index], v[:, index], q_ref[:, index])
        return u

    def torque_for(self, q, v, u_c, out) -> np.ndarray:
        """eq. (10) for every column into ``out`` [N m], shape (nv, N)."""
        a = self._a
        np.subtract(u_c, v, out=a)
        np.subtract(a, q, out=a)  # a = u_c - v - q, as FeedbackLinearization.torque_for
        pin.rneaInParallel(self.threads, self.pool, q, v, a, out)
        return out
