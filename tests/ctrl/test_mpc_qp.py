"""The constrained MPC (mpc-qp) on the real ED7220C problem: the QP against eq. (9)'s
closed form, active torque limits, soft joint limits with slack, and the fallback."""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers

from armlaws.core.errors import ConfigError
from armlaws.ctrl.laws import make
from armlaws.ctrl.mpc_qp import MPCQP, MPCQPSettings
from armlaws.lab.experiment import Experiment, run
from armlaws.sim.perturbations import PlantSettings, scale_effort

TIGHT_STEP = [2.0, -1.0, 1.5, 1.5]  # [rad]: the shoulder raises the arm against gravity
TIGHT_SCALE = 0.3  # [1]: shoulder limit 9 N m, above its 8.6 N m gravity torque at q = 0


def _state(q, v=None, q_prev=None, v_prev=None):
    q = np.asarray(q, float)
    v = np.zeros_like(q) if v is None else np.asarray(v, float)
    q_prev = q if q_prev is None else np.asarray(q_prev, float)
    v_prev = v if v_prev is None else np.asarray(v_prev, float)
    return np.column_stack([q - q_prev, v - v_prev, q]), np.column_stack([q, v])


@pytest.fixture(scope="module")
def tight_runs():
    """MPC and mpc-qp on the tight-limit step, with actuator saturation."""
    out = {}
    for law in ("mpc", "mpc-qp"):
        exp = Experiment(law=law, amplitude=TIGHT_STEP, duration=2.0, effort_scale=TIGHT_SCALE,
                         plant=PlantSettings(saturation=True))
        out[law] = run(exp)
    return out


@pytest.mark.parametrize("solver", sorted(qpsolvers.available_solvers))
def test_qp_equals_closed_form_when_no_constraint_is_active(ed7220c, solver):
    law = MPCQP(MPCQPSettings(solver=solver, screening=False), model=ed7220c)
    q = np.array([0.1, -0.2, 0.3, 0.1])
    x, xm = _state(q, v=[0.05, 0.0, -0.1, 0.2], q_prev=q - 0.001)
    r = np.array([0.5, -0.4, 0.6, 0.3])  # inside every joint limit
    M, bias = law.dynamics(q, xm[:, 1])
    z, reason = law.solve(x, xm, q, r, M, bias)
    assert reason is None
    dU, slack = law.problem.unpack(z)
    expected = np.array([law.design.plan(x[j], r[j]) for j in range(4)])
    np.testing.assert_allclose(dU, expected, atol=1e-5)
    np.testing.assert_allclose(slack, 0.0, atol=1e-6)
    # the screened law skips the solver and returns eq. (9) itself
    screened = MPCQP(MPCQPSettings(solver=solver), model=ed7220c)
    z2, _ = screened.solve(x, xm, q, r, M, bias)
    assert screened.qp_calls == 0
    np.testing.assert_allclose(screened.problem.unpack(z2)[0], expected, atol=1e-12)


def test_closed_loop_equals_paper_mpc_inside_the_limits():
    amp = [1.0, -0.5, 1.0, 1.0]
    a = run(Experiment(law="mpc", amplitude=amp, duration=1.5))
    b = run(Experiment(law="mpc-qp", amplitude=amp, duration=1.5, law_params={"screening": False}))
    assert b.metrics["qp_failures"] == 0
    np.testing.assert_allclose(b.trajectory.q, a.trajectory.q, atol=1e-6)
    np.testing.assert_allclose(b.trajectory.u_c, a.trajectory.u_c, atol=1e-5)


