"""Cost of a contact-rich physics step against a contact-free one (armlaws.sim.contact).

The scene: the ED7220C (4 joints) with its gripper pressing on the table (2 contacts) and two
30 mm blocks resting on it (4 contacts each): 10 point contacts, nv = 16. Timed, per physics
step (median of --repeats runs of --steps steps each):

- contact-rich: ``ContactStep.step`` on that scene (candidates, ABA, the Delassus matrix,
  Pinocchio's ADMM or PGS solve, integration);
- contact-free, the same step: the same scene with the arm stretched up and the table 100 m
  down, so the blocks fall freely (the same kinematics, Jacobians, ABA and integration; no
  contact problem);
- contact-free, the loop's own step: ABA and semi-implicit Euler on the arm alone, as the
  Python stepper of ``armlaws.sim.stepping`` writes it.

Goal (issue 33): contact-rich at most 3x contact-free. Prints both, the ratios and the goal.

With ``--pick-place``, also the wall time per physics step of a whole pick-and-place run (the
law, eq. (10) and the contact step with the jaws and a held block: ``sim/contact/pick_place.py``).

Run: python benchmarks/bench_contact.py [--steps N] [--repeats N] [--solver admm|pgs] [--pick-place]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import pinocchio as pin
from argtypes import count

from armlaws.ctrl import FeedbackLinearization
from armlaws.ctrl.laws import make as make_law
from armlaws.ctrl.pd import PD
from armlaws.sim.contact import pick_place
from armlaws.sim.contact.objects import Block
from armlaws.sim.contact.scene import Scene, Table
from armlaws.sim.contact.solver import SOLVERS, SolverSettings
from armlaws.sim.contact.step import ContactSettings, ContactStep
from armlaws.sim.loop import LoopSettings, simulate
from armlaws.sim.model.collision import CollisionModel
from armlaws.sim.model.robot import Robot
from armlaws.sim.references.pick_place import PickPlace

GOAL = 3.0  # [1] contact-rich over contact-free, at most
DT = 1e-3  # [s]
Q_PRESS = np.array([0.0, 0.458, 0.4, -0.6])  # [rad] the gripper 0.1 rad of shoulder below the top's touch
Q_UP = np.zeros(4)  # [rad] the arm stretched up, nothing near the table


def _scene(robot, drop: float):
    """The arm and two blocks standing at the base's level, the table ``drop`` [m] below it."""
    collisions = CollisionModel(robot, Q_UP, "base")
    blocks = [Block(name=f"block{i}", position=(0.2 * (i + 1), 0.15, collisions.table_z + 0.015)) for i in range(2)]
    return Scene(blocks, Table(height=collisions.table_z - drop), robot=robot, collisions=collisions)


def _time_contact(scene, q_arm, solver, steps, repeats, settle):
    step = ContactStep(scene, ContactSettings(solver=SolverSettings(solver=solver)))
    controller = FeedbackLinearization(scene.robot, PD())
    q, v = scene.q0(q_arm), np.zeros(scene.nv)
    tau = np.zeros(scene.nv)
    # the arm held where it is by its gravity torque (q_ref = q_arm: eq. (10) with PD at rest)
    tau[:scene.nv_arm] = controller.torque_for(q_arm, np.zeros(scene.nv_arm), q_arm)
    q_ref = q_arm
    for _ in range(settle):  # come to rest pressing, the blocks on the top
        tau[:scene.nv_arm] = controller.torque_for(q[:4], v[:4], controller.update(0.0, q[:4], v[:4], q_ref))
        q, v = step.step(q, v, tau, DT)
    walls, contacts = [], set()
    for _ in range(repeats):
        qq, vv = q.copy(), v.copy()
        start = time.perf_counter()
        for _ in range(steps):
            qq, vv = step.step(qq, vv, tau, DT)
            contacts.add(len(step.contacts.bodies))
        walls.append((time.perf_counter() - start) / steps)
    return statistics.median(walls), "-".join(str(n) for n in sorted(contacts))


