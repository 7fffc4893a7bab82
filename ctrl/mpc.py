"""Model predictive auxiliary law, section III.A of the paper (eq. 7-9, 11).

Design, on the ZOH-discretized linearized joint ``(Am, Bm, Cm)``:

- incremental model augmented with the output, state ``x = [dx_m; y]``:
  ``A = [[Am, 0], [Cm Am, 1]]``, ``B = [Bm; Cm Bm]``, ``C = [0, 1]``;
- prediction matrices ``F = [CA; CA^2; ...; CA^Np]`` and the lower-triangular
  Toeplitz ``Phi`` of Markov parameters ``C A^i B`` (Np x Nc);
- eq. (9): ``dU = (Phi^T Phi + R_bar)^-1 (Phi^T R_s - Phi^T F x)`` with
  ``R_bar = r_w I`` and ``R_s = [1 ... 1]^T r``;
- receding horizon: only the first move is applied,
  ``du(k) = K_y r(k) - K_mpc x(k)`` with ``K_y`` and ``K_mpc`` the first
  element / row of the two gain matrices, and ``u_c(k) = sum du`` (eq. 11).

Gains are computed once at design time; the closed loop ``A - B K_mpc`` must
have every eigenvalue strictly inside the unit circle, else the design is
refused. At ``reset`` the sum starts from ``u_c = q0``, the value that holds a
joint at rest at q0 (``q'' + q' + q = u_c``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.ctrl.auxiliary import AuxiliaryLaw
from armlaws.ctrl.linear_joint import discretize
from armlaws.sim.errors import ConfigError, DesignError
from armlaws.sim.fields import Integer, Number, Settings, setting

# r_w chosen by the search in lab/studies/paper.py (``search_r_w``) for the value whose
# linear closed-loop step response best reproduces the MPC row of Table III
# (least RMS log-ratio over rise, peak and settling time and overshoot); a
# test reruns the search and checks that it still lands here.
PAPER_R_W = 0.607202


@dataclass(frozen=True)
class MPCSettings(Settings):
    """Settings of the paper's MPC."""

    n_p: int = setting(100, unit="samples", check=Integer(lo=1), flag="--np",
                       help="prediction horizon Np (paper IV.A: 100, 0.5 s at 5 ms)")
    n_c: int = setting(20, unit="samples", check=Integer(lo=1), flag="--nc",
                       help="control horizon Nc (paper IV.A: 20)")
    r_w: float = setting(PAPER_R_W, unit="1", check=Number(lo=0.0), flag="--rw",
                         help="weight r_w of R_bar = r_w I (unpublished; default from the search "
                              "of armlaws.lab.studies.paper)")
    control_period: float = setting(0.005, unit="s", check=Number(lo=0.0, lo_open=True),
                                    help="sampling time (paper IV: 5 ms)")

    def validate(self):
        if self.n_c > self.n_p:
            raise ConfigError(f"Nc={self.n_c} must not exceed Np={self.n_p}")


@dataclass(frozen=True)
class MPCDesign:
    """Matrices and gains of a designed MPC (shapes for one joint)."""

    settings: MPCSettings
    A: np.ndarray  # (3, 3) augmented state matrix
    B: np.ndarray  # (3, 1)
    C: np.ndarray  # (1, 3)
    F: np.ndarray  # (Np, 3)
    Phi: np.ndarray  # (Np, Nc)
    H: np.ndarray  # (Nc, Nc) = Phi^T Phi + R_bar
    K_y: float  # first element of H^-1 Phi^T R_s_bar
    K_mpc: np.ndarray  # (3,) first row of H^-1 Phi^T F
    closed_loop_eigenvalues: np.ndarray  # (3,) of A - B K_mpc

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.closed_loop_eigenvalues)))

    def plan(self, x, r) -> np.ndarray:
        """The whole optimal sequence dU of eq. (9), shape (Nc,), for state x (3,) and set point r."""
        rhs = self.Phi.T @ (np.full(self.settings.n_p, float(r)) - self.F @ np.asarray(x, float))
        return np.linalg.solve(self.H, rhs)

    def step_response(self, n_steps: int, r: float = 1.0) -> np.ndarray:
        """Outputs y(k), k = 0..n_steps-1, of the linear closed loop (one joint at
        rest at 0, step r at k = 0), exact at the samples. Shape (n_steps,)."""
        Am, Bm, _ = discretize(self.settings.control_period)
        xm = np.zeros(2)
        xm_prev = xm.copy()
        u = 0.0
        y = np.empty(n_steps)
        for k in range(n_steps):
            y[k] = xm[0]
            x = np.array([xm[0] - xm_prev[0], xm[1] - xm_prev[1], xm[0]])
            u += self.K_y * r - self.K_mpc @ x
            xm_prev = xm
            xm = Am @ xm + Bm[:, 0] * u
        return y


