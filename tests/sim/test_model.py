"""The ED7220C model against the paper's kinematics (eq. 1-2) and rigid-body physics."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from armlaws import urdf
from armlaws.urdf.generate import generate_string, load_params

PARAMS = load_params(urdf.parameters("ed7220c"))
L = {k: v for k, v in PARAMS["lengths"].items() if k != "source"}


def mdh(alpha, a, theta, d):
    """Craig's modified-DH transform, eq. (1): RotX(alpha) TransX(a) RotZ(theta) TransZ(d)."""
    ca, sa, ct, st = math.cos(alpha), math.sin(alpha), math.cos(theta), math.sin(theta)
    return np.array([
        [ct, -st, 0.0, a],
        [st * ca, ct * ca, -sa, -sa * d],
        [st * sa, ct * sa, ca, ca * d],
        [0.0, 0.0, 0.0, 1.0],
    ])


def paper_fk(q5):
    """0_6 T of eq. (2): the product of Table I's six transforms (theta_6 = 0)."""
    rows = [  # Table I: alpha_{i-1}, a_{i-1}, d_i (d_1 printed "1" is l1, see eq. 1)
        (0.0, 0.0, L["l1"]), (-math.pi / 2, 0.0, 0.0), (0.0, L["l2"], 0.0),
        (0.0, L["l3"], 0.0), (-math.pi / 2, 0.0, 0.0), (0.0, 0.0, L["l4"]),
    ]
    T = np.eye(4)
    for (alpha, a, d), theta in zip(rows, list(q5) + [0.0], strict=False):
        T = T @ mdh(alpha, a, theta, d)
    return T


def test_tool_frame_matches_table_i_product(ed7220c_full, rng):
    for _ in range(200):
        q = rng.uniform(-math.pi, math.pi, 5)
        np.testing.assert_allclose(ed7220c_full.frame_placement(q, "tool"), paper_fk(q), atol=1e-12)


def test_paper_zero_pose(ed7220c_full):
    """q = 0: arm stretched horizontally along x, tool pointing down, tool at (l2 + l3, 0, l1 - l4)."""
    T = ed7220c_full.frame_placement(np.zeros(5), "tool")
    np.testing.assert_allclose(T[:3, 3], [L["l2"] + L["l3"], 0.0, L["l1"] - L["l4"]], atol=1e-12)
    np.testing.assert_allclose(T[:3, 2], [0.0, 0.0, -1.0], atol=1e-12)


def test_eq2_closed_form_entries(ed7220c_full, rng):
    """Entries of eq. (2) that survive the text extraction: r31 = -s234 c5, r32 = s234 s5, r33 = -c234."""
    for _ in range(50):
        q = rng.uniform(-math.pi, math.pi, 5)
        R = ed7220c_full.frame_placement(q, "tool")[:3, :3]
        s234, c234 = math.sin(q[1] + q[2] + q[3]), math.cos(q[1] + q[2] + q[3])
        np.testing.assert_allclose(R[2], [-s234 * math.cos(q[4]), s234 * math.sin(q[4]), -c234], atol=1e-12)


def test_locked_model_is_the_papers_4x4(ed7220c, ed7220c_full, rng):
    assert ed7220c.joint_names == ["waist", "shoulder", "elbow", "wrist_pitch"]
    assert ed7220c.mass_matrix(np.zeros(4)).shape == (4, 4)
    q = rng.uniform(-1, 1, 4)
    np.testing.assert_allclose(
        ed7220c.frame_placement(q, "tool"), ed7220c_full.frame_placement(np.r_[q, 0.0], "tool"), atol=1e-12
    )


@pytest.mark.parametrize("fixture", ["ed7220c", "ed7220c_full"])
def test_rnea_equals_m_a_plus_v_plus_g(fixture, request, rng):
    robot = request.getfixturevalue(fixture)
    for _ in range(50):
        q, v, a = rng.uniform(-2, 2, (3, robot.nv))
        lhs = robot.inverse_dynamics(q, v, a)
        rhs = robot.mass_matrix(q) @ a + robot.coriolis(q, v) + robot.gravity(q)
        np.testing.assert_allclose(lhs, rhs, atol=1e-12)


