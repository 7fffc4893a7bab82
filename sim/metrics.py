"""Step-response metrics per joint, measured relative to the initial value.

The response ``y`` of a step from ``y0`` to ``r`` is normalised as
``s = (y - y0) / (r - y0)`` so that steps starting away from zero and negative
steps are measured alike (python-control's ``step_info`` on raw data takes
y0 = 0 and the last sample as the target). Crossing times are interpolated
linearly between samples. Definitions (the ones that make Table III of the
paper self-consistent, see README):

- rise time 10-90 %: first time s >= 0.9 minus first time s >= 0.1;
- rise time 0-100 %: first time s >= 1, from the step instant;
- peak time: time of the maximum of s, from the step instant, when s > 1;
- settling time (5 % and 2 %): the last time |y - r| leaves the band
  ``band * |r - y0|`` around the reference r (the "desired joint angle"),
  from the step instant; 0 if never outside, None if still outside at the end;
- overshoot: ``100 (max s - 1)`` [% of the step], 0 if s never exceeds 1;
- steady-state error: ``|r - y|`` at the last sample [rad].
"""

from __future__ import annotations

import numpy as np


def _first_crossing(t, s, level):
    """First time s reaches level, linearly interpolated; None if never."""
    idx = np.flatnonzero(s >= level)
    if idx.size == 0:
        return None
    i = idx[0]
    if i == 0:
        return float(t[0])
    s0, s1 = s[i - 1], s[i]
    return float(t[i - 1] + (level - s0) / (s1 - s0) * (t[i] - t[i - 1]))


def _settling(t, err, tol):
    """Time after which |err| <= tol stays true; None if violated at the end."""
    outside = np.flatnonzero(np.abs(err) > tol)
    if outside.size == 0:
        return float(t[0])
    i = outside[-1]
    if i == len(t) - 1:
        return None
    e0, e1 = abs(err[i]), abs(err[i + 1])
    return float(t[i] + (e0 - tol) / (e0 - e1) * (t[i + 1] - t[i]))


def step_metrics(t, y, r, y0=None, t_step=0.0, tau=None) -> dict:
    """Metrics of one joint's step response.

    Parameters
    ----------
    t : array, shape (n,)
        Sample times [s].
    y : array, shape (n,)
        Joint angle [rad].
    r : float
        Target angle [rad]; must differ from y0.
    y0 : float, optional
        Initial angle [rad] (default: y at t_step).
    t_step : float
        Step instant [s].
    tau : array, shape (n,), optional
        Joint torque [N m], for ``max_abs_torque_Nm``.

    Returns
    -------
    dict
        ``rise_time_10_90_s``, ``rise_time_0_100_s``, ``peak_time_s``,
        ``settling_time_5pct_s``, ``settling_time_2pct_s``, ``overshoot_pct``,
        ``steady_state_error_rad``, ``max_abs_torque_Nm``; None where a
        metric is undefined.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    keep = t >= t_step
    t, y = t[keep] - t_step, y[keep]
    if y0 is None:
        y0 = float(y[0])
    height = float(r) - float(y0)
    if height == 0.0:
        raise ValueError(f"step height r - y0 = 0 at r={r}: no step to measure")
    s = (y - y0) / height
    t10, t90, t100 = (_first_crossing(t, s, lv) for lv in (0.1, 0.9, 1.0))
    peak = int(np.argmax(s))
    err = y - float(r)
    return {
        "rise_time_10_90_s": None if t10 is None or t90 is None else t90 - t10,
        "rise_time_0_100_s": t100,
        "peak_time_s": float(t[peak]) if s[peak] > 1.0 else None,
        "settling_time_5pct_s": _settling(t, err, 0.05 * abs(height)),
        "settling_time_2pct_s": _settling(t, err, 0.02 * abs(height)),
        "overshoot_pct": max(0.0, 100.0 * (float(s[peak]) - 1.0)),
        "steady_state_error_rad": abs(float(err[-1])),
        "max_abs_torque_Nm": None if tau is None else float(np.max(np.abs(tau))),
    }


def tracking_metrics(q_ref, q) -> dict:
    """RMS and max tracking error [rad] over all samples and joints."""
    e = np.asarray(q_ref) - np.asarray(q)
    return {"rms_error_rad": float(np.sqrt(np.mean(e * e))), "max_error_rad": float(np.max(np.abs(e)))}


def second_order_step(zeta: float, wn: float) -> dict:
    """Closed-form step metrics of ``wn^2 / (s^2 + 2 zeta wn s + wn^2)``, 0 < zeta < 1.

    Rise 0-100 % and peak time are exact; overshoot is exact.
    """
    if not 0.0 < zeta < 1.0:
        raise ValueError(f"zeta={zeta} must lie in (0, 1) for the closed forms")
    wd = wn * np.sqrt(1.0 - zeta * zeta)
    phi = np.arccos(zeta)
    return {
        "rise_time_0_100_s": (np.pi - phi) / wd,
        "peak_time_s": np.pi / wd,
        "overshoot_pct": 100.0 * np.exp(-zeta * np.pi / np.sqrt(1.0 - zeta * zeta)),
    }