def design(settings: MPCSettings = MPCSettings()) -> MPCDesign:
    """Design the MPC of eq. (9) for the linearized joint; DesignError if unstable."""
    Am, Bm, Cm = discretize(settings.control_period)
    n = Am.shape[0]
    A = np.zeros((n + 1, n + 1))
    A[:n, :n] = Am
    A[n:, :n] = Cm @ Am
    A[n, n] = 1.0
    B = np.vstack([Bm, Cm @ Bm])
    C = np.zeros((1, n + 1))
    C[0, n] = 1.0
    n_p, n_c = settings.n_p, settings.n_c
    F = np.empty((n_p, n + 1))
    markov = np.empty(n_p)
    Ai = np.eye(n + 1)
    for i in range(n_p):
        markov[i] = (C @ Ai @ B)[0, 0]  # C A^i B
        Ai = Ai @ A
        F[i] = (C @ Ai)[0]  # C A^(i+1)
    Phi = np.zeros((n_p, n_c))
    for j in range(n_c):
        Phi[j:, j] = markov[: n_p - j]
    H = Phi.T @ Phi + settings.r_w * np.eye(n_c)
    try:
        gains = np.linalg.solve(H, np.column_stack([Phi.T @ np.ones(n_p), Phi.T @ F]))
    except np.linalg.LinAlgError:
        raise DesignError(
            f"Phi^T Phi + r_w I is singular at Np={n_p}, Nc={n_c}, r_w={settings.r_w}; "
            "use r_w > 0"
        ) from None
    K_y, K_mpc = float(gains[0, 0]), gains[0, 1:].copy()
    eig = np.linalg.eigvals(A - B @ K_mpc[None, :])
    result = MPCDesign(settings, A, B, C, F, Phi, H, K_y, K_mpc, eig)
    if result.spectral_radius >= 1.0:
        raise DesignError(
            f"MPC design Np={n_p}, Nc={n_c}, r_w={settings.r_w} gives an unstable closed loop "
            f"(spectral radius {result.spectral_radius:.6f} >= 1); lengthen Np or raise r_w"
        )
    return result


class MPC(AuxiliaryLaw):
    """The paper's unconstrained receding-horizon MPC, all joints at once.

    Per joint ``x = [q - q_prev, v - v_prev, q]`` and
    ``u_c += K_y r - K_mpc x`` (eq. 11).
    """

    name = "mpc"
    settings_class = MPCSettings

    def __init__(self, settings: MPCSettings = MPCSettings()):
        self.settings = settings
        self.design = design(settings)
        self._K_y = self.design.K_y
        self._K_dq, self._K_dv, self._K_q = self.design.K_mpc
        self._q_prev = self._v_prev = self._u = None

    def reset(self, q0, v0) -> None:
        self._q_prev = np.array(q0, dtype=float)
        self._v_prev = np.array(v0, dtype=float)
        self._u = np.array(q0, dtype=float)  # holds the joints at rest at q0

    def update(self, t, q, v, q_ref):
        du = (self._K_y * q_ref - self._K_q * q
              - self._K_dq * (q - self._q_prev) - self._K_dv * (v - self._v_prev))
        self._q_prev, self._v_prev = q.copy(), v.copy()
        self._u = self._u + du
        return self._u

    def describe(self) -> dict:
        s, d = self.settings, self.design
        return {
            "n_p": s.n_p, "n_c": s.n_c, "r_w": s.r_w, "control_period_s": s.control_period,
            "K_y": d.K_y, "K_mpc": d.K_mpc.tolist(), "spectral_radius": d.spectral_radius,
        }