def test_active_torque_limit_is_met_at_every_control_step(tight_runs):
    qp, mpc = tight_runs["mpc-qp"], tight_runs["mpc"]
    assert qp.metrics["qp_failures"] == 0
    assert qp.error is None and mpc.error is None
    limit = qp.robot.limits.effort
    np.testing.assert_allclose(limit, TIGHT_SCALE * np.array([30.0, 30.0, 15.0, 4.0]))
    for j, m in qp.metrics["joints"].items():
        assert m["effort_limit_Nm"] == pytest.approx(TIGHT_SCALE * {"waist": 30, "shoulder": 30,
                                                                    "elbow": 15, "wrist_pitch": 4}[j])
        assert m["max_abs_torque_Nm"] <= m["effort_limit_Nm"]  # strictly, at every control step
    # the shoulder's limit is active (reached to solver tolerance), not merely respected
    shoulder = qp.metrics["joints"]["shoulder"]
    assert shoulder["max_abs_torque_Nm"] == pytest.approx(shoulder["effort_limit_Nm"], rel=1e-4)
    # the paper's unconstrained law asks for more than the actuator has (the saturation's record:
    # the log holds the torque delivered, at the limit) and tracks worse
    over = mpc.metrics["torque_limits"]["joints"]["shoulder"]
    assert over["peak_commanded_Nm"] > 1.2 * over["limit_Nm"]
    assert mpc.metrics["joints"]["shoulder"]["max_abs_torque_Nm"] == over["limit_Nm"]

    def rms(result):
        e = result.trajectory.q_ref - result.trajectory.q
        return float(np.sqrt(np.mean(e * e)))

    assert rms(qp) < 0.8 * rms(mpc)


def test_soft_joint_limit_exceeded_only_by_the_reported_slack(ed7220c):
    law = MPCQP(MPCQPSettings(rate_limit=5.0), model=ed7220c)
    # shoulder 0.011 rad below its 0.611 rad upper limit, at 2 rad/s towards it: with u_c's
    # rate limited no move stops it before the first checked sample, the slack has to open
    q = np.array([0.0, 0.6, 0.0, 0.0])
    x, xm = _state(q, v=[0.0, 2.0, 0.0, 0.0], v_prev=[0.0, 1.9, 0.0, 0.0])
    r = np.array([0.0, 1.0, 0.0, 0.0])  # beyond the limit
    M, bias = law.dynamics(q, xm[:, 1])
    z, reason = law.solve(x, xm, q, r, M, bias)
    assert reason is None and law.qp_calls >= 1
    dU, slack = law.problem.unpack(z)
    y = law.problem.predicted_outputs(x, dU)[:, law.problem.limit_samples - 1]
    upper = ed7220c.limits.upper
    excess = y - upper[:, None]
    assert slack[1] > 1e-4  # the shoulder's prediction does exceed its limit ...
    assert np.all(excess <= slack[:, None] + 1e-6)  # ... by no more than the slack
    assert np.max(excess[1]) == pytest.approx(slack[1], abs=1e-5)
    np.testing.assert_allclose(slack[[0, 2, 3]], 0.0, atol=1e-6)
    # closed loop on the idealized plant (no stops: the controller alone keeps the limit): the
    # unconstrained MPC overshoots the shoulder limit by the full step
    a = run(Experiment(law="mpc", amplitude=[0.0, 1.0, 0.0, 0.0], duration=2.0, plant=PlantSettings.idealized()))
    b = run(Experiment(law="mpc-qp", amplitude=[0.0, 1.0, 0.0, 0.0], duration=2.0, plant=PlantSettings.idealized()))
    assert a.trajectory.q[:, 1].max() > 1.0
    assert b.trajectory.q[:, 1].max() < upper[1] + 0.05


def test_shoulder_held_at_its_soft_limit_solves_every_step():
    """The default 1 rad step puts the shoulder's reference 0.39 rad beyond its limit: the
    soft-limit rows are active for most of the run. ProxQP 0.8.0 reported such feasible QPs
    primal infeasible when the limit was checked every 5 samples (ctrl/mpc_qp.py)."""
    result = run(Experiment(law="mpc-qp", duration=2.0))
    assert result.controller.law.settings.solver == "proxqp"
    assert result.metrics["qp_failures"] == 0
    q = result.trajectory.q
    upper = result.robot.limits.upper[1]
    assert q[:, 1].max() < upper + 0.005  # held at the limit (the paper's MPC goes to 1.08 rad)
    assert q[-1, 1] == pytest.approx(upper, abs=0.005)
    np.testing.assert_allclose(q[-1, [0, 2, 3]], 1.0, atol=0.01)  # the others reach the step


