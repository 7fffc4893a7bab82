"""The arm pushing a block, and the jaws gripping and lifting one, against MuJoCo on the same
scene (the peers extra).

Both simulators step the same scene (``armlaws.sim.contact.mjcf.to_mjcf`` writes the arm from
the scene's own Pinocchio model: its mass matrix and bias forces agree with Pinocchio's to
4e-15, tested to 1e-12) at dt = 1 ms under the same torques, computed from each simulator's own state by the
same function: a computed-torque law on the rigid arm's model, M(q) (q''_ref + kp e + kd e') +
h(q, q') (eq. (10) with a PD auxiliary law, kp = 2500 s^-2, kd = 100 s^-1: stiff, so the arm
follows its path under the contact's reaction in both), and for the jaws ``gripper.JawLaw``.

What the physics should agree on, and the tolerance each comparison is held to, from the
contact models' known differences (MuJoCo's soft contact sinks a 50 g block 0.108 mm into the
table at rest, ``test_contact_mujoco.py``; everything else is the same rigid-body dynamics):

- a block pushed face-on 80 mm across the table by the gripper (5 mm gap, then the tool
  backs off 20 mm so nothing leans on it): its displacement along the push within 0.25 mm of
  MuJoCo's (the sink plus the soft contact's give under the push force, mu m g <= m g:
  at most about two sinks); across it and in yaw nothing (the push is symmetric). Measured:
  0.061 mm (mu 0.5), 0.063 mm (mu 0.2).
- a 30 mm block gripped by the jaws (20 mm commanded: 10 N a jaw) and lifted 60 mm: its rise
  within 0.25 mm of MuJoCo's (the block sits 0.108 mm deeper in MuJoCo when gripped; measured
  0.086 mm) and no slip in the jaws in either (under 0.1 mm: measured 0.001 mm here, 0.022 mm in
  MuJoCo) when MuJoCo runs its noslip pass (``noslip_iterations`` 10); without it MuJoCo's soft
  friction lets the held block creep down the jaws (0.99 mm in 1.5 s and still going), a
  difference of the models, tested as one.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from armlaws.sim.contact import gripper
from armlaws.sim.contact.mjcf import from_qpos, to_mjcf, to_qpos
from armlaws.sim.contact.objects import Block
from armlaws.sim.contact.scene import Scene, Table
from armlaws.sim.contact.solver import SolverSettings
from armlaws.sim.contact.step import ContactSettings, ContactStep
from armlaws.sim.model.collision import CollisionModel
from armlaws.sim.model.robot import Robot
from armlaws.sim.references import paths
from armlaws.sim.references.cartesian import CartesianReference

mujoco = pytest.importorskip("mujoco")

DT = 1e-3  # [s] both simulators' step
KP, KD = 2500.0, 100.0  # [s^-2], [s^-1] the computed-torque law's gains (critically damped)
SINK = 0.108e-3  # [m] MuJoCo's 50 g block at rest on the table under solref 0.02 s (test_contact_mujoco.py)


class _Tracking:
    """The arm's torque [N m] along a joint path: eq. (10) on the rigid arm's model with a PD
    auxiliary law, u_c = q''_ref + kp (q_ref - q) + kd (q'_ref - q'); the path held at its end."""

    def __init__(self, robot, ref, t0: float = 0.0):
        self.model, self.data, self.ref, self.t0 = robot.model, robot.model.createData(), ref, t0

    def __call__(self, t, q, v):
        ref, k = self.ref, round((t - self.t0) / DT)
        i = min(max(k, 0), len(ref.q) - 1)
        moving = 0 <= k < len(ref.q)
        qd, qdd = (ref.qd[i], ref.qdd[i]) if moving else (np.zeros_like(q), np.zeros_like(q))
        M = pin.crba(self.model, self.data, q)
        M = np.triu(M) + np.triu(M, 1).T
        u_c = qdd + KP * (ref.q[i] - q) + KD * (qd - v)
        return M @ u_c + pin.nonLinearEffects(self.model, self.data, q, v)  # eq. (10)


def _ours(scene, settings, q0, torque, seconds):
    """Configurations (n, nq) of ``scene`` stepped by ``ContactStep`` under torque(t, q, v) -> (nv,)."""
    step = ContactStep(scene, settings)
    q, v, out = q0.copy(), np.zeros(scene.nv), []
    for k in range(round(seconds / DT)):
        q, v = step.step(q, v, torque(k * DT, q, v), DT)
        out.append(q)
    return np.array(out)


def _theirs(scene, q0, torque, seconds, **mjcf):
    """The same in MuJoCo (its qpos turned into the scene's q)."""
    m = mujoco.MjModel.from_xml_string(to_mjcf(scene, DT, **mjcf))
    d = mujoco.MjData(m)
    d.qpos[:] = to_qpos(scene, q0)
    out = []
    for k in range(round(seconds / DT)):
        d.qfrc_applied[:] = torque(k * DT, from_qpos(scene, d.qpos), d.qvel.copy())
        mujoco.mj_step(m, d)
        out.append(from_qpos(scene, d.qpos))
    return np.array(out)


@pytest.mark.parametrize("jaws", [False, True])
def test_the_mjcf_arm_has_pinocchios_mass_matrix_and_bias_forces(ed7220c, jaws):
    """The same model in two libraries: M(q) and h(q, v) agree to 1e-12 at seeded states."""
    arm = gripper.mechanism(ed7220c) if jaws else ed7220c
    scene = Scene([Block(position=(0.3, 0.0, 0.015))], Table(), robot=arm,
                  collisions=CollisionModel(arm, np.zeros(arm.nq), 0.0))
    m = mujoco.MjModel.from_xml_string(to_mjcf(scene))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    model, data = scene.model, scene.model.createData()
    for _ in range(5):
        q_arm = rng.uniform(-1.0, 1.0, 4)  # [rad]
        q = scene.q0(np.append(q_arm, [0.01, 0.012]) if jaws else q_arm)  # the jaws [m]
        v = np.zeros(scene.nv)
        v[:scene.nv_arm] = rng.uniform(-1.0, 1.0, scene.nv_arm)  # the block at rest: its twist's frames differ
        d.qpos[:], d.qvel[:] = to_qpos(scene, q), v
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        Mp = pin.crba(model, data, q)  # with the model's armature
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        np.testing.assert_allclose(M, Mp, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(d.qfrc_bias, pin.rnea(model, data, q, v, np.zeros(scene.nv)), rtol=0.0,
                                   atol=1e-12)


@pytest.mark.parametrize("friction", [0.5, 0.2])
def test_a_block_pushed_by_the_arm_ends_where_mujocos_does(ed7220c, friction):
    """The gripper's 20 mm face pushes a 30 mm block face-on along x: the tool moves 80 mm in 1 s
    (a quintic line at z = 0: the gripper's bottom 5 mm over the top), backs off 20 mm in 0.3 s
    and rests; after 2 s the block's displacement along the push is within 0.25 mm of MuJoCo's
    (module docstring), about the tool's travel less the 5 mm gap (within 1 mm: the arm gives a
    little under the push), and neither moved it across or turned it by more than 0.05 mm at its
    corners. MuJoCo's push is symmetric to 1e-14; ours turns the block 0.006 deg (mu 0.5) and
    0.062 deg (mu 0.2: 0.016 mm at a corner), from the ADMM iterates it keeps on the steps where
    it does not converge (546 of 2000 at mu 0.2; PGS, 261 unconverged, turns it 0.001 deg)."""
    ref = CartesianReference(ed7220c, paths.waypoints([(0.22, 0.0, 0.0), (0.30, 0.0, 0.0), (0.28, 0.0, 0.0)],
                                                      [1.0, 0.3]), control_period=DT)
    q0 = ref.q[0]
    block = Block(mass=0.05, size=(0.03, 0.03, 0.03), friction=friction, position=(0.28, 0.0, 0.015))
    scene = Scene([block], Table(), robot=ed7220c, collisions=CollisionModel(ed7220c, q0, 0.0))
    law = _Tracking(ed7220c, ref)

    def torque(t, q, v):
        tau = np.zeros(scene.nv)
        tau[:4] = law(t, q[:4], v[:4])
        return tau

    start = scene.q0(q0)
    ours = _ours(scene, None, start, torque, 2.0)[-1]
    theirs = _theirs(scene, start, torque, 2.0)[-1]
    moved = scene.object_pose(ours, 0)[:3] - block.position
    their_moved = scene.object_pose(theirs, 0)[:3] - block.position
    assert abs(moved[0] - their_moved[0]) < 0.25e-3, (moved, their_moved)
    assert abs(moved[0] - 0.075) < 1e-3, moved  # 80 mm of travel less the 5 mm gap
    assert abs(moved[1]) < 0.05e-3 and abs(their_moved[1]) < 0.05e-3
    corner = np.linalg.norm(np.array(block.size[:2])) / 2  # [m] the block's corners from its axis
    for pose in (scene.object_pose(ours, 0), scene.object_pose(theirs, 0)):
        R = pin.Quaternion(pose[3:]).matrix()  # (x, y, z, w)
        assert abs(np.arctan2(R[1, 0], R[0, 0])) * corner < 0.05e-3  # turned: its corners moved under 0.05 mm
    assert abs(moved[2]) < 1e-6 and abs(their_moved[2] + SINK) < 0.02e-3  # on the top; MuJoCo's sink


def _grasp_and_lift(noslip_iterations):
    """The jaws close from 50 to 20 mm on a 30 mm block at t = 0.05 s; at 0.5 s the tool lifts it
    60 mm in 0.8 s (a quintic line), then holds until 2 s. Returns, ours then MuJoCo's: the
    block's rise [m] (its centre's height at 2 s less at the start), its slip [m] (the largest
    displacement of its centre in the tool's frame from the lift's start on) and the opening at
    the end [m]."""
    rigid = Robot.from_urdf()
    arm = gripper.mechanism(rigid)
    start = np.array([0.30, 0.0, 0.015])  # [m] the block's centre, the tool's point at the grasp
    lift_at, seconds = 0.5, 2.0
    ref = CartesianReference(rigid, paths.line(start, start + [0.0, 0.0, 0.06], 0.8), control_period=DT)
    q_arm = np.concatenate([ref.q[0], [0.025, 0.025]])  # [rad, m] the jaws 50 mm open
    block = Block(mass=0.05, size=(0.03, 0.03, 0.03), friction=0.5, position=tuple(start))
    scene = Scene([block], Table(), robot=arm, collisions=CollisionModel(arm, q_arm, 0.0))
    jaws = gripper.Gripper(scene.model, gripper.Opening.from_mm([(0.0, 50.0), (0.05, 20.0)]))
    law = _Tracking(rigid, ref, lift_at)  # the laws' model: the rigid arm

    def torque(t, q, v):
        tau = np.zeros(scene.nv)
        tau[:4] = law(t, q[:4], v[:4])
        tau[jaws.v_index] = jaws.force(t, q, v)
        return tau

    q0 = scene.q0(q_arm)
    out = []
    for qs in (_ours(scene, ContactSettings(solver=SolverSettings(solver="pgs")), q0, torque, seconds),
               _theirs(scene, q0, torque, seconds, noslip_iterations=noslip_iterations)):
        centre = np.array([scene.object_pose(q, 0)[:3] for q in qs])
        k0 = round(lift_at / DT)
        offsets = []
        for q, p in zip(qs[k0:], centre[k0:], strict=True):
            M = arm.frame_placement(q[:arm.nq], "tool")
            offsets.append(M[:3, :3].T @ (p - M[:3, 3]))
        offsets = np.array(offsets)
        out.append((centre[-1, 2] - start[2], float(np.linalg.norm(offsets - offsets[0], axis=1).max()),
                    float(qs[-1][jaws.q_index].sum())))
    return out


def test_a_gripped_block_lifts_as_in_mujoco_with_its_noslip_pass():
    """Rise within 0.25 mm of MuJoCo's, no slip (< 0.1 mm) in either (module docstring); MuJoCo's
    soft jaws sink into the block (its opening under 30 mm by about 1 mm a jaw at 10 N), ours do not."""
    (rise, slip, opening), (their_rise, their_slip, their_opening) = _grasp_and_lift(10)
    assert abs(rise - 0.06) < 0.2e-3  # lifted with the tool (60 mm)
    assert abs(rise - their_rise) < 0.25e-3, (rise, their_rise)
    assert slip < 0.1e-3 and their_slip < 0.1e-3, (slip, their_slip)
    assert abs(opening - 0.030) < 0.01e-3  # the hard contact: the block's width
    assert 0.027 < their_opening < 0.0295, their_opening  # measured 28.18 mm (MuJoCo 4.2.0)


def test_without_its_noslip_pass_mujocos_held_block_creeps_down_the_jaws():
    """MuJoCo's default soft friction cannot hold a load inside the cone without slip: the held
    block creeps (0.99 mm in 1.5 s, measured), where the NCP's friction holds it (0.001 mm)."""
    (_, slip, _), (_, their_slip, _) = _grasp_and_lift(0)
    assert slip < 0.01e-3
    assert 0.5e-3 < their_slip < 2e-3, their_slip  # MuJoCo 4.2.0 as measured; a new version may move it
