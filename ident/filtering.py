"""Zero-phase filtering and differentiation of a sampled joint position.

An encoder gives q in counts: the velocity and acceleration identification needs come from
differentiating it, which amplifies the quantization (one count at 5 ms is about 0.07 rad/s and
15 rad/s^2 for the ED7220C's base). Two zero-phase methods (no delay between q and its
derivatives, which a causal filter would add):

- ``butterworth``: a Butterworth low-pass of ``order`` at ``cutoff`` [Hz] run forward and
  backward (``scipy.signal.sosfiltfilt``: the magnitude squared, no phase), then central
  differences (``numpy.gradient``) for q' and q'';
- ``savgol``: a Savitzky-Golay fit of degree ``degree`` over ``window`` [s], whose derivatives
  give q' and q'' (``scipy.signal.savgol_filter``).

A measured torque (a current) is noisy too: with ``filter_torque`` it goes through the same
filter (``smooth``), so both sides of ``tau = Y phi`` see the same frequency response. A torque
command is known exactly and is not filtered by default: filtering it would smear Coulomb
friction's sign changes, which ``sat(q'/v_s)`` of the filtered q' does not. The first and last
``trim`` seconds are dropped: forward-backward filters are not reliable at the ends.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Boolean, Integer, Number, OneOf, Settings, setting
from armlaws.ident.errors import NotIdentifiable

METHODS = ("butterworth", "savgol")
UNIFORM_TOLERANCE = 1e-6  # [1] relative spread of the sample interval that still counts as uniform


@dataclass(frozen=True)
class FilterSettings(Settings):
    """How q is filtered and differentiated (module docstring)."""

    method: str = setting("butterworth", check=OneOf(METHODS), flag="--filter",
                          help="zero-phase filter: butterworth (forward-backward) or savgol")
    cutoff: float = setting(4.0, unit="Hz", check=Number(lo=0.0, lo_open=True), flag="--cutoff", metavar="HZ",
                            help="butterworth: cutoff frequency (default 4 Hz: estimate, 8x the 0.5 Hz "
                                 "top harmonic of the default excitation)")
    order: int = setting(4, unit="1", check=Integer(lo=1, hi=10), help="butterworth: filter order")
    window: float = setting(0.25, unit="s", check=Number(lo=0.0, lo_open=True),
                            help="savgol: length of the fitting window")
    degree: int = setting(4, unit="1", check=Integer(lo=2, hi=8), help="savgol: polynomial degree (>= 2 for q'')")
    filter_torque: bool = setting(False, check=Boolean(), flag="--filter-torque",
                                  help="filter the torque column too (a measured current; default: a command, "
                                       "exact)")
    trim: float = setting(0.5, unit="s", check=Number(lo=0.0), flag="--trim", metavar="S",
                          help="seconds dropped at each end of the log after filtering (default 0.5)")


def sample_interval(t) -> float:
    """dt [s] of uniformly sampled, increasing times t, shape (n,); NotIdentifiable otherwise."""
    t = np.asarray(t, float)
    if t.ndim != 1 or t.size < 3:
        raise NotIdentifiable(f"the log has {t.size} samples; at least 3 are needed to differentiate q")
    if not np.all(np.isfinite(t)):
        raise NotIdentifiable("the time column has non-finite values")
    dt = np.diff(t)
    if not np.all(dt > 0):
        k = int(np.argmax(~(dt > 0)))
        raise NotIdentifiable(f"time does not increase at sample {k + 1} "
                              f"(t = {float(t[k + 1])!r} s after {float(t[k])!r} s)")
    mean = float(np.mean(dt))
    if np.max(np.abs(dt - mean)) > UNIFORM_TOLERANCE * mean:
        raise NotIdentifiable(f"the log is not uniformly sampled (intervals {dt.min():.6g} to {dt.max():.6g} s); "
                              "resample it first")
    return mean


def _check(settings: FilterSettings, dt: float, n: int) -> None:
    nyquist = 0.5 / dt
    if settings.method == "butterworth" and not settings.cutoff < nyquist:
        raise ConfigError(f"cutoff={settings.cutoff:g} Hz must be below the Nyquist frequency {nyquist:g} Hz "
                          f"of the log's {dt:g} s sampling")
    need = _min_samples(settings, dt)
    if n < need:
        raise NotIdentifiable(f"the log is too short to filter: {n} samples, the {settings.method} filter needs "
                              f"at least {need} (plus {settings.trim:g} s trimmed at each end)")


def _min_samples(settings: FilterSettings, dt: float) -> int:
    if settings.method == "butterworth":
        return 3 * (2 * ((settings.order + 1) // 2) * 2 + 1)  # sosfiltfilt's default pad length, and more
    return _window_samples(settings, dt)


def _window_samples(settings: FilterSettings, dt: float) -> int:
    w = int(round(settings.window / dt)) | 1  # odd
    return max(w, settings.degree + 2 | 1)


def smooth(t, x, settings: FilterSettings = FilterSettings()) -> np.ndarray:
    """x filtered by the zero-phase filter of ``settings`` along time, shape of x ((n,) or (n, nv))."""
    dt = sample_interval(t)
    x = np.asarray(x, float)
    _check(settings, dt, x.shape[0])
    if settings.method == "butterworth":
        sos = scipy.signal.butter(settings.order, settings.cutoff, fs=1.0 / dt, output="sos")
        return scipy.signal.sosfiltfilt(sos, x, axis=0)
    return scipy.signal.savgol_filter(x, _window_samples(settings, dt), settings.degree, axis=0, mode="interp")


def differentiate(t, q, settings: FilterSettings = FilterSettings()):
    """(q, q', q'') filtered, [rad], [rad/s], [rad/s^2], each the shape of q ((n,) or (n, nv)).

    Parameters
    ----------
    t : array, shape (n,)
        [s] uniformly sampled times.
    q : array, shape (n,) or (n, nv)
        [rad] positions (counts already divided by counts per radian).
    """
    dt = sample_interval(t)
    q = np.asarray(q, float)
    _check(settings, dt, q.shape[0])
    if settings.method == "butterworth":
        qf = smooth(t, q, settings)
        v = np.gradient(qf, dt, axis=0)
        return qf, v, np.gradient(v, dt, axis=0)
    w = _window_samples(settings, dt)
    return tuple(scipy.signal.savgol_filter(q, w, settings.degree, deriv=d, delta=dt, axis=0, mode="interp")
                 for d in range(3))


def kept(t, settings: FilterSettings = FilterSettings()) -> np.ndarray:
    """Boolean mask of the samples kept after trimming ``trim`` seconds at each end, shape (n,)."""
    t = np.asarray(t, float)
    keep = (t >= t[0] + settings.trim) & (t <= t[-1] - settings.trim)
    if not np.any(keep):
        raise NotIdentifiable(f"the log is too short: {t[-1] - t[0]:.3g} s, not more than the "
                              f"{2 * settings.trim:g} s trimmed at its ends (trim={settings.trim:g} s)")
    return keep
