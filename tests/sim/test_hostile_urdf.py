"""Hostile URDFs: each edge case is one URDFError (or ConfigError) naming the file and the
element, from the Python API and as one line with exit status 2 from the CLI; never a
RecursionError, a bare ValueError from Pinocchio, or urdfdom's own lines on stderr."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest

from armlaws.core.errors import ConfigError, URDFError
from armlaws.lab.cli import main
from armlaws.sim.model.kinematic_tree import _paths, check_tree, plan_locks, read_joints
from armlaws.sim.model.resolve import resolve
from armlaws.sim.model.robot import Robot

INERTIAL = ('<inertial>{origin}<mass value="{mass}"/><inertia ixx="{ixx}" iyy="0.01" izz="0.01" '
            'ixy="{ixy}" ixz="0" iyz="0"/></inertial>')
LIMIT = '<limit lower="{lower}" upper="{upper}" effort="{effort}" velocity="{velocity}"/>'


def link(name, origin="", mass="1", ixx="0.01", ixy="0"):
    return f'<link name="{name}">' + INERTIAL.format(origin=origin, mass=mass, ixx=ixx, ixy=ixy) + "</link>"


def joint(name, parent, child, kind="revolute", xyz="0 0 0.1", rpy="0 0 0", axis="0 0 1",
          lower="-1", upper="1", effort="10", velocity="1", extra=""):
    limit = LIMIT.format(lower=lower, upper=upper, effort=effort, velocity=velocity)
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>{limit}{extra}</joint>')


def robot(*parts):
    return '<robot name="hostile">\n' + "\n".join(parts) + "\n</robot>\n"


def arm(j1=None, links=None, j2=None):
    """A 2-joint arm base -> l1 -> l2 with one part replaced."""
    links = links or [link("base"), link("l1"), link("l2")]
    return robot(*links, j1 or joint("j1", "base", "l1"), j2 or joint("j2", "l1", "l2"))


CASES = [
    # (id, text, pattern of the one-line message)
    ("cycle", robot(link("a"), link("b"), joint("j1", "a", "b"), joint("j2", "b", "a")),
     r"joint cycle j2 -> j1 -> j2: the link is its own ancestor"),
    ("self_loop", robot(link("a"), joint("j1", "a", "a")), r"link 'a': joint cycle j1 -> j1"),
    ("long_cycle", robot(*(link(f"l{i}") for i in range(4)),
                         *(joint(f"j{i}", f"l{i}", f"l{(i + 1) % 4}") for i in range(4))),
     r"joint cycle j\d -> j\d -> j\d -> j\d -> j\d"),
    ("nan_origin", arm(j1=joint("j1", "base", "l1", xyz="nan 0 0")),
     r"joint 'j1' <origin> xyz: 'nan 0 0' must be 3 finite numbers \[m\]"),
    ("inf_rpy", arm(j1=joint("j1", "base", "l1", rpy="0 inf 0")),
     r"joint 'j1' <origin> rpy: '0 inf 0' must be 3 finite numbers \[rad\]"),
    ("overflow_rpy", arm(j1=joint("j1", "base", "l1", rpy="0 1e400 0")), r"rpy: '0 1e400 0' must be 3 finite"),
    ("nan_axis", arm(j1=joint("j1", "base", "l1", axis="0 nan 1")), r"joint 'j1' <axis> xyz: '0 nan 1'"),
    ("zero_axis", arm(j1=joint("j1", "base", "l1", axis="0 0 0")),
     r"joint 'j1' <axis>: xyz='0 0 0' must be a non-zero direction"),
    ("nan_lower", arm(j1=joint("j1", "base", "l1", lower="nan")), r"joint 'j1' <limit> lower: 'nan'"),
    ("inf_upper", arm(j1=joint("j1", "base", "l1", upper="inf")), r"joint 'j1' <limit> upper: 'inf'"),
    ("nan_effort", arm(j1=joint("j1", "base", "l1", effort="nan")),
     r"joint 'j1' <limit> effort: 'nan' must be a finite number \[N m"),
    ("inf_velocity", arm(j1=joint("j1", "base", "l1", velocity="inf")), r"<limit> velocity: 'inf'"),
    ("lower_above_upper", arm(j1=joint("j1", "base", "l1", lower="1", upper="-1")),
     r"joint 'j1' <limit>: lower=1 > upper=-1"),
    ("nan_mass", arm(links=[link("base"), link("l1", mass="nan"), link("l2")]),
     r"link 'l1' <mass> value: 'nan' must be a finite number \[kg\]"),
    ("inf_mass", arm(links=[link("base"), link("l1", mass="inf"), link("l2")]), r"link 'l1' <mass> value: 'inf'"),
    ("nan_inertia", arm(links=[link("base"), link("l1", ixy="nan"), link("l2")]),
     r"link 'l1' <inertia> ixy: 'nan' must be a finite number \[kg m\^2\]"),
    ("inf_inertia", arm(links=[link("base"), link("l1", ixx="-inf"), link("l2")]), r"<inertia> ixx: '-inf'"),
    # Pinocchio would drop this inertial (urdfdom prints an error and carries on)
    ("nan_com", arm(links=[link("base"), link("l1", origin='<origin xyz="0 nan 0"/>'), link("l2")]),
     r"link 'l1' <origin> xyz: '0 nan 0'"),
    ("text_number", arm(j1=joint("j1", "base", "l1", effort="lots")), r"effort: 'lots' must be a finite number"),
    ("duplicate_joint", arm(j2=joint("j1", "l1", "l2")),
     r"joint 'j1': defined twice \(lines \d+ and \d+\); joint names must be unique"),
    ("duplicate_link", robot(link("base"), link("l1"), link("l1"), joint("j1", "base", "l1")),
     r"link 'l1': defined twice \(lines \d+ and \d+\); link names must be unique"),
    ("undefined_link", arm(j2=joint("j2", "l1", "nowhere")), r"joint 'j2': child link 'nowhere' is not defined"),
    ("two_roots", robot(link("base"), link("l1"), link("x"), link("y"),
                        joint("j1", "base", "l1"), joint("j2", "x", "y")),
     r"2 root links \(base, x\): a URDF is one tree"),
    ("unattached_link", robot(link("base"), link("l1"), link("stray"), joint("j1", "base", "l1")),
     r"2 root links \(base, stray\)"),
    ("floating_base", robot(link("world"), link("base"), link("l1"),
                            joint("free", "world", "base", kind="floating"), joint("j1", "base", "l1")),
     r"joint 'free': type 'floating' is a floating base"),
    ("planar_base", robot(link("world"), link("base"), link("l1"),
                          joint("free", "world", "base", kind="planar"), joint("j1", "base", "l1")),
     r"type 'planar' is a floating base"),
    ("mimic", arm(j2=joint("j2", "l1", "l2", extra='<mimic joint="j1"/>')),
     r"joint 'j2' mimics 'j1': a coupled \(closed\) linkage"),
    ("not_a_robot", "<robt/>", r"the root element is <robt>, not <robot>"),
]
IDS = [c[0] for c in CASES]


@pytest.fixture
def write(tmp_path):
    def _write(name, text):
        path = tmp_path / f"{name}.urdf"
        path.write_text(text)
        return path
    return _write


@pytest.mark.parametrize(("name", "text", "pattern"), CASES, ids=IDS)
def test_api_raises_urdf_error(write, name, text, pattern):
    path = write(name, text)
    for load in (resolve, Robot.from_urdf):
        with pytest.raises(URDFError, match=pattern) as info:
            load(path)
        assert str(path) in str(info.value) and "\n" not in str(info.value)
        assert isinstance(info.value, ValueError)


@pytest.mark.parametrize(("name", "text", "pattern"), CASES, ids=IDS)
def test_cli_one_line_exit_2(write, capfd, tmp_path, name, text, pattern):
    """capfd: urdfdom writes on file descriptor 2 directly, past sys.stderr."""
    path = write(name, text)
    assert main(["simulate", "--robot", str(path), "--duration", "0.05", "--out", str(tmp_path / "o")]) == 2
    err = capfd.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith("armlaws simulate: error: ")
    assert re.search(pattern, err), err
    assert not (tmp_path / "o").exists()  # refused before anything is written


def test_binary_file_is_one_line(tmp_path, capfd):
    path = tmp_path / "binary.urdf"
    path.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(URDFError, match="XML line 1"):
        resolve(path)
    assert main(["view", "--robot", str(path), "--html", str(tmp_path / "v.html")]) == 2
    assert capfd.readouterr().err.count("\n") == 1


def test_tree_checks_without_the_file_checks(write):
    """check_tree / plan_locks are public: a cycle is a URDFError there too (it was a
    RecursionError), and a long chain does not hit the recursion limit."""
    path = write("cycle", CASES[0][1])
    with pytest.raises(URDFError, match="joint cycle"):
        plan_locks(path, read_joints(path))
    n = 3000  # > sys.getrecursionlimit()
    chain = robot(*(link(f"l{i}") for i in range(n + 1)), *(joint(f"j{i}", f"l{i}", f"l{i + 1}") for i in range(n)))
    long = write("long", chain)
    joints = read_joints(long)
    check_tree(long, joints)
    assert len(_paths(joints)[f"l{n}"]) == n


def test_nan_limit_is_not_read_as_unknown(write):
    """read_joints used to take effort="nan" for 'no limit' and give the default."""
    path = write("nan_effort", arm(j1=joint("j1", "base", "l1", effort="nan")))
    with pytest.raises(URDFError, match=r"joint 'j1' <limit> effort: 'nan'"):
        read_joints(path)


def test_pinocchio_failures_are_one_urdf_error(tmp_path, capfd):
    """What passes our checks but not urdfdom: its lines are captured into the message."""
    from armlaws.sim.model.urdf_check import build_model

    path = tmp_path / "x.urdf"
    with pytest.raises(URDFError, match=r"x.urdf: Pinocchio cannot build the model \(.*not unique"):
        build_model(path, robot(link("base"), link("l1"), link("l2"), joint("j1", "base", "l1"),
                                joint("j1", "l1", "l2")))
    assert capfd.readouterr().err == ""


# -- a joint named like a link --------------------------------------------------------


def test_joint_named_like_a_link_kept_and_locked(write):
    """A joint may share a link's name (URDF allows it; so100's "gripper", z1's
    "gripperStator"). Kept: the name as a frame means the link. Locked: renamed in the model
    (resolve, and Robot.from_urdf, which raised Pinocchio's "Several frames match")."""
    path = write("shared", robot(link("base"), link("l1"), link("l2"), link("l3"), joint("j1", "base", "l1"),
                                 joint("l1", "l1", "l2"), joint("j3", "l2", "l3")))
    kept = resolve(path).robot
    assert kept.joint_names == ["j1", "l1", "j3"]
    assert kept.model.frames[kept.frame_id("l1")].type == pin.FrameType.BODY
    locked = [resolve(path, lock=["l1"]).robot, Robot.from_urdf(path, locked=("l1",))]
    for r in locked:
        assert r.joint_names == ["j1", "j3"] and r.locked == ("l1",)
        assert r.model.frames[r.frame_id("l1")].type == pin.FrameType.BODY
    q = np.array([0.3, -0.7])
    np.testing.assert_allclose(locked[0].mass_matrix(q), locked[1].mass_matrix(q), atol=1e-14)
    np.testing.assert_allclose(locked[0].gravity(q), locked[1].gravity(q), atol=1e-14)


def test_so100_gripper_still_locks_and_keeps():
    assert resolve("so100").plan.locked == {"gripper": "gripper finger"}
    path = resolve("so100").robot.urdf_path
    assert "gripper" not in Robot.from_urdf(path, locked=("gripper",)).joint_names
    assert resolve("so100", lock=()).robot.joint_names[-1] == "gripper"


# -- a 1-joint arm and a task-space reference ----------------------------------------


@pytest.mark.parametrize("reference", ["line", "circle", "waypoints"])
def test_one_joint_arm_refuses_a_task_reference(write, capfd, tmp_path, reference):
    """It was a numpy broadcasting ValueError deep in the IK (eigenpy gives a 6 x 1 Jacobian
    as shape (6,))."""
    from armlaws.lab.experiment import Experiment, run

    path = write("one", robot(link("base"), link("l1"), joint("j1", "base", "l1")))
    with pytest.raises(ConfigError, match=rf"the {reference} reference .* needs at least 2 joints; "
                                          r"hostile has 1 \(j1\)"):
        run(Experiment(robot=str(path), reference=reference, duration=0.1))
    assert main(["simulate", "--robot", str(path), "--reference", reference, "--duration", "0.1",
                 "--out", str(tmp_path / "o")]) == 2
    assert capfd.readouterr().err.count("\n") == 1


def test_one_joint_arm_runs_joint_references(write):
    from armlaws.lab.experiment import Experiment, run

    path = write("one", robot(link("base"), link("l1"), joint("j1", "base", "l1")))
    for reference in ("step", "quintic"):
        result = run(Experiment(robot=str(path), reference=reference, amplitude=0.5, duration=0.5))
        assert result.error is None and result.trajectory.q.shape[1] == 1


def test_two_joint_jacobian_shapes_unchanged():
    """The reshape of the Jacobian is a no-op for nv > 1 (double pendulum, numeric IK)."""
    from armlaws.sim.kinematics.numeric_ik import NumericIK

    r = resolve("double_pendulum").robot
    ik = NumericIK(r, r.model.frames[r.model.nframes - 1].name)
    e, A = ik.residual(r.neutral() + 0.2, (np.eye(3), np.zeros(3)))
    assert e.shape == (6,) and A.shape == (6, 2)

