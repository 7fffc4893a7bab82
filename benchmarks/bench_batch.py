"""Throughput of batched closed-loop rollouts, and a 1,000-point Monte Carlo robustness sweep.

Throughput: arm-seconds simulated per wall-clock second on the paper's 8 s MPC step (ED7220C,
idealized plant, 5 ms control / 1 ms physics, eq. 10 at every physics step), for

- the per-point loop (``armlaws.sim.loop.simulate``, one process);
- a process pool of one worker per core running per-point loops;
- batches of N = 1, 16, 256, 4096 columns (``armlaws.sim.loop.simulate_columns``, the one loop),
  on one thread and on every core the process may use. Each column has its own amplitude and
  encoder-noise seed (the per-column sensor hooks are exercised; the physics runs on the
  compiled step when it is built).

MuJoCo's own batched stepping as a contender (the ``peers`` extra; without it the script says so
in one line): ``mujoco.rollout.rollout`` on the same model (``bench_peers.mujoco_model``: the same
URDF, 1 ms semi-implicit Euler, limits and contacts off), N = 256 columns, OPEN LOOP: no law and no
eq. (10) in it, the torques given ahead as ``qfrc_applied`` (those MuJoCo's own closed loop, the
paper's MPC and eq. (10) from its M and bias, applied at every physics step on 16 steps of 0.5-1.5
rad, tiled: the replay retraces those loops, its end states printed against theirs), on one thread
and on every core; its output buffers are allocated outside its timing. Goal: the closed-loop batch at N = 256 on one
thread at least 1.5x rollout's open-loop throughput per core.

Where the time goes: the batch's cost per arm and physics step against one RNEA plus one ABA per
column (``rneaInParallel`` + ``abaInParallel`` at N = 4096 on one thread, measured in the same run).

"per core" divides by the cores a contender uses (the pool's workers, the batch's threads).
Contenders are interleaved within each repeat.

Monte Carlo: ``armlaws sweep``'s engine (``run_sweep`` on a process pool, ``--batch auto``) on
1,000 points: the paper's 1 rad step under the MPC on the idealized plant, with encoder noise
(5e-4 rad, 5e-3 rad/s) and band-limited torque noise (0.2 N m, 5 Hz) on every joint, each point
its own plant seed (a torque hook: the Python stepper). Target: under 10 s here. The machine's
load is printed with the figures.

Run: python benchmarks/bench_batch.py [--sizes 1,16,256,4096] [--repeats 3] [--points 1000]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pinocchio as pin
from argtypes import count, counts

from armlaws.ctrl import FeedbackLinearization
from armlaws.ctrl.laws import make
from armlaws.lab.batch import default_threads
from armlaws.lab.sweep.executors import open_executor
from armlaws.lab.sweep.run import parse_spec, run_sweep
from armlaws.sim import compiled
from armlaws.sim.loop import LoopSettings, simulate, simulate_columns
from armlaws.sim.model.robot import Robot
from armlaws.sim.perturbations import PlantSettings, build_plant
from armlaws.sim.plant import Plant
from armlaws.sim.references.joint import Step

DURATION = 8.0  # [s]


def single_run(amplitude: float = 1.0) -> float:
    """One per-point 8 s MPC step; its wall time [s]."""
    robot = Robot.from_urdf() if not hasattr(single_run, "robot") else single_run.robot
    single_run.robot = robot
    controller = FeedbackLinearization(robot.copy(), make("mpc"))
    start = time.perf_counter()
    simulate(Plant(robot), controller, Step(amplitude), DURATION, LoopSettings())
    return time.perf_counter() - start


def batch_parts(robot, n: int):
    """A batch of n 8 s MPC steps: amplitudes 0.5-1.5 rad, each column its encoder-noise seed."""
    amplitudes = np.linspace(0.5, 1.5, n)
    plants = [build_plant(robot, PlantSettings.idealized(seed=c, q_noise=5e-4, v_noise=5e-3)) for c in range(n)]
    law = make("mpc")
    controllers = [FeedbackLinearization(robot, law) for _ in range(n)]
    steps = int(round(DURATION / 0.005)) + 1
    t = np.arange(steps) * 0.005
    q_ref = np.stack([Step(float(a)).sample(t, np.zeros(robot.nv)) for a in amplitudes], axis=2)
    return plants, controllers, q_ref


def batch_wall(robot, n: int, threads: int) -> float:
    plants, controllers, q_ref = batch_parts(robot, n)
    return simulate_columns(plants, controllers, q_ref, DURATION, LoopSettings(), threads=threads).wall_time


ROLLOUT_N = 256  # [runs] the batch size at which MuJoCo's rollout is timed
GOAL_VS_ROLLOUT = 1.5  # [1] the closed-loop batch's throughput per core over rollout's open-loop one


MUJOCO_LOOPS = 16  # [runs] distinct closed loops whose torques the rollout replays, tiled to its N columns


def mujoco_closed_loop(model, data, amplitude: float) -> tuple:
    """MuJoCo's own closed loop on the step of ``amplitude`` [rad] (``bench_peers``' Python loop around
    ``mj_step1`` / ``mj_step2``: the paper's MPC at 5 ms, eq. (10) from MuJoCo's M and bias at every
    1 ms step): the torque it applied at every physics step [N m] (steps, nv), and its end state."""
    import mujoco  # the peers extra

    law = make("mpc")
    n, sub = int(round(DURATION / 0.005)) + 1, LoopSettings().substeps
    q_ref = Step(amplitude).sample(np.arange(n) * 0.005, np.zeros(model.nv))
    mujoco.mj_resetData(model, data)
    law.reset(data.qpos.copy(), data.qvel.copy())
    tau = np.empty(((n - 1) * sub, model.nv))
    a, Ma = np.empty(model.nv), np.empty(model.nv)
    for k in range(n - 1):
        u = law.update(k * 0.005, data.qpos.copy(), data.qvel.copy(), q_ref[k])
        for i in range(sub):
            mujoco.mj_step1(model, data)  # positions and velocities: M, bias
            np.subtract(u, data.qvel, out=a)
            np.subtract(a, data.qpos, out=a)
            mujoco.mj_mulM(model, data, Ma, a)
            np.add(Ma, data.qfrc_bias, out=data.qfrc_applied)  # eq. (10)
            tau[k * sub + i] = data.qfrc_applied
            mujoco.mj_step2(model, data)  # acceleration, semi-implicit Euler
    return tau, np.concatenate([data.qpos, data.qvel])


def rollout_parts(n: int):
    """``(model, data, initial states, torques, end states)`` for ``mujoco.rollout`` on MuJoCo's model
    of the same URDF: torques [N m] (n, steps, nv), the ones MuJoCo's own closed loops applied on
    ``MUJOCO_LOOPS`` steps of 0.5-1.5 rad (``mujoco_closed_loop``), tiled to n columns, so that the
    open-loop replay retraces those loops; None without MuJoCo."""
    try:
        import mujoco  # the peers extra
        from bench_peers import Job, mujoco_model
    except ImportError:
        return None
    model, data = mujoco_model(Job())
    loops = [mujoco_closed_loop(model, data, a) for a in np.linspace(0.5, 1.5, MUJOCO_LOOPS)]
    tau = np.stack([loops[c % MUJOCO_LOOPS][0] for c in range(n)])
    ends = np.stack([loops[c % MUJOCO_LOOPS][1] for c in range(n)])
    mujoco.mj_resetData(model, data)
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, full))
    mujoco.mj_getState(model, data, state, full)  # at rest at q = 0, as every column starts
    return model, data, np.tile(state, (n, 1)), tau, ends


def rollout_wall(parts, threads: int, out=None) -> float:
    """Wall time [s] of one open-loop ``mujoco.rollout`` of every column on ``threads`` threads;
    its states into ``out`` (n, steps, nstate) if given."""
    import mujoco  # the peers extra
    from mujoco import rollout

    model, data, states, tau, _ = parts
    datas = data if threads == 1 else [mujoco.MjData(model) for _ in range(threads)]
    if out is None:
        out = np.empty((tau.shape[0], tau.shape[1], states.shape[1]))  # allocated outside the timing
    start = time.perf_counter()
    rollout.rollout(model, datas, states, tau, control_spec=mujoco.mjtState.mjSTATE_QFRC_APPLIED, state=out)
    return time.perf_counter() - start


def rollout_replay_gap(parts) -> float:
    """max |replay - closed loop| [rad, rad/s] of the end states: the open-loop rollout (run once,
    untimed) against the MuJoCo closed loops whose torques it was given."""
    model, _, states, tau, ends = parts
    out = np.empty((tau.shape[0], tau.shape[1], states.shape[1]))
    rollout_wall(parts, 1, out)
    nv = model.nv
    return float(np.max(np.abs(out[:, -1, 1:1 + 2 * nv] - ends)))


def dynamics_cost(robot, n: int = 4096, repeats: int = 20) -> float:
    """[us] of one RNEA plus one ABA per column, Pinocchio's parallel calls on one thread."""
    pool = pin.ModelPool(robot.model, 1)
    rng = np.random.default_rng(0)
    q, v, a = (np.asfortranarray(rng.uniform(-1, 1, (robot.nv, n))) for _ in range(3))
    out = np.empty((robot.nv, n), order="F")
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        pin.rneaInParallel(1, pool, q, v, a, out)
        pin.abaInParallel(1, pool, q, v, out, a)
        times.append(time.perf_counter() - start)
    return statistics.median(times) / n * 1e6


