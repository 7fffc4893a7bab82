"""Step metrics against closed-form second-order responses."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from armlaws.sim.metrics import second_order_step, step_metrics


def unit_response(zeta, wn):
    """Closed-form unit-step response of wn^2 / (s^2 + 2 zeta wn s + wn^2), 0 < zeta < 1."""
    wd = wn * np.sqrt(1 - zeta**2)
    phi = np.arccos(zeta)

    def s(t):
        return 1 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / np.sqrt(1 - zeta**2)

    return s


@pytest.mark.parametrize("zeta", [0.3, 0.6, 0.8])
@pytest.mark.parametrize(("y0", "r"), [(0.0, 1.0), (0.5, 1.7), (0.2, -0.6), (-1.0, -2.5)])
def test_metrics_match_closed_form(zeta, y0, r):
    wn = 4.0
    s = unit_response(zeta, wn)
    t = np.arange(0, 15, 1e-3)
    y = y0 + (r - y0) * s(t)
    m = step_metrics(t, y, r, y0)
    exact = second_order_step(zeta, wn)
    assert m["rise_time_0_100_s"] == pytest.approx(exact["rise_time_0_100_s"], abs=1e-6)
    assert m["peak_time_s"] == pytest.approx(exact["peak_time_s"], abs=1e-3)
    assert m["overshoot_pct"] == pytest.approx(exact["overshoot_pct"], abs=1e-4)
    t10, t90 = brentq(lambda x: s(x) - 0.1, 0, exact["rise_time_0_100_s"]), brentq(
        lambda x: s(x) - 0.9, 0, exact["rise_time_0_100_s"])
    assert m["rise_time_10_90_s"] == pytest.approx(t90 - t10, abs=1e-6)
    assert m["steady_state_error_rad"] == pytest.approx(abs((r - y0) * (1 - s(t[-1]))), abs=1e-12)
    # Settling into +-5 %: the last crossing of the band edges, found on the closed form.
    for band, key in ((0.05, "settling_time_5pct_s"), (0.02, "settling_time_2pct_s")):
        grid = np.arange(0, 15, 1e-4)
        outside = np.flatnonzero(np.abs(s(grid) - 1) > band)
        i = outside[-1]
        edge = 1 + band if s(grid[i]) > 1 else 1 - band
        exact_ts = brentq(lambda x, e=edge: s(x) - e, grid[i], grid[i + 1])
        assert m[key] == pytest.approx(exact_ts, abs=1e-5)


def test_settling_before_rise_when_overshoot_below_band():
    """Table III's pattern: with overshoot under 5 %, settling into +-5 % (reaching 95 %) comes
    before the 0-100 % rise time."""
    s = unit_response(0.8, 5.0)  # 1.5 % overshoot
    t = np.arange(0, 10, 1e-3)
    m = step_metrics(t, s(t), 1.0, 0.0)
    assert m["overshoot_pct"] < 5
    assert m["settling_time_5pct_s"] < m["rise_time_0_100_s"] < m["peak_time_s"]
    assert m["settling_time_5pct_s"] == pytest.approx(brentq(lambda x: s(x) - 0.95, 0, 1), abs=1e-6)


def test_overdamped_never_reaching_target():
    t = np.arange(0, 5, 1e-3)
    y = 0.98 * (1 - np.exp(-2 * t))  # stalls 2 % short
    m = step_metrics(t, y, 1.0, 0.0, tau=np.sin(t))
    assert m["rise_time_0_100_s"] is None
    assert m["peak_time_s"] is None
    assert m["overshoot_pct"] == 0.0
    assert m["settling_time_5pct_s"] == pytest.approx(np.log(0.98 / 0.03) / 2, abs=1e-5)
    assert m["settling_time_2pct_s"] is None  # still outside +-2 % at the end
    assert m["steady_state_error_rad"] == pytest.approx(0.02, abs=1e-4)
    assert m["max_abs_torque_Nm"] == pytest.approx(1.0, abs=1e-5)


def test_step_instant_offsets_times():
    s = unit_response(0.6, 3.0)
    t = np.arange(0, 12, 1e-3)
    y = np.where(t >= 2.0, s(np.maximum(t - 2.0, 0)), 0.0)
    m = step_metrics(t, y, 1.0, 0.0, t_step=2.0)
    assert m["rise_time_0_100_s"] == pytest.approx(second_order_step(0.6, 3.0)["rise_time_0_100_s"], abs=1e-3)


def test_zero_step_rejected():
    with pytest.raises(ValueError, match="step height"):
        step_metrics([0, 1], [1.0, 1.0], 1.0, 1.0)