def test_mass_matrix_symmetric_positive_definite(ed7220c_full, rng):
    for _ in range(50):
        q = rng.uniform(-math.pi, math.pi, 5)
        M = ed7220c_full.mass_matrix(q)
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0
        # Pinocchio cross-check: inv(crba) against computeMinverse.
        Minv = pin.computeMinverse(ed7220c_full.model, ed7220c_full.data, q)
        Minv = np.triu(Minv) + np.triu(Minv, 1).T
        np.testing.assert_allclose(Minv, np.linalg.inv(M), rtol=1e-9, atol=1e-9)


def test_aba_inverts_rnea(ed7220c, rng):
    for _ in range(50):
        q, v, tau = rng.uniform(-2, 2, (3, 4))
        a = ed7220c.forward_dynamics(q, v, tau)
        np.testing.assert_allclose(ed7220c.inverse_dynamics(q, v, a), tau, atol=1e-10)


def test_coriolis_has_no_gravity_and_vanishes_at_rest(ed7220c, rng):
    q = rng.uniform(-2, 2, 4)
    np.testing.assert_allclose(ed7220c.coriolis(q, np.zeros(4)), 0.0, atol=1e-14)
    v = rng.uniform(-2, 2, 4)
    np.testing.assert_allclose(ed7220c.coriolis(q, 2 * v), 4 * ed7220c.coriolis(q, v), atol=1e-12)


def test_kinetic_energy_is_sum_of_eq4_over_links(ed7220c_full, rng):
    """0.5 v^T M v = sum_i 0.5 m_i v_ci^T v_ci + 0.5 w_i^T I_i w_i (eq. 4), link by link."""
    model, data = ed7220c_full.model, ed7220c_full.model.createData()
    for _ in range(30):
        q, v = rng.uniform(-2, 2, (2, 5))
        pin.forwardKinematics(model, data, q, v)
        total = 0.0
        for i in range(1, model.njoints):
            body = model.inertias[i]
            w = data.v[i].angular  # link angular velocity in its own (DH) frame
            v_com = data.v[i].linear + np.cross(w, body.lever)
            total += 0.5 * body.mass * v_com @ v_com + 0.5 * w @ body.inertia @ w
        M = ed7220c_full.mass_matrix(q)
        assert total == pytest.approx(0.5 * v @ M @ v, rel=1e-12)


def test_effort_limits_cover_stretched_arm_with_payload(ed7220c):
    """The parameter file's estimate: effort = about twice the holding torque of the stretched,
    horizontal arm with the 1 kg rated payload at the tool."""
    model = ed7220c.model.copy()
    tool = model.frames[model.getFrameId("tool")]
    model.inertias[tool.parentJoint] += pin.Inertia(
        PARAMS["payload"]["mass"], tool.placement.translation, np.zeros((3, 3)))
    q = np.array([0.0, 0.0, 0.0, -math.pi / 2])  # tool pointing along the arm
    hold = np.abs(pin.computeGeneralizedGravity(model, model.createData(), q))
    effort = ed7220c.limits.effort
    np.testing.assert_allclose(hold[1:], [15.00, 7.23, 2.05], atol=0.01)  # the figures in ed7220c.toml
    assert np.all(effort[1:] >= 1.9 * hold[1:])
    assert np.all(effort[1:] <= 2.2 * hold[1:] + 0.5)


def test_every_link_estimate_is_physical_and_documented(ed7220c_full):
    """Positive mass, positive-definite inertia obeying the triangle inequality, and a stated
    estimate, for every link of the parameter file and every body of the loaded model."""
    for link in PARAMS["links"] + [PARAMS["gripper"], PARAMS["base"]]:
        assert link["mass"] > 0 and link["estimate"].strip()
    for body in list(ed7220c_full.model.inertias)[1:]:
        principal = np.sort(np.linalg.eigvalsh(body.inertia))
        assert body.mass > 0 and principal[0] > 0
        assert principal[0] + principal[1] >= principal[2]


def test_regenerated_urdf_is_the_committed_file():
    committed = urdf.bundled("ed7220c").read_text()
    assert generate_string(urdf.parameters("ed7220c")) == committed


def test_limits_read_from_urdf(ed7220c):
    lim = ed7220c.limits
    np.testing.assert_allclose(np.degrees(lim.lower), [-155, -130, -130, -130])
    np.testing.assert_allclose(np.degrees(lim.upper), [155, 35, 130, 130])
    np.testing.assert_allclose(lim.effort, [30, 30, 15, 4])
    np.testing.assert_allclose(lim.velocity, 3.0)
