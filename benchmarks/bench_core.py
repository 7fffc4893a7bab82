"""Core speed figures on the ED7220C (4 joints, wrist roll locked).

Prints the per-call cost of M (CRBA), V, g and forward dynamics (ABA), the
per-step cost of each auxiliary law for 4 joints, and the real-time factor of
the 8 s closed loop (1,600 control steps of 5 ms, 8,000 physics steps of 1 ms)
with each law. Then the physical arm: the cost of one collision check (on the
ED7220C's boxes, and on Kinova's meshes, whose links meet the table through their
convex hulls), and the paper's 8 s MPC step on the idealized plant, with joint stops, with
collision checks, and with both (interleaved within each repeat). Figures are
medians over repeats, measured in one run.

Run: python benchmarks/bench_core.py [--repeats N]
"""

from __future__ import annotations

import argparse
import statistics
import timeit

import numpy as np
from argtypes import count

from armlaws.ctrl import FeedbackLinearization
from armlaws.ctrl.laws import make
from armlaws.sim import compiled
from armlaws.sim.loop import LoopSettings, simulate
from armlaws.sim.model.collision import CollisionModel
from armlaws.sim.model.robot import Robot
from armlaws.sim.perturbations import PlantSettings, build_plant
from armlaws.sim.references.joint import Step


def per_call_us(fn, number=20_000, repeats=7) -> float:
    """Median over repeats of the mean time of one call [us]."""
    return statistics.median(t / number * 1e6 for t in timeit.repeat(fn, number=number, repeat=repeats))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=count(1, 1000), default=7, help="repeats per figure (default 7)")
    args = parser.parse_args(argv)
    robot = Robot.from_urdf()
    rng = np.random.default_rng(0)
    q, v, tau = rng.uniform(-1, 1, (3, robot.nv))
    linearization = FeedbackLinearization(robot, make("pd"))
    print(f"ED7220C, nv={robot.nv}; medians of {args.repeats} repeats; the loop's hot path: {compiled.status()}\n")
    print("| quantity | per call [us] |\n|---|---|")
    for name, fn in [
        ("M(q), CRBA (symmetrised)", lambda: robot.mass_matrix(q)),
        ("V(q, v)", lambda: robot.coriolis(q, v)),
        ("g(q)", lambda: robot.gravity(q)),
        ("forward dynamics, ABA", lambda: robot.forward_dynamics(q, v, tau)),
        ("eq. (10) torque, one RNEA", lambda: linearization.torque_for(q, v, tau)),
    ]:
        print(f"| {name} | {per_call_us(fn, repeats=args.repeats):.2f} |")

    print("\n| law | update, 4 joints [us] | 8 s loop wall [ms] | real-time factor |\n|---|---|---|---|")
    laws = {name: make(name) for name in ("pd", "mpc", "hinf")}
    controllers = {name: FeedbackLinearization(robot.copy(), law) for name, law in laws.items()}
    walls = {name: [] for name in laws}
    for _ in range(args.repeats):  # interleaved: the machine's drift hits every law alike
        for name, controller in controllers.items():
            walls[name].append(simulate(robot, controller, Step(1.0), 8.0, LoopSettings(), plant="paper").wall_time)
    for name, law in laws.items():
        law.reset(np.zeros(robot.nv), np.zeros(robot.nv))
        r = np.ones(robot.nv)
        step_us = per_call_us(lambda law=law, r=r: law.update(0.0, q, v, r), repeats=args.repeats)
        wall = statistics.median(walls[name])
        print(f"| {name} | {step_us:.2f} | {wall * 1e3:.1f} | {8.0 / wall:.0f}x |")

    controller = FeedbackLinearization(robot.copy(), make("pd"))
    held = [simulate(robot, controller, Step(1.0), 8.0, LoopSettings(linearize_at="control"), plant="paper")
            for _ in range(args.repeats)]
    wall = statistics.median(run.wall_time for run in held)
    print(f"\nPD with the torque held at the control period (--linearize-at control): "
          f"{wall * 1e3:.1f} ms, {8.0 / wall:.0f}x real time")
    physical_arm(robot, args.repeats)


def physical_arm(robot, repeats: int) -> None:
    """Collision-check cost, and the MPC step's real-time factor with stops and collisions on."""
    model = CollisionModel(robot, np.zeros(robot.nv))
    free, touching = np.zeros(robot.nv), np.array([0.0, 1.5, 0.0, 0.0])
    print(f"\nCollision check ({len(model.pairs)} pairs of boxes and the table): "
          f"{per_call_us(lambda: model.touching(free), repeats=repeats):.2f} us with no contact, "
          f"{per_call_us(lambda: model.touching(touching), repeats=repeats):.2f} us with "
          f"{len(model.touching(touching))} pairs in contact; depth of one pair "
          f"{per_call_us(lambda: model.depth(model.touching(touching)[0]), repeats=repeats):.1f} us (a pair's "
          "first contact only)")
    mesh_arm(repeats)
    plants = {
        "idealized (the paper's)": PlantSettings.idealized(),
        "joint stops (enforce)": PlantSettings(joint_limits="enforce", collisions="off"),
        "collision checks (warn)": PlantSettings(joint_limits="off", collisions="warn"),
        "stops and collision checks": PlantSettings(),
    }
    walls = {name: [] for name in plants}
    for _ in range(repeats):
        for name, settings in plants.items():
            plant = build_plant(robot, settings)
            controller = FeedbackLinearization(robot.copy(), make("mpc"))
            walls[name].append(simulate(plant, controller, Step(1.0), 8.0, LoopSettings()).wall_time)
    print("\n| MPC 8 s step, plant | wall [ms] | real-time factor |\n|---|---|---|")
    for name, ws in walls.items():
        w = statistics.median(ws)
        print(f"| {name} | {w * 1e3:.1f} | {8.0 / w:.0f}x |")


def mesh_arm(repeats: int) -> None:
    """One collision check on an arm of meshes (example-robot-data's Kinova at its SRDF start), whose
    links meet the table through their convex hulls (armlaws.sim.model.collision)."""
    from armlaws.sim.model.resolve import resolve

    kinova = resolve("kinova").robot
    model = CollisionModel(kinova, kinova.start[0])
    n_table = sum(p[1] == "table" for p in model.pairs)
    print(f"Collision check on Kinova's meshes ({len(model.pairs)} pairs, {n_table} of them a link's hull "
          f"and the table): {per_call_us(lambda: model.touching(kinova.start[0]), number=200, repeats=repeats):.0f} "
          "us with no contact")


if __name__ == "__main__":
    main()
