"""Inverse kinematics: the ED7220C's closed form (eq. 2) and damped least squares on any arm."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from armlaws.core.errors import ArmlawsError, ConfigError, IKNotConverged, OrientationUnreachable, Unreachable
from armlaws.sim.kinematics import analytic as K
from armlaws.sim.kinematics.numeric_ik import IKSettings, NumericIK

N_POSES = 10_000


@pytest.fixture(scope="module")
def kin5(ed7220c_full):
    return K.RobotKinematics(ed7220c_full)


@pytest.fixture(scope="module")
def poses(kin5):
    """10,000 configurations uniform within the joint limits (seeded), with their branches."""
    g = kin5.geometry
    rng = np.random.default_rng(7)
    qs = rng.uniform(g.lower, g.upper, (N_POSES, 5))
    return qs, [kin5.branch(q) for q in qs]


def _angle(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def test_geometry_read_from_the_urdf_is_table_one(kin5, ed7220c):
    g = kin5.geometry
    assert (g.l1, g.l2, g.l3, g.l4) == pytest.approx((0.385, 0.22, 0.22, 0.155), abs=1e-12)
    assert np.allclose(g.lower, K.Geometry().lower) and np.allclose(g.upper, K.Geometry().upper)
    k4 = K.RobotKinematics(ed7220c)  # the paper's model: roll locked at 0
    assert k4.roll_locked and k4.locked_roll == 0.0


def test_eq2_placement_equals_pinocchio(ed7220c_full, poses):
    g = K.Geometry()
    for q in poses[0][:200]:
        assert np.allclose(K.placement(g, q), ed7220c_full.frame_placement(q), atol=1e-12)


def test_zero_configuration_is_the_papers(kin5):
    pose = K.forward(kin5.geometry, np.zeros(5))
    assert pose.position == pytest.approx((0.44, 0.0, 0.23), abs=1e-12)
    assert pose.pitch == 0.0 and pose.roll == 0.0
    assert np.allclose(K.placement(kin5.geometry, np.zeros(5))[:3, 2], [0, 0, -1])  # tool points down


def test_round_trip_10000_poses_both_branches(kin5, poses):
    """IK(FK(q)) on q's own branch returns q; every other branch found reaches the same pose."""
    g = kin5.geometry
    qs, branch = poses
    counts = {"up": 0, "down": 0}
    worst_p = worst_a = worst_q = 0.0
    others = 0
    for q, (elbow, reach) in zip(qs, branch, strict=True):
        pose = K.forward(g, q)
        counts[elbow] += 1
        theta = K.inverse(g, pose.position, pose.pitch, pose.roll, elbow, reach)
        worst_q = max(worst_q, float(np.max(np.abs(_angle(theta - q)))))
        for sol in K.branches(g, pose.position, pose.pitch, pose.roll).values():
            back = K.forward(g, sol)
            worst_p = max(worst_p, float(np.max(np.abs(np.subtract(back.position, pose.position)))))
            worst_a = max(worst_a, abs(float(_angle(back.pitch - pose.pitch))),
                          abs(float(_angle(back.roll - pose.roll))))
            others += 1
    assert min(counts.values()) > 2000  # both branches well represented
    assert others > N_POSES  # poses often have a second branch within the limits
    assert worst_p < 1e-9 and worst_a < 1e-9
    assert worst_q < 1e-6  # joint angles: conditioned by sin(theta3), still far below 1e-6


def test_locked_roll_robot_round_trip(ed7220c, rng):
    k4 = K.RobotKinematics(ed7220c)
    g = k4.geometry
    for _ in range(200):
        q = rng.uniform(g.lower[:4], g.upper[:4])
        pose = k4.pose(q)
        q_back = k4.solve(pose.position, pose.pitch, None, *k4.branch(q))
        assert np.allclose(_angle(q_back - q), 0, atol=1e-9)
    with pytest.raises(ConfigError, match="wrist_roll is locked"):
        k4.solve((0.3, 0.0, 0.2), 0.0, roll=0.5)


