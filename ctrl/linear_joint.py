"""The linearized joint that eq. (10) leaves: ``q'' + q' + q = u_c``.

State ``x_m = [q, q']``, input u_c [rad], output q [rad]. Both of the paper's
auxiliary laws are designed on this single-input single-output plant and
applied to every joint, since all joints are identical and decoupled after
feedback linearization.
"""

from __future__ import annotations

import numpy as np

# Continuous-time model (eq. 12 with D = 0).
A_C = np.array([[0.0, 1.0], [-1.0, -1.0]])
B_C = np.array([[0.0], [1.0]])
C_C = np.array([[1.0, 0.0]])


def discretize(dt: float, A_c=A_C, B_c=B_C, C_c=C_C):
    """Zero-order-hold discretization at period dt [s]: (Am, Bm, Cm), eq. (7)-(8).

    ``A_c``, ``B_c``, ``C_c`` (shapes (n, n), (n, m), (1, n)) default to the linearized
    joint; another continuous model gives a controller's (mismatched) model of it.
    """
    import scipy.linalg  # scipy (0.25 s) only when a law is designed: not at every command's start

    A_c, B_c = np.asarray(A_c, dtype=float), np.asarray(B_c, dtype=float)
    n, m = B_c.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = A_c, B_c
    E = scipy.linalg.expm(block * dt)
    return E[:n, :n], E[:n, n:], np.array(C_c, dtype=float)


def transfer_function():
    """``G(s) = 1 / (s^2 + s + 1)`` as a python-control TransferFunction."""
    import control  # python-control loads in about 1 s: only for the H-infinity design

    return control.tf([1.0], [1.0, 1.0, 1.0])
