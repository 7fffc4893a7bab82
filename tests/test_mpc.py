"""The paper's MPC (eq. 9, 11): gains, stability check, and the loop it produces."""

from __future__ import annotations

import numpy as np
import pytest

from armlaws.ctrl import FeedbackLinearization
from armlaws.ctrl.mpc import MPC, PAPER_R_W, MPCSettings, design
from armlaws.sim.errors import ConfigError, DesignError
from armlaws.sim.loop import simulate
from armlaws.sim.metrics import step_metrics
from armlaws.sim.references.joint import Step


@pytest.fixture(scope="module")
def paper_design():
    return design(MPCSettings())


def test_prediction_matrices_predict_the_augmented_model(paper_design, rng):
    """Y = F x + Phi dU, with dU held at zero beyond Nc, is what the augmented model outputs."""
    d = paper_design
    x0 = rng.normal(size=3)
    dU = rng.normal(size=d.settings.n_c)
    x, y = x0.copy(), []
    for k in range(d.settings.n_p):
        x = d.A @ x + d.B[:, 0] * (dU[k] if k < d.settings.n_c else 0.0)
        y.append((d.C @ x)[0])
    np.testing.assert_allclose(d.F @ x0 + d.Phi @ dU, y, rtol=1e-10, atol=1e-12)


def test_gains_equal_least_squares_solve_of_the_finite_horizon_cost(paper_design, rng):
    """min_dU ||R_s - F x - Phi dU||^2 + r_w ||dU||^2, solved by lstsq on the stacked system."""
    d = paper_design
    n_p, n_c, r_w = d.settings.n_p, d.settings.n_c, d.settings.r_w
    for _ in range(5):
        x, r = rng.normal(size=3), rng.normal()
        A_ls = np.vstack([d.Phi, np.sqrt(r_w) * np.eye(n_c)])
        b_ls = np.concatenate([np.full(n_p, r) - d.F @ x, np.zeros(n_c)])
        dU = np.linalg.lstsq(A_ls, b_ls, rcond=None)[0]
        np.testing.assert_allclose(d.plan(x, r), dU, rtol=1e-8, atol=1e-10)
        # Receding horizon: the first move is K_y r - K_mpc x.
        assert dU[0] == pytest.approx(d.K_y * r - d.K_mpc @ x, rel=1e-8, abs=1e-10)


def test_output_gain_equals_reference_gain(paper_design):
    """The last entry of K_mpc (on y) equals K_y: du = K_y (r - y) - K_x dx_m (Wang's form)."""
    assert paper_design.K_mpc[2] == pytest.approx(paper_design.K_y, rel=1e-10)


def test_design_is_stable_and_unstable_designs_refused(paper_design):
    assert paper_design.spectral_radius < 1
    with pytest.raises(DesignError, match=r"Np=25, Nc=20, r_w=0.1 gives an unstable closed loop"):
        design(MPCSettings(n_p=25, n_c=20, r_w=0.1))


@pytest.mark.parametrize(("kwargs", "pattern"), [
    ({"n_p": 10, "n_c": 20}, r"Nc=20 must not exceed Np=10"),
    ({"n_p": 0}, r"n_p=0 must be an integer >= 1"),
    ({"n_c": 0}, r"n_c=0 must be an integer >= 1"),
    ({"n_p": 2.5}, r"n_p=2.5 must be an integer"),
    ({"r_w": -0.1}, r"r_w=-0.1 must be finite and >= 0"),
    ({"control_period": 0.0}, r"control_period=0.0 must be positive"),
])
def test_bad_settings(kwargs, pattern):
    with pytest.raises(ConfigError, match=pattern):
        MPCSettings(**kwargs)


def test_nonlinear_loop_reproduces_the_linear_closed_loop(ed7220c, paper_design):
    """Controller model = plant: the feedback-linearized arm follows the designed linear loop."""
    controller = FeedbackLinearization(ed7220c.copy(), MPC())
    traj = simulate(ed7220c, controller, Step(1.0), 8.0).trajectory
    linear = paper_design.step_response(len(traj))
    for j in range(ed7220c.nv):
        assert np.max(np.abs(traj.q[:, j] - linear)) < 2e-3  # 1 ms semi-implicit physics vs exact ZOH
        ours, lin = step_metrics(traj.t, traj.q[:, j], 1.0), step_metrics(traj.t, linear, 1.0)
        for key in ("rise_time_0_100_s", "peak_time_s", "settling_time_5pct_s"):
            assert ours[key] == pytest.approx(lin[key], abs=0.01)
        assert ours["overshoot_pct"] == pytest.approx(lin["overshoot_pct"], abs=0.1)


def test_overshoot_falls_as_np_grows():
    """The paper's conclusion: a larger prediction window reduces MPC overshoot (Nc, r_w fixed)."""
    t = np.arange(2001) * 0.005
    overshoot = []
    for n_p in (80, 100, 150, 200, 300):
        d = design(MPCSettings(n_p=n_p, n_c=20, r_w=PAPER_R_W))
        overshoot.append(step_metrics(t, d.step_response(len(t)), 1.0)["overshoot_pct"])
    assert np.all(np.diff(overshoot) < 0), overshoot


def test_default_r_w_is_the_search_result():
    """PAPER_R_W is not tuned by hand: it is what the documented search returns."""
    from armlaws.lab.studies.paper import search_r_w

    assert search_r_w()[0].r_w == PAPER_R_W


def test_update_holds_at_rest_and_vectorizes(rng):
    law = MPC()
    q0 = rng.normal(size=4)
    law.reset(q0, np.zeros(4))
    for _ in range(10):  # at rest on the reference: no move
        np.testing.assert_allclose(law.update(0.0, q0, np.zeros(4), q0), q0, atol=1e-12)
