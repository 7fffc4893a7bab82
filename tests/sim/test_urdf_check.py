"""Malformed URDFs are rejected before Pinocchio sees them, with the file and element named."""

from __future__ import annotations

import re

import pytest

from armlaws import urdf
from armlaws.core.errors import ArmlawsError, JointNotFound, URDFError
from armlaws.sim.model.robot import Robot

GOOD = urdf.bundled("ed7220c").read_text()
FOREARM_INERTIAL = re.search(r'(<link name="forearm">\s*<inertial>.*?</inertial>)', GOOD, re.S).group(1)


def _forearm(new_inertial_body):
    head = '<link name="forearm">\n    '
    return GOOD.replace(FOREARM_INERTIAL, head + new_inertial_body)


def _mass(value):
    inertial = FOREARM_INERTIAL.replace('<mass value="1.0"/>', f'<mass value="{value}"/>')
    return GOOD.replace(FOREARM_INERTIAL, inertial)


CASES = [
    ("xml", GOOD.replace("</robot>", "</robt>"), r"XML line \d+"),
    ("missing_inertial", GOOD.replace(FOREARM_INERTIAL, '<link name="forearm">'),
     r"link 'forearm'.*missing <inertial>"),
    ("zero_mass", _mass("0.0"), r"link 'forearm' inertial: mass=0.0 must be positive"),
    ("negative_mass", _mass("-1.0"), r"mass=-1.0 must be positive"),
    ("not_pd", _forearm(
        '<inertial><origin xyz="0.11 0 0"/><mass value="1.0"/>'
        '<inertia ixx="-0.001" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.005"/></inertial>'),
     r"link 'forearm' inertia.*not positive definite"),
    ("triangle", _forearm(
        '<inertial><origin xyz="0.11 0 0"/><mass value="1.0"/>'
        '<inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.005"/></inertial>'),
     r"triangle inequality"),
    ("bad_child", GOOD.replace('<child link="forearm"/>', '<child link="nowhere"/>'), r"nowhere"),
]


@pytest.mark.parametrize(("name", "text", "pattern"), CASES, ids=[c[0] for c in CASES])
def test_malformed_urdf_rejected(tmp_path, name, text, pattern):
    path = tmp_path / f"{name}.urdf"
    path.write_text(text)
    with pytest.raises(URDFError, match=pattern) as info:
        Robot.from_urdf(path)
    assert str(path) in str(info.value)
    assert isinstance(info.value, ValueError) and isinstance(info.value, ArmlawsError)


def test_missing_file(tmp_path):
    with pytest.raises(URDFError, match="file not found"):
        Robot.from_urdf(tmp_path / "absent.urdf")


def test_unknown_locked_joint():
    with pytest.raises(JointNotFound, match="unknown joint 'wrist_yaw'; expected one of waist"):
        Robot.from_urdf(locked=("wrist_yaw",))


def test_lock_nothing_and_everything():
    assert Robot.from_urdf(locked=()).nv == 5
    with pytest.raises(ArmlawsError, match="leaves no movable joint"):
        Robot.from_urdf(locked=("waist", "shoulder", "elbow", "wrist_pitch", "wrist_roll"))
