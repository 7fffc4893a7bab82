"""The infinite-horizon (LQ) limit of the MPC's first-move gains, from the Riccati equation.

With ``Nc = Np = N`` the cost of eq. (9) is the finite-horizon LQ cost

    sum_{i=1..N} (r - y(k+i))^2 + r_w sum_{i=0..N-1} v(k+i)^2

on the form's prediction model ``(A, B, C)`` (``armlaws.ctrl.mpc.prediction``),
with ``v = du`` (incremental: the augmented model) or ``v = u`` (positional).
As N grows, the first move of its minimiser tends to the stationary LQ law

    P = A^T P A - A^T P B (r_w + B^T P B)^-1 B^T P A + C^T C    (DARE)
    K_mpc = (r_w + B^T P B)^-1 B^T P A
    K_y = (r_w + B^T P B)^-1 B^T (I - (A - B K_mpc)^T)^-1 C^T

``P`` from ``scipy.linalg.solve_discrete_are``. ``K_y`` is the limit of the
reference term (the linear term ``-2 r C x`` summed along the closed loop).
For the incremental form it equals the last entry of ``K_mpc``: the
equilibrium ``x = [0; r]`` needs du = 0, so ``du = -K_mpc (x - [0; r])`` and
the loop has no offset. For the positional form the cost keeps a price on u,
and the loop a small steady-state offset.

How fast the finite horizon gets there: the first-move feedback gain is that
of N steps of the Riccati recursion from ``C^T C``, whose error shrinks about
like ``rho^(2N)``, ``rho`` the spectral radius of the limit's closed loop
``A - B K_mpc`` (``LQLimit.convergence_per_sample``); the positional form's
reference gain K_y sums the closed loop's response over the horizon, so its
error shrinks only about like ``rho^N``; both oscillate with the loop's damped
frequency. At 5 ms and the speed of Table III's MPC row, rho is about 0.985:
measured over N = 100..600 (``armlaws.lab.studies.mpc_reading.convergence``,
tests/ctrl/test_mpc_lq.py), K_mpc's error falls by 0.970-0.972 per sample (rho^2 =
0.969-0.970), a decade every 75-80 samples, the positional K_y's by about
0.986 per sample (rho = 0.985), a decade every 170; at N = 400 they are about
3e-5 and 5e-4.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from armlaws.core.errors import DesignError
from armlaws.ctrl.linear_loop import ClosedLoop, closed_loop
from armlaws.ctrl.mpc import MPCSettings, prediction


@dataclass(frozen=True)
class LQLimit:
    """The Np = Nc -> infinity limit of ``armlaws.ctrl.mpc.design(settings)`` (n: 3 or 2)."""

    settings: MPCSettings  # n_p, n_c and beyond_nc are not used
    A: np.ndarray  # (n, n)
    B: np.ndarray  # (n, 1)
    C: np.ndarray  # (1, n)
    P: np.ndarray  # (n, n) stabilizing solution of the DARE
    K_y: float
    K_mpc: np.ndarray  # (n,)
    closed_loop_eigenvalues: np.ndarray  # (n,) of A - B K_mpc
    model: tuple  # (Am, Bm, Cm) the joint model the limit is computed on

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.closed_loop_eigenvalues)))

    @property
    def convergence_per_sample(self) -> float:
        """rho^2 [1]: the factor by which the finite-horizon gains' error shrinks per sample of
        horizon (Riccati recursion, module docstring)."""
        return self.spectral_radius ** 2

    @property
    def steady_state_gain(self) -> float:
        return self.closed_loop().steady_state_gain

    def closed_loop(self, plant=None, delay: int = 0) -> ClosedLoop:
        """The linear closed loop on ``plant`` (default: ``model``), ``armlaws.ctrl.linear_loop``."""
        s = self.settings
        plant = self.model if plant is None else plant
        return closed_loop(self.K_y, self.K_mpc, s.incremental, s.control_period, plant, delay)

    def step_response(self, n_steps: int, r: float = 1.0) -> np.ndarray:
        """y(k), k = 0..n_steps-1, of the linear closed loop, exact at the samples."""
        return self.closed_loop().step_response(n_steps, r)


def lq_limit(settings: MPCSettings, model=None) -> LQLimit:
    """The infinite-horizon limit of the MPC of ``settings`` (its form, r_w, sampling time).

    Parameters
    ----------
    settings : MPCSettings
    model : tuple (Am, Bm, Cm), optional
        The controller's discrete model of the joint (default: the linearized joint).

    Raises
    ------
    DesignError
        r_w = 0 (the LQ problem needs a price on the input) or no stabilizing solution.
    """
    if settings.r_w <= 0.0:
        raise DesignError(f"the LQ limit needs r_w > 0 (got r_w={settings.r_w})")
    pred = prediction(settings.form, 1, settings.control_period, model)
    A, B, C = pred.A, pred.B, pred.C
    R = np.array([[settings.r_w]])
    try:
        P = scipy.linalg.solve_discrete_are(A, B, C.T @ C, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f"no stabilizing DARE solution at r_w={settings.r_w}: {exc}") from None
    S = settings.r_w + (B.T @ P @ B)[0, 0]
    K = (B.T @ P @ A)[0] / S
    Acl = A - B @ K[None, :]
    n = A.shape[0]
    K_y = float(B[:, 0] @ np.linalg.solve(np.eye(n) - Acl.T, C[0]) / S)
    eig = np.linalg.eigvals(Acl)
    result = LQLimit(settings, A, B, C, P, K_y, K, eig, pred.model)
    if result.spectral_radius >= 1.0:
        raise DesignError(f"the LQ limit at r_w={settings.r_w} is not stabilizing "
                          f"(spectral radius {result.spectral_radius:.6f})")
    return result