def test_infeasible_qp_falls_back_to_saturation_and_is_counted():
    # 10 % of the effort limits: the shoulder cannot hold the arm (8.6 N m > 3 N m); with
    # u_c's rate limited to 1e-3 rad/s no move reaches the torque band: every QP is infeasible.
    exp = Experiment(law="mpc-qp", duration=0.2, effort_scale=0.1,
                     law_params={"rate_limit": 1e-3}, plant=PlantSettings(saturation=True))
    result = run(exp)
    law = result.controller.law
    n = len(result.trajectory)
    assert result.metrics["qp_failures"] == n
    np.testing.assert_array_equal(result.trajectory.events["qp_failure"], np.ones(n))
    assert len(law.failures) == n
    # the fallback saturates: eq. (10)'s torque stays at the limit
    for m in result.metrics["joints"].values():
        assert m["max_abs_torque_Nm"] <= m["effort_limit_Nm"]


def test_failing_solver_uses_the_last_plan_shifted(ed7220c, monkeypatch):
    law = MPCQP(MPCQPSettings(screening=False), model=ed7220c)
    q0 = np.zeros(4)
    law.reset(q0, q0)
    r = np.array([0.5, -0.3, 0.4, 0.2])
    law.update(0.0, q0, q0, r)
    plan = law._plan.copy()
    u_before = law._u.copy()

    def broken(*args, **kwargs):
        raise RuntimeError("backend crashed")

    monkeypatch.setattr(qpsolvers, "solve_problem", broken)
    u1 = law.update(0.005, q0, q0, r)
    u2 = law.update(0.010, q0, q0, r)
    np.testing.assert_allclose(u1, u_before + plan[:, 1])
    np.testing.assert_allclose(u2, u_before + plan[:, 1] + plan[:, 2])
    assert law.event_log["qp_failure"] == [0.0, 1.0, 1.0]
    assert "RuntimeError: backend crashed" in law.failures[0][1]


def test_scaled_effort_limits_reach_the_law(ed7220c):
    weak = scale_effort(ed7220c, 0.5)
    law = make("mpc-qp", model=weak)
    np.testing.assert_allclose(law.effort_limit, 0.5 * ed7220c.limits.effort)
    np.testing.assert_allclose(ed7220c.limits.effort, [30.0, 30.0, 15.0, 4.0])  # untouched


@pytest.mark.parametrize("kwargs, match", [
    ({"solver": "no-such-solver"}, "not an installed qpsolvers backend"),
    ({"rate_limit": 0.0}, "rate_limit=0.0 must be positive"),
    ({"n_c": 30, "n_p": 20}, "Nc=30 must not exceed Np=20"),
    ({"torque_horizon": 40}, "torque_horizon=40 must lie in 0..Nc=20"),
    ({"u_min": 1.0, "u_max": 0.0}, "u_min=1.0 must be below u_max=0.0"),
])
def test_bad_settings_are_refused(ed7220c, kwargs, match):
    with pytest.raises(ConfigError, match=match):
        make("mpc-qp", model=ed7220c, **kwargs)


def test_law_needs_the_model():
    with pytest.raises(ConfigError, match="needs the controller's robot model"):
        make("mpc-qp")


# -- the positional form (issue 12): the QP over U instead of dU ----------------------------

POSITIONAL = {"form": "positional", "r_w": 0.003}


