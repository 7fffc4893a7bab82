"""The infinite-horizon (LQ) limit of both MPC forms, and how fast the finite horizon gets there."""

from __future__ import annotations

import control
import numpy as np
import pytest

from armlaws.core.errors import DesignError
from armlaws.ctrl.mpc import MPCSettings, design
from armlaws.ctrl.mpc_lq import lq_limit

CASES = [  # form, r_w: the paper's r_w for the incremental form, reading (3)'s order for the positional
    ("incremental", 0.607202),
    ("positional", 0.003),
]


@pytest.mark.parametrize(("form", "r_w"), CASES)
def test_limit_solves_the_riccati_equation_and_matches_dlqr(form, r_w):
    """P solves the DARE of the form's model (A, B, C^T C, r_w); K_mpc equals python-control's
    dlqr (slycot's sb02od, another solver than scipy's solve_discrete_are)."""
    lim = lq_limit(MPCSettings(form=form, r_w=r_w))
    A, B, C, P = lim.A, lim.B, lim.C, lim.P
    S = r_w + (B.T @ P @ B)[0, 0]
    residual = A.T @ P @ A - (A.T @ P @ B) @ (B.T @ P @ A) / S + C.T @ C - P
    assert np.max(np.abs(residual)) < 1e-8 * np.max(np.abs(P))
    K, _, _ = control.dlqr(A, B, C.T @ C, np.array([[r_w]]))
    np.testing.assert_allclose(lim.K_mpc, np.asarray(K)[0], rtol=1e-7)
    assert lim.spectral_radius < 1.0


def test_incremental_limit_has_integral_action_and_the_positional_an_offset():
    inc = lq_limit(MPCSettings(r_w=0.607202))
    assert inc.K_y == pytest.approx(inc.K_mpc[2], rel=1e-9)  # du = -K (x - [0; r])
    assert inc.steady_state_gain == pytest.approx(1.0, abs=1e-9)
    pos = lq_limit(MPCSettings(form="positional", r_w=0.003))
    assert 0.99 < pos.steady_state_gain < 1.0


@pytest.mark.parametrize(("form", "r_w"), CASES)
def test_finite_horizon_gains_converge_to_the_limit_geometrically(form, r_w):
    """At Np = Nc = N the first-move gains approach the DARE limit: K_mpc's error shrinks about
    like rho^(2N), K_y's about like rho^N (rho: the limit's spectral radius, about 0.985 here),
    oscillating with the loop's damped frequency. Measured rates are fitted over N = 100..600."""
    lim = lq_limit(MPCSettings(form=form, r_w=r_w))
    rho = lim.spectral_radius
    horizons = (100, 150, 200, 300, 400, 500, 600)
    err_k, err_y = [], []
    for n in horizons:
        d = design(MPCSettings(form=form, r_w=r_w, n_p=n, n_c=n))
        err_k.append(np.max(np.abs(d.K_mpc - lim.K_mpc)) / np.max(np.abs(lim.K_mpc)))
        err_y.append(abs(d.K_y - lim.K_y) / abs(lim.K_y))
    assert err_k[-1] < 1e-6 and err_y[-1] < 1e-4
    assert err_k[-1] < 1e-3 * err_k[0] and err_y[-1] < 1e-2 * err_y[0]
    rate_k = np.exp(np.polyfit(horizons, np.log(err_k), 1)[0])
    rate_y = np.exp(np.polyfit(horizons, np.log(err_y), 1)[0])
    assert abs(np.log(rate_k) / np.log(rho ** 2) - 1.0) < 0.25, (rate_k, rho ** 2)
    assert rate_y < rho ** 0.5 and rate_y > rho ** 3, (rate_y, rho)


def test_limit_refuses_a_free_input():
    with pytest.raises(DesignError, match="the LQ limit needs r_w > 0"):
        lq_limit(MPCSettings(r_w=0.0))


def test_limit_closed_loop_is_what_the_finite_horizon_tends_to():
    """The step of the long-horizon positional MPC is the LQ limit's step to 1e-3 rad."""
    s = MPCSettings(form="positional", r_w=0.003)
    long = design(MPCSettings(form="positional", r_w=0.003, n_p=400, n_c=400))
    np.testing.assert_allclose(long.step_response(2001), lq_limit(s).step_response(2001), atol=1e-3)
