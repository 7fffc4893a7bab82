"""A pick-and-place run and its metrics: the ED7220C's jaws take a block from the table and put
it down elsewhere (``reference = "pick-place"``, ``armlaws.sim.references.pick_place``).

``plant(robot, reference)`` is the physical plant resolving contacts (``collisions =
"resolve"``) with the task's block on the table and the gripper's jaws attached
(``armlaws.sim.contact.gripper.attach``, its contact step at ``GRASP_CONTACT``) following the
reference's opening schedule (``equip`` does the same to a plant built elsewhere); the laws'
model stays the rigid arm's, so the block and the jaws' motion are unknown to eq. (10).
``metrics(robot, reference, contact, trajectory)`` measures what the task did:

- ``placement_error_m`` [m]: the distance from the block's centre at the end to the goal;
- ``slip_m`` [m]: the largest displacement of the block's centre in the tool's frame during the
  carry (from the start of the lift to the tool's arrival at the goal), against where it sat
  at the lift's start;
- ``peak_contact_force_n`` [N]: the largest force on the block from one body (a jaw or the
  table), sampled at the control period;
- ``time_s`` [s]: the task's time, to the end of the retreat's rest;
- ``success``: placed within ``PLACE_TOLERANCE`` and no slip over ``SLIP_TOLERANCE``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from armlaws.core.errors import ConfigError
from armlaws.sim.contact.gripper import Opening, attach
from armlaws.sim.contact.solver import SolverSettings
from armlaws.sim.contact.step import ContactSettings
from armlaws.sim.plant_choice import build, plant_settings
from armlaws.sim.references.pick_place import BLOCK, block

# The grasp's contact step: Pinocchio's PGS at the room's tolerance (1e-10), not its default
# ADMM. Two 4-point jaw patches on a held block are redundant frictional contacts on which ADMM
# does not reach 1e-10 within its 1000 iterations on most steps, and the last iterate it then
# returns lets the block slide in the jaws (8.5 mm in one seeded run, over 1 mm in 12 of 20:
# docs/guide/contact.md); at 1e-6 it converges and holds the block, but a block resting on the
# table then chatters by micrometres (its sampled force off m g by up to 90 %). PGS converges on
# the held block (tens of iterations) and keeps the resting one at m g within 1e-9. While the
# gripped block is still on the table PGS does not converge at all; its iterations are capped at
# 100 there (Pinocchio's default 1000 cost 3-4 ms a 1 ms step, more than the twin's real time
# allows), with the task's results as before (docs/guide/contact.md).
GRASP_CONTACT = ContactSettings(solver=SolverSettings(solver="pgs", max_iterations=100))
PLACE_TOLERANCE = 0.005  # [m] a placement within 5 mm of the goal is a success (the task's target)
SLIP_TOLERANCE = 0.001  # [m] "no slip": the block moves less than 1 mm in the gripper during the carry


def plant(robot, reference, physics_dt: float = 0.001, law=None):
    """The physical plant of ``robot`` resolving contacts with the task's block on the table and
    the jaws attached (``equip``); ``law`` the jaws' ``JawLawSettings`` (default)."""
    p = build(robot, plant_settings({"collisions": "resolve"}), physics_dt, reference.q_start)
    return equip(p, robot, reference, law)


def require_resolve(reference_name: str, resolves: bool) -> None:
    """ConfigError naming the setting unless the plant resolves contacts (``collisions =
    "resolve"``): a task held by contact forces (``simulate``'s and ``run``'s one refusal)."""
    if not resolves:
        raise ConfigError(f"reference={reference_name!r} needs collisions='resolve' (the jaws hold the block by "
                          "their contact forces)")


def equip(plant, robot, reference, law=None):
    """``plant`` (resolving contacts) with the task's block (``pick_place.block``) added to its
    objects and the gripper's jaws attached, driven to ``reference.opening_schedule()``;
    ConfigError naming the setting when the plant does not resolve contacts."""
    require_resolve(reference.name, plant.contact is not None)
    attach(plant, Opening.from_mm(reference.opening_schedule()), law, q_start=reference.q_start,
           objects=(block(robot, reference),), contact_settings=GRASP_CONTACT)
    return plant


def metrics(robot, reference, contact, trajectory) -> dict:
    """What a pick-and-place run did (module docstring); ``contact`` the plant's ``ArmContact``,
    ``trajectory`` the run's (its samples are ``contact``'s)."""
    t = np.asarray(trajectory.t)
    index = [o.name for o in contact.scene.objects].index(BLOCK)
    poses = np.array([p[index] for p in contact.poses])[:len(t)]
    goal = np.asarray(reference.task.goal, dtype=float)
    phases = reference.phases
    fid = robot.frame_id(reference.frame)
    model, data = robot.model, robot.model.createData()
    carry = np.flatnonzero((t >= phases["lift"]) & (t <= phases["place"]))
    offsets = []
    for k in carry:
        pin.framesForwardKinematics(model, data, trajectory.q[k])
        M = data.oMf[fid]
        offsets.append(M.rotation.T @ (poses[k, :3] - M.translation))
    offsets = np.array(offsets).reshape(-1, 3)
    slip = float(np.max(np.linalg.norm(offsets - offsets[0], axis=1))) if len(offsets) else float("nan")
    error = float(np.linalg.norm(poses[-1, :3] - goal))
    return {"success": bool(error <= PLACE_TOLERANCE and slip <= SLIP_TOLERANCE),
            "placement_error_m": error, "slip_m": slip,
            "peak_contact_force_n": float(contact.peak_object_force), "time_s": float(t[-1]),
            "block_start_m": poses[0, :3].tolist(), "block_end_m": poses[-1, :3].tolist(), "goal_m": goal.tolist()}
