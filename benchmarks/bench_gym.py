"""Environment steps per second per core: armlaws.gym against a Gymnasium wrapper of the same
task on MuJoCo's Python API.

The task: ``armlaws/ED7220C-Reach-v0``'s (the ED7220C, wrist roll locked; a target within 0.8 rad
of q = 0 per joint; the action u_c of eq. (10), its torque computed at the sample from what the
controller reads and held over the 5 ms period; the encoder counts of the robot's parameter file
and the backward-difference velocity; 1 ms semi-implicit Euler; joint limits on, contacts off;
the reward and success of ``armlaws.gym.tasks``). Every env is driven by the same numpy PD on its
observations (``u_c = r + 24 (r - q) - 7 v``), reset when an episode ends.

- armlaws: ``ArmEnv`` (N = 1) and ``ArmVectorEnv`` (N columns, one thread), on the stepper
  ``armlaws.sim.compiled.status()`` names, and on the Python stepper
  (``ARMLAWS_COMPILED_STEP=off``).
- MuJoCo: the same URDF (``bench_peers.fixed_urdf``), a ``gymnasium.Env`` written as a user
  would: eq. (10) by ``mj_inverse`` on a second model without limits (the controller's), at the
  measured state; ``mj_step(m, d, 5)`` with the torque in ``qfrc_applied``; MuJoCo's joint limits
  (soft constraints: its nearest equivalent of the stops). N = 1 as it is, N > 1 through
  ``gymnasium.vector.SyncVectorEnv`` (Gymnasium's way of batching a CPU env; MuJoCo's Python API
  has no batched step for a closed loop).

All on one core (one thread each); medians over repeats, contenders interleaved. The goal: the
vector env at least 3x MuJoCo's best steps per second per core.

Run: pip install ".[gym,peers]"; python benchmarks/bench_gym.py [--repeats 5] [--sizes 1,256]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from importlib import metadata

import gymnasium
import numpy as np
from argtypes import count, counts
from bench_peers import fixed_urdf

from armlaws.gym.arm_env import ArmEnv
from armlaws.gym.vector_env import ArmVectorEnv
from armlaws.sim import compiled
from armlaws.sim.model.robot import Robot

COLUMN_STEPS = 60_000  # env steps per timed run (all columns together)
GOAL = 3.0  # the vector env's steps/s over MuJoCo's best, per core


def pd(obs, nv):
    """The policy of every contender: a PD on the observation (armlaws.ctrl.pd's gains)."""
    q, v, r = obs[..., :nv], obs[..., nv:2 * nv], obs[..., 2 * nv:]
    return r + 24.0 * (r - q) - 7.0 * v


class MujocoReach(gymnasium.Env):
    """The reach task on MuJoCo (module docstring); rewards and targets as ``armlaws.gym.tasks``."""

    def __init__(self, settings, counts_per_rad):
        import mujoco  # the peers extra

        self.mujoco = mujoco
        self.s = settings
        robot = Robot.from_urdf()
        xml = fixed_urdf(robot)
        self.m = mujoco.MjModel.from_xml_string(xml)
        self.m.opt.timestep = settings.physics_dt
        self.m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER  # semi-implicit Euler
        self.m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        self.m.jnt_limited[:] = 1
        self.m.jnt_range[:] = np.stack([robot.limits.lower, robot.limits.upper], axis=1)
        self.mc = mujoco.MjModel.from_xml_string(xml)  # the controller's model: no limits, no contact
        self.mc.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_LIMIT)
        self.d, self.dc = mujoco.MjData(self.m), mujoco.MjData(self.mc)
        self.nv = nv = self.m.nv
        self.c = np.asarray(counts_per_rad, float)
        self.lower, self.upper = robot.limits.lower.copy(), robot.limits.upper.copy()
        low, high = self.lower - settings.action_margin, self.upper + settings.action_margin
        self.action_space = gymnasium.spaces.Box(low, high, dtype=np.float64)
        self.observation_space = gymnasium.spaces.Box(-np.inf, np.inf, shape=(3 * nv,), dtype=np.float64)
        self.sub = round(settings.control_period / settings.physics_dt)

    def _obs(self):
        return np.concatenate((self.q_meas, self.v_hat, self.target))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        s, mj = self.s, self.mujoco
        mj.mj_resetData(self.m, self.d)
        q0 = np.zeros(self.nv)
        lo = np.maximum(self.lower + s.margin, q0 - s.reach)
        hi = np.minimum(self.upper - s.margin, q0 + s.reach)
        self.target = lo + (hi - lo) * self.np_random.random((1, self.nv))[0]
        self.q_meas, self.v_hat, self.k = q0, np.zeros(self.nv), 0
        return self._obs(), {}

    def step(self, action):
        s, mj, d, dc = self.s, self.mujoco, self.d, self.dc
        u = np.clip(action, self.action_space.low, self.action_space.high)
        dc.qpos[:], dc.qvel[:] = self.q_meas, self.v_hat
        dc.qacc[:] = u - self.v_hat - self.q_meas
        mj.mj_inverse(self.mc, dc)  # eq. (10): M a + bias at what the controller reads
        d.qfrc_applied[:] = dc.qfrc_inverse
        mj.mj_step(self.m, d, self.sub)
        q, v = d.qpos, d.qvel
        q_meas = np.round(self.c * q) / self.c  # the encoder
        self.v_hat = (q_meas - self.q_meas) / s.control_period
        self.q_meas = q_meas
        self.k += 1
        e = q - self.target
        reward = -(e @ e + s.velocity_weight * (v @ v))
        done = bool(np.all(np.abs(e) < s.position_tolerance) and np.all(np.abs(v) < s.velocity_tolerance))
        return self._obs(), reward + s.success_bonus * done, done, not done and self.k >= s.episode_steps, {}


