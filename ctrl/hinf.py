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

slycot's ``sb10ad`` (Fortran, under ``mixsyn``) does not return for some
weights (``W_u = 1e-10``) and fails for others (``W_u = 1e300``). ``W_u`` and
the gain of ``W_p`` are therefore held to ``WU_RANGE`` and ``WP_GAIN_RANGE``,
where it was measured to return a consistent design quickly
(``benchmarks/bench_hinf_weights.py``), and the synthesis runs in a forked
child process under ``SYNTHESIS_TIME_LIMIT``: a call into Fortran cannot be
interrupted from a thread, a child process can be killed.
"""

from __future__ import annotations

import os
import pickle
import selectors
import signal
import time
import warnings
from dataclasses import dataclass

import numpy as np

from armlaws.core import stops
from armlaws.core.errors import ConfigError, DesignError
from armlaws.core.fields import Number, Sequence, Settings, setting
from armlaws.core.orphans import die_with_thread
from armlaws.ctrl.linear_joint import transfer_function
from armlaws.ctrl.linear_law import LinearLaw, Realization

# Where mixsyn behaves with W_p of eq. (17)'s shape: measured by
# benchmarks/bench_hinf_weights.py on the paper's G(s) (python-control 0.10.2, slycot 0.7.1).
# With wp_gain = 0.95, sb10ad did not return within 10 s for W_u <= 10^-7.75, returned
# erratic gamma (0.97 to 1.45 instead of 0.95 = |W_p(inf)|) for 10^-7.5 <= W_u <= 10^-6.25,
# and failed ("had not full column rank") for W_u >= 1e15; for wp_gain = 1e6 it never
# returned. Inside these ranges every design of the scan returned in well under a second.
WU_RANGE = (1e-5, 1e10)  # [1]
WP_GAIN_RANGE = (1e-2, 1e2)  # [1]
# [s] wall time a synthesis may take: designs take about 0.05 s on a quiet machine and were
# seen to take up to 8 s on a heavily loaded one; past this, the child is killed and the
# design refused.
SYNTHESIS_TIME_LIMIT = 30.0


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
        for name, value, (lo, hi) in (("wu", self.wu, WU_RANGE), ("wp_gain", self.wp_gain, WP_GAIN_RANGE)):
            if not lo <= value <= hi:
                raise ConfigError(
                    f"{name}={value:g} is outside [{lo:g}, {hi:g}], the range where the H-infinity "
                    "synthesis (mixsyn, slycot sb10ad) was measured to behave: beyond it, it fails "
                    "or never returns (armlaws.ctrl.hinf.WU_RANGE, WP_GAIN_RANGE)")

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


def _polynomial(coefficients) -> str:
    """(1, 1.5, 1) -> "s^2 + 1.5 s + 1"."""
    c = np.asarray(coefficients, dtype=float)
    n = len(c) - 1
    text = ""
    for k, x in enumerate(c):
        if not x:
            continue
        power = n - k
        s = "" if power == 0 else "s" if power == 1 else f"s^{power}"
        magnitude = "" if abs(x) == 1 and s else f"{abs(x):g}"
        term = " ".join(t for t in (magnitude, s) if t)
        text += (" - " if x < 0 else " + ") + term if text else ("-" if x < 0 else "") + term
    return text or "0"


def weights_text(settings: HinfSettings) -> str:
    """The weights on one line, for messages."""
    return (f"W_p = {settings.wp_gain:g} ({_polynomial(settings.wp_num)}) / ({_polynomial(settings.wp_den)}), "
            f"W_u = {settings.wu:g}")


def _mixsyn(settings: HinfSettings):
    """(A, B, C, D, gamma) of K from python-control's mixsyn (eq. 16)."""
    import control  # python-control + slycot load in about 1 s: only when H-infinity is used

    G = control.ss(transfer_function())
    wp, wu = settings.weights()
    with warnings.catch_warnings():
        # python-control 0.10 calls its own deprecated connect() inside mixsyn.
        warnings.simplefilter("ignore", FutureWarning)
        K, _, info = control.mixsyn(G, w1=control.ss(wp), w2=control.ss(wu))
    return np.asarray(K.A), np.asarray(K.B), np.asarray(K.C), np.asarray(K.D), float(info[0])


def _in_child(settings: HinfSettings, time_limit: float):
    """``_mixsyn`` in a forked child killed after ``time_limit`` [s]: ("ok", result) or
    ("error", one line), or ("timeout", None)."""
    parent = os.getpid()
    read_end, write_end = os.pipe()
    with stops.held():  # a stop arriving mid-fork is raised after it, in the parent
        pid = os.fork()
    if pid == 0:  # the child: never returns
        status = 0
        try:
            stops.release_in_child()
            os.close(read_end)
            die_with_thread(signal.SIGKILL, parent)  # killed with the thread waiting for it
            quiet = os.open(os.devnull, os.O_WRONLY)  # slycot may write on 1 and 2 itself
            os.dup2(quiet, 1)
            os.dup2(quiet, 2)
            try:
                answer = ("ok", _mixsyn(settings))
            except Exception as exc:  # slycot raises its own kinds (e.g. SlycotArithmeticError)
                answer = ("error", " ".join(str(exc).split()) or type(exc).__name__)
            data = pickle.dumps(answer)
            while data:
                data = data[os.write(write_end, data):]
        except BaseException:
            status = 1
        finally:
            os._exit(status)
    os.close(write_end)
    chunks, deadline, answered = [], time.monotonic() + time_limit, False
    try:
        with selectors.DefaultSelector() as sel:
            sel.register(read_end, selectors.EVENT_READ)
            while True:
                left = deadline - time.monotonic()
                if left <= 0 or not sel.select(left):
                    return "timeout", None
                chunk = os.read(read_end, 1 << 16)
                if not chunk:
                    answered = True
                    break
                chunks.append(chunk)
    finally:  # also on a timeout or Ctrl-C: the child must not outlive the wait
        os.close(read_end)
        if not answered:
            os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
    if not chunks:
        return "error", "the synthesis process ended without an answer"
    return pickle.loads(b"".join(chunks))


