"""The arm pressing on the table, and curling into its base, under eq. (10) with a PD law on
the plant that resolves its contacts (``--collisions resolve``).

Physics checks: the ED7220C starts with its gripper 2.3 mm over the table and its PD reference
0.1 rad lower at the shoulder, so it presses; at rest the table's force on the gripper equals
the force eq. (10)'s torque predicts through the contact point's Jacobian (J^T f = g(q) - tau,
solved by least squares) within 2 % (measured 1.5e-4, the arm still creeping at 4e-3 rad/s
after 3 s); the arm never goes below the top, while under ``warn`` it passes 34 mm through; curled into its base by the
paper's step, it does not go into itself (1.2 um at worst; 87 mm under ``warn``); a batch's
columns equal their single runs bit for bit.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest

from armlaws.core.errors import ConfigError
from armlaws.ctrl import FeedbackLinearization
from armlaws.ctrl.pd import PD, PDSettings
from armlaws.sim.loop import LoopSettings, simulate, simulate_columns
from armlaws.sim.plant_choice import build, plant_settings
from armlaws.sim.references import Step

Q0 = np.array([0.0, 0.358, 0.4, -0.6])  # [rad] the gripper's lowest corner 2.3 mm over the table
PRESS = [0.0, 0.1, 0.0, 0.0]  # [rad] the reference's step: the shoulder 0.1 rad lower
SECONDS = 3.0  # [s] to rest


def _lowest(plant, qs) -> float:
    """[m] the lowest point of the arm's moving collision boxes over the configurations qs (n, nq),
    relative to the table's top."""
    scene = plant.contact.scene if plant.contact is not None else None
    model = plant.robot.model
    data = model.createData()
    low = np.inf
    bodies = scene.bodies
    for q in qs:
        pin.forwardKinematics(model, data, q)
        for b in bodies:
            M = data.oMi[b.joint]
            low = min(low, float((b.points @ M.rotation.T + M.translation)[:, 2].min()))
    return low - scene.table.height


def _press(ed7220c, collisions):
    plant = build(ed7220c, plant_settings({"collisions": collisions}), 0.001, Q0)
    controller = FeedbackLinearization(ed7220c, PD())
    run = simulate(plant, controller, Step(amplitude=PRESS), SECONDS, LoopSettings(), q0=Q0)
    return plant, controller, run


def test_pressing_on_the_table_the_contact_force_is_the_one_eq10s_torque_predicts(ed7220c):
    plant, controller, run = _press(ed7220c, "resolve")
    traj = run.trajectory
    q, v = traj.q[-1], traj.v[-1]
    contacts = plant.contact.contacts
    assert contacts.bodies and set(contacts.bodies) == {"gripper"}
    assert np.abs(v).max() < 1e-2  # at rest (rad/s)
    # eq. (10) at the final state: the torque the law commands there
    u_c = controller.update(traj.t[-1], q, v, Q0 + np.array(PRESS))
    tau = controller.torque_for(q, v, u_c)
    model, data = ed7220c.model, ed7220c.model.createData()
    pin.computeJointJacobians(model, data, q)
    point = contacts.points.mean(axis=0)  # the gripper's edge on the top: its corners' midpoint
    joint = plant.contact.scene.bodies[-1].joint
    J6 = pin.getJointJacobian(model, data, joint, pin.LOCAL_WORLD_ALIGNED)
    J = J6[:3] - pin.skew(point - data.oMi[joint].translation) @ J6[3:]  # the point's, world frame
    g = pin.computeGeneralizedGravity(model, data, q)
    predicted = np.linalg.lstsq(J.T, g - tau, rcond=None)[0]  # J^T f = g - tau at rest
    resolved = contacts.total()
    assert resolved[2] > 1.0  # it presses (N)
    assert np.linalg.norm(resolved - predicted) < 0.02 * np.linalg.norm(predicted), (resolved, predicted)
    assert _lowest(plant, traj.q) > -1e-6  # never through the top (1 um)