def drive_single(env, steps: int) -> tuple:
    """(wall time [s], episodes reached) of ``steps`` env steps under the PD, resetting at ends."""
    nv = env.action_space.shape[0]
    obs, _ = env.reset(seed=0)
    reached = 0
    start = time.perf_counter()
    for _ in range(steps):
        obs, _, terminated, truncated, _ = env.step(pd(obs, nv))
        if terminated or truncated:
            reached += terminated
            obs, _ = env.reset()
    return time.perf_counter() - start, reached


def drive_vector(env, steps: int) -> tuple:
    """The same for a vector env (its next-step autoreset)."""
    nv = env.single_action_space.shape[0]
    obs, _ = env.reset(seed=0)
    reached = 0
    start = time.perf_counter()
    for _ in range(steps):
        obs, _, terminated, _, _ = env.step(pd(obs, nv))
        reached += int(terminated.sum())
    return time.perf_counter() - start, reached


def contenders(sizes) -> dict:
    """name -> (number of envs, run() -> (wall [s], reached), the env's column steps per run)."""
    reach = ArmEnv()
    settings, c = reach.settings, reach.columns.counts_per_rad
    out = {}
    for n in sizes:
        steps = max(1, COLUMN_STEPS // n)
        if n == 1:
            out["armlaws ArmEnv"] = (1, lambda e=reach, s=steps: drive_single(e, s), steps)
            mj = MujocoReach(settings, c)
            out["MuJoCo env"] = (1, lambda e=mj, s=steps: drive_single(e, s), steps)
        else:
            vec = ArmVectorEnv(n)
            out[f"armlaws ArmVectorEnv N={n}"] = (n, lambda e=vec, s=steps: drive_vector(e, s), steps * n)
            sync = gymnasium.vector.SyncVectorEnv([lambda: MujocoReach(settings, c) for _ in range(n)],
                                                  autoreset_mode=gymnasium.vector.AutoresetMode.NEXT_STEP)
            out[f"MuJoCo SyncVectorEnv N={n}"] = (n, lambda e=sync, s=steps: drive_vector(e, s), steps * n)
    return out


def python_stepper(sizes) -> dict:
    """armlaws' contenders built with the Python stepper (the stepper is chosen at construction)."""
    before = os.environ.get(compiled.VARIABLE)
    os.environ[compiled.VARIABLE] = "off"
    try:
        out = {}
        for n in sizes:
            steps = max(1, COLUMN_STEPS // n)
            if n == 1:
                env = ArmEnv()
                out["armlaws ArmEnv (Python stepper)"] = (1, lambda e=env, s=steps: drive_single(e, s), steps)
            else:
                vec = ArmVectorEnv(n)
                out[f"armlaws ArmVectorEnv N={n} (Python stepper)"] = (
                    n, lambda e=vec, s=steps: drive_vector(e, s), steps * n)
        return out
    finally:
        if before is None:
            del os.environ[compiled.VARIABLE]
        else:
            os.environ[compiled.VARIABLE] = before


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="bench_gym.py", description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=count(1, 1000), default=5, help="timed runs per contender (default 5)")
    parser.add_argument("--sizes", type=counts(1, 4096, "envs"), default=[1, 256],
                        help="numbers of envs, comma-separated (default 1,256)")
    args = parser.parse_args(argv)
    import mujoco  # the peers extra

    print(f"armlaws {metadata.version('armlaws')}, gymnasium {gymnasium.__version__}, mujoco {mujoco.__version__}, "
          f"Python {sys.version.split()[0]}; one thread each")
    print(f"armlaws stepper: {compiled.status()}")
    runs = {**contenders(args.sizes), **python_stepper(args.sizes)}
    figures = {name: [] for name in runs}
    reached = {}
    for _ in range(args.repeats):
        for name, (_, run, steps) in runs.items():  # interleaved within each repeat
            wall, ok = run()
            figures[name].append(steps / wall)
            reached[name] = ok
    print(f"\n{'contender':<44} {'steps/s per core':>18} {'min-max':>21} {'targets reached':>16}")
    for name, values in figures.items():
        print(f"{name:<44} {statistics.median(values):>18,.0f} {min(values):>10,.0f}-{max(values):<10,.0f} "
              f"{reached[name]:>16}")
    best_mujoco = max(statistics.median(v) for k, v in figures.items() if k.startswith("MuJoCo"))
    for name, values in figures.items():
        if name.startswith("armlaws ArmVectorEnv") and "Python" not in name:
            ratio = statistics.median(values) / best_mujoco
            verdict = "met" if ratio >= GOAL else f"missed by {GOAL - ratio:.2f}x"
            print(f"\ngoal: {name} at least {GOAL:g}x MuJoCo's best per core ({best_mujoco:,.0f} steps/s): "
                  f"{ratio:.2f}x, {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
