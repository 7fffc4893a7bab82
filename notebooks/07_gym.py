# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 7. Learning on the arm: Gymnasium environments, the paper's laws as baselines
#
# `armlaws.gym` (`pip install "armlaws[gym]"`) puts the arm behind Gymnasium's API: reaching and
# step-tracking tasks whose observation is what the controller reads (encoder counts as q [rad],
# the backward-difference velocity, the reference) and whose action is the auxiliary input u_c of
# eq. (10) (or a joint torque, or the motors' voltage), on the physical plant (joint stops).
# The paper's laws are baseline policies, and the base of a residual action for a learned
# correction.

# %% [markdown]
# On a hosted notebook service (Colab, Binder, Kaggle) the next cell installs armlaws with the
# course's extra; where armlaws is already installed (a local Jupyter, the tests) it does nothing.

# %%
import importlib.util
import subprocess
import sys

if importlib.util.find_spec("armlaws") is None:  # a fresh hosted kernel: install the project first
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "armlaws[notebooks]"], check=True)

# %%
import warnings

import gymnasium
import numpy as np
from gymnasium.utils.env_checker import check_env
from IPython.display import display

import armlaws.gym  # noqa: F401  (registers the environments)
from armlaws.gym.baselines import LawPolicy, ResidualAction
from armlaws.gym.registration import ENVS
from armlaws.gym.vector_env import ArmVectorEnv
from armlaws.viz.notebook import inline

for name in ENVS.names():
    print(name, "-", ENVS.entry(name).help)
print(len(ENVS.names()))  # -> 5

# %% [markdown]
# ## The reaching task
#
# A target within 0.8 rad of q = 0 per joint (inside the limits by 0.1 rad), drawn from the
# episode's seed; success (the episode terminates) when every joint is within 0.02 rad of it and
# slower than 0.05 rad/s, on the true state; 3 s at most (600 steps of 5 ms). The reward is
# `-(|q - q_ref|^2 + 0.01 |q'|^2)` per step, plus 10 on the step that succeeds.

# %%
env = gymnasium.make("armlaws/ED7220C-Reach-v0", render_mode="html")
with warnings.catch_warnings():  # it recommends [-1, 1] spaces: these are in rad and rad/s, unbounded
    warnings.simplefilter("ignore")
    check_env(env.unwrapped, skip_render_check=True)
print(env.observation_space.shape, env.action_space.shape)  # -> (12,) (4,)
obs, info = env.reset(seed=0)
print(obs[8:].round(3))  # -> [ 0.219 -0.446 -0.734 -0.774]

# %% [markdown]
# ## The paper's MPC as a policy
#
# `LawPolicy(env, "mpc")` reads the observation as the controller's view and returns u_c; it keeps
# the law's memory (the MPC's sum of moves), so it is reset with each episode's first observation.

# %%
policy = LawPolicy(env, "mpc")
policy.reset(obs)
total, steps = 0.0, 0
while True:
    obs, reward, terminated, truncated, info = env.step(policy(obs))
    total, steps = total + reward, steps + 1
    if terminated or truncated:
        break
print(terminated, steps, round(info["distance"], 4))  # -> True 288 0.0051
display(inline(env.render()))

# %% [markdown]
# Over 10 seeds, the MPC, the PD and the H-infinity law (the paper's, slow: its rise time is 4 s,
# longer than the episode):

# %%
def success_rate(law, seeds=range(10)):
    policy, reached = LawPolicy(env, law), 0
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        policy.reset(obs)
        terminated = truncated = False
        while not (terminated or truncated):
            obs, _, terminated, truncated, _ = env.step(policy(obs))
        reached += terminated
    return reached


print({law: success_rate(law) for law in ("mpc", "pd", "hinf")})  # -> {'mpc': 10, 'pd': 10, 'hinf': 0}

# %% [markdown]
# ## A residual action
#
# `ResidualAction(env, policy, scale)` makes the agent's action in [-1, 1] per joint a correction
# of the baseline's u_c, at most `scale` rad: an agent starts from the MPC's behaviour. With a zero
# correction it is the MPC, bit for bit:

# %%
residual = ResidualAction(env, LawPolicy(env, "mpc"), scale=0.5)
obs, _ = residual.reset(seed=0)
steps = 0
while True:
    obs, reward, terminated, truncated, info = residual.step(np.zeros(4))
    steps += 1
    if terminated or truncated:
        break
print(terminated, steps)  # -> True 288

# %% [markdown]
# ## Many arms at once
#
# `ArmVectorEnv` (or `gymnasium.make_vec(id, num_envs=N)`) steps N arms as the columns of one
# batch (one physics call per period for all of them), each column equal to its single env bit
# for bit; a column that ends is reset on its next step (Gymnasium's next-step autoreset).

# %%
vec = gymnasium.make_vec("armlaws/ED7220C-Reach-v0", num_envs=64)
obs, _ = vec.reset(seed=0)
ends = 0
for _ in range(300):
    q, v, ref = obs[:, :4], obs[:, 4:8], obs[:, 8:]
    obs, reward, terminated, truncated, info = vec.step(ref + 24.0 * (ref - q) - 7.0 * v)  # a PD
    ends += int(terminated.sum())
print(obs.shape, ends)  # -> (64, 12) 64
single = gymnasium.make("armlaws/ED7220C-Reach-v0").unwrapped
print(np.array_equal(single.reset(seed=5)[0], ArmVectorEnv(8).reset(seed=0)[0][5]))  # -> True

# %% [markdown]
# ## Exercises
#
# 1. Train an agent on `ResidualAction(env, LawPolicy(env, "mpc"), scale=0.5)` with your favourite
#    library (Stable-Baselines3's SAC takes the env as it is): can it beat the MPC's return?
# 2. `ArmVectorEnv(64, task="track")`: the reference steps every second. Compare the MPC and the PD
#    on its reward (a `LawPolicy` per column, or stack the laws yourself).
# 3. Make the action a torque (`armlaws/ED7220C-ReachTorque-v0`): the baseline policy then applies
#    eq. (10) itself. Why is the torque task harder to learn from scratch?
