"""--robot resolution: example-robot-data arms by name, automatic locking, clear errors,
and every law giving the same linearized step on UR5 and Panda as on the ED7220C."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from armlaws.core.errors import ConfigError, JointNotFound, URDFError
from armlaws.lab.experiment import Experiment, load_robot, run
from armlaws.sim.model.resolve import DEFAULT_EFFORT, DEFAULT_VELOCITY, resolve

# -- resolution -------------------------------------------------------------


@pytest.mark.parametrize(("spec", "stem", "nv"), [
    ("ur5", "ur5_robot", 6), ("UR5", "ur5_robot", 6), ("ur5_robot", "ur5_robot", 6),
    ("panda", "panda", 7), ("franka", "panda", 7), ("kinova", "kinova", 6),
    ("ur10", "ur10_robot", 6), ("xarm7", "xarm7", 7), ("z1", "z1", 6), ("so100", "so100", 5),
])
def test_example_robot_data_names(spec, stem, nv):
    res = resolve(spec)
    assert res.robot.urdf_path.stem == stem
    assert res.robot.urdf_path.is_file()
    assert res.robot.nv == res.robot.nq == nv


def test_package_dirs_find_the_meshes():
    import pinocchio as pin

    robot = resolve("ur5").robot
    full = pin.buildModelFromUrdf(str(robot.urdf_path))
    geom = pin.buildGeomFromUrdf(full, str(robot.urdf_path), pin.GeometryType.VISUAL,
                                 package_dirs=list(robot.package_dirs))
    assert geom.ngeoms == 7
    assert all(Path(o.meshPath).is_file() for o in geom.geometryObjects)


def test_a_path_works_like_the_name():
    by_name = resolve("panda").robot
    by_path = resolve(str(by_name.urdf_path)).robot
    assert by_path.joint_names == by_name.joint_names
    q = np.linspace(-0.5, 0.5, 7)
    np.testing.assert_allclose(by_path.mass_matrix(q), by_name.mass_matrix(q), atol=1e-14)


def test_ed7220c_default_is_the_papers_4_joints():
    assert load_robot().joint_names == ["waist", "shoulder", "elbow", "wrist_pitch"]
    assert load_robot().locked == ("wrist_roll",)
    assert Experiment().locked is None
    assert resolve("ed7220c").robot.locked == ("wrist_roll",)
    assert resolve(None, lock=()).robot.nv == 5


# -- automatic locking --------------------------------------------------------


def test_panda_fingers_are_locked_and_said():
    res = resolve("panda")
    assert res.plan.locked == {"panda_finger_joint1": "gripper finger",
                               "panda_finger_joint2": "gripper finger"}
    assert res.robot.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    assert any("panda_finger_joint1" in line and "gripper finger" in line for line in res.notes())


def test_locked_fingers_keep_their_mass():
    """Locking merges a finger into the hand: gravity equals the full model's, fingers at 0."""
    import pinocchio as pin

    res = resolve("panda")
    full = pin.buildModelFromUrdf(str(res.robot.urdf_path))
    q = np.array([0.3, -0.4, 0.2, -1.8, 0.1, 1.2, 0.5])
    q_full = np.concatenate([q, [0.0, 0.0]])
    g_full = pin.computeGeneralizedGravity(full, full.createData(), q_full)[:7]
    np.testing.assert_allclose(res.robot.gravity(q), g_full, atol=1e-12)


def test_off_chain_joints_are_locked():
    res = resolve("tiago_no_hand")
    assert res.robot.joint_names[0] == "torso_lift_joint"
    assert res.robot.nv == 8
    assert set(res.plan.locked) == {"wheel_right_joint", "wheel_left_joint", "head_1_joint",
                                    "head_2_joint"}
    assert set(res.plan.locked.values()) == {"off the chain"}


def test_tip_chooses_the_chain_of_a_branching_robot():
    right = resolve("baxter@right_gripper").robot
    assert right.joint_names == ["right_s0", "right_s1", "right_e0", "right_e1", "right_w0",
                                 "right_w1", "right_w2"]
    assert resolve("baxter", tip="left_wrist").robot.joint_names[0] == "left_s0"


