"""Auxiliary laws that are discrete linear systems, and their one update.

PD, the paper's incremental MPC (its closed-form gains, eq. 11) and H-infinity (its Tustin K)
are each, per joint, a discrete linear system with the reference as an input::

    u_c(k)   = C x(k) + D w(k),                 w = (q_ref, q, v)
    x(k + 1) = A x(k) + B w(k) + E u_c(k),      x(0) = X0 (q0, v0)

``E`` feeds the output back into the state (the MPC keeps the u_c it sent); the standard form
of the same system is ``(A + E C, B + E D, C, D)`` (``Realization.standard``). Every entry is
one number or one per joint, shape (J,), J = 1 or nv.

``LinearLaw.update`` is this realization's update and the only one these laws have: elementwise
on (nv,) or (nv, N) arrays, each output and state a sum of products in a fixed order (states,
then inputs, then the output), columns of a matrix that are zero for every joint skipped (its
structure, part of ``stack_key``: laws stack only with laws of the same structure), so a column
of a stacked law (each column its own coefficients, shape (..., J, N)) is computed by the
operations of its single run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.ctrl.auxiliary import AuxiliaryLaw, per_column

INPUTS = ("q_ref", "q", "v")  # w: the reference [rad], the position [rad], the velocity [rad/s]


@dataclass(frozen=True)
class Realization:
    """One joint's law as a discrete linear system (module docstring); the last axis of every
    array is the joint's, length J (1: every joint alike, or nv).

    A : (nx, nx, J), B : (nx, 3, J), C : (nx, J), D : (3, J), E : (nx, J), X0 : (nx, 2, J)
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    E: np.ndarray
    X0: np.ndarray

    @classmethod
    def of(cls, A=None, B=None, C=None, D=None, E=None, X0=None, nx: int = 0) -> Realization:
        """A realization from matrices of one joint (or with a trailing joint axis); absent ones are zero."""
        def arr(x, shape):
            x = np.zeros((*shape, 1)) if x is None else np.asarray(x, dtype=float)
            return x if x.ndim == len(shape) + 1 else x[..., None]
        return cls(arr(A, (nx, nx)), arr(B, (nx, 3)), arr(C, (nx,)), arr(D, (3,)), arr(E, (nx,)), arr(X0, (nx, 2)))

    @property
    def order(self) -> int:
        return self.A.shape[0]

    def standard(self, joint: int = 0):
        """``(A + E C, B + E D, C, D)`` of joint ``joint``: ``x+ = A x + B w``, ``u_c = C x + D w``."""
        A, B, C, D, E = (m[..., min(joint, m.shape[-1] - 1)] for m in (self.A, self.B, self.C, self.D, self.E))
        return A + np.outer(E, C), B + np.outer(E, D), C, D

    def structure(self) -> tuple:
        """Per column of A, B, C (its entries), D, X0 and for E: 0 if zero for every row and
        joint (the update skips it), 1 if one for every row and joint (it adds the value itself:
        ``x * 1.0 == x`` exactly), 2 otherwise: the terms the update computes."""
        def kind(m):
            return 0 if not np.any(m != 0.0) else 1 if np.all(m == 1.0) else 2

        def columns(m, axis):
            return tuple(kind(np.take(m, j, axis=axis)) for j in range(m.shape[axis]))
        return (columns(self.A, 1), columns(self.B, 1), columns(self.C, 0), columns(self.D, 0),
                kind(self.E) if self.E.size else 0, columns(self.X0, 1))