def test_numeric_agrees_with_analytic_on_99_percent(ed7220c_full, kin5, poses):
    """From a start 0.5 rad (std) off per joint, within 50 iterations, to 1e-6 rad."""
    g = kin5.geometry
    ik = NumericIK(ed7220c_full, settings=IKSettings(max_iterations=50))
    rng = np.random.default_rng(11)
    qs = poses[0][:2000]
    agree = 0
    for q in qs:
        q0 = np.clip(q + rng.normal(0.0, 0.5, 5), g.lower, g.upper)
        try:
            res = ik.solve(ed7220c_full.frame_placement(q), q0)
        except IKNotConverged:
            continue
        assert res.iterations <= 50
        pose = kin5.pose(res.q)
        qa = K.inverse(g, pose.position, pose.pitch, pose.roll, *kin5.branch(res.q))
        agree += np.max(np.abs(_angle(res.q - qa))) < 1e-6 and np.allclose(
            ed7220c_full.frame_placement(res.q), ed7220c_full.frame_placement(q), atol=1e-9)
    assert agree / len(qs) >= 0.99


def test_numeric_from_the_neutral_start(ed7220c_full, poses):
    """Cold start at q = 0 with restarts: most poses within 50 iterations (README figure)."""
    ik = NumericIK(ed7220c_full)
    qs = poses[0][:500]
    ok = 0
    for q in qs:
        try:
            ik.solve(ed7220c_full.frame_placement(q))
            ok += 1
        except IKNotConverged:
            pass
    assert ok / len(qs) >= 0.95


def test_stretched_arm_and_wrist_over_waist_axis_give_no_nan(kin5, ed7220c_full):
    g = kin5.geometry
    stretched = np.array([0.3, -0.4, 0.0, 0.5, 0.2])  # theta3 = 0: the wrist at full reach
    t2 = -1.2  # wrist centre on the waist axis: l2 c2 + l3 c23 = 0
    over = np.array([0.0, t2, -math.acos(-g.l2 * math.cos(t2) / g.l3) - t2, 0.0, 0.0])
    over[3] = -over[1] - over[2]  # psi = 0: the tool hangs below the wrist, on the axis too
    for q in (stretched, over):
        pose = K.forward(g, q)
        for sol in K.branches(g, pose.position, pose.pitch, pose.roll, waist=q[0]).values():
            assert np.all(np.isfinite(sol))
            assert np.allclose(K.placement(g, sol), K.placement(g, q), atol=1e-9)
        res = NumericIK(ed7220c_full).solve(ed7220c_full.frame_placement(q), q + 0.05)
        assert np.all(np.isfinite(res.q)) and res.residual < 1e-9
    assert math.hypot(*K.forward(g, over).position[:2]) < 1e-12  # really on the axis
    # on the axis any waist angle will do: the hint is honoured
    pose = K.forward(g, over)
    assert K.inverse(g, pose.position, 0.0, 0.0, waist=0.7)[0] == pytest.approx(0.7)


UNREACHABLE = [
    ((0.9, 0.0, 0.3), 0.0, "any", "exceeds l2 \\+ l3"),
    ((0.0, 0.0, 1.2), 0.0, "any", "exceeds l2 \\+ l3"),
    ((0.30, 0.0, 0.20), 0.0, "down", "shoulder = .* outside"),
    ((0.30, 0.0, 0.20), -1.6, "up", "wrist_pitch = .* outside"),
    ((-0.30, 0.05, 0.20), 0.0, "up", "waist = .* outside"),
]


@pytest.mark.parametrize("position, pitch, elbow, match", UNREACHABLE)
def test_unreachable_targets_name_the_failed_condition(position, pitch, elbow, match):
    with pytest.raises(Unreachable, match=match) as info:
        K.inverse(K.Geometry(), position, pitch, 0.0, elbow, reach="front")
    assert isinstance(info.value, ArmlawsError) and isinstance(info.value, ValueError)
    assert info.value.reasons