def test_lock_overrides_the_automatic_choice():
    res = resolve("panda", lock=["panda_joint7", "panda_finger_joint1", "panda_finger_joint2"])
    assert res.robot.nv == 6
    assert not res.plan.automatic
    assert resolve("ur5", lock=()).robot.nv == 6


def test_continuous_joints_become_unbounded_revolute():
    res = resolve("kinova")
    lim = res.robot.limits
    cont = [res.robot.joint_names.index(j) for j in res.plan.continuous]
    assert len(cont) == 3
    assert np.all(np.isinf(lim.lower[cont])) and np.all(np.isinf(lim.upper[cont]))
    assert res.robot.nq == res.robot.nv == 6


def test_missing_limits_get_the_documented_defaults():
    res = resolve("double_pendulum")  # effort="0" velocity="0" in the URDF
    lim = res.robot.limits
    np.testing.assert_array_equal(lim.effort, DEFAULT_EFFORT["revolute"])
    np.testing.assert_array_equal(lim.velocity, DEFAULT_VELOCITY["revolute"])
    assert any("no effort limit" in line for line in res.notes())
    ur5 = resolve("ur5")
    assert ur5.defaults == {}
    np.testing.assert_array_equal(ur5.robot.limits.effort, [150, 150, 150, 28, 28, 28])


# -- clear errors ---------------------------------------------------------------

LINK = ('<link name="{}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01"'
        ' ixy="0" ixz="0" iyz="0"/></inertial></link>')


def _joint(name, kind, parent, child, extra=""):
    limit = '<limit lower="-1" upper="1" effort="10" velocity="1"/>' if kind != "fixed" else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<axis xyz="0 0 1"/>{limit}{extra}</joint>')


def _urdf(tmp_path, links, joints):
    text = '<robot name="t">' + "".join(LINK.format(n) for n in links) + "".join(joints) + "</robot>"
    path = tmp_path / "t.urdf"
    path.write_text(text)
    return path


def test_floating_base_is_refused(tmp_path):
    path = _urdf(tmp_path, ["world", "base", "l1"],
                 [_joint("free", "floating", "world", "base"),
                  _joint("j1", "revolute", "base", "l1")])
    with pytest.raises(URDFError, match="floating base"):
        resolve(path)


def test_mimic_joint_in_the_chain_is_refused(tmp_path):
    path = _urdf(tmp_path, ["base", "l1", "l2"],
                 [_joint("j1", "revolute", "base", "l1"),
                  _joint("j2", "revolute", "l1", "l2", '<mimic joint="j1"/>')])
    with pytest.raises(URDFError, match="'j2' mimics 'j1': a coupled"):
        resolve(path)
    assert resolve(path, lock=["j2"]).robot.joint_names == ["j1"]


def test_closed_chain_is_refused(tmp_path):
    from armlaws.sim.model.kinematic_tree import plan_locks, read_joints

    path = _urdf(tmp_path, ["base", "l1", "l2"],
                 [_joint("j1", "revolute", "base", "l1"), _joint("j2", "revolute", "l1", "l2"),
                  _joint("j3", "revolute", "base", "l2")])
    # yourdfpy may refuse the file first; the tree check says why in any case.
    with pytest.raises(URDFError):
        resolve(path)
    with pytest.raises(URDFError, match="closed kinematic chain: it is the child of joints 'j2'"):
        plan_locks(path, read_joints(path))


def test_no_movable_joint_is_refused(tmp_path):
    path = _urdf(tmp_path, ["base", "l1"], [_joint("j1", "fixed", "base", "l1")])
    with pytest.raises(URDFError, match="no movable joint"):
        resolve(path)
    with pytest.raises(URDFError, match="no movable joint"):
        resolve("iris_simple")


def test_locking_everything_is_refused():
    with pytest.raises(URDFError, match="leaves no movable joint"):
        resolve("double_pendulum", lock=["joint1", "joint2"])


