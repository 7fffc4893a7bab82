"""Base parameters: the combinations of the standard parameters that the joint torques determine.

Many columns of the stacked regressor W (``armlaws.ident.regressor``) are zero (the
mass of a body turning about a vertical axis) or combinations of others (a link's mass and the
first moment of the next), so phi itself is not identifiable; its base parameters are. A QR
decomposition with column pivoting of W over random states, ``W P = Q R``, ranks the columns:
the first r (|R_ii| above ``tolerance`` |R_00|) are independent, and the others are

    W_2 = W_1 beta,   beta = R_11^-1 R_12,

so ``W phi = W_1 phi_b`` with the base parameters ``phi_b = phi_1 + beta phi_2 = K phi``. The
structure holds at every state (it follows from the kinematics, not from the samples), so it is
computed once from seeded random states inside the joint limits; a log then identifies phi_b
only if its own W_1 has full column rank (``armlaws.ident.fit``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from armlaws.ident.regressor import parameter_names, stacked, unit_of

RANK_TOLERANCE = 1e-9  # [1] |R_ii| / |R_00| below which a column is dependent (estimate: 1e6 x eps x p)
COEFFICIENT_ROUNDING = 1e-10  # [1] beta entries below this, relative to the largest, are structural zeros
STRUCTURE_SAMPLES = 60  # [1] random states the structure is computed from (p / nv = 13 rows needed)
STRUCTURE_SPEED = 2.0  # [rad/s] and [rad/s^2] scale of the random velocities and accelerations


@dataclass(frozen=True)
class BaseParameters:
    """The base parameters of a model (module docstring).

    Attributes
    ----------
    names : tuple of str
        The standard parameters, in phi's order (``regressor.parameter_names``).
    independent : numpy.ndarray of int, shape (r,)
        Indices of the independent columns: base parameter i is named after ``names[independent[i]]``.
    dependent : numpy.ndarray of int, shape (p - r,)
    beta : numpy.ndarray, shape (r, p - r)
        ``W[:, dependent] = W[:, independent] beta``.
    """

    names: tuple
    independent: np.ndarray
    dependent: np.ndarray
    beta: np.ndarray

    @property
    def size(self) -> int:
        return len(self.independent)

    @property
    def matrix(self) -> np.ndarray:
        """K, shape (r, p): ``phi_b = K phi``."""
        K = np.zeros((self.size, len(self.names)))
        K[np.arange(self.size), self.independent] = 1.0
        K[:, self.dependent] = self.beta
        return K

    def of(self, phi) -> np.ndarray:
        """phi_b = K phi, shape (r,)."""
        return self.matrix @ np.asarray(phi, float)

    def columns(self, W) -> np.ndarray:
        """W_1: the independent columns of a stacked regressor, shape (rows, r)."""
        return np.asarray(W)[:, self.independent]

    def base_names(self) -> list:
        """One name per base parameter: its leading standard parameter, with ``*`` when others join it."""
        return [self.names[i] + ("*" if np.any(self.beta[k] != 0) else "")
                for k, i in enumerate(self.independent)]

    def combinations(self) -> list:
        """Each base parameter as text, e.g. ``Izz_waist + Ia_waist + 0.0484 m_shoulder``."""
        out = []
        for k, i in enumerate(self.independent):
            terms = [self.names[i]]
            for c in np.argsort(self.dependent, kind="stable"):  # in phi's order, whatever the pivoting
                j, b = self.dependent[c], self.beta[k, c]
                if b == 0:
                    continue
                sign = "-" if b < 0 else "+"
                coefficient = f"{abs(b):.6g}"
                terms.append(f"{sign} {self.names[j]}" if coefficient == "1" else
                             f"{sign} {coefficient} {self.names[j]}")
            out.append(" ".join(terms))
        return out

    def unit(self, k: int) -> str:
        return unit_of(self.names[self.independent[k]])


def random_states(model, n: int, seed: int = 0):
    """(q, v, a) of n seeded random states, shape (n, nv) each: q uniform inside the joint limits
    (within +-pi where a limit is unbounded), v and a normal of scale ``STRUCTURE_SPEED``."""
    rng = np.random.default_rng(seed)
    lo = np.maximum(np.asarray(model.lowerPositionLimit, float), -np.pi)
    hi = np.minimum(np.asarray(model.upperPositionLimit, float), np.pi)
    hi = np.where(hi > lo, hi, lo + 2 * np.pi)
    q = lo + (hi - lo) * rng.random((n, model.nv))
    v = STRUCTURE_SPEED * rng.standard_normal((n, model.nv))
    a = STRUCTURE_SPEED * rng.standard_normal((n, model.nv))
    return q, v, a


def decompose(W, names, tolerance: float = RANK_TOLERANCE) -> BaseParameters:
    """The base parameters of the columns of W (QR with column pivoting).

    Parameters
    ----------
    W : array, shape (rows, p)
    names : sequence of str, length p
    tolerance : float
        [1] rank threshold on |R_ii| / |R_00|.
    """
    W = np.asarray(W, float)
    _, R, perm = scipy.linalg.qr(W, mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    r = int(np.sum(diag > tolerance * diag[0])) if diag.size and diag[0] > 0 else 0
    independent, dependent = perm[:r], perm[r:]
    beta = scipy.linalg.solve_triangular(R[:r, :r], R[:r, r:]) if r else np.zeros((0, len(dependent)))
    if beta.size:
        beta[np.abs(beta) < COEFFICIENT_ROUNDING * max(1.0, np.abs(beta).max())] = 0.0
    order = np.argsort(independent, kind="stable")  # base parameters in phi's order, for reading
    return BaseParameters(tuple(names), independent[order], dependent, beta[order])


def base_parameters(model, joint_names, coulomb_speed: float, seed: int = 0,
                    samples: int = STRUCTURE_SAMPLES) -> BaseParameters:
    """The base parameters of a model's identification model (``regressor.stacked``), from
    ``samples`` seeded random states."""
    q, v, a = random_states(model, samples, seed)
    W = stacked(model, q, v, a, coulomb_speed)
    return decompose(W, parameter_names(joint_names))
