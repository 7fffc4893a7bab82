"""The linear closed loop of a linear auxiliary law on a linear joint, exact at the samples.

Both MPC forms (``armlaws.ctrl.mpc``) and their infinite-horizon limits
(``armlaws.ctrl.mpc_lq``) are linear laws of the measured joint state
``x_m = [q, v]``::

    u(k) = a u(k-1) + K_y r - K_x x_m(k) - K_p x_m(k-1)

with ``a = 1`` for the incremental form (eq. 11: ``u = sum du``,
``du = K_y r - K_mpc [x_m(k) - x_m(k-1); q(k)]``) and ``a = 0`` for the
positional one (``u = K_y r - K_mpc x_m``). On a ZOH-discretized joint
``x_m(k+1) = Am x_m(k) + Bm u(k - d)`` (``d`` samples of computation delay)
the closed loop is linear, state ``z = [x_m(k), x_m(k-1), u(k-1), u(k-2) .. u(k-d)]``;
its step response is exact at the samples. The joint the law acts on may
differ from the one it was designed on (a model mismatch), which is why the
plant is a separate argument.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.core.fields import Integer, require
from armlaws.ctrl.linear_joint import discretize


@dataclass(frozen=True)
class ClosedLoop:
    """``z(k+1) = A z(k) + b r``, ``y(k) = c z(k)``; ``z(0) = 0`` is the joint at rest at 0.

    Shapes: A (n, n), b (n,), c (n,) with n = 5 + max(delay - 1, 0).
    """

    A: np.ndarray
    b: np.ndarray
    c: np.ndarray

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(self.A))))

    @property
    def steady_state_gain(self) -> float:
        """y(inf) / r [1] of a step; 1 means no steady-state offset."""
        n = self.A.shape[0]
        return float(self.c @ np.linalg.solve(np.eye(n) - self.A, self.b))

    def step_response(self, n_steps: int, r: float = 1.0) -> np.ndarray:
        """y(k), k = 0..n_steps-1, for the step r applied at k = 0. Shape (n_steps,)."""
        return step_response(self.A, self.b * float(r), self.c, n_steps)


def closed_loop(K_y: float, K_mpc, incremental: bool, control_period: float, plant=None,
                delay: int = 0) -> ClosedLoop:
    """The closed loop of an MPC's first-move gains on a joint.

    Parameters
    ----------
    K_y : float
        [1] reference gain.
    K_mpc : array
        State gain: shape (3,) on ``[q - q_prev, v - v_prev, q]`` for the
        incremental form, (2,) on ``[q, v]`` for the positional one.
    incremental : bool
        Whether the law sums its moves (eq. 11) or applies them as inputs.
    control_period : float
        [s] the sampling time.
    plant : tuple (Am, Bm, Cm), optional
        The discrete joint the law acts on; default the linearized joint
        ``q'' + q' + q = u_c`` under ZOH at ``control_period``.
    delay : int
        [samples] computation delay: u computed at k is applied at k + delay.
    """
    Am, Bm, Cm = discretize(control_period) if plant is None else plant
    K = np.asarray(K_mpc, dtype=float)
    c_q = np.asarray(Cm, dtype=float).reshape(-1)  # q = Cm x_m
    if incremental:
        K_x, K_p, a = K[:2] + K[2] * c_q, -K[:2], 1.0
    else:
        K_x, K_p, a = K, np.zeros(2), 0.0
    delay = require("delay", delay, Integer(lo=0), "samples")
    n = 5 + max(delay - 1, 0)
    A = np.zeros((n, n))
    b = np.zeros(n)
    # u(k) as a row over z = [x_m(k) (0:2), x_m(k-1) (2:4), u(k-1) (4), u(k-2) .. u(k-delay) (5:)]
    u_row = np.zeros(n)
    u_row[:2], u_row[2:4], u_row[4] = -K_x, -K_p, a
    if delay == 0:
        applied, applied_r = u_row, K_y
    else:  # u(k - delay): z[4] for one sample, the end of the queue for more
        applied, applied_r = np.eye(n)[4 if delay == 1 else n - 1], 0.0
    A[:2] = Am @ np.eye(2, n) + np.outer(Bm[:, 0], applied)
    b[:2] = Bm[:, 0] * applied_r
    A[2:4, :2] = np.eye(2)
    A[4] = u_row
    b[4] = K_y
    for i in range(5, n):  # the queue of computed, not yet applied inputs
        A[i, i - 1] = 1.0
    c = np.zeros(n)
    c[:2] = c_q
    return ClosedLoop(A, b, c)


def step_response(A, b, c, n_steps: int) -> np.ndarray:
    """``y(k) = c z(k)``, ``z(k+1) = A z(k) + b``, ``z(0) = 0``, k = 0..n_steps-1.

    Blocks of m samples (m a power of 2 near sqrt(n_steps)):
    ``y(jm + i) = c A^i z(jm) + y(i)``, with ``c A^i``, ``z(i)`` and the block
    starts ``z(jm)`` built by doubling, ``z(i + s) = A^s z(i) + z(s)``: about
    6 log2(n_steps) small products instead of n_steps (exact in exact
    arithmetic; rounding grows with log2(n_steps) only).
    """
    A, b, c = (np.asarray(x, dtype=float) for x in (A, b, c))
    m = 1 << max(0, int(np.ceil(np.log2(max(n_steps, 1)) / 2)))
    c_powers = c[None, :]  # c A^i, i < s
    head = np.zeros((1, A.shape[0]))  # z(i), i < s
    A_s, z_s = A, b.copy()  # A^s, z(s)
    while head.shape[0] < m:
        c_powers = np.vstack([c_powers, c_powers @ A_s])
        head = np.vstack([head, head @ A_s.T + z_s])
        z_s = A_s @ z_s + z_s
        A_s = A_s @ A_s
    starts = np.zeros((1, A.shape[0]))  # z(jm), j < blocks
    blocks = -(-n_steps // m)
    while starts.shape[0] < blocks:
        starts = np.vstack([starts, starts @ A_s.T + z_s])
        z_s = A_s @ z_s + z_s
        A_s = A_s @ A_s
    y = starts[:blocks] @ c_powers.T + (head @ c)[None, :]  # (blocks, m)
    return y.ravel()[:n_steps]
