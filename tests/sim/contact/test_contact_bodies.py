"""Contacts between bodies: a block on a block, and the arm pushing a block (coal's contact
patches, Pinocchio's solver).

Physics checks: a 20 g block resting on a 50 g one is carried by it with m_top g and the table
carries both, (m_top + m_bottom) g, within 1 % (measured 5e-9), neither sinking; the ED7220C
sweeping its waist 0.3 rad with the gripper beside a block pushes it along the sweep (measured
9.1 cm along +y and 2.0 cm back in x in 2 s, turning 15 deg), the block stays on the table's top
and the gripper does not go into it by more than 0.5 mm (measured 4e-8 m at the samples).
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from armlaws.ctrl import FeedbackLinearization
from armlaws.ctrl.pd import PD
from armlaws.sim.contact.objects import Block
from armlaws.sim.contact.scene import Scene
from armlaws.sim.contact.step import ContactStep
from armlaws.sim.loop import LoopSettings, simulate
from armlaws.sim.plant_choice import build, plant_settings
from armlaws.sim.references import Step

G = 9.81  # [m/s^2]
DT = 1e-3  # [s]


def test_a_block_on_a_block_is_carried_with_its_weight():
    bottom = Block(name="bottom", mass=0.05, position=(0.0, 0.0, 0.015))
    top = Block(name="top", mass=0.02, position=(0.005, 0.003, 0.0451))  # 0.1 mm over the bottom block
    scene = Scene([bottom, top])
    step = ContactStep(scene)
    q, v = scene.q0(), np.zeros(scene.nv)
    for _ in range(1000):
        q, v = step.step(q, v, np.zeros(scene.nv), DT)
    c = step.contacts
    assert c.sources.count("bottom") == 4  # the top block's face on the bottom's: a 4-point patch
    assert abs(c.total("top")[2] - top.mass * G) < 0.01 * top.mass * G
    assert abs(c.total()[2] - (top.mass + bottom.mass) * G) < 0.01 * (top.mass + bottom.mass) * G
    assert abs(c.total("bottom")[2] - bottom.mass * G) < 0.01 * bottom.mass * G  # table up, top block down
    assert c.depths.min() > -0.5e-3
    assert abs(scene.object_pose(q, 1)[2] - 0.045) < 0.5e-3


def test_the_arm_sweeping_its_waist_pushes_a_block_along_the_table(ed7220c):
    q0 = np.array([0.0, 0.358, 0.4, -0.6])  # [rad] the gripper 2.3 mm over the top, at x = 0.37 m
    objects = [{"kind": "block", "mass": 0.05, "size": [0.03, 0.03, 0.03], "position": [0.37, 0.04, 0.015]}]
    plant = build(ed7220c, plant_settings({"collisions": "resolve", "objects": objects}), DT, q0)
    run = simulate(plant, FeedbackLinearization(ed7220c, PD()), Step(amplitude=[0.3, 0.0, 0.0, 0.0]), 2.0,
                   LoopSettings(), q0=q0)
    poses = np.array(plant.contact.poses)[:, 0, :]  # (samples, 7)
    assert poses[-1, 1] - poses[0, 1] > 0.05  # pushed along +y, the sweep's direction at the gripper
    assert np.abs(poses[:, 2] - 0.015).max() < 0.5e-3  # on the top throughout
    scene = plant.contact.scene
    gripper = next(s for s in scene.shapes if s.name == "gripper")
    block = scene.shapes[0]
    model, data = scene.model, scene.model.createData()
    worst = np.inf
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    for q_arm, pose in zip(run.trajectory.q, poses, strict=True):
        q = np.concatenate([q_arm, pose])
        pin.forwardKinematics(model, data, q)
        MA = data.oMi[gripper.joint] * gripper.placement
        MB = data.oMi[block.joint] * block.placement
        result.clear()
        d = coal.distance(gripper.geometry, coal.Transform3s(MA.rotation, MA.translation), block.geometry,
                          coal.Transform3s(MB.rotation, MB.translation), request, result)
        worst = min(worst, d)
    assert worst > -0.5e-3, worst
