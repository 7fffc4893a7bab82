"""The linear loop of a law on one feedback-linearized joint with a delayed, held torque command.

The nonlinear loop with eq. (10) evaluated at the sample and held (``linearize_at="control"``)
commands per joint the acceleration ``a(k) = u_c(k) - v(k) - q(k)`` (eq. 10: the torque
``M a + h`` makes ``q'' = a`` while it acts); a delay tau of the command (computation plus
actuation) makes ``a(k)`` act on ``[kT + tau, (k+1)T + tau]``. With ``tau = m T + theta``
(``0 <= theta < T``) the joint (``q'' = a``, exact between samples) moves over one period as

    x(k+1) = Phi x(k) + g(theta) a(k-m-1) + h(theta) a(k-m),      Phi = [[1, T], [0, 1]]
    g = [(T^2 - (T - theta)^2) / 2, theta],   h = [(T - theta)^2 / 2, T - theta]

A law is a discrete linear controller from ``(q, v, r)`` to u_c (``law_controller``); the loop's
state is the joint's, the law's and the queue of commands. Broken at the command a, the loop
gain ``L(z) = -K(z) P(z)`` (P the undelayed joint, K the law with the ``- v - q`` of eq. 10)
gives python-control's margins (``control.margin``): a delay consumes the phase margin PM at
the crossover w_c, so ``tau_max = PM / w_c``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg


@dataclass(frozen=True)
class LawController:
    """``xc(k+1) = A xc + B [q, v, r]``, ``u(k) = C xc + D [q, v, r]``; shapes (n, n), (n, 3), (n,), (3,)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


def law_controller(law) -> LawController:
    """The linear form of an MPC (``armlaws.ctrl.mpc.MPC``) or H-infinity (``armlaws.ctrl.hinf.Hinf``) law
    around rest at 0 (both are linear: ``ctrl.linear_loop``, ``Hinf.update``)."""
    name = law.name
    if name == "mpc":
        d = law.design
        K = np.asarray(d.K_mpc, float)
        if law.settings.incremental:  # u(k) = u(k-1) + K_y r - K_x x(k) - K_p x(k-1); xc = [x(k-1), u(k-1)]
            K_x, K_p = K[:2] + K[2] * np.array([1.0, 0.0]), -K[:2]
            A = np.zeros((3, 3))
            A[2, :2], A[2, 2] = -K_p, 1.0
            B = np.zeros((3, 3))
            B[0, 0] = B[1, 1] = 1.0
            B[2, :2], B[2, 2] = -K_x, d.K_y
            C = np.array([-K_p[0], -K_p[1], 1.0])
            D = np.array([-K_x[0], -K_x[1], d.K_y])
            return LawController(A, B, C, D)
        return LawController(np.zeros((0, 0)), np.zeros((0, 3)), np.zeros(0), np.array([-K[0], -K[1], d.K_y]))
    if name == "hinf":  # u = K_d(z) e, e = r - q
        Kd = law.design.K_discrete
        A, Bk = np.asarray(Kd.A, float), np.asarray(Kd.B, float)[:, 0]
        Ct, Dk = np.asarray(Kd.C, float)[0], float(np.asarray(Kd.D)[0, 0])
        n = A.shape[0]
        B = np.zeros((n, 3))
        B[:, 0], B[:, 2] = -Bk, Bk
        return LawController(A, B, np.asarray(Ct), np.array([-Dk, 0.0, Dk]))
    raise ValueError(f"no linear form for law {name!r}")


def _held(T: float, theta: float, stiffness: float):
    """``(Phi, g, h)`` of the joint ``q'' = b - kappa q`` over one period: b(k-m-1) held on
    ``[0, theta]`` enters through g, b(k-m) on ``[theta, T]`` through h (shapes (2, 2), (2,), (2,))."""
    Ap = np.array([[0.0, 1.0], [-stiffness, 0.0]])

    def integral(span):  # (e^{Ap span}, int_0^span e^{Ap s} ds B)
        block = np.zeros((3, 3))
        block[:2, :2], block[1, 2] = Ap, 1.0
        E = scipy.linalg.expm(block * span)
        return E[:2, :2], E[:2, 2]

    Phi, _ = integral(T)
    E_rest, h = integral(T - theta)
    _, g0 = integral(theta)
    return Phi, E_rest @ g0, h


