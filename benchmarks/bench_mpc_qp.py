"""Constrained MPC (mpc-qp) solve time per control step, every installed qpsolvers backend.

The problem sequence: the ED7220C (4 joints, wrist roll locked), Np = 100,
Nc = 20, a step of (2, -1, 1.5, 1.5) rad from the zero configuration with the
effort limits scaled by 0.3 and actuator saturation, where the torque limit of
the shoulder is active during the rise. One run with the default backend
(proxqp) logs the states; every backend then solves the QP of each logged step
in order (its own warm start), in two modes:

- ``screened`` (the law's default): the closed-form minimiser of eq. (9) when
  it is feasible, else a solve on the near-active rows (ctrl/mpc_qp.py);
- ``full``: the whole QP handed to the solver at every step.

Per step time = building the QP + every solver call of that step. Targets:
median <= 300 us, p99 <= 2 ms (real-time budget: the 5 ms control period).
Each backend runs ``--repeat`` passes and keeps, per step, the fastest (on a
shared machine a pass preempted mid-solve times the scheduler).
Run: ``python benchmarks/bench_mpc_qp.py [--duration S] [--repeat N]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import qpsolvers
from argtypes import count, number

from armlaws.ctrl.mpc_qp import MPCQP, MPCQPSettings
from armlaws.lab.experiment import Experiment, run
from armlaws.sim.perturbations import PlantSettings

AMPLITUDE = (2.0, -1.0, 1.5, 1.5)  # [rad]
EFFORT_SCALE = 0.3  # [1]


def logged_sequence(duration: float):
    """(result, inputs): the reference run and per-step (x, xm, u_prev, r) arrays."""
    exp = Experiment(law="mpc-qp", amplitude=list(AMPLITUDE), duration=duration,
                     effort_scale=EFFORT_SCALE, plant=PlantSettings(saturation=True))
    result = run(exp)
    tr = result.trajectory
    q_prev = np.vstack([tr.q[:1], tr.q[:-1]])
    v_prev = np.vstack([tr.v[:1], tr.v[:-1]])
    u_prev = np.vstack([tr.q[:1], tr.u_c[:-1]])  # u_c starts at q0 (armlaws.ctrl.mpc)
    steps = []
    for k in range(len(tr)):
        x = np.column_stack([tr.q[k] - q_prev[k], tr.v[k] - v_prev[k], tr.q[k]])
        xm = np.column_stack([tr.q[k], tr.v[k]])
        steps.append((x, xm, u_prev[k], tr.q_ref[k]))
    return result, steps


def time_backend(model, solver: str, steps, screening: bool):
    """Per-step wall times [s], solver calls, failures and first moves, for one backend."""
    law = MPCQP(MPCQPSettings(solver=solver, screening=screening), model=model)
    law.reset(steps[0][1][:, 0], steps[0][1][:, 1])
    times, calls, fails, moves = [], [], 0, []
    for x, xm, u_prev, r in steps:
        M, bias = law.dynamics(xm[:, 0], xm[:, 1])
        start = time.perf_counter()
        z, _ = law.solve(x, xm, u_prev, r, M, bias)
        times.append(time.perf_counter() - start)
        calls.append(law.qp_calls)
        fails += z is None
        moves.append(np.full(model.nv, np.nan) if z is None else law.problem.unpack(z)[0][:, 0])
    return np.array(times), np.array(calls), fails, np.array(moves)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=number("s", positive=True, hi=600), default=2.0,
                        help="simulated time [s] (default 2)")
    parser.add_argument("--repeat", type=count(1, 1000), default=3,
                        help="timing passes per backend; per step the fastest is kept (default 3)")
    args = parser.parse_args(argv)
    result, steps = logged_sequence(args.duration)
    model = result.controller.model
    print(f"ED7220C, Np=100, Nc=20, {len(steps)} control steps, effort scale {EFFORT_SCALE}, "
          f"step {AMPLITUDE} rad; backends: {', '.join(qpsolvers.available_solvers)}")
    print(f"reference run (proxqp): qp_failures={result.metrics.get('qp_failures')}, max |tau|/limit = "
          + ", ".join(f"{j['max_abs_torque_Nm'] / j['effort_limit_Nm']:.3f}"
                      for j in result.metrics["joints"].values()))
    ref = None
    print("| backend | mode | median [us] | p99 [us] | max [us] | steps with a QP | "
          "median of those [us] | failures | max abs(du - du_proxqp) [rad] | targets met |")
    print("|" + "---|" * 10)
    for screening in (True, False):
        for solver in sorted(qpsolvers.available_solvers, key=lambda s: (s != "proxqp", s)):
            passes = [time_backend(model, solver, steps, screening)
                      for _ in range(max(1, args.repeat))]
            # per step, the fastest pass: the machine is shared, and a pass
            # preempted mid-solve measures the scheduler, not the solver
            times = np.min([p[0] for p in passes], axis=0)
            _, calls, fails, moves = passes[0]
            if solver == "proxqp" and screening:
                ref = moves
            dev = np.nanmax(np.abs(moves - ref)) if ref is not None else float("nan")
            med, p99 = np.median(times) * 1e6, np.percentile(times, 99) * 1e6
            ok = "yes" if med <= 300 and p99 <= 2000 else "no"
            qp_steps = times[calls > 0]
            qp_med = f"{np.median(qp_steps) * 1e6:.0f}" if qp_steps.size else "-"
            print(f"| {solver} | {'screened' if screening else 'full'} | {med:.0f} | {p99:.0f} | "
                  f"{times.max() * 1e6:.0f} | {qp_steps.size} | {qp_med} | {fails} | {dev:.1e} | "
                  f"{ok} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