def test_without_resolve_the_arm_passes_through_the_table(ed7220c):
    plant, _, run = _press(ed7220c, "warn")
    resolved_plant = build(ed7220c, plant_settings({"collisions": "resolve"}), 0.001, Q0)
    assert _lowest(resolved_plant, run.trajectory.q) < -0.01  # 10 mm below the top


def test_resolve_needs_a_table(ed7220c):
    with pytest.raises(ConfigError, match="table_height='none'"):
        build(ed7220c, plant_settings({"collisions": "resolve", "table_height": "none"}), 0.001, Q0)


def test_resolve_refuses_another_integrator(ed7220c):
    plant = build(ed7220c, plant_settings({"collisions": "resolve"}), 0.001, Q0)
    with pytest.raises(ConfigError, match="integrator='rk4'"):
        simulate(plant, FeedbackLinearization(ed7220c, PD()), Step(amplitude=PRESS), 0.01,
                 LoopSettings(integrator="rk4"), q0=Q0)


def test_a_batch_under_resolve_steps_each_column_as_its_single_run(ed7220c):
    """simulate_columns with two pressing columns (different gains): each equals its single run
    bit for bit (the same contact step per column; eq. (10) by rneaInParallel and by rnea)."""
    gains = [24.0, 40.0]
    n = round(1.0 / 0.005) + 1
    t = np.arange(n) * 0.005
    plants = [build(ed7220c, plant_settings({"collisions": "resolve"}), 0.001, Q0) for _ in gains]
    controllers = [FeedbackLinearization(ed7220c.copy(), PD(PDSettings(kp=k))) for k in gains]
    refs = np.stack([Step(amplitude=PRESS).sample(t, Q0) for _ in gains], axis=2)
    batch = simulate_columns(plants, controllers, refs, 1.0, q0=np.stack([Q0, Q0], axis=1))
    for c, k in enumerate(gains):
        plant = build(ed7220c, plant_settings({"collisions": "resolve"}), 0.001, Q0)
        single = simulate(plant, FeedbackLinearization(ed7220c.copy(), PD(PDSettings(kp=k))), Step(amplitude=PRESS),
                          1.0, LoopSettings(), q0=Q0)
        np.testing.assert_array_equal(batch.trajectories[c].q, single.trajectory.q)
        np.testing.assert_array_equal(plants[c].contact.contacts.forces, plant.contact.contacts.forces)


def test_the_arm_no_longer_passes_through_itself(ed7220c):
    """The paper's step of 1 rad on every joint from q = 0 curls the arm into its base: under
    ``warn`` the wrist goes 87 mm into the base; under ``resolve`` no pair the collision monitor
    checks overlaps by more than 0.5 mm at any sample (measured 1.2 um, the gripper on the base)."""
    def deepest(plant, qs):
        scene = plant.contact.scene
        model, data = scene.model, scene.model.createData()
        request, result = coal.DistanceRequest(), coal.DistanceResult()
        worst = np.inf
        for q in qs:
            pin.forwardKinematics(model, data, q)
            for a, b in scene.pairs:
                A, B = scene.shapes[a], scene.shapes[b]
                MA, MB = data.oMi[A.joint] * A.placement, data.oMi[B.joint] * B.placement
                result.clear()
                worst = min(worst, coal.distance(A.geometry, coal.Transform3s(MA.rotation, MA.translation), B.geometry,
                                                 coal.Transform3s(MB.rotation, MB.translation), request, result))
        return worst

    resolved = build(ed7220c, plant_settings({"collisions": "resolve"}), 0.001)
    run = simulate(resolved, FeedbackLinearization(ed7220c, PD()), Step(amplitude=1.0), 3.0, LoopSettings())
    assert deepest(resolved, run.trajectory.q) > -0.5e-3
    warned = build(ed7220c, plant_settings({"collisions": "warn"}), 0.001)
    through = simulate(warned, FeedbackLinearization(ed7220c, PD()), Step(amplitude=1.0), 3.0, LoopSettings())
    assert deepest(resolved, through.trajectory.q) < -0.05  # 50 mm into itself
