"""Model predictive auxiliary law, section III.A of the paper (eq. 7-9, 11), in two forms.

Both forms are designed on the ZOH-discretized linearized joint ``(Am, Bm, Cm)``
(``armlaws.ctrl.linear_joint``), with prediction matrices ``F`` (Np rows) and
``Phi`` (Np x Nc, built from the Markov parameters ``C A^i B``), and the first
move of eq. (9)'s minimiser applied (receding horizon):

- ``form = "incremental"`` (default: the paper's equations, Wang's
  incremental MPC): model augmented with the output, state ``x = [dx_m; y]``,
  ``A = [[Am, 0], [Cm Am, 1]]``, ``B = [Bm; Cm Bm]``, ``C = [0, 1]``; eq. (9)
  ``dU = (Phi^T Phi + R_bar)^-1 (Phi^T R_s - Phi^T F x)`` with ``R_bar = r_w I``
  and ``R_s = [1 ... 1]^T r``; ``du(k) = K_y r(k) - K_mpc x(k)`` and
  ``u_c(k) = sum du`` (eq. 11). The cost penalizes the moves du, so the loop
  has integral action.
- ``form = "positional"`` (Wang's non-incremental form): the model itself,
  state ``x = x_m = [q, q']``, the outputs predicted from
  ``U = [u(k) ... u(k+Nc-1)]``, cost ``(R_s - Y)^T (R_s - Y) + U^T R_bar U``,
  ``U = (Phi^T Phi + R_bar)^-1 (Phi^T R_s - Phi^T F x)`` and
  ``u_c(k) = K_y r(k) - K_mpc x(k)``. The cost penalizes u itself, so on
  ``1/(s^2 + s + 1)`` (static gain 1) the loop keeps a small steady-state
  offset: ``MPCDesign.steady_state_gain`` < 1.

The input beyond the control horizon (``beyond_nc``) enters the last column
of Phi: ``"hold"`` keeps u(k+Nc-1) up to Np, which is what the printed Phi
(last column ``C A^(Np-Nc) B``, dU = 0 beyond Nc) means for the incremental
form; ``"zero"`` sets u = 0 beyond Nc, which is what the same printed Phi
means when applied to the positional model. The incremental state does not
contain u(k-1), so ``"zero"`` is refused for it.

``F``, ``A``, ``B``, ``C`` and the Markov parameters depend on the form, Np and
the sampling time only (``prediction``), Phi and ``Phi^T Phi`` on Nc and the
tail too (``horizon``): a search over r_w or Nc reuses them.
Gains are computed once at design time; the closed loop ``A - B K_mpc`` must
have every eigenvalue strictly inside the unit circle, else the design is
refused. At ``reset`` the incremental sum starts from ``u_c = q0``, the value
that holds a joint at rest at q0 (``q'' + q' + q = u_c``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.core.errors import ConfigError, DesignError
from armlaws.core.fields import Integer, Number, OneOf, Settings, setting
from armlaws.ctrl.linear_joint import discretize
from armlaws.ctrl.linear_law import LinearLaw, Realization
from armlaws.ctrl.linear_loop import ClosedLoop, closed_loop

# r_w chosen by the search in lab/studies/paper.py (``search_r_w``) for the value whose
# linear closed-loop step response best reproduces the MPC row of Table III
# (least RMS log-ratio over rise, peak and settling time and overshoot); a
# test reruns the search and checks that it still lands here.
PAPER_R_W = 0.607202
FORMS = ("incremental", "positional")
BEYOND_NC = ("hold", "zero")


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
    form: str = setting("incremental", check=OneOf(FORMS), flag="--mpc-form",
                        help="incremental: the paper's eq. (9), cost on du, state [dx; y]; positional: "
                             "cost on u, state x (Wang's non-incremental MPC)")
    beyond_nc: str = setting("hold", check=OneOf(BEYOND_NC),
                             help="the predicted input beyond Nc: hold u(k+Nc-1) (the printed Phi of "
                                  "the incremental form) or zero (the printed Phi on the positional model)")

    def validate(self):
        if self.n_c > self.n_p:
            raise ConfigError(f"Nc={self.n_c} must not exceed Np={self.n_p}")
        if self.form == "incremental" and self.beyond_nc == "zero":
            raise ConfigError("beyond_nc='zero' needs form='positional': the incremental state "
                              "[dx; y] does not hold u(k-1), so u = 0 beyond Nc cannot be predicted")

    @property
    def incremental(self) -> bool:
        return self.form == "incremental"


@dataclass(frozen=True)
class Prediction:
    """The prediction model of one form: what does not depend on Nc, r_w or the tail.

    Shapes for one joint, n = 3 (incremental) or 2 (positional).
    """

    A: np.ndarray  # (n, n) state matrix of the predicted model
    B: np.ndarray  # (n, 1)
    C: np.ndarray  # (1, n)
    F: np.ndarray  # (Np, n): row i is C A^(i+1)
    markov: np.ndarray  # (Np,): C A^i B, i = 0..Np-1
    model: tuple  # (Am, Bm, Cm): the controller's discrete model of the joint


def prediction(form: str, n_p: int, control_period: float, model=None) -> Prediction:
    """F and the Markov parameters of ``form`` over Np samples.

    Parameters
    ----------
    form : str
        "incremental" or "positional".
    n_p : int
        [samples] prediction horizon.
    control_period : float
        [s] sampling time.
    model : tuple (Am, Bm, Cm), optional
        The controller's discrete model of the joint; default the linearized
        joint under ZOH at ``control_period``.
    """
    model = discretize(control_period) if model is None else model
    Am, Bm, Cm = model
    if form == "incremental":
        n = Am.shape[0]
        A = np.zeros((n + 1, n + 1))
        A[:n, :n] = Am
        A[n:, :n] = Cm @ Am
        A[n, n] = 1.0
        B = np.vstack([Bm, Cm @ Bm])
        C = np.zeros((1, n + 1))
        C[0, n] = 1.0
    else:
        A, B, C = np.array(Am, float), np.array(Bm, float), np.array(Cm, float)
    F = np.empty((n_p, A.shape[0]))
    markov = np.empty(n_p)
    CAi = C[0].copy()
    for i in range(n_p):
        markov[i] = CAi @ B[:, 0]  # C A^i B
        CAi = CAi @ A
        F[i] = CAi  # C A^(i+1)
    return Prediction(A, B, C, F, markov, model)


def phi_matrix(markov, n_c: int, hold_last: bool = False) -> np.ndarray:
    """Phi (Np x Nc) of eq. (9): the lower-triangular Toeplitz of the Markov parameters
    ``C A^i B`` as printed (the decision variable is 0 beyond Nc), or, with ``hold_last``, with
    the last decision variable held up to Np (its column sums the Markov parameters).

    The incremental form's "u held beyond Nc" is the printed Phi (dU = 0); the positional
    form's is ``hold_last``.
    """
    import scipy.linalg  # scipy (0.25 s) only when an MPC is designed: not at every command's start

    markov = np.asarray(markov, dtype=float)
    Phi = scipy.linalg.toeplitz(markov, np.zeros(n_c))
    if hold_last:  # v(k+j) = v(k+Nc-1) for j >= Nc: y(k+i) gains C A^l B, l <= i-Nc+1
        Phi[n_c - 1:, n_c - 1] = np.cumsum(markov[: markov.size - n_c + 1])
    return Phi


@dataclass(frozen=True)
class Horizon:
    """Everything of eq. (9) that does not depend on r_w, for one form, Np, Nc and tail.

    With ``spectral`` (for searches over r_w), ``Phi^T W^2 Phi = V diag(lam) V^T`` is kept
    (W = I as printed), so that the first move at any r_w costs O(Nc^2): the first row of
    ``H^-1`` is ``V ((V^T e_1) / (lam + r_w))``; otherwise each design solves ``H h = e_1``.
    """

    prediction: Prediction
    Phi: np.ndarray  # (Np, Nc)
    gram: np.ndarray  # (Nc, Nc) Phi^T W^2 Phi
    ref: np.ndarray  # (Nc,) Phi^T W^2 [1 ... 1]^T
    state: np.ndarray  # (Nc, n) Phi^T W^2 F
    weights: np.ndarray  # (Np,) W: square roots of the weights on the predicted errors (1: the paper)
    lam: np.ndarray | None = None  # (Nc,) eigenvalues of gram, >= 0 (spectral only)
    V: np.ndarray | None = None  # (Nc, Nc) its orthonormal eigenvectors (spectral only)


def horizon(predicted: Prediction, n_c: int, hold_last: bool = False,
            terminal_weight: float = 1.0, spectral: bool = False) -> Horizon:
    """The r_w-independent part of eq. (9) for ``predicted`` and Nc (``phi_matrix``).

    ``terminal_weight`` [1] weighs the last predicted error ``(r - y(k+Np))^2`` (the paper
    weighs all alike: 1; other values are a reading of Table III tried in
    ``armlaws.lab.studies.mpc_reading``). The weight enters as ``sqrt(w)`` on the last rows
    of F, Phi and R_s. ``spectral`` keeps the eigendecomposition for searches over r_w.
    """
    Phi = phi_matrix(predicted.markov, n_c, hold_last)
    weights = np.ones(Phi.shape[0])
    weights[-1] = np.sqrt(terminal_weight)
    Phi_w, F_w = Phi * weights[:, None], predicted.F * weights[:, None]
    gram = Phi_w.T @ Phi_w
    lam = V = None
    if spectral:
        lam, V = np.linalg.eigh(gram)
        lam = np.maximum(lam, 0.0)
    return Horizon(predicted, Phi, gram, Phi_w.T @ weights, Phi_w.T @ F_w, weights, lam, V)


def horizon_of(settings: MPCSettings, model=None, spectral: bool = False) -> Horizon:
    """``horizon`` for these settings (their form, Np, Nc, tail and sampling time)."""
    pred = prediction(settings.form, settings.n_p, settings.control_period, model)
    return horizon(pred, settings.n_c, hold_last=not settings.incremental and settings.beyond_nc == "hold",
                   spectral=spectral)


@dataclass(frozen=True)
class MPCDesign:
    """Matrices and gains of a designed MPC (shapes for one joint; n = 3 incremental, 2 positional)."""

    settings: MPCSettings
    A: np.ndarray  # (n, n) state matrix of the predicted model
    B: np.ndarray  # (n, 1)
    C: np.ndarray  # (1, n)
    F: np.ndarray  # (Np, n)
    Phi: np.ndarray  # (Np, Nc)
    H: np.ndarray  # (Nc, Nc) = Phi^T Phi + R_bar
    K_y: float  # first element of H^-1 Phi^T R_s_bar
    K_mpc: np.ndarray  # (n,) first row of H^-1 Phi^T F
    closed_loop_eigenvalues: np.ndarray  # (n,) of A - B K_mpc
    weights: np.ndarray | None = None  # (Np,) W of ``horizon`` (None: all 1, the paper)
    model: tuple | None = None  # (Am, Bm, Cm) the design's discrete joint model

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.closed_loop_eigenvalues)))

    @property
    def steady_state_gain(self) -> float:
        """y(inf) / r [1] of the designed loop; 1 (no offset) for the incremental form."""
        return self.closed_loop().steady_state_gain

    def plan(self, x, r) -> np.ndarray:
        """The whole optimal sequence of eq. (9), shape (Nc,): dU (incremental) or U
        (positional), for state x (n,) and set point r."""
        error = np.full(self.settings.n_p, float(r)) - self.F @ np.asarray(x, float)
        if self.weights is not None:
            error = error * self.weights ** 2
        return np.linalg.solve(self.H, self.Phi.T @ error)

    def closed_loop(self, plant=None, delay: int = 0) -> ClosedLoop:
        """The linear closed loop of these gains on ``plant`` (Am, Bm, Cm), by default the
        joint model the design predicts with (``armlaws.ctrl.linear_loop.closed_loop``)."""
        s = self.settings
        plant = self.model if plant is None else plant
        return closed_loop(self.K_y, self.K_mpc, s.incremental, s.control_period, plant, delay)

    def step_response(self, n_steps: int, r: float = 1.0) -> np.ndarray:
        """Outputs y(k), k = 0..n_steps-1, of the linear closed loop (one joint at
        rest at 0, step r at k = 0), exact at the samples. Shape (n_steps,)."""
        return self.closed_loop().step_response(n_steps, r)


def design(settings: MPCSettings = MPCSettings(), model=None, precomputed: Horizon | None = None) -> MPCDesign:
    """Design the MPC of eq. (9) for the linearized joint; DesignError if unstable.

    Parameters
    ----------
    settings : MPCSettings
    model : tuple (Am, Bm, Cm), optional
        The controller's discrete model of the joint (default: the linearized joint).
    precomputed : Horizon, optional
        ``horizon_of(settings, model)`` when already computed (a search over r_w reuses it).
    """
    h = horizon_of(settings, model) if precomputed is None else precomputed
    n_p, n_c = settings.n_p, settings.n_c
    if h.Phi.shape != (n_p, n_c):
        raise ConfigError(f"the precomputed horizon is {h.Phi.shape[0]} x {h.Phi.shape[1]}, "
                          f"the settings Np={n_p}, Nc={n_c}")
    H = h.gram + settings.r_w * np.eye(n_c)
    singular = DesignError(f"Phi^T Phi + r_w I is singular at Np={n_p}, Nc={n_c}, r_w={settings.r_w}; "
                           "use r_w > 0")
    if h.V is not None:
        if settings.r_w <= 0.0 and np.min(h.lam) <= 1e-12 * max(np.max(h.lam), 1.0):
            raise singular
        first_row = h.V @ (h.V[0] / (h.lam + settings.r_w))  # first row of H^-1 (H symmetric)
    else:
        try:
            first_row = np.linalg.solve(H, np.eye(n_c)[0])
        except np.linalg.LinAlgError:
            raise singular from None
    K_y, K_mpc = float(first_row @ h.ref), first_row @ h.state
    pred = h.prediction
    eig = np.linalg.eigvals(pred.A - pred.B @ K_mpc[None, :])
    weights = None if np.all(h.weights == 1.0) else h.weights
    result = MPCDesign(settings, pred.A, pred.B, pred.C, pred.F, h.Phi, H, K_y, K_mpc, eig, weights,
                       pred.model)
    if result.spectral_radius >= 1.0:
        raise DesignError(
            f"MPC design Np={n_p}, Nc={n_c}, r_w={settings.r_w} gives an unstable closed loop "
            f"(spectral radius {result.spectral_radius:.6f} >= 1); lengthen Np or raise r_w"
        )
    return result


class MPC(LinearLaw):
    """The paper's unconstrained receding-horizon MPC, all joints at once, as a linear law
    (``armlaws.ctrl.linear_law``).

    Incremental form (eq. 11), per joint ``u_c(k) = u_c(k-1) + K_y r - K_mpc [q - q_prev,
    v - v_prev, q]``, ``K_mpc = [K_dq, K_dv, K_q]``: one state, ``s = u_prev + K_dq q_prev +
    K_dv v_prev`` (from ``(1 + K_dq) q0 + K_dv v0``: u_c = q0 holds the joints at rest at q0),
    ``u_c = s + K_y r - (K_q + K_dq) q - K_dv v`` and ``s+ = K_dq q + K_dv v + u_c``. Positional
    form ``u_c = K_y r - K_q q - K_v v``, no state. Steps (nv, N) columns; stacked laws (one
    form) keep each column's gains.
    """

    name = "mpc"
    settings_class = MPCSettings

    def __init__(self, settings: MPCSettings = MPCSettings()):
        self.settings = settings
        self.design = design(settings)
        K_y = self.design.K_y
        if settings.incremental:
            K_dq, K_dv, K_q = self.design.K_mpc
            realization = Realization.of(nx=1, C=[1.0], D=[K_y, -(K_q + K_dq), -K_dv], E=[1.0], B=[[0.0, K_dq, K_dv]],
                                         X0=[[1.0 + K_dq, K_dv]])
        else:
            K_q, K_v = self.design.K_mpc
            realization = Realization.of(D=[K_y, -K_q, -K_v])
        self._compile(realization)

    def describe(self) -> dict:
        s, d = self.settings, self.design
        return {
            "n_p": s.n_p, "n_c": s.n_c, "r_w": s.r_w, "control_period_s": s.control_period,
            "form": s.form, "beyond_nc": s.beyond_nc,
            "K_y": d.K_y, "K_mpc": d.K_mpc.tolist(), "spectral_radius": d.spectral_radius,
            "steady_state_gain": d.steady_state_gain,
        }
