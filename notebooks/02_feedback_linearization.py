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
# # 2. Feedback linearization, eq. (10)
#
# The paper's controllers are two-stage. An **auxiliary law** chooses a signal u_c per joint;
# **feedback linearization** turns it into torque with the arm's own model:
#
#     tau = M(q) (u_c - q' - q) + g(q) + V(q, q')            eq. (10)
#
# Put into eq. (6), `M q'' + V + g = tau`, it leaves every joint obeying the same linear system,
# `q'' + q' + q = u_c`: the transfer function `1 / (s^2 + s + 1)` on which the MPC and the
# H-infinity law are designed (notebooks 3 and 4).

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
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import display

import armlaws
from armlaws.sim.loop import LoopSettings
from armlaws.viz.html_export import replay_html
from armlaws.viz.notebook import inline

robot = armlaws.Robot.from_urdf()

# %% [markdown]
# ## Every joint the same second-order system
#
# With the auxiliary law `u_c = q_ref` (a PD with both gains 0), each joint's 1 rad step is the
# step response of `1 / (s^2 + s + 1)`: omega_n = 1 rad/s, zeta = 0.5, an overshoot of
# `exp(-pi zeta / sqrt(1 - zeta^2))` = 16.3 % at `t_p = pi / sqrt(1 - zeta^2)` = 3.63 s, whatever
# the joint's inertia and gravity load. The paper's plant (`plant="paper"`: the joints pass their
# limits) and eq. (10) at every 1 ms physics step:

# %%
law = armlaws.PD(armlaws.PDSettings(kp=0.0, kd=0.0))  # u_c = q_ref
controller = armlaws.FeedbackLinearization(robot.copy(), law)  # eq. (10) around it
run = armlaws.simulate(robot, controller, armlaws.Step(1.0), duration=8.0, plant="paper")
traj = run.trajectory
metrics = [armlaws.step_metrics(traj.t, traj.q[:, j], 1.0) for j in range(robot.nv)]
print([round(m["overshoot_pct"], 2) for m in metrics])  # -> [16.29, 16.29, 16.29, 16.29]
print([m["peak_time_s"] for m in metrics])  # -> [3.625, 3.625, 3.625, 3.625]
zeta = 0.5
print(round(100 * np.exp(-np.pi * zeta / np.sqrt(1 - zeta**2)), 2))  # -> 16.3

# %% [markdown]
# The four joints print the same figures, to the digit. The closed form, sampled every 5 ms,
# lies on top of the four joints:

# %%
t = traj.t
wd = np.sqrt(1 - zeta**2)
closed = 1 - np.exp(-zeta * t) * (np.cos(wd * t) + zeta / wd * np.sin(wd * t))
fig, ax = plt.subplots(figsize=(7, 3))
for j, name in enumerate(robot.joint_names):
    ax.plot(t, traj.q[:, j], label=name)
ax.plot(t, closed, "k--", label="1 / (s^2 + s + 1)")
ax.set(xlabel="t [s]", ylabel="q [rad]", title="1 rad steps under eq. (10), u_c = q_ref")
ax.legend()
plt.show()
print(float(np.abs(traj.q - closed[:, None]).max()) < 2e-3)  # -> True

# %% [markdown]
# The small difference from the closed form is the zero-order hold of u_c over the 5 ms period
# against a continuous step. The torque eq. (10) asks for differs joint by joint (inertia,
# gravity); the motion does not. The run in 3D (solid: the arm; transparent blue: the reference):

# %%
display(inline(replay_html(robot, traj, fps=15, caption="eq. (10), u_c = q_ref: 1 rad steps")))

# %% [markdown]
# ## Where eq. (10) is evaluated
#
# The paper's Simulink plant and linearization run in continuous time. A digital controller
# computes the torque at the sample and holds it for the period (`linearize_at="control"`):
# within 5 ms inertia and gravity change, the joints couple, and the light wrist pitch departs
# the most from 16.3 %:

# %%
held = armlaws.simulate(robot, controller, armlaws.Step(1.0), duration=8.0, plant="paper",
                        settings=LoopSettings(linearize_at="control"))
overshoots = [armlaws.step_metrics(held.trajectory.t, held.trajectory.q[:, j], 1.0)["overshoot_pct"]
              for j in range(robot.nv)]
print(np.round(overshoots, 1))  # -> [16.1 17.3 10.1 27.5]

# %% [markdown]
# ## Exercises
#
# 1. Give the controller a wrong model: `model = robot.copy()` with the elbow link's mass
#    doubled (`model.model.inertias[3].mass *= 2`). Which joints leave the 16.3 % response?
# 2. Replace `u_c = q_ref` by the PD of `armlaws.PD()` (kp = 24, kd = 7): check omega_n = 5 rad/s
#    and zeta = 0.8 from the step metrics (overshoot 1.5 %).
# 3. With `linearize_at="control"`, shorten the control period to 1 ms
#    (`LoopSettings(control_period=0.001, linearize_at="control")`): how close do the four joints
#    come back to 16.3 %?
