"""H-infinity mixed-sensitivity auxiliary law, section III.B (eq. 16-17).

On the linearized joint ``G(s) = 1 / (s^2 + s + 1)`` find a stabilizing K
minimizing ``|| [W_p S; W_u K S] ||_inf < gamma`` with ``S = (1 + G K)^-1``
(eq. 16), by python-control's ``mixsyn`` (two Riccati equations, through
slycot). The paper's weights (eq. 17) are the defaults:

    W_p(s) = 0.95 (s^2 + 1.5 s + 1) / (s^2 + 40 s + 0.1),    W_u = 0.01

K maps the tracking error ``e = q_ref - q`` [rad] to u_c [rad]. It is
discretized by Tustin at the control period and its state stepped inside the
loop, one copy per joint. K has no integrator (W_p is finite at s = 0), so a
step leaves a small steady-state error (0.47 % with the paper's weights).

The law is ``u_c = q0 + K e``: after eq. (10) a joint is at rest only where
``u_c = q``, so the offset q0 (the start, fixed at ``reset``) holds it at rest
there, and the loop from q0 is the paper's loop from 0 (the MPC starts its
sum of eq. 11 at q0 for the same reason). From q0 = 0 it is the paper's
``u_c = K e`` exactly. Without it, a run starting elsewhere (a task-space path,
an arm whose default start is not 0) first falls towards q = 0.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from armlaws.ctrl.auxiliary import AuxiliaryLaw
from armlaws.ctrl.linear_joint import transfer_function
from armlaws.sim.errors import ConfigError, DesignError
from armlaws.sim.fields import Number, Sequence, Settings, setting


@dataclass(frozen=True)
class HinfSettings(Settings):
    """Weights of eq. (17) and the sampling of K."""

    wp_gain: float = setting(0.95, unit="1", check=Number(lo=0.0, lo_open=True), help="gain of W_p, eq. (17)")
    wp_num: tuple = setting((1.0, 1.5, 1.0), check=Sequence(Number()),
                            help="coefficients of s^2, s, 1 in W_p's numerator, eq. (17)")
    wp_den: tuple = setting((1.0, 40.0, 0.1), check=Sequence(Number()),
                            help="coefficients of W_p's denominator, eq. (17)")
    wu: float = setting(0.01, unit="1", check=Number(lo=0.0, lo_open=True), flag="--wu",
                        why="W_u = 0 leaves K unbounded", help="W_u (default 0.01, eq. 17)")
    control_period: float = setting(0.005, unit="s", check=Number(lo=0.0, lo_open=True),
                                    help="sampling of K (paper IV: 5 ms)")

    def validate(self):
        num = np.trim_zeros(np.asarray(self.wp_num, dtype=float), "f")
        den = np.trim_zeros(np.asarray(self.wp_den, dtype=float), "f")
        if num.size == 0 or den.size == 0 or not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
            raise ConfigError(f"W_p = {self.wp_num} / {self.wp_den} must have finite, non-zero coefficients")
        if num.size > den.size:
            raise ConfigError(
                f"W_p = {tuple(self.wp_num)} / {tuple(self.wp_den)} is not proper "
                "(numerator degree exceeds denominator degree)"
            )
        poles = np.roots(den)
        if np.any(poles.real >= 0):
            raise ConfigError(
                f"W_p denominator {tuple(self.wp_den)} has poles {np.round(poles, 6).tolist()}; "
                "the weight must be stable (all poles in the open left half-plane)"
            )

    def weights(self):
        """(W_p, W_u) as python-control transfer functions."""
        import control  # python-control + slycot load in about 1 s: only when H-infinity is used

        wp = control.tf(self.wp_gain * np.asarray(self.wp_num, float), np.asarray(self.wp_den, float))
        return wp, control.tf([self.wu], [1.0])


@dataclass(frozen=True)
class HinfDesign:
    """A synthesized controller."""

    settings: HinfSettings
    K: object  # continuous-time control.StateSpace, e -> u_c
    K_discrete: object  # Tustin discretization at the control period
    gamma: float  # achieved ||[W_p S; W_u K S]||_inf
    closed_loop_poles: np.ndarray  # of the continuous loop G K / (1 + G K)

    def sensitivity(self):
        """(S, K S) of the continuous loop as python-control systems."""
        import control  # python-control + slycot load in about 1 s: only when H-infinity is used

        G = control.ss(transfer_function())
        L = control.series(self.K, G)
        S = control.feedback(control.ss([], [], [], [[1.0]]), L)
        return S, control.series(S, self.K)


def design(settings: HinfSettings = HinfSettings()) -> HinfDesign:
    """Synthesize K by mixsyn; DesignError if the synthesis fails or is unstable."""
    import control  # python-control + slycot load in about 1 s: only when H-infinity is used

    G = control.ss(transfer_function())
    wp, wu = settings.weights()
    try:
        with warnings.catch_warnings():
            # python-control 0.10 calls its own deprecated connect() inside mixsyn.
            warnings.simplefilter("ignore", FutureWarning)
            K, _, info = control.mixsyn(G, w1=control.ss(wp), w2=control.ss(wu))
    except Exception as exc:  # slycot raises its own kinds (e.g. SlycotArithmeticError)
        raise DesignError(f"H-infinity synthesis failed for W_p={wp}, W_u={settings.wu}: {exc}") from None
    gamma = float(info[0])
    closed = control.feedback(control.series(K, G), 1)
    poles = np.asarray(closed.poles())
    if not np.all(poles.real < 0):
        raise DesignError(f"H-infinity design gives an unstable closed loop (poles {poles})")
    Kd = control.sample_system(K, settings.control_period, method="tustin")
    return HinfDesign(settings, K, Kd, gamma, poles)


class Hinf(AuxiliaryLaw):
    """The paper's H-infinity auxiliary law: ``u_c = q0 + K (q_ref - q)`` per joint (module docstring)."""

    name = "hinf"
    settings_class = HinfSettings

    def __init__(self, settings: HinfSettings = HinfSettings()):
        self.settings = settings
        self.design = design(settings)
        Kd = self.design.K_discrete
        self._At = np.asarray(Kd.A).T.copy()  # row-vector form: X (nv, nk) @ A^T
        self._B = np.asarray(Kd.B)[:, 0].copy()
        self._Ct = np.asarray(Kd.C)[0].copy()
        self._D = float(np.asarray(Kd.D)[0, 0])
        self._x = None

    def reset(self, q0, v0) -> None:
        self._u0 = np.array(q0, dtype=float)  # holds the joints at rest at q0 (module docstring)
        self._x = np.zeros((self._u0.shape[0], self._At.shape[0]))

    def update(self, t, q, v, q_ref):
        e = q_ref - q
        u = self._u0 + self._x @ self._Ct + self._D * e
        self._x = self._x @ self._At + np.outer(e, self._B)
        return u

    def describe(self) -> dict:
        s = self.settings
        return {
            "gamma": self.design.gamma, "wp_gain": s.wp_gain, "wp_num": list(s.wp_num),
            "wp_den": list(s.wp_den), "wu": s.wu, "controller_order": int(self._At.shape[0]),
            "control_period_s": s.control_period,
        }
