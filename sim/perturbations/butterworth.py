"""The 2nd-order Butterworth low-pass of the torque noise (``armlaws.sim.perturbations.disturbance``),
designed and run in numpy and Python floats, without ``scipy.signal``.

``design(cutoff)`` follows ``scipy.signal.butter(2, cutoff)``'s steps with its operations in its
order: the analog prototype's poles ``-exp(1j pi m / 4)``, m = -1, 1; the prewarped cut-off
``4 tan(pi cutoff / 2)``; the low-pass scaling; the bilinear transform at fs = 2; the polynomials
by ``np.convolve``. ``run(b, a, x, z)`` is the direct form II transposed of
``scipy.signal.lfilter`` (``y = z0 + b0 x``, ``z0 = (z1 + x b1) - y a1``, ``z1 = x b2 - y a2``),
one IEEE-754 double operation each; ``run_columns`` runs many such filters at once, elementwise, with
the same bits. Importing ``scipy.signal`` costs about a second (it loads
``scipy.stats``) in every process that draws a noise; on x86-64, where scipy's compiled filter
fuses no multiply and add, both give scipy's bits (``tests/sim/test_butterworth.py``), so a seed
draws the noise it drew before.
"""

from __future__ import annotations

import numpy as np

from armlaws.core.errors import ConfigError


def design(cutoff: float) -> tuple:
    """``(b, a)`` of the digital 2nd-order Butterworth low-pass, each shape (3,), a[0] = 1.

    Parameters
    ----------
    cutoff : float
        [1] the -3 dB frequency as a fraction of the Nyquist frequency, 0 < cutoff < 1.
    """
    wn = np.asarray(cutoff, dtype=np.float64)
    if not 0.0 < wn < 1.0:
        raise ConfigError(f"cutoff={cutoff!r} must be between 0 and 1 (a fraction of the Nyquist frequency)")
    m = np.arange(-1, 2, 2, dtype=np.float64)
    poles = -np.exp(1j * np.pi * m / 4)  # the analog prototype's, at 1 rad/s
    fs = 2.0  # the bilinear transform's sampling frequency for a cut-off in fractions of Nyquist
    warped = 2 * fs * np.tan(np.pi * wn / fs)  # prewarped [rad/s]
    wo = float(warped)
    analog = wo * poles  # the low-pass scaled to the cut-off
    gain = 1.0 * wo**2
    fs2 = 2.0 * fs
    poles = (fs2 + analog) / (fs2 - analog)  # bilinear transform; both zeros at z = -1
    gain = gain * np.real(np.prod(fs2 - np.zeros(0)) / np.prod(fs2 - analog))
    b = np.multiply(np.atleast_1d(np.asarray(gain, dtype=np.float64)), _poly(-np.ones(2)))
    a = _poly(poles)
    if np.all(np.sort(np.imag(poles)) == np.sort(np.imag(np.conj(poles)))):  # conjugate poles: a real
        a = np.real(a).copy()
    return b, a


def _poly(roots) -> np.ndarray:
    """The monic polynomial with these roots, highest power first (``np.poly``'s convolutions)."""
    out = np.ones((1,), dtype=roots.dtype)
    one = np.ones_like(roots[0])
    for root in roots:
        out = np.convolve(out, np.stack((one, -root)), mode="full")
    return out


def run(b, a, x, z) -> tuple:
    """The filter ``(b, a)`` (shape (3,) each) over the samples x, from the state z (2,): ``(y,
    z_end)``, y shape x's, z_end (2,) (``scipy.signal.lfilter(b, a, x, zi=z)``)."""
    a0 = float(a[0])
    b0, b1, b2 = (float(c) / a0 for c in b)  # lfilter divides both by a[0] once
    _, a1, a2 = (float(c) / a0 for c in a)
    z0, z1 = float(z[0]), float(z[1])
    y = []
    append = y.append
    for xn in np.asarray(x, dtype=float).tolist():
        yn = z0 + b0 * xn
        z0 = z1 + xn * b1 - yn * a1
        z1 = xn * b2 - yn * a2
        append(yn)
    return np.array(y, dtype=float), np.array([z0, z1])


def run_columns(b, a, x, z) -> tuple:
    """``run`` on G filters at once, elementwise: b, a (3, G), x (G, L), z (2, G); ``(y (G, L),
    z_end (2, G))``, row g ``run(b[:, g], a[:, g], x[g], z[:, g])`` bit for bit (the same
    IEEE-754 operations in the same order, on arrays of G)."""
    b, a, x = np.asarray(b, dtype=float), np.asarray(a, dtype=float), np.asarray(x, dtype=float)
    b0, b1, b2 = b / a[0]  # lfilter divides both by a[0] once
    _, a1, a2 = a / a[0]
    z0, z1 = np.array(z[0], dtype=float), np.array(z[1], dtype=float)
    y = np.empty_like(x)
    for k in range(x.shape[1]):
        xn = x[:, k]
        yn = z0 + b0 * xn
        z0 = z1 + xn * b1 - yn * a1
        z1 = xn * b2 - yn * a2
        y[:, k] = yn
    return y, np.array([z0, z1])