def pool_wall(workers: int, runs: int) -> float:
    """Wall time [s] of ``runs`` per-point loops on a pool of ``workers`` (started beforehand)."""
    with ProcessPoolExecutor(workers) as pool:
        list(pool.map(single_run, [1.0] * workers))  # start and warm the workers
        start = time.perf_counter()
        list(pool.map(single_run, np.linspace(0.5, 1.5, runs).tolist()))
        return time.perf_counter() - start


def monte_carlo_spec(points: int):
    return parse_spec({
        "name": "monte-carlo",
        "base": {"law": "mpc", "reference": "step", "duration": DURATION,
                 "plant": {"joint_limits": "off", "collisions": "off", "q_noise": 5e-4, "v_noise": 5e-3,
                           "disturbances": [{"kind": "noise", "joints": [], "start": 0.0, "duration": DURATION,
                                             "magnitude": 0.2, "bandwidth": 5.0}]}},
        "random": {"draws": points, "seed": 0, "plant.seed": {"integers": [0, 1_000_000]}},
    })


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} CPUs"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=counts(1, 65536, "runs"), default="1,16,256,4096",
                        help="batch sizes N (default 1,16,256,4096)")
    parser.add_argument("--repeats", type=count(1, 1000), default=3, help="interleaved repeats (default 3)")
    parser.add_argument("--points", type=count(0, 100_000), default=1000,
                        help="Monte Carlo points (default 1000); 0 skips it")
    args = parser.parse_args(argv)
    sizes = args.sizes
    cores = default_threads()
    robot = Robot.from_urdf()
    print(f"paper's 8 s MPC step on the ED7220C, idealized plant; {cores} cores this process may use")
    print(f"the per-point loop's hot path: {compiled.status()}")
    print(f"before: {load()}\n")
    pool_runs = 4 * cores
    thread_counts = sorted({1, cores})
    walls = {"per-point loop": [], f"process pool, {cores} workers": []}
    walls.update({(n, k): [] for n in sizes for k in thread_counts})
    parts = rollout_parts(ROLLOUT_N)
    if parts is None:
        print("MuJoCo is not installed (pip install \".[peers]\"): its rollout is not timed\n")
    else:
        import mujoco  # the peers extra

        print(f"MuJoCo {mujoco.__version__}: rollout open loop on the same model, N = {ROLLOUT_N}, the torques of "
              f"{MUJOCO_LOOPS} of MuJoCo's own closed loops tiled; its end states differ from those loops' by "
              f"{rollout_replay_gap(parts):.1e} at most\n")
        walls.update({("rollout", k): [] for k in thread_counts})
    for _ in range(args.repeats):
        # the per-point loop is timed beside every contender: this machine's speed changes for
        # seconds at a time, and a batch of 4,096 takes a minute
        walls["per-point loop"].append(single_run())
        walls[f"process pool, {cores} workers"].append(pool_wall(cores, pool_runs) / pool_runs)
        for n in sizes:
            for k in thread_counts:
                walls["per-point loop"].append(single_run())
                walls[(n, k)].append(batch_wall(robot, n, k) / n)
        if parts is not None:
            for k in thread_counts:
                walls["per-point loop"].append(single_run())
                walls[("rollout", k)].append(rollout_wall(parts, k) / ROLLOUT_N)
    single = statistics.median(walls["per-point loop"])
    base = DURATION / single
    print("| contender | cores | arm-s per wall-s | per core | per core / per-point loop |\n|---|---|---|---|---|")
    rows = [("per-point loop", 1, walls["per-point loop"]),
            (f"process pool, {cores} workers", cores, walls[f"process pool, {cores} workers"])]
    rows += [(f"batch N = {n}, {k} thread{'s' if k != 1 else ''}", k, walls[(n, k)]) for n in sizes
             for k in thread_counts]
    if parts is not None:
        rows += [(f"MuJoCo rollout N = {ROLLOUT_N}, OPEN LOOP (torques given, no law), {k} "
                  f"thread{'s' if k != 1 else ''}", k, walls[("rollout", k)]) for k in thread_counts]
    per_core_256 = []
    for name, used, w in rows:
        rate = DURATION / statistics.median(w)
        print(f"| {name} | {used} | {rate:.0f} | {rate / used:.0f} | {rate / used / base:.2f} |")
        if name.startswith("batch N = ") and int(name.split()[3].rstrip(",")) >= 256:
            per_core_256.append(rate / used / base)
    if per_core_256:
        best = max(per_core_256)
        print(f"\nper core at N >= 256: {best:.2f}x the per-point loop")
    if parts is not None and ROLLOUT_N in sizes:
        ours = DURATION / statistics.median(walls[(ROLLOUT_N, 1)])
        for k in thread_counts:
            theirs = DURATION / statistics.median(walls[("rollout", k)]) / k
            ratio = ours / theirs
            verdict = "met" if ratio >= GOAL_VS_ROLLOUT else f"not met, by {GOAL_VS_ROLLOUT - ratio:.2f}"
            print(f"closed-loop batch N = {ROLLOUT_N}, 1 thread, per core / MuJoCo's open-loop rollout on {k} "
                  f"thread{'s' if k != 1 else ''}, per core: {ratio:.2f}x (goal at least {GOAL_VS_ROLLOUT:g}x: "
                  f"{verdict})")
    big = max(sizes)
    arm_step = statistics.median(walls[(big, 1)]) / (DURATION / 0.001) * 1e6  # [us] per arm and physics step
    bound = dynamics_cost(robot)
    print(f"where the time goes at N = {big}, 1 thread: {arm_step:.2f} us per arm and physics step (the law, "
          f"eq. 10, the plant and the log included), against {bound:.2f} us for one RNEA + one ABA per column "
          f"(rneaInParallel + abaInParallel, N = 4096, 1 thread): {arm_step / bound:.2f}x")

    if args.points:
        spec = monte_carlo_spec(args.points)
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            with open_executor(cores) as executor:
                records = run_sweep(spec, out, executor, batch=256, threads=1, workers=cores)
            wall = time.perf_counter() - start
        ok = sum(r["status"] == "ok" for r in records)
        print(f"\nMonte Carlo: {args.points} points (8 s MPC steps, encoder noise and torque-noise seeds), "
              f"{cores} workers, batches of up to 256 (at least one per worker), 1 thread each: {wall:.1f} s, {ok} ok "
              f"(target under 10 s: {'met' if wall < 10 else 'not met'}); "
              f"{args.points * DURATION / wall:.0f} arm-s per wall-s")
    print(f"\nafter: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
