"""A block dropped on the table, against MuJoCo on the same scene (the peers extra).

The block falls 5 cm onto the table and comes to rest; its rest pose is compared with MuJoCo's
(``armlaws.sim.contact.mjcf``: the same block, table, friction, step and elliptic cones) by the
largest distance between corresponding corners. Measured: a flat drop 0.108 mm (MuJoCo's soft
contact sinks 0.108 mm at rest under its default solref; the hard contact here does not sink),
onto an edge with mu = 2 (no slip at impact) 0.110 mm, onto a corner 0.292 mm (mu = 2) and
0.119 mm (mu = 0.5). Not tested as agreeing, because they do not: landings on an edge that slip
at impact (mu = 0.5) differ by 1.7 mm (tilt 0.05 rad) and 2.8 mm (0.1 rad), and a tumbling drop
(rpy 0.3, 0.2, 0.1 rad) by 10.1 mm at mu = 0.5 and 0.96 mm at mu = 2 (docs/guide/contact.md).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from armlaws.sim.contact.mjcf import to_mjcf
from armlaws.sim.contact.objects import Block
from armlaws.sim.contact.scene import Scene, Table
from armlaws.sim.contact.step import ContactStep

mujoco = pytest.importorskip("mujoco")

DT = 1e-3  # [s]
SECONDS = 3.0  # [s] long enough to settle


def _rest_poses(block):
    scene = Scene([block])
    step = ContactStep(scene)
    q, v = scene.q0(), np.zeros(scene.nv)
    m = mujoco.MjModel.from_xml_string(to_mjcf(scene, DT))
    d = mujoco.MjData(m)
    for _ in range(round(SECONDS / DT)):
        q, v = step.step(q, v, np.zeros(scene.nv), DT)
    mujoco.mj_step(m, d, round(SECONDS / DT))
    ours = pin.XYZQUATToSE3(scene.object_pose(q, 0))
    theirs = pin.SE3(pin.Quaternion(*d.qpos[3:7]).matrix(), d.qpos[:3].copy())  # (w, x, y, z)
    return ours, theirs, np.linalg.norm(v), np.linalg.norm(d.qvel)


@pytest.mark.parametrize("rpy, friction", [
    ((0.0, 0.0, 0.0), 0.5),  # flat
    ((0.05, 0.0, 0.0), 2.0),  # onto an edge
    ((0.1, 0.1, 0.0), 2.0),  # onto a corner
    ((0.1, 0.1, 0.0), 0.5),  # onto a corner, the default friction
])
def test_a_dropped_block_rests_within_1_mm_of_mujocos_rest_pose(rpy, friction):
    """Dropped from 5 cm (its bottom 5 cm over the top): at rest after 3 s, every corner of the
    block within 1 mm of the same corner in MuJoCo (the pose's distance in mm: position and
    orientation together), both at rest."""
    block = Block(mass=0.05, size=(0.03, 0.03, 0.03), friction=friction, position=(0.0, 0.0, 0.015 + 0.05),
                  rpy=rpy)
    ours, theirs, speed, their_speed = _rest_poses(block)
    corners = block.contact_points()
    apart = np.linalg.norm(corners @ ours.rotation.T + ours.translation
                           - (corners @ theirs.rotation.T + theirs.translation), axis=1).max()
    assert apart < 1e-3, apart
    assert speed < 1e-4 and their_speed < 1e-4  # at rest: under 0.1 mm/s (measured 7e-6 here, 1e-5 in MuJoCo)
    assert abs(ours.translation[2] - 0.015) < 1e-6  # on a face, on the top: hard contact does not sink


@pytest.mark.parametrize("tilt_deg, friction, mujoco_error", [(35.0, 0.5, 0.052), (30.0, 0.2, 0.0034)])
def test_on_a_slope_mujocos_soft_friction_slides_faster_than_coulomb(tilt_deg, friction, mujoco_error):
    """The docs' slope comparison: after 0.5 s on the slope, MuJoCo's block (the same scene)
    is faster than Coulomb's g (sin a - mu cos a) t by 5.2 % (35 deg, mu 0.5) and 0.34 %
    (30 deg, mu 0.2), where ours is within 2e-7 (test_contact_table.py): MuJoCo's friction is
    soft (regularized), so a sliding block feels less than mu N."""
    tilt = np.radians(tilt_deg)
    table = Table(tilt=tilt)
    top = table.placement()
    block = Block(mass=0.05, size=(0.03, 0.03, 0.03), friction=friction,
                  position=tuple(top.act(np.array([0.0, 0.0, 0.015]))), rpy=tuple(pin.rpy.matrixToRpy(top.rotation)))
    m = mujoco.MjModel.from_xml_string(to_mjcf(Scene([block], table), DT))
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, 500)
    normal = top.rotation[:, 2]
    downhill = np.array([0.0, 0.0, -1.0]) + normal * normal[2]
    downhill /= np.linalg.norm(downhill)
    expected = 9.81 * (np.sin(tilt) - friction * np.cos(tilt)) * 0.5
    error = (d.qvel[:3] @ downhill - expected) / expected
    assert abs(error - mujoco_error) < 0.1 * mujoco_error  # MuJoCo 4.2.0 as measured; a new version may move it


def test_below_the_friction_angle_mujocos_block_creeps():
    """20 deg, mu = 0.5: MuJoCo's block creeps 0.56 mm in 0.5 s (ours: 6e-10 m in 1 s)."""
    table = Table(tilt=np.radians(20.0))
    top = table.placement()
    block = Block(mass=0.05, size=(0.03, 0.03, 0.03), friction=0.5,
                  position=tuple(top.act(np.array([0.0, 0.0, 0.015]))), rpy=tuple(pin.rpy.matrixToRpy(top.rotation)))
    m = mujoco.MjModel.from_xml_string(to_mjcf(Scene([block], table), DT))
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, 500)
    moved = np.linalg.norm(d.qpos[:3] - np.array(block.position))
    assert 0.3e-3 < moved < 1e-3, moved
