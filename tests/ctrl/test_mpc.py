"""The paper's MPC (eq. 9, 11): gains, stability check, and the loop it produces."""

from __future__ import annotations

import numpy as np
import pytest

from armlaws.core.errors import ConfigError, DesignError
from armlaws.ctrl import FeedbackLinearization
from armlaws.ctrl.linear_joint import discretize
from armlaws.ctrl.mpc import MPC, PAPER_R_W, MPCSettings, design, horizon_of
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
    traj = simulate(ed7220c, controller, Step(1.0), 8.0, plant="paper").trajectory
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


# -- the positional form (issue 12) -------------------------------------------------------


@pytest.mark.parametrize("beyond_nc", ["hold", "zero"])
def test_positional_prediction_is_the_joint_model_with_the_stated_tail(beyond_nc, rng):
    """Y = F x + Phi U predicts the joint itself (state x = [q, v]) with u beyond Nc held at
    u(k+Nc-1) or zero, as beyond_nc states."""
    d = design(MPCSettings(form="positional", beyond_nc=beyond_nc, r_w=0.003))
    Am, Bm, Cm = discretize(d.settings.control_period)
    n_p, n_c = d.settings.n_p, d.settings.n_c
    x0, U = rng.normal(size=2), rng.normal(size=n_c)
    x, y = x0.copy(), []
    for k in range(n_p):
        u = U[k] if k < n_c else (U[-1] if beyond_nc == "hold" else 0.0)
        x = Am @ x + Bm[:, 0] * u
        y.append((Cm @ x)[0])
    np.testing.assert_allclose(d.F @ x0 + d.Phi @ U, y, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("beyond_nc", ["hold", "zero"])
def test_positional_gains_equal_a_direct_least_squares_solve(beyond_nc, rng):
    """min_U ||R_s - F x - Phi U||^2 + r_w ||U||^2 by lstsq on the stacked system; the first
    move is u = K_y r - K_mpc x."""
    d = design(MPCSettings(form="positional", beyond_nc=beyond_nc, r_w=0.003))
    n_p, n_c, r_w = d.settings.n_p, d.settings.n_c, d.settings.r_w
    assert d.K_mpc.shape == (2,) and d.F.shape == (n_p, 2)
    for _ in range(5):
        x, r = rng.normal(size=2), rng.normal()
        A_ls = np.vstack([d.Phi, np.sqrt(r_w) * np.eye(n_c)])
        b_ls = np.concatenate([np.full(n_p, r) - d.F @ x, np.zeros(n_c)])
        U = np.linalg.lstsq(A_ls, b_ls, rcond=None)[0]
        np.testing.assert_allclose(d.plan(x, r), U, rtol=1e-8, atol=1e-10)
        assert U[0] == pytest.approx(d.K_y * r - d.K_mpc @ x, rel=1e-8, abs=1e-10)


def test_the_two_tails_differ_and_the_incremental_form_holds_u():
    """For the incremental form, dU = 0 beyond Nc (the printed Phi) is u held; the positional
    form's two tails give different laws; u = 0 beyond Nc is refused for the incremental form."""
    hold = design(MPCSettings(form="positional", r_w=0.003))
    zero = design(MPCSettings(form="positional", beyond_nc="zero", r_w=0.003))
    assert not np.allclose(hold.K_mpc, zero.K_mpc)
    np.testing.assert_array_equal(hold.Phi[:, :-1], zero.Phi[:, :-1])  # only the last column differs
    with pytest.raises(ConfigError, match=r"beyond_nc='zero' needs form='positional'"):
        MPCSettings(beyond_nc="zero")
    with pytest.raises(ConfigError, match=r"form='velocity'; expected one of incremental, positional"):
        MPCSettings(form="velocity")


def test_a_u_penalty_leaves_a_steady_state_offset_the_law_reports(ed7220c):
    """With the cost on u, y(inf)/r = K_y Cm (I - Am + Bm K)^-1 Bm < 1 on the joint (static gain 1);
    the feedback-linearized arm stops where the linear loop says. The incremental form has none."""
    s = MPCSettings(form="positional", n_p=400, n_c=400, r_w=0.003)
    d = design(s)
    Am, Bm, Cm = discretize(s.control_period)
    gain = d.K_y * (Cm @ np.linalg.solve(np.eye(2) - Am + Bm @ d.K_mpc[None, :], Bm))[0, 0]
    assert d.steady_state_gain == pytest.approx(gain, rel=1e-10)
    assert 0.99 < gain < 1.0
    assert design(MPCSettings()).steady_state_gain == pytest.approx(1.0, abs=1e-10)
    controller = FeedbackLinearization(ed7220c.copy(), MPC(s))
    traj = simulate(ed7220c, controller, Step(1.0), 8.0, plant="paper").trajectory
    np.testing.assert_allclose(traj.q[-1], gain, atol=1e-5)
    linear = d.step_response(len(traj))
    assert np.max(np.abs(traj.q[:, 0] - linear)) < 2e-3


def test_step_response_is_the_closed_loop_iterated(rng):
    """The block-doubling step response equals z(k+1) = A z + b iterated sample by sample."""
    for s in (MPCSettings(), MPCSettings(form="positional", beyond_nc="zero", r_w=0.003)):
        loop = design(s).closed_loop(delay=1)
        z, y = np.zeros(loop.A.shape[0]), []
        for _ in range(777):
            y.append(loop.c @ z)
            z = loop.A @ z + loop.b
        np.testing.assert_allclose(loop.step_response(777), y, atol=1e-12)


def test_a_search_reuses_the_horizon_and_gets_the_same_gains():
    """design(precomputed=horizon_of(..., spectral=True)) (the searches' path) equals the direct solve."""
    for s in (MPCSettings(r_w=0.05), MPCSettings(form="positional", n_p=300, n_c=300, r_w=0.002)):
        direct = design(s)
        fast = design(s, precomputed=horizon_of(s, spectral=True))
        assert fast.K_y == pytest.approx(direct.K_y, rel=1e-9)
        np.testing.assert_allclose(fast.K_mpc, direct.K_mpc, rtol=1e-9)
    with pytest.raises(ConfigError, match="the precomputed horizon is 100 x 20, the settings Np=100, Nc=10"):
        design(MPCSettings(n_c=10), precomputed=horizon_of(MPCSettings()))
