"""A block on the table, resolved by Pinocchio's constraint solvers (armlaws.sim.contact).

Physics checks: a block at rest on a level table carries exactly its weight (the sum of its
corner forces is m g), does not sink (penetration under 0.5 mm) and does not drift over 10 s;
on a table tilted below the friction angle atan(mu) it sticks, above it slides down with
Coulomb's acceleration g (sin a - mu cos a); a cylinder stands on its rim like the block on its
corners. Both of Pinocchio's solvers are checked.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from armlaws.core.errors import ConfigError
from armlaws.sim.contact.objects import Block, Cylinder, make
from armlaws.sim.contact.scene import Scene, Table
from armlaws.sim.contact.solver import SOLVERS, SolverSettings
from armlaws.sim.contact.step import ContactSettings, ContactStep

G = 9.81  # [m/s^2] the norm of Pinocchio's default gravity
DT = 1e-3  # [s] physics step


def _run(scene, step, seconds, q=None, v=None):
    """Step ``scene`` for ``seconds`` from q (default its start) at rest; returns q, v."""
    q = scene.q0() if q is None else q
    v = np.zeros(scene.nv) if v is None else v
    tau = np.zeros(scene.nv)
    for _ in range(round(seconds / DT)):
        q, v = step.step(q, v, tau, DT)
    return q, v


def _on_table(obj_kind, table: Table, half_height: float, **fields):
    """An object resting on ``table`` (its bottom face on the top, axes along the table's)."""
    top = table.placement()
    centre = top.act(np.array([0.0, 0.0, half_height]))
    rpy = pin.rpy.matrixToRpy(top.rotation)
    return obj_kind(position=tuple(centre), rpy=tuple(rpy), **fields)


@pytest.mark.parametrize("solver", SOLVERS.names())
def test_a_block_at_rest_carries_its_weight_without_sinking_or_drifting(solver):
    """50 g cube of 30 mm placed on the table: over 10 s its corners carry m g within 1 %
    (measured: to the solver's tolerance), it sinks less than 0.5 mm and moves less than 1 um,
    and the table's friction on it stays under 1e-4 m g. Its four coplanar corners make G singular:
    on OpenBLAS's kernels without FMA (Sandybridge, Nehalem, Core2, ...) the block rocks by up to
    7e-6 rad/s and friction reaches 2.3e-5 m g at one step (8.4 s in), where the FMA kernels
    (Haswell, Zen, SkylakeX) keep it under 3e-12 m g; both move the block by nanometres."""
    block = Block(mass=0.05, size=(0.03, 0.03, 0.03), position=(0.1, -0.05, 0.015))
    scene = Scene([block])
    step = ContactStep(scene, ContactSettings(solver=SolverSettings(solver=solver)))
    q0 = scene.q0()
    q, v = q0, np.zeros(scene.nv)
    worst_depth, worst_force, worst_friction = 0.0, 0.0, 0.0
    for k in range(10_000):  # 10 s
        q, v = step.step(q, v, np.zeros(scene.nv), DT)
        if k >= 10:  # after the first steps settle the four corners' share
            c = step.contacts
            worst_depth = max(worst_depth, float(-c.depths.min()))
            worst_force = max(worst_force, abs(c.total()[2] - block.mass * G) / (block.mass * G))
            worst_friction = max(worst_friction, float(np.abs(c.total()[:2]).max()) / (block.mass * G))
            assert c.converged
    assert len(step.contacts.bodies) == 4  # the bottom corners
    assert worst_depth < 0.5e-3
    assert worst_force < 0.01
    drift = np.linalg.norm(scene.object_pose(q, 0)[:3] - scene.object_pose(q0, 0)[:3])
    assert drift < 1e-6, drift
    assert worst_friction < 1e-4, worst_friction  # no friction at rest (docstring)


def _slope_run(tilt: float, friction: float, seconds: float, solver: str = "admm"):
    table = Table(tilt=tilt)
    block = _on_table(Block, table, 0.015, mass=0.05, size=(0.03, 0.03, 0.03), friction=friction)
    scene = Scene([block], table)
    step = ContactStep(scene, ContactSettings(solver=SolverSettings(solver=solver)))
    q0 = scene.q0()
    q, v = _run(scene, step, seconds, q0)
    return scene, q0, q, v, table


@pytest.mark.parametrize("solver", SOLVERS.names())
def test_below_the_friction_angle_a_block_sticks(solver):
    """mu = 0.5 (friction angle 26.6 deg), table at 20 deg: after 1 s the block has not moved
    (less than 1 um); friction holds it with m g sin(a) along the slope."""
    tilt = np.radians(20.0)
    scene, q0, q, v, _ = _slope_run(tilt, 0.5, 1.0, solver)
    moved = np.linalg.norm(scene.object_pose(q, 0)[:3] - scene.object_pose(q0, 0)[:3])
    assert moved < 1e-6, moved


@pytest.mark.parametrize("solver", SOLVERS.names())
@pytest.mark.parametrize("tilt_deg, friction", [(35.0, 0.5), (30.0, 0.2)])
def test_above_the_friction_angle_a_block_slides_with_the_coulomb_acceleration(solver, tilt_deg, friction):
    """Above atan(mu) the block slides down the slope with a = g (sin a - mu cos a): its speed
    after 0.5 s is a t within 2 %, downhill, and it stays on the top (no lift, no sinking)."""
    tilt = np.radians(tilt_deg)
    seconds = 0.5
    scene, q0, q, v, table = _slope_run(tilt, friction, seconds, solver)
    expected = G * (np.sin(tilt) - friction * np.cos(tilt))  # [m/s^2] Coulomb, sliding
    R = pin.XYZQUATToSE3(scene.object_pose(q, 0)).rotation
    velocity = R @ scene.object_velocity(v, 0)[:3]  # world frame [m/s]
    normal = table.placement().rotation[:, 2]
    downhill = np.array([0.0, 0.0, -1.0]) - normal * -normal[2]
    downhill /= np.linalg.norm(downhill)
    speed = velocity @ downhill
    assert abs(speed - expected * seconds) / (expected * seconds) < 0.02, (speed, expected * seconds)
    assert abs(velocity @ normal) < 1e-6  # sliding on the top
    assert abs(velocity[0]) < 1e-6 * speed  # straight down the slope (PGS: 3e-8 m/s sideways at 1 m/s)
    top = table.placement()
    centre = top.actInv(scene.object_pose(q, 0)[:3])
    assert abs(centre[2] - 0.015) < 0.5e-3


def test_a_cylinder_stands_on_its_rim():
    """A 40 mm tall cylinder standing on the table: m g carried, less than 0.5 mm sinking."""
    cyl = Cylinder(mass=0.08, radius=0.02, height=0.04, position=(0.0, 0.0, 0.02))
    scene = Scene([cyl])
    step = ContactStep(scene)
    q, v = _run(scene, step, 1.0)
    assert len(step.contacts.bodies) == 16  # the bottom rim
    assert abs(step.contacts.total()[2] - cyl.mass * G) < 0.01 * cyl.mass * G
    assert abs(scene.object_pose(q, 0)[2] - 0.02) < 0.5e-3


@pytest.mark.parametrize("call, match", [
    (lambda: Block(mass=-1.0), r"mass=-1.0 must be .*\[kg\]"),
    (lambda: Block(size=(0.03, 0.03)), r"size=\(0.03, 0.03\)"),
    (lambda: Cylinder(friction=-0.1), r"friction=-0.1"),
    (lambda: make("sphere"), r"object kind='sphere'; expected one of block, cylinder"),
    (lambda: Scene([Block(), Block()]), r"object name 'block' is used twice"),
    (lambda: Table(tilt=2.0), r"tilt=2.0"),
    (lambda: SolverSettings(solver="lcp"), r"solver='lcp'.*admm, pgs"),
])
def test_bad_settings_are_refused_with_the_value_named(call, match):
    with pytest.raises(ConfigError, match=match):
        call()