def _time_loop_step(robot, steps, repeats):
    model, data = robot.model, robot.model.createData()
    q, v, tau = Q_UP.copy(), np.zeros(4), pin.computeGeneralizedGravity(model, data, Q_UP)
    walls = []
    for _ in range(repeats):
        qq, vv = q.copy(), v.copy()
        start = time.perf_counter()
        for _ in range(steps):
            a = pin.aba(model, data, qq, vv, tau, pin.Convention.WORLD)
            vv = vv + DT * a
            qq = qq + DT * vv
        walls.append((time.perf_counter() - start) / steps)
    return statistics.median(walls)


def _time_pick_place(robot):
    """[s] of wall time per physics step of one pick-and-place run (the whole loop: the law, eq.
    (10) and the contact step with the jaws and a held block, PGS), the run's step count and the
    range of its contact counts."""
    reference = PickPlace(robot)
    plant = pick_place.plant(robot, reference, DT)
    step, counts = plant.contact.contact, set()

    def counted(q, v, tau, dt, step=step.step):
        out = step(q, v, tau, dt)
        counts.add(len(plant.contact.contact.contacts.bodies))
        return out

    step.step = counted  # the contact counts, for the table (a set insertion per step)
    run = simulate(plant, FeedbackLinearization(robot, make_law("mpc")), reference, reference.phases["end"],
                   LoopSettings(), q0=reference.q_start)
    steps = round(reference.phases["end"] / DT)
    return run.wall_time / steps, steps, f"{min(counts)} to {max(counts)}"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    # at most 4000: the free-falling blocks of the contact-free scene must not reach its table (100 m)
    parser.add_argument("--steps", type=count(1, 4000), default=2000, help="steps per run (default 2000)")
    parser.add_argument("--repeats", type=count(1, 1000), default=5, help="runs, median taken (default 5)")
    parser.add_argument("--solver", choices=SOLVERS.names(), default="admm", help="constraint solver (default admm)")
    parser.add_argument("--pick-place", action="store_true",
                        help="also time a pick-and-place run (sim/contact/pick_place.py), per physics step")
    args = parser.parse_args(argv)
    robot = Robot.from_urdf()
    rich, n_rich = _time_contact(_scene(robot, 0.0), Q_PRESS, args.solver, args.steps, args.repeats, 3000)
    free, n_free = _time_contact(_scene(robot, 100.0), Q_UP, args.solver, args.steps, args.repeats, 0)
    loop = _time_loop_step(robot, args.steps, args.repeats)
    print(f"ED7220C + 2 blocks, {args.solver}, dt = {DT * 1e3:g} ms; median of {args.repeats} x {args.steps} steps\n")
    print("| physics step | contacts (over the steps) | per step [us] |\n|---|---|---|")
    print(f"| contact-rich (ContactStep) | {n_rich} | {rich * 1e6:.1f} |")
    print(f"| contact-free, the same ContactStep | {n_free} | {free * 1e6:.1f} |")
    print(f"| contact-free, the loop's ABA + Euler (arm only) | 0 | {loop * 1e6:.1f} |")
    if args.pick_place:
        per_step, steps, counts = _time_pick_place(robot)
        print(f"| a pick-and-place run, the whole loop (FL + MPC, jaws and a block, PGS; {steps} steps) | "
              f"{counts} | {per_step * 1e6:.1f} |")
    print(f"\nratio contact-rich / contact-free (same step): {rich / free:.2f} (goal <= {GOAL:g}: "
          f"{'met' if rich / free <= GOAL else 'missed'})")
    print(f"ratio contact-rich / the loop's contact-free step: {rich / loop:.1f} (goal <= {GOAL:g}: "
          f"{'met' if rich / loop <= GOAL else 'missed'})")


if __name__ == "__main__":
    main()
