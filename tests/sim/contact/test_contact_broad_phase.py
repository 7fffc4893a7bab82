"""The pairs' broad phase (``ContactStep.pairs_in_reach``): bounding spheres that leave out a pair
of shapes only when the two are farther apart than the contact margin, so coal is not asked about
it and the step is the one it would be with every pair asked.

Checks: on 2000 seeded random poses of the ED7220C with its jaws and two blocks dropped near its
shapes, every pair coal's exact test finds within the margin (arm-block, block-block) is in
reach, while the broad phase leaves out most pairs (the arm's own pairs are always tested:
Pinocchio's collision pass keeps state from call to call); and a run of the arm sweeping into a
block and the task's grasp are the same, bit for bit (==), with the broad phase as with every
pair handed to coal.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from armlaws.ctrl import FeedbackLinearization, laws
from armlaws.ctrl.pd import PD
from armlaws.sim.contact import gripper, pick_place
from armlaws.sim.contact.objects import Block
from armlaws.sim.contact.scene import Scene, Table
from armlaws.sim.contact.step import ContactStep
from armlaws.sim.loop import LoopSettings, simulate
from armlaws.sim.model.collision import CollisionModel
from armlaws.sim.plant_choice import build, plant_settings
from armlaws.sim.references import Step
from armlaws.sim.references.pick_place import PickPlace

POSES = 2000  # seeded random poses
DT = 1e-3  # [s]


def _scene(robot):
    """The ED7220C with its jaws, two 30 mm blocks, the table at the base's level."""
    arm = gripper.mechanism(robot)
    q_ref = np.concatenate([robot.start[0], [0.02, 0.02]])
    collisions = CollisionModel(arm, q_ref, "base")
    blocks = [Block(name=f"block{i}", position=(0.3, 0.1 * i, collisions.table_z + 0.015)) for i in range(2)]
    return Scene(blocks, Table(height=collisions.table_z), robot=arm, collisions=collisions)


def _touching(scene, data, margin: float) -> np.ndarray:
    """coal's exact answer for every pair: within ``margin`` [m] of each other, shape (len(pairs),)."""
    request = coal.CollisionRequest()
    request.security_margin = margin
    out = []
    for a, b in scene.pairs:
        A, B = scene.shapes[a], scene.shapes[b]
        MA, MB = data.oMi[A.joint] * A.placement, data.oMi[B.joint] * B.placement
        result = coal.CollisionResult()
        out.append(coal.collide(A.geometry, coal.Transform3s(MA.rotation, MA.translation), B.geometry,
                                coal.Transform3s(MB.rotation, MB.translation), request, result))
    return np.array(out, dtype=bool)