def delayed_loop(ctrl: LawController, T: float, tau: float, stiffness: float = 0.0):
    """``(A, b, c)``: ``z(k+1) = A z(k) + b r``, ``q(k) = c z(k)``, the loop with command delay tau [s].

    ``stiffness`` kappa [1/s^2]: the joint's gravity stiffness ``(M^-1 dg/dq)_jj`` at the
    operating point. Eq. (10) cancels gravity at the sample the command was computed at, so with
    a delay the joint feels ``q'' = a(k-m) + kappa (q(k-m) - q(t))``: the command is
    ``b = a + kappa q`` and the joint ``q'' = b - kappa q`` (module docstring for kappa = 0).
    """
    m = int(np.floor(tau / T + 1e-9))
    theta = max(0.0, tau - m * T)
    Phi, g, h = _held(T, theta, stiffness)
    nc = ctrl.A.shape[0]
    nq = m + 1  # b(k-1) .. b(k-m-1)
    n = 2 + nc + nq
    A = np.zeros((n, n))
    b = np.zeros(n)
    # b(k) as a row over z and r: u(k) - v - q + kappa q
    a_row = np.zeros(n)
    a_row[:2] = ctrl.D[:2] - 1.0
    a_row[0] += stiffness
    a_row[2:2 + nc] = ctrl.C
    a_r = ctrl.D[2]
    A[:2, :2] = Phi
    oldest = 2 + nc + m  # b(k-m-1)
    A[:2, oldest] += g
    if m == 0:  # b(k-m) = b(k), computed now
        A[:2] += np.outer(h, a_row)
        b[:2] += h * a_r
    else:
        A[:2, 2 + nc + m - 1] += h
    A[2:2 + nc, :2] = ctrl.B[:, :2]
    A[2:2 + nc, 2:2 + nc] = ctrl.A
    b[2:2 + nc] = ctrl.B[:, 2]
    A[2 + nc] = a_row  # the queue: b(k) enters, the others move on
    b[2 + nc] = a_r
    for i in range(1, nq):
        A[2 + nc + i, 2 + nc + i - 1] = 1.0
    c = np.zeros(n)
    c[0] = 1.0
    return A, b, c


def loop_gain(ctrl: LawController, T: float, stiffness: float = 0.0):
    """``L(z) = -K(z) P(z)`` broken at the command b (undelayed), a python-control discrete system."""
    import control  # python-control loads in about 1 s: only for this analysis

    Phi, _, h = _held(T, 0.0, stiffness)
    P = control.ss(Phi, h[:, None], np.eye(2), np.zeros((2, 1)), T)
    nc = ctrl.A.shape[0]
    if nc:
        K = control.ss(ctrl.A, ctrl.B[:, :2], ctrl.C[None, :], ctrl.D[None, :2], T)
    else:
        K = control.ss([], [], [], ctrl.D[None, :2], T)
    K_full = K + control.ss([], [], [], np.array([[stiffness - 1.0, -1.0]]), T)
    return -control.series(P, K_full)


def delay_margin(ctrl: LawController, T: float, stiffness: float = 0.0) -> dict:
    """python-control's margins of ``loop_gain`` and the delay margin PM / w_c [s].

    ``control.margin`` is ``control.stability_margins``' first four figures; its default method
    (``poly``) finds no gain crossover on the MPC's loop (whose gain is large and of phase near
    +90 deg at low frequency: conditionally stable), so the frequency-response method is used.
    """
    import control  # python-control loads in about 1 s: only for this analysis

    gm, pm, _, wcg, wcp, _ = control.stability_margins(loop_gain(ctrl, T, stiffness), method="frd")
    return {"gain_margin": float(gm), "phase_margin_deg": float(pm), "crossover_rad_s": float(wcp),
            "delay_margin_s": float(np.radians(pm) / wcp)}


