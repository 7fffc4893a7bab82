"""The column laws as discrete linear systems (``armlaws.ctrl.linear_law``): each law's update is
its realization's, checked against the realization's standard form, against the law's own
definition (PD's formula, eq. 11's increments, python-control's Tustin K), and column by column
against its single run."""

from __future__ import annotations

import numpy as np
import pytest

from armlaws.ctrl.auxiliary import stack_laws
from armlaws.ctrl.hinf import Hinf
from armlaws.ctrl.laws import make as make_law
from armlaws.ctrl.linear_law import LinearLaw
from armlaws.ctrl.mpc import MPC, MPCSettings
from armlaws.ctrl.pd import PD, PDSettings

STEPS = 200


def inputs(rng, nv=4, n=STEPS):
    """Random (q_ref, q, v) sequences, shape (n, nv) each."""
    return rng.uniform(-1, 1, (n, nv)), rng.uniform(-1, 1, (n, nv)), rng.uniform(-3, 3, (n, nv))


def standard_form_outputs(law: LinearLaw, q0, v0, w, joint=0):
    """u_c of joint ``joint`` from ``x+ = A x + B w``, ``u = C x + D w`` (the standard form), x(0) = X0 (q0, v0)."""
    A, B, C, D = law.realization.standard(joint)
    X0 = law.realization.X0[..., min(joint, law.realization.X0.shape[-1] - 1)]
    x = X0 @ np.array([q0[joint], v0[joint]])
    out = []
    for k in range(len(w[0])):
        wk = np.array([w[0][k, joint], w[1][k, joint], w[2][k, joint]])
        out.append(C @ x + D @ wk)
        x = A @ x + B @ wk
    return np.array(out)


@pytest.fixture(scope="module")
def laws():
    return {"pd": PD(PDSettings(kp=[24.0, 10.0, 3.0, 0.5], kd=7.0)), "mpc": MPC(), "mpc-positional":
            MPC(MPCSettings(form="positional")), "hinf": Hinf()}


@pytest.mark.parametrize("name", ["pd", "mpc", "mpc-positional", "hinf"])
def test_the_update_is_the_realizations_standard_form(laws, name, rng):
    law = laws[name]
    w = inputs(rng)
    q0, v0 = rng.uniform(-1, 1, 4), rng.uniform(-1, 1, 4)
    law.reset(q0, v0)
    u = np.array([law.update(0.0, w[1][k], w[2][k], w[0][k]) for k in range(STEPS)])
    for joint in range(4):
        np.testing.assert_allclose(u[:, joint], standard_form_outputs(law, q0, v0, w, joint), rtol=1e-12, atol=1e-12)


def test_pd_is_its_formula_and_mpc_is_eq_11(laws, rng):
    q_ref, q, v = inputs(rng)
    pd = laws["pd"]
    kp, kd = np.array([24.0, 10.0, 3.0, 0.5]), 7.0
    pd.reset(q[0], v[0])
    for k in range(STEPS):
        np.testing.assert_allclose(pd.update(0.0, q[k], v[k], q_ref[k]), q_ref[k] + kp * (q_ref[k] - q[k]) - kd * v[k],
                                   rtol=0, atol=1e-13)
    mpc = laws["mpc"]
    K_dq, K_dv, K_q = mpc.design.K_mpc
    mpc.reset(q[0], v[0])
    u, q_prev, v_prev = q[0].copy(), q[0].copy(), v[0].copy()
    for k in range(STEPS):  # eq. (11): u_c accumulates K_y r - K_mpc [q - q_prev, v - v_prev, q]
        u = u + mpc.design.K_y * q_ref[k] - K_q * q[k] - K_dq * (q[k] - q_prev) - K_dv * (v[k] - v_prev)
        q_prev, v_prev = q[k], v[k]
        np.testing.assert_allclose(mpc.update(0.0, q[k], v[k], q_ref[k]), u, rtol=1e-12, atol=1e-12)


def test_hinf_is_pythoncontrols_tustin_k_around_the_start(laws, rng):
    import control

    law = laws["hinf"]
    q_ref, q, v = inputs(rng)
    q0 = rng.uniform(-1, 1, 4)
    law.reset(q0, np.zeros(4))
    u = np.array([law.update(0.0, q[k], v[k], q_ref[k]) for k in range(STEPS)])
    Kd = law.design.K_discrete
    for joint in range(4):
        e = q_ref[:, joint] - q[:, joint]
        _, y = control.forced_response(Kd, np.arange(STEPS) * Kd.dt, e)
        np.testing.assert_allclose(u[:, joint] - q0[joint], np.ravel(y), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("name", ["pd", "mpc", "hinf"])
def test_a_stacked_law_is_each_columns_single_law_bit_for_bit(name, rng):
    params = {"pd": [{"kp": 24.0}, {"kp": [1.0, 2.0, 3.0, 4.0], "kd": 0.5}, {"kd": 2.0}],
              "mpc": [{}, {"r_w": 0.9}, {"n_p": 120}], "hinf": [{}, {"wu": 0.02}, {}]}[name]
    singles = [make_law(name, **p) for p in params]
    stacked = stack_laws([make_law(name, **p) for p in params])
    N = len(params)
    w = [rng.uniform(-1, 1, (STEPS, 4, N)) for _ in range(3)]
    q0, v0 = rng.uniform(-1, 1, (4, N)), rng.uniform(-1, 1, (4, N))
    stacked.reset(q0, v0)
    singles = [stack_laws([law]) for law in singles]  # as the loop steps a single run: one column
    for c, law in enumerate(singles):
        law.reset(q0[:, c:c + 1], v0[:, c:c + 1])
    for k in range(STEPS):
        u = stacked.update(0.0, w[1][k], w[2][k], w[0][k])
        for c, law in enumerate(singles):
            assert np.array_equal(u[:, c:c + 1], law.update(0.0, w[1][k][:, c:c + 1], w[2][k][:, c:c + 1],
                                                            w[0][k][:, c:c + 1]))