def test_the_broad_phase_never_leaves_out_a_pair_within_the_margin(ed7220c):
    scene = _scene(ed7220c)
    step = ContactStep(scene)
    model, data = scene.model, scene.model.createData()
    rng = np.random.default_rng(0)
    lower, upper = model.lowerPositionLimit[:scene.nq_arm], model.upperPositionLimit[:scene.nq_arm]
    arm_shapes = [i for i, s in enumerate(scene.shapes) if s.joint not in scene.object_joints]
    own = np.zeros(len(scene.pairs), dtype=bool)
    own[[index for _, index in scene.self_pairs]] = True
    touching_kinds, in_reach, left_out = {"arm-object": 0, "object-object": 0}, 0, 0
    for _ in range(POSES):
        q = scene.q0(rng.uniform(lower, upper))
        pin.forwardKinematics(model, data, q)
        # the first block about one of the arm's shapes, the second about the first block, each
        # within a few centimetres, so that pairs touch, nearly touch and are clear in turn
        target = scene.shapes[rng.choice(arm_shapes)]
        centre = (data.oMi[target.joint] * target.placement).translation
        first = centre + rng.uniform(-1.0, 1.0, 3) * (target.radius + 0.02)
        second = first + rng.uniform(-0.045, 0.045, 3)
        for k, position in enumerate((first, second)):
            i = model.joints[scene.object_joints[k]].idx_q
            q[i:i + 7] = pin.SE3ToXYZQUAT(pin.SE3(pin.exp3(rng.uniform(-np.pi, np.pi, 3)), position))
        pin.forwardKinematics(model, data, q)
        touching = _touching(scene, data, step.settings.margin)
        near = step.pairs_in_reach(q)
        missed = np.flatnonzero(touching & ~near)
        assert not len(missed), f"pairs {[scene.pairs[i] for i in missed]} touch at q={q.tolist()} but were left out"
        assert near[own].all()  # the arm's own pairs are always tested (Pinocchio's pass keeps state)
        for i in np.flatnonzero(touching & ~own):
            objects = sum(scene.shapes[j].joint in scene.object_joints for j in scene.pairs[i])
            touching_kinds["object-object" if objects == 2 else "arm-object"] += 1
        in_reach += int(near[~own].sum())
        left_out += int((~near[~own]).sum())
    # not vacuous: both kinds of culled pair touched in many poses, and most of them were left out
    assert min(touching_kinds.values()) >= 50, touching_kinds
    assert left_out > 0.7 * (in_reach + left_out), (in_reach, left_out)


def _every_pair(step: ContactStep) -> ContactStep:
    """``step`` with its broad phase handing every pair to coal (the exact tests alone)."""
    step._pair_reach2 = np.full_like(step._pair_reach2, np.inf)
    return step


def _records(plant) -> tuple:
    c = plant.contact
    return np.array(c.poses), np.array(c.object_forces), np.array(c.arm_force), np.array(c.grip_forces)


def test_a_sweep_into_a_block_is_the_same_with_the_broad_phase_as_without(ed7220c):
    """The arm sweeping its waist into a block (as in test_contact_bodies), 0.6 s, run twice:
    culled as shipped and with every pair to coal; every sampled record must be the same."""
    q0 = np.array([0.0, 0.358, 0.4, -0.6])  # [rad] the gripper 2.3 mm over the top, at x = 0.37 m
    objects = [{"kind": "block", "mass": 0.05, "size": [0.03, 0.03, 0.03], "position": [0.37, 0.04, 0.015]}]
    runs = []
    for every in (False, True):
        plant = build(ed7220c, plant_settings({"collisions": "resolve", "objects": objects}), DT, q0)
        if every:
            _every_pair(plant.contact.contact)
        simulate(plant, FeedbackLinearization(ed7220c, PD()), Step(amplitude=[0.3, 0.0, 0.0, 0.0]), 0.6,
                 LoopSettings(), q0=q0)
        runs.append(_records(plant))
    for x, y in zip(*runs, strict=True):
        assert x.tobytes() == y.tobytes()
    pushed = np.abs(runs[0][1][:, 0, :2]).max()  # [N] the block's horizontal force: the gripper's push
    assert pushed > 0.1


def test_the_tasks_grasp_is_the_same_with_the_broad_phase_as_without(ed7220c):
    """The pick-and-place plant's own step through the jaws' closing to the lift's start (1.5 s),
    run twice: culled as shipped and with every pair to coal; every sampled record the same."""
    runs = []
    for every in (False, True):
        ref = PickPlace(ed7220c)
        plant = pick_place.plant(ed7220c, ref)
        if every:
            _every_pair(plant.contact.contact)
        simulate(plant, FeedbackLinearization(ed7220c, laws.make("mpc")), ref, ref.phases["lift"], LoopSettings(),
                 q0=ref.q_start)
        runs.append(_records(plant))
    for x, y in zip(*runs, strict=True):
        assert x.tobytes() == y.tobytes()
    assert np.all(np.abs(runs[0][3][-1]) > 9.0)  # the jaws grip the block at the end: about 10 N each
