"""The vector environment: each of its columns is its single environment bit for bit, through
resets (next-step autoreset, as Gymnasium 1.x defines it)."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import armlaws.gym  # noqa: F401  (registers the environments)
from armlaws.core.errors import ConfigError
from armlaws.gym.arm_env import ArmEnv
from armlaws.gym.vector_env import ArmVectorEnv


def actions_for(obs, nv, noise):
    """A PD on the observation plus noise: on the even columns the PD of armlaws.ctrl.pd (wn = 5
    rad/s), which reaches its target (terminated); on the odd ones a PD too slow to settle within
    the episode (truncated): both kinds of reset happen."""
    q, v, ref = obs[..., :nv], obs[..., nv:2 * nv], obs[..., 2 * nv:]
    kp = np.where(np.arange(obs.shape[0]) % 2, 0.5, 24.0)[:, None]
    return ref + kp * (ref - q) - 7.0 * v + noise


def run_singles(n, steps, seed, settings, noises):
    """``n`` single envs driven as a next-step autoreset vector env would drive them."""
    envs = [ArmEnv(**settings) for _ in range(n)]
    obs = np.stack([env.reset(seed=seed + i)[0] for i, env in enumerate(envs)])
    nv = envs[0].columns.nv
    pending = np.zeros(n, dtype=bool)
    log = [(obs.copy(), np.zeros(n), pending.copy(), pending.copy())]
    for k in range(steps):
        actions = actions_for(obs, nv, noises[k])
        rewards, terms, truncs = np.zeros(n), np.zeros(n, bool), np.zeros(n, bool)
        for i, env in enumerate(envs):
            if pending[i]:
                obs[i], _ = env.reset()
            else:
                obs[i], rewards[i], terms[i], truncs[i], _ = env.step(actions[i])
        pending = terms | truncs
        log.append((obs.copy(), rewards, terms, truncs))
    return log


def run_vector(n, steps, seed, settings, noises):
    env = ArmVectorEnv(n, **settings)
    obs, _ = env.reset(seed=seed)
    nv = env.columns.nv
    log = [(obs.copy(), np.zeros(n), np.zeros(n, bool), np.zeros(n, bool))]
    for k in range(steps):
        obs, rewards, terms, truncs, _ = env.step(actions_for(obs, nv, noises[k]))
        log.append((obs.copy(), rewards.copy(), terms.copy(), truncs.copy()))
    return log


@pytest.mark.parametrize("n, steps, settings", [
    (64, 1000, {"episode_steps": 300}),  # the default env: u_c, counts, eq. (10) at the sample
    (8, 300, {"episode_steps": 120, "action": "torque"}),
    (8, 300, {"episode_steps": 120, "saturation": True}),  # the compiled step's clip (its one torque hook)
    (8, 300, {"episode_steps": 120, "action": "voltage"}),  # the motors' forward model per physics step
    (8, 300, {"episode_steps": 120, "sensor": "state", "linearize_at": "physics", "task": "track"}),
])
def test_a_vector_env_equals_its_single_envs_bit_for_bit(n, steps, settings):
    noises = np.random.default_rng(0).normal(0.0, 0.02, (steps, n, 4))
    if settings.get("action") == "torque":
        noises *= 10.0  # [N m]
    single = run_singles(n, steps, 100, settings, noises)
    vector = run_vector(n, steps, 100, settings, noises)
    for k, (a, b) in enumerate(zip(single, vector, strict=True)):
        for name, x, y in zip(("obs", "reward", "terminated", "truncated"), a, b, strict=True):
            assert np.array_equal(x, y), f"step {k}: {name} differs"
    ends = sum(int((t | u).sum()) for _, _, t, u in vector)
    if n == 64:
        successes = sum(int(t.sum()) for _, _, t, _ in vector)
        truncations = sum(int(u.sum()) for _, _, _, u in vector)
        assert successes > 64 and truncations > 64  # resets of both kinds, in every column on average
    assert ends > n


def test_next_step_autoreset_returns_the_first_observation_with_no_reward():
    env = ArmVectorEnv(2, episode_steps=3)
    obs0, _ = env.reset(seed=1)
    hold = obs0[:, 8:]
    for _ in range(3):
        obs, reward, terminated, truncated, _ = env.step(hold)
    assert truncated.all() and not terminated.any()
    obs, reward, terminated, truncated, info = env.step(np.full((2, 4), 99.0))  # ignored: a reset step
    assert np.array_equal(reward, [0.0, 0.0]) and not (terminated | truncated).any()
    assert np.array_equal(obs[:, :8], np.zeros((2, 8)))  # at rest at the start again
    assert not np.array_equal(obs[:, 8:], obs0[:, 8:])  # a new target from each column's generator
    assert info["_success"].all()


def test_make_vec_builds_the_column_env():
    env = gymnasium.make_vec("armlaws/ED7220C-Reach-v0", num_envs=3)
    assert isinstance(env.unwrapped, ArmVectorEnv) and env.num_envs == 3
    obs, _ = env.reset(seed=0)
    assert obs.shape == (3, 12) and env.action_space.shape == (3, 4)
    assert env.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP


def test_a_reset_mask_resets_those_columns_only():
    env = ArmVectorEnv(3)
    obs, _ = env.reset(seed=0)
    moved, *_ = env.step(obs[:, 8:])
    again, _ = env.reset(seed=[10, 11, 12], options={"reset_mask": np.array([False, True, False])})
    assert np.array_equal(again[[0, 2]], moved[[0, 2]])
    assert np.array_equal(again[1], ArmEnv().reset(seed=11)[0])


@pytest.mark.parametrize("make, match", [
    (lambda: ArmVectorEnv(0), r"n=0 must be a whole number of arms >= 1"),
    (lambda: ArmVectorEnv(2).reset(seed=[1, 2, 3]), r"seed has 3 values; expected one per environment \(2\)"),
    (lambda: ArmVectorEnv(2).step(np.zeros((2, 4))), r"step\(\) before reset\(\)"),
    (lambda: ArmVectorEnv(2).reset(options={"reset_mask": np.array([True, False])}),
     r"the first reset\(\) must reset every environment"),
])
def test_bad_input_to_the_vector_env(make, match):
    with pytest.raises(ConfigError, match=match):
        make()