def test_tied_branches_name_the_tips():
    with pytest.raises(URDFError, match=r"4 branches tie .*FL_calf.*@TIP_LINK"):
        resolve("a1")


@pytest.mark.parametrize(("spec", "kwargs", "error", "match"), [
    ("no_such_arm", {}, ConfigError, "'no_such_arm' is neither a URDF file nor a known robot"),
    ("anymal", {}, ConfigError, "ambiguous; expected one of anymal_b"),
    ("/nonexistent/arm.urdf", {}, URDFError, "file not found"),
    ("ur5", {"lock": ["wrist_9_joint"]}, JointNotFound, "unknown joint 'wrist_9_joint'"),
    ("ur5", {"tip": "no_link"}, JointNotFound, "unknown link 'no_link'"),
    ("ur5", {"q_locked": {"elbow_joint": 1.0}}, ConfigError, "not a locked joint"),
])
def test_bad_specs(spec, kwargs, error, match):
    with pytest.raises(error, match=match):
        resolve(spec, **kwargs)


def test_cli_robots_lists_the_arms(capsys):
    from armlaws.lab.cli import main

    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    for name in ("ed7220c", "ur5_robot", "panda", "kinova"):
        assert f"\n{name} " in out
    assert main(["robots", "a1"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


# -- every law on every arm ------------------------------------------------------

def _laws():
    from armlaws.ctrl.laws import LAWS

    return sorted(LAWS)


STEP = 0.1  # [rad]
# Laws that see each arm's own limits (the constrained MPC's soft position limits: Panda
# starts at q = 0, outside joint 4's range), so their response may differ between arms.
LIMIT_AWARE = {"mpc-qp"}


def _normalized_step(law, robot, amplitude):
    exp = Experiment(law=law, robot=robot, amplitude=amplitude, duration=5.0)
    result = run(exp)
    assert result.error is None, result.error
    traj = result.trajectory
    return (traj.q - traj.q[0]) / np.asarray(amplitude, dtype=float), result


@pytest.fixture(scope="module")
def ed7220c_steps():
    return {law: _normalized_step(law, None, STEP) for law in _laws()}


@pytest.mark.parametrize("law", _laws())
@pytest.mark.parametrize("robot", ["ur5", "panda"])
def test_every_law_settles_the_same_step(law, robot, ed7220c_steps):
    """Under eq. (10) with the exact model every joint of every arm is q'' + q' + q = u_c:
    the normalized response equals the ED7220C's, joint by joint, whatever the step's sign
    (a per-joint amplitude)."""
    arm = load_robot(robot)
    limits, q0 = arm.limits, arm.start[0]  # the default start: inside the limits (SRDF, or 0)
    nv = len(limits.upper)
    # Per joint: a step up from the start where the upper limit allows it, else down.
    amplitude = np.where(limits.upper >= q0 + STEP, STEP, -STEP)
    y, result = _normalized_step(law, robot, amplitude)
    y_ref, ref = ed7220c_steps[law]
    if law not in LIMIT_AWARE:
        np.testing.assert_allclose(y, np.repeat(y_ref[:, :1], nv, axis=1), atol=1e-6)
    for name, row in result.metrics["joints"].items():
        assert row["settling_time_5pct_s"] is not None, (law, robot, name)
        assert row["steady_state_error_rad"] < 0.05 * STEP, (law, robot, name)
        assert row["max_abs_torque_Nm"] <= row["effort_limit_Nm"], (law, robot, name)


def test_simulate_says_what_it_locked(tmp_path, capsys):
    from armlaws.lab.cli import main

    assert main(["simulate", "--robot", "panda", "--duration", "0.05", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "locked automatically: panda_finger_joint1, panda_finger_joint2 (gripper finger)" in out
    config = tmp_path / "exp.toml"
    config.write_text('robot = "kinova"\nduration = 0.05\n')
    assert main(["simulate", "--config", str(config), "--out", str(tmp_path / "k")]) == 0
    assert "continuous joints j2s6s200_joint_1" in capsys.readouterr().out