def coupled_loop(ctrl: LawController, T: float, tau: float, stiffness):
    """``delayed_loop`` for all joints at once, coupled through the gravity stiffness matrix
    ``K = M^-1 dg/dq`` [1/s^2], shape (nv, nv), at the operating point: the joints obey
    ``q'' = b(t - tau) - K q``, ``b = u_c - v - q + K q`` (eq. 10's gravity compensation of
    the sample the command was computed at); the law acts on every joint alike.

    Returns ``(A, b, C)``: ``z(k+1) = A z(k) + b r`` for the same step r on every joint, and
    ``q(k) = C z(k)``, shapes (n, n), (n,), (nv, n).
    """
    K = np.atleast_2d(np.asarray(stiffness, dtype=float))
    nv = K.shape[0]
    m = int(np.floor(tau / T + 1e-9))
    theta = max(0.0, tau - m * T)
    I, Z = np.eye(nv), np.zeros((nv, nv))
    Ap = np.block([[Z, I], [-K, Z]])

    def integral(span):  # (e^{Ap span}, int_0^span e^{Ap s} ds B), B = [0; I]
        block = np.zeros((3 * nv, 3 * nv))
        block[:2 * nv, :2 * nv], block[nv:2 * nv, 2 * nv:] = Ap, I
        E = scipy.linalg.expm(block * span)
        return E[:2 * nv, :2 * nv], E[:2 * nv, 2 * nv:]

    Phi, _ = integral(T)
    E_rest, h = integral(T - theta)
    _, g0 = integral(theta)
    g = E_rest @ g0
    nc = ctrl.A.shape[0]
    ix, ic, iq = 0, 2 * nv, 2 * nv + nc * nv  # offsets: [q, v], controller states, queue
    n = iq + (m + 1) * nv
    A = np.zeros((n, n))
    b = np.zeros(n)
    # b(k) = u(k) - v - q + K q as rows over z, and its r column
    b_rows = np.zeros((nv, n))
    b_rows[:, ix:ix + nv] = (ctrl.D[0] - 1.0) * I + K
    b_rows[:, ix + nv:ix + 2 * nv] = (ctrl.D[1] - 1.0) * I
    if nc:
        b_rows[:, ic:iq] = np.kron(I, ctrl.C[None, :])
    b_r = np.full(nv, ctrl.D[2])
    A[:2 * nv, :2 * nv] = Phi
    oldest = iq + m * nv  # b(k-m-1)
    A[:2 * nv, oldest:oldest + nv] += g
    if m == 0:
        A[:2 * nv] += h @ b_rows
        b[:2 * nv] += h @ b_r
    else:
        A[:2 * nv, iq + (m - 1) * nv:iq + m * nv] += h
    if nc:  # each joint's law: xc_j(k+1) = A_c xc_j + B_c [q_j, v_j, r]
        A[ic:iq, ic:iq] = np.kron(I, ctrl.A)
        A[ic:iq, ix:ix + nv] = np.kron(I, ctrl.B[:, :1])
        A[ic:iq, ix + nv:ix + 2 * nv] = np.kron(I, ctrl.B[:, 1:2])
        b[ic:iq] = np.tile(ctrl.B[:, 2], nv)
    A[iq:iq + nv] = b_rows  # the queue: b(k) enters, the others move on
    b[iq:iq + nv] = b_r
    for i in range(1, m + 1):
        A[iq + i * nv:iq + (i + 1) * nv, iq + (i - 1) * nv:iq + i * nv] = I
    C = np.zeros((nv, n))
    C[:, :nv] = I
    return A, b, C