# [designs] how many a process keeps (``design``)
DESIGNS_KEPT = 256
_DESIGNS: dict = {}  # (settings, time_limit) -> HinfDesign, oldest first


def design(settings: HinfSettings = HinfSettings(), time_limit: float | None = SYNTHESIS_TIME_LIMIT) -> HinfDesign:
    """Synthesize K by mixsyn.

    A process keeps its last ``DESIGNS_KEPT`` designs and gives the same weights their kept
    design: the synthesis is deterministic, a design is a frozen value, and a process designs the
    same weights again and again (the studies, a sweep's points; the test suite asked for 95
    syntheses of a few weights, about 0.1 s each with the fork). A synthesis that fails is not kept.

    Parameters
    ----------
    settings : HinfSettings
    time_limit : float or None
        [s] wall time the synthesis may take, in a forked child process (``None``, or a
        platform without ``fork``: in this process, without a limit).

    Raises
    ------
    DesignError
        The synthesis fails, takes longer than ``time_limit``, or gives an unstable loop;
        one line naming the weights.
    """
    key = (settings, time_limit)
    try:
        kept = _DESIGNS.get(key)
    except TypeError:  # a field set by hand to something unhashable (a list): designed afresh
        return _synthesize(settings, time_limit)
    if kept is None:
        kept = _synthesize(settings, time_limit)
        if len(_DESIGNS) >= DESIGNS_KEPT:
            del _DESIGNS[next(iter(_DESIGNS))]
        _DESIGNS[key] = kept
    return kept


def _synthesize(settings: HinfSettings, time_limit: float | None) -> HinfDesign:
    """``design`` without the kept designs."""
    import control  # python-control + slycot load in about 1 s: only when H-infinity is used

    G = control.ss(transfer_function())
    if time_limit is None or not hasattr(os, "fork"):
        try:
            kind, answer = "ok", _mixsyn(settings)
        except Exception as exc:  # slycot raises its own kinds (e.g. SlycotArithmeticError)
            kind, answer = "error", " ".join(str(exc).split())
    else:
        kind, answer = _in_child(settings, time_limit)
    if kind == "timeout":
        raise DesignError(f"H-infinity synthesis did not finish within {time_limit:g} s for "
                          f"{weights_text(settings)} (slycot's sb10ad does not return for some weights)")
    if kind == "error":
        raise DesignError(f"H-infinity synthesis failed for {weights_text(settings)}: {answer}")
    A, B, C, D, gamma = answer
    K = control.ss(A, B, C, D)
    closed = control.feedback(control.series(K, G), 1)
    poles = np.asarray(closed.poles())
    if not np.all(poles.real < 0):
        raise DesignError(f"H-infinity design gives an unstable closed loop (poles {poles})")
    Kd = control.sample_system(K, settings.control_period, method="tustin")
    return HinfDesign(settings, K, Kd, gamma, poles)


class Hinf(LinearLaw):
    """The paper's H-infinity auxiliary law: ``u_c = q0 + K (q_ref - q)`` per joint (module
    docstring), as a linear law (``armlaws.ctrl.linear_law``): the discrete K (Tustin),
    ``x' = A_K x + B_K e``, ``u = C_K x + D_K e`` with ``e = q_ref - q``, and the start q0 held as
    one more state (``x(0) = [0, ..., 0, q0]``). Laws of one controller order stack, each column
    with its own K.
    """

    name = "hinf"
    settings_class = HinfSettings

    def __init__(self, settings: HinfSettings = HinfSettings()):
        self.settings = settings
        self.design = design(settings)
        Kd = self.design.K_discrete
        A_K, B_K = np.asarray(Kd.A, float), np.asarray(Kd.B, float)[:, 0]
        C_K, D_K = np.asarray(Kd.C, float)[0], float(np.asarray(Kd.D)[0, 0])
        nk = A_K.shape[0]
        self._order = nk
        A = np.zeros((nk + 1, nk + 1))
        A[:nk, :nk], A[nk, nk] = A_K, 1.0
        B = np.zeros((nk + 1, 3))
        B[:nk, 0], B[:nk, 1] = B_K, -B_K
        X0 = np.zeros((nk + 1, 2))
        X0[nk, 0] = 1.0
        self._compile(Realization.of(nx=nk + 1, A=A, B=B, C=[*C_K, 1.0], D=[D_K, -D_K, 0.0], X0=X0))

    def describe(self) -> dict:
        s = self.settings
        return {
            "gamma": self.design.gamma, "wp_gain": s.wp_gain, "wp_num": list(s.wp_num),
            "wp_den": list(s.wp_den), "wu": s.wu, "controller_order": int(self._order),
            "control_period_s": s.control_period,
        }