def test_bad_branch_names_and_non_finite_input():
    with pytest.raises(ConfigError, match="elbow='sideways'"):
        K.inverse(K.Geometry(), (0.3, 0, 0.2), 0.0, elbow="sideways")
    with pytest.raises(ConfigError, match="finite"):
        K.inverse(K.Geometry(), (np.nan, 0, 0.2), 0.0)


def test_six_d_orientation_is_projected_onto_the_arm_plane(kin5):
    g = kin5.geometry
    theta = np.array([0.4, -0.6, 1.2, -0.3, 0.5])
    T = K.placement(g, theta)
    assert np.allclose(K.inverse_placement(g, T)[0], theta, atol=1e-9)  # reachable: exact
    tilted = T.copy()
    tilted[:3, :3] = T[:3, :3] @ pin.exp3(np.array([0.2, 0.0, 0.0]))  # tool axis out of the plane
    with pytest.raises(OrientationUnreachable, match="out of the arm's vertical plane") as info:
        K.inverse_placement(g, tilted)
    closest, angle = info.value.closest, info.value.angle
    a, a_req = closest[:3, 2], tilted[:3, 2]
    r_hat = np.array([math.cos(theta[0]), math.sin(theta[0]), 0.0])
    normal = np.cross([0.0, 0.0, 1.0], r_hat)
    projected = a_req - (a_req @ normal) * normal
    assert np.allclose(a, projected / np.linalg.norm(projected), atol=1e-12)
    assert angle == pytest.approx(math.asin(abs(a_req @ normal)), abs=1e-12)
    theta_c, reached = K.inverse_placement(g, tilted, project=True)
    assert np.allclose(reached, closest, atol=1e-9)
    assert np.allclose(K.inverse_placement(g, closest)[0], theta_c, atol=1e-9)


def test_numeric_ik_that_cannot_converge_reports_residual_and_iterations(ed7220c_full):
    far = np.eye(4)
    far[:3, 3] = (1.5, 0.0, 0.4)
    with pytest.raises(IKNotConverged, match="did not converge: residual .* after 50 iterations") as info:
        NumericIK(ed7220c_full).solve(far)
    assert info.value.iterations == 50 and info.value.residual > 0.5
    lo, hi = ed7220c_full.limits.lower, ed7220c_full.limits.upper
    assert np.all(info.value.q >= lo) and np.all(info.value.q <= hi)  # limits respected
    with pytest.raises(ConfigError, match="max_iterations"):
        IKSettings(max_iterations=0)


def test_analytic_ik_refuses_another_arm():
    from armlaws.sim.model.resolve import resolve

    ur5 = resolve("ur5").robot
    with pytest.raises(ConfigError, match="use armlaws.sim.kinematics.numeric_ik"):
        K.RobotKinematics(ur5)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_numeric_ik_on_example_robot_data_arms(name):
    from armlaws.sim.kinematics.tool import tool_frame
    from armlaws.sim.model.resolve import resolve

    robot = resolve(name).robot
    frame = tool_frame(robot)
    ik = NumericIK(robot, frame)
    rng = np.random.default_rng(3)
    lo, hi = robot.limits.lower, robot.limits.upper
    ok = 0
    for _ in range(50):
        q = rng.uniform(lo, hi)
        target = robot.frame_placement(q, frame)
        try:
            res = ik.solve(target, np.clip(q + rng.normal(0, 0.3, robot.nq), lo, hi))
        except IKNotConverged:
            continue
        assert np.allclose(robot.frame_placement(res.q, frame), target, atol=1e-9)
        assert np.all(res.q >= lo) and np.all(res.q <= hi)
        ok += 1
    assert ok >= 48


def test_cli_unreachable_path_exits_2(tmp_path, capsys):
    from armlaws.lab.cli import main

    task = tmp_path / "far.toml"
    task.write_text("[task.line]\nstart = [0.90, 0.0, 0.20]\nend = [0.30, 0.0, 0.20]\n")
    assert main(["simulate", "--reference", "line", "--config", str(task), "--out", str(tmp_path)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "unreachable" in lines[0] and "exceeds l2 + l3" in lines[0]