@pytest.mark.parametrize("beyond_nc", ["hold", "zero"])
def test_positional_qp_equals_its_closed_form_when_no_constraint_is_active(ed7220c, beyond_nc):
    law = MPCQP(MPCQPSettings(**POSITIONAL, beyond_nc=beyond_nc, screening=False), model=ed7220c)
    assert law.design.settings.form == "positional" and law.design.K_mpc.shape == (2,)
    q = np.array([0.1, -0.2, 0.3, 0.1])
    xm = np.column_stack([q, [0.05, 0.0, -0.1, 0.2]])
    r = np.array([0.15, -0.25, 0.32, 0.12])  # small steps: no torque limit near
    M, bias = law.dynamics(q, xm[:, 1])
    z, reason = law.solve(xm, xm, q, r, M, bias)
    assert reason is None
    U, slack = law.problem.unpack(z)
    np.testing.assert_allclose(U, [law.design.plan(xm[j], r[j]) for j in range(4)], atol=1e-5)
    np.testing.assert_allclose(slack, 0.0, atol=1e-6)
    # the first input is the law's u_c itself (no sum)
    assert U[:, 0] == pytest.approx(law.design.K_y * r - xm @ law.design.K_mpc, abs=1e-5)


def test_positional_closed_loop_equals_the_positional_mpc_inside_the_limits():
    amp = [1.0, -0.5, 1.0, 1.0]
    a = run(Experiment(law="mpc", amplitude=amp, duration=1.5, law_params=POSITIONAL))
    b = run(Experiment(law="mpc-qp", amplitude=amp, duration=1.5, law_params={**POSITIONAL, "screening": False}))
    assert b.metrics["qp_failures"] == 0
    np.testing.assert_allclose(b.trajectory.q, a.trajectory.q, atol=1e-6)
    np.testing.assert_allclose(b.trajectory.u_c, a.trajectory.u_c, atol=1e-5)


def test_positional_torque_limit_is_met_at_every_control_step():
    exp = Experiment(law="mpc-qp", amplitude=TIGHT_STEP, duration=2.0, effort_scale=TIGHT_SCALE,
                     plant=PlantSettings(saturation=True), law_params=POSITIONAL)
    qp = run(exp)
    assert qp.metrics["qp_failures"] == 0 and qp.error is None
    for m in qp.metrics["joints"].values():
        assert m["max_abs_torque_Nm"] <= m["effort_limit_Nm"]
    shoulder = qp.metrics["joints"]["shoulder"]
    assert shoulder["max_abs_torque_Nm"] == pytest.approx(shoulder["effort_limit_Nm"], rel=1e-4)


@pytest.mark.parametrize("limits", [
    {"rate_limit": 3.0, "u_min": -0.2, "u_max": 0.45},  # rate rows (U_i - U_i-1) and the box on U
    {"u_max": 0.45},  # the box alone: screening must keep the boxed joints (no row involves them)
])
def test_positional_rate_and_u_limits_are_met(limits):
    result = run(Experiment(law="mpc-qp", amplitude=[0.5, -0.3, 0.4, 0.2], duration=1.0,
                            law_params={**POSITIONAL, **limits}))
    assert result.metrics["qp_failures"] == 0
    u = result.trajectory.u_c
    tol = 1e-6  # [rad] solver tolerance
    if "rate_limit" in limits:  # from u_c = q0 = 0 at reset, then sample to sample
        assert np.max(np.abs(np.diff(np.vstack([np.zeros(4), u]), axis=0))) <= limits["rate_limit"] * 0.005 + tol
    assert u.max() <= limits["u_max"] + tol
    assert u.min() >= limits.get("u_min", -np.inf) - tol
    assert np.any(np.isclose(u, limits["u_max"], atol=1e-6))  # the bound is active, not merely met


def test_incremental_rate_limit_alone_is_solved_with_screening():
    """A rate limit is a box on dU and no row: screening keeps the joints whose box is near active
    (before, their sub-problem had no variables and every solve failed)."""
    result = run(Experiment(law="mpc-qp", amplitude=[0.5, -0.3, 0.4, 0.2], duration=1.0,
                            law_params={"rate_limit": 2.0}))
    assert result.metrics["qp_failures"] == 0
    du = np.diff(result.trajectory.u_c, axis=0)
    assert np.max(np.abs(du)) <= 2.0 * 0.005 + 1e-6
