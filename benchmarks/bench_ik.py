"""Inverse-kinematics cost on the 5-joint ED7220C: closed form (eq. 2) against damped least squares.

Prints the median time per pose over random reachable poses (configurations
uniform within the joint limits, seeded):

- analytic: ``armlaws.sim.kinematics.analytic.inverse`` for one branch (position, pitch, roll);
- analytic, all branches: ``armlaws.sim.kinematics.analytic.branches`` (four attempts);
- numeric: ``armlaws.sim.kinematics.numeric_ik.NumericIK.solve`` of the 6-D tool placement, from a warm
  start (the solution plus 0.1 rad std noise, as when tracking a path), from
  a start 0.5 rad (std) off, and cold from the neutral configuration (with
  the solver's restarts); with the median iterations and the share converged;
- conversion of the 2 s line of ``armlaws.sim.references.tasks`` (401 samples, IK and
  Jacobian-derived q', q'').

Targets of issue 7: analytic under 20 us, numeric under 1 ms per pose.

Run: python benchmarks/bench_ik.py [--poses N]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from argtypes import count

from armlaws.core.errors import IKNotConverged
from armlaws.sim.kinematics import analytic as K
from armlaws.sim.kinematics.numeric_ik import NumericIK
from armlaws.sim.model.robot import Robot
from armlaws.sim.references import tasks


def timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=count(1, 1_000_000), default=2000, help="random poses (default 2000)")
    args = parser.parse_args(argv)
    robot = Robot.from_urdf(locked=())
    kin = K.RobotKinematics(robot)
    g = kin.geometry
    rng = np.random.default_rng(0)
    qs = rng.uniform(g.lower, g.upper, (args.poses, 5))
    poses = [K.forward(g, q) for q in qs]
    branch = [kin.branch(q) for q in qs]
    targets = [robot.frame_placement(q) for q in qs]

    one = [timed(lambda p=p, b=b: K.inverse(g, p.position, p.pitch, p.roll, *b))
           for p, b in zip(poses, branch, strict=True)]
    every = [timed(lambda p=p: K.branches(g, p.position, p.pitch, p.roll)) for p in poses]
    print(f"ED7220C, 5 joints; {args.poses} random reachable poses; medians\n")
    print("| method | per pose [us] | iterations | converged |\n|---|---|---|---|")
    print(f"| analytic, one branch | {statistics.median(one) * 1e6:.1f} | - | 100 % |")
    print(f"| analytic, all four branches | {statistics.median(every) * 1e6:.1f} | - | 100 % |")

    ik = NumericIK(robot)
    for label, noise in (("warm start (0.1 rad off)", 0.1), ("start 0.5 rad off", 0.5), ("cold start (q = 0)", None)):
        times, iters, ok = [], [], 0
        for q, T in zip(qs, targets, strict=True):
            q0 = None if noise is None else np.clip(q + rng.normal(0, noise, 5), g.lower, g.upper)
            start = time.perf_counter()
            try:
                iters.append(ik.solve(T, q0).iterations)
                ok += 1
            except IKNotConverged:
                pass
            times.append(time.perf_counter() - start)
        print(f"| numeric, {label} | {statistics.median(times) * 1e6:.0f} | "
              f"{statistics.median(iters):.0f} | {100 * ok / len(qs):.1f} % |")

    four = Robot.from_urdf()
    walls = [timed(lambda: tasks.make("line", four)) for _ in range(5)]
    print(f"\n2 s line -> 401 joint samples with q', q'' (analytic, 4 joints): "
          f"{statistics.median(walls) * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