class LinearLaw(AuxiliaryLaw):
    """An auxiliary law stepped as its ``Realization`` (module docstring). A subclass sets
    ``self.realization`` in its ``__init__`` and calls ``_compile``."""

    columns = True

    def _compile(self, realization: Realization) -> None:
        """The update's terms from ``realization`` (its used columns): an output's coefficient as
        one number (J = 1) or per joint (J,), a state update's column as (nx, J); ``stack`` gives
        them a trailing column axis."""
        self.realization = realization
        self._structure = realization.structure()
        self._terms(lambda get: (lambda m: m[0] if m.shape == (1,) else m)(get(realization)),
                    lambda get: get(realization))
        self._x = None
        self._stacked = False

    def _terms(self, output, state) -> None:
        """The used columns' ``(index, kind, coefficient)`` (``Realization.structure``):
        ``output(get)`` for an output's, ``state(get)`` for a state update's, ``get`` reading the
        entry (or column) from a realization."""
        a_cols, b_cols, c_cols, d_cols, e_kind, x0_cols = self._structure

        def used(kinds, make):
            return [(j, k, make(j)) for j, k in enumerate(kinds) if k]
        self._A = used(a_cols, lambda j: state(lambda m: m.A[:, j]))
        self._B = used(b_cols, lambda j: state(lambda m: m.B[:, j]))
        self._E = (e_kind, state(lambda m: m.E)) if e_kind else None
        self._X0 = used(x0_cols, lambda j: state(lambda m: m.X0[:, j]))
        self._C = used(c_cols, lambda j: output(lambda m: m.C[j]))
        self._D = used(d_cols, lambda j: output(lambda m: m.D[j]))

    def stack_key(self):
        return self._structure

    @classmethod
    def stack(cls, laws):
        """One law over the columns of ``laws`` (one structure): each coefficient of shape
        (J, N), or (nx, J, N) for a state update's column, J the largest of the laws'."""
        out = object.__new__(cls)
        out.__dict__.update(laws[0].__dict__)
        mats = [law.realization for law in laws]
        J = max(m.shape[-1] for r in mats for m in (r.A, r.B, r.C, r.D, r.E, r.X0))

        def column(get):  # one coefficient of every law side by side, broadcast to J joints
            return per_column([get(r) for r in mats], (*get(mats[0]).shape[:-1], J))

        out._terms(column, column)
        out._x = None
        out._stacked = True
        return out

    def reset(self, q0, v0) -> None:
        q0, v0 = np.asarray(q0, dtype=float), np.asarray(v0, dtype=float)
        shape = (self.realization.order, *q0.shape)
        x = np.zeros(shape)
        for j, kind, coef in self._X0:
            x = x + ((q0, v0)[j][None] if kind == 1 else coef * (q0, v0)[j])
        self._x = x

    def update(self, t, q, v, q_ref):
        return self.step((q_ref, q, v))

    def step(self, w, reference_term=None):
        """u_c [rad] from the inputs ``w = (q_ref, q, v)``, and the state's step (module docstring).
        ``reference_term`` [rad], if given, stands for ``D_q_ref q_ref`` (a preview's ``L R_s``).
        Each sum adds its terms in order, into a new array: no input and no state is written to."""
        x = self._x
        if x is None:  # not reset: a law without a state needs none (PD); one with a state does
            if self.realization.order:
                raise RuntimeError(f"{type(self).__name__}.update before reset(q0, v0): its state is not set")
            x = np.zeros((0, *np.shape(w[1])))
        u = None
        for j, kind, coef in self._C:  # the output: the states' terms, then the inputs', in order
            term = x[j] if kind == 1 else coef * x[j]
            u = term if u is None else u + term
        for j, kind, coef in self._D:
            if j == 0 and reference_term is not None:
                term = reference_term
            else:
                term = w[j] if kind == 1 else coef * w[j]
            u = term if u is None else u + term
        if u is None:
            u = np.zeros_like(np.asarray(w[1], dtype=float))
        elif u is reference_term or any(u is value for value in w) or any(u is row for row in x):
            u = np.array(u, dtype=float)  # the output is an input or a state itself: a copy of its own
        if x.shape[0]:
            nxt, view = None, False
            for j, kind, coef in self._A:  # the state update: the states' columns, the inputs', the output's
                term = x[j][None] if kind == 1 else coef * x[j]
                nxt, view = (term, kind == 1) if nxt is None else (nxt + term, False)
            for j, kind, coef in self._B:
                term = w[j][None] if kind == 1 else coef * w[j]
                nxt, view = (term, kind == 1) if nxt is None else (nxt + term, False)
            if self._E is not None:
                term = u[None] if self._E[0] == 1 else self._E[1] * u
                nxt, view = (term, self._E[0] == 1) if nxt is None else (nxt + term, False)
            if nxt is None or view or nxt.shape != x.shape:  # no term, a view of one, or not every state
                nxt = np.zeros_like(x) if nxt is None else np.array(np.broadcast_to(nxt, x.shape))
            self._x = nxt
        return u

    def compiled_terms(self, n: int, nv: int):
        """This update's terms for a caller that steps it in compiled code (``armlaws.sim._advance``'s
        ``samples``), on N = ``n`` columns of ``nv`` joints, or None where a subclass redefines
        the update. The terms are the ones ``step`` adds, in its order, each ``(source, index,
        kind)`` (source 0 the state x, 1 the inputs w, 2 the output u_c; kind 1 added as it is, 2
        times its coefficient) with its coefficient per column and joint: ``(output_terms (T, 3),
        output_coefs (T, N, nv), update_terms (S, 3), update_coefs (S, N, nx, nv))``, all flat.
        The state goes with ``compiled_state`` and comes back by ``set_compiled_state``."""
        if type(self).update is not LinearLaw.update or type(self).step is not LinearLaw.step:
            return None
        nx = self.realization.order

        def spread(coef, shape):  # one coefficient per column and joint (a law of its own: one column)
            c = np.asarray(coef, dtype=float)
            return np.broadcast_to(c if self._stacked else c[..., None], shape)
        outputs = [(0, j, kind, coef) for j, kind, coef in self._C] + [(1, j, kind, coef) for j, kind, coef in self._D]
        updates = [(0, j, kind, coef) for j, kind, coef in self._A] + [(1, j, kind, coef) for j, kind, coef in self._B]
        if self._E is not None:
            updates.append((2, 0, *self._E))

        def spec(terms):
            return np.array([t[:3] for t in terms], dtype=np.int64).reshape(-1)
        output_coefs = np.array([spread(t[3], (nv, n)).T for t in outputs]).reshape(-1)
        update_coefs = np.array([spread(t[3], (nx, nv, n)).transpose(2, 0, 1) for t in updates]).reshape(-1)
        return spec(outputs), output_coefs, spec(updates), update_coefs

    def compiled_state(self, n: int, nv: int) -> np.ndarray:
        """The state x as rows (N, nx, nv), C-contiguous (a copy), for ``compiled_terms``' caller."""
        x = np.zeros((self.realization.order, nv, n)) if self._x is None else self._x
        return np.array(np.broadcast_to(x, (self.realization.order, nv, n)).transpose(2, 0, 1), order="C")

    def set_compiled_state(self, rows) -> None:
        """The state back from rows (N, nx, nv) (``compiled_state``), as ``step`` keeps it."""
        self._x = np.ascontiguousarray(np.asarray(rows).transpose(1, 2, 0))
