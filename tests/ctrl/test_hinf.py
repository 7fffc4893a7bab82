"""The paper's H-infinity law (eq. 16-17): synthesis, norm bound, discretization, bad weights."""

from __future__ import annotations

import control
import numpy as np
import pytest

from armlaws.core.errors import ConfigError
from armlaws.ctrl.hinf import Hinf, HinfSettings, design
from armlaws.ctrl.linear_joint import discretize


@pytest.fixture(scope="module")
def paper_design():
    return design(HinfSettings())


def test_closed_loop_stable(paper_design):
    assert np.all(paper_design.closed_loop_poles.real < 0)


def test_weighted_norm_below_gamma_by_frequency_sweep(paper_design):
    """|| [W_p S; W_u K S] ||_inf <= gamma (1 + tol) on a dense sweep (eq. 16)."""
    S, KS = paper_design.sensitivity()
    wp, wu = paper_design.settings.weights()
    w = np.logspace(-4, 4, 4000)
    resp = [np.abs(np.squeeze(sys(1j * w))) for sys in (wp * S, wu * KS)]
    peak = np.max(np.sqrt(resp[0] ** 2 + resp[1] ** 2))
    assert peak <= paper_design.gamma * (1 + 1e-6)
    # gamma is bounded below by W_p(inf) = 0.95 (S -> 1 at high frequency); mixsyn attains it.
    assert paper_design.gamma == pytest.approx(0.95, abs=1e-6)
    assert peak == pytest.approx(0.95, abs=1e-3)


def test_discrete_controller_step_matches_continuous(paper_design):
    """Tustin K at 5 ms on the ZOH plant against the continuous loop, unit step: within 2e-3 rad."""
    dt = paper_design.settings.control_period
    Am, Bm, _ = discretize(dt)
    law = Hinf()
    law.reset(np.zeros(1), np.zeros(1))
    n = int(15 / dt)
    xm, y = np.zeros(2), np.empty(n)
    for k in range(n):
        y[k] = xm[0]
        u = law.update(k * dt, xm[:1], xm[1:], np.ones(1))[0]
        xm = Am @ xm + Bm[:, 0] * u
    G = control.ss(control.tf([1.0], [1.0, 1.0, 1.0]))
    closed = control.feedback(control.series(paper_design.K, G), 1)
    t = np.arange(n) * dt
    _, y_c = control.step_response(closed, t)
    assert np.max(np.abs(y - np.squeeze(y_c))) < 2e-3


@pytest.mark.parametrize(("kwargs", "pattern"), [
    ({"wp_num": (1.0, 0.0, 0.0, 1.0)}, r"not proper"),
    ({"wp_den": (1.0, -40.0, 0.1)}, r"must be stable"),
    ({"wu": 0.0}, r"wu=0.0 must be positive"),
    ({"wu": -0.01}, r"wu=-0.01 must be positive"),
    ({"wp_gain": 0.0}, r"wp_gain=0.0 must be positive"),
])
def test_bad_weights(kwargs, pattern):
    with pytest.raises(ConfigError, match=pattern):
        HinfSettings(**kwargs)


def test_steady_state_error_of_a_type_0_loop(paper_design):
    """K has no integrator: the DC gain of the loop is below 1 by the documented 0.47 %."""
    G = control.ss(control.tf([1.0], [1.0, 1.0, 1.0]))
    dc = control.dcgain(control.feedback(control.series(paper_design.K, G), 1))
    assert 1 - float(np.real(dc)) == pytest.approx(0.0047, abs=5e-5)


def test_a_process_keeps_its_designs_and_not_its_failures(monkeypatch):
    from dataclasses import replace

    from armlaws.core.errors import DesignError
    from armlaws.ctrl import hinf

    monkeypatch.setattr(hinf, "_DESIGNS", {})
    monkeypatch.setattr(hinf, "DESIGNS_KEPT", 2)
    paper = hinf.HinfSettings()
    first = hinf.design(paper)
    assert hinf.design(hinf.HinfSettings()) is first  # equal weights: the kept design
    other = hinf.design(replace(paper, wu=0.02))
    assert other is not first and not np.allclose(other.closed_loop_poles, first.closed_loop_poles)
    hinf.design(replace(paper, wu=0.03))  # a third: the oldest (the paper's) goes
    assert list(hinf._DESIGNS) == [(replace(paper, wu=0.02), hinf.SYNTHESIS_TIME_LIMIT),
                                   (replace(paper, wu=0.03), hinf.SYNTHESIS_TIME_LIMIT)]
    again = hinf.design(paper)
    assert again is not first  # designed afresh: the same design
    for m in ("A", "B", "C", "D"):
        np.testing.assert_array_equal(getattr(again.K_discrete, m), getattr(first.K_discrete, m))
    failing = hinf.HinfSettings()
    object.__setattr__(failing, "wu", 1e300)  # past the range check: sb10ad fails
    for _ in range(2):
        with pytest.raises(DesignError, match="failed for"):
            hinf.design(failing)
    assert all(key[0].wu != 1e300 for key in hinf._DESIGNS)
