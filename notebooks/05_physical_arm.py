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
# # 5. The physical arm and the controller's view
#
# The paper's plant is ideal: the joints pass their limits, the links pass through each other,
# the controller knows q and q' exactly and acts at once. The arm as modelled (`plant="physical"`,
# the default) has hard joint stops and reports collisions; its controller reads encoder counts
# (no velocity sensor), estimates q', and its commands arrive late.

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
import numpy as np
from IPython.display import display

import armlaws
from armlaws.ctrl.estimators.registry import ESTIMATORS
from armlaws.ctrl.estimators.registry import make as make_estimator
from armlaws.sim.loop import LoopSettings
from armlaws.viz.html_export import replay_html
from armlaws.viz.notebook import inline

# %% [markdown]
# ## Stops and contacts
#
# The paper's MPC and its 1 rad step on every joint, on the physical arm: the shoulder may go
# only 35 degrees (0.611 rad) down, so it ends at its stop; the stop's impulse couples into the
# elbow, which overshoots far more than the paper's 7.8 %. Collisions are reported, not felt.

# %%
physical = armlaws.run(armlaws.Experiment(law="mpc", duration=3.0))
for line in physical.events[1:]:
    print(line)
joints = physical.metrics["joints"]
print(joints["shoulder"]["overshoot_pct"], round(joints["elbow"]["overshoot_pct"], 1))  # -> 0.0 53.6
stop = physical.events[0]
print(stop)  # -> shoulder reached its upper limit 0.6109 rad at t=0.401 s (stopped there, joint limits enforced)

# %%
display(inline(replay_html(physical.robot, physical.trajectory, fps=20,
                           caption="the MPC on the physical arm: the shoulder ends at its 35 degree stop")))

# %% [markdown]
# ## Encoder counts and velocity estimates
#
# The ED7220C's optical encoders give whole counts; `urdf/ed7220c.toml`'s `[encoders]` table
# estimates their counts per radian. One count is a position quantum of 1 / c rad; differenced
# over one 5 ms period it is a velocity step of 1 / (c T): 0.096 rad/s on the shoulder.

# %%
c = np.array([2758.6, 2087.2, 2521.0, 1090.0])  # [counts/rad], [encoders] of urdf/ed7220c.toml
print((1.0 / (c * 0.005)).round(3))  # -> [0.073 0.096 0.079 0.183]

# %% [markdown]
# The estimators of `armlaws.ctrl.estimators` (one registry) on the encoder's view of a paper
# MPC run: each reads the counts (and the u_c held over the last period) and estimates q'.
# The RMS error of the estimate against the true q', per joint [rad/s]:

# %%
paper = armlaws.run(armlaws.Experiment(law="mpc", plant="paper", duration=3.0)).trajectory
counted = np.round(paper.q * c) / c  # what the encoders report [rad]
errors = {}
for name in ESTIMATORS.names():
    if name == "true":
        continue
    estimator = make_estimator(name, 0.005, 1.0 / c)
    estimator.reset(paper.q[0])
    v_hat = np.array([estimator.update(paper.t[k], counted[k], paper.u_c[k - 1] if k else paper.q[0])[1]
                      for k in range(len(paper.t))])
    errors[name] = np.sqrt(np.mean((v_hat - paper.v) ** 2, axis=0))
    print(name, errors[name].round(4))
print(min(errors, key=lambda n: errors[n].max()))  # -> luenberger

# %% [markdown]
# The backward difference is noisy (a count step per period), the filtered difference smooth but
# late, and the two observers, which predict with the linearized joint `q'' + q' + q = u_c`
# (exact on this plant), best. In the closed loop the estimate replaces q' in the law and in
# eq. (10), which must then be evaluated at the sample (`linearize_at="control"`):

# %%
for name in ("backward-difference", "kalman"):
    sensed = armlaws.run(armlaws.Experiment(
        law="mpc", plant={"preset": "paper", "counts_per_rad": "robot"}, sensing={"estimator": name},
        loop=LoopSettings(linearize_at="control"), duration=3.0))
    print(name, round(sensed.metrics["joints"]["shoulder"]["overshoot_pct"], 2))  # -> backward-difference 7.38

# %% [markdown]
# ## Delays
#
# A command that reaches the joints late (`actuation_delay` [s], on the 1 ms physics grid): the
# MPC's 1 rad step overshoots less up to 40 ms of delay, then the loop loses its margin and
# diverges before 60 ms.

# %%
for delay in (0.0, 0.02, 0.04, 0.06):
    late = armlaws.run(armlaws.Experiment(law="mpc", plant={"preset": "paper", "actuation_delay": delay},
                                          duration=3.0))
    shown = "diverged" if late.error else round(late.metrics["joints"]["shoulder"]["overshoot_pct"], 1)
    print(delay, shown)
print(late.error is not None)  # -> True

# %% [markdown]
# ## Exercises
#
# 1. Add `count_noise=1` (counts) and `missed_counts=0.01` to the plant: which estimator copes?
# 2. Find the delay margin by bisection between 40 and 60 ms. Compare with `armlaws reproduce`'s
#    sensing study (`docs/sensing.md`).
# 3. Drive the arm by voltage (`actuators="robot"`, `sensing={"interface": "voltage"}`): where do
#    the motors saturate on the 1 rad step?
