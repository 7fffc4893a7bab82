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
# # 4. H-infinity: the mixed-sensitivity law, its S and KS
#
# Section III.B of the paper shapes the loop of the linearized joint `G = 1 / (s^2 + s + 1)`
# (eq. 10) by mixed sensitivity: find K minimizing `|| [W_p S; W_u K S] ||_inf` (eq. 16), with
# `S = 1 / (1 + G K)` the sensitivity and `K S` the control sensitivity, under the weights of
# eq. (17): `W_p = 0.95 (s^2 + 1.5 s + 1) / (s^2 + 40 s + 0.1)` (high at low frequency: small
# tracking error) and `W_u = 0.01` (a bound on the control effort). `armlaws.ctrl.hinf`
# synthesizes it with python-control's `mixsyn` (slycot) and samples K by Tustin at 5 ms; the law
# is `u_c = q0 + K (q_ref - q)` per joint.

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
import control
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import display

import armlaws
from armlaws.ctrl.hinf import design, weights_text
from armlaws.lab.studies.paper import table3_rows
from armlaws.viz.html_export import replay_html
from armlaws.viz.notebook import inline

robot = armlaws.Robot.from_urdf()
settings = armlaws.HinfSettings()
print(weights_text(settings))  # -> W_p = 0.95 (s^2 + 1.5 s + 1) / (s^2 + 40 s + 0.1), W_u = 0.01

# %% [markdown]
# ## The synthesis
#
# gamma is the achieved norm; below 1 every weighted objective is met. The controller has four
# states (the plant's two and the weights' two):

# %%
d = design(settings)
print(round(d.gamma, 3))  # -> 0.95
print(d.K.nstates)  # -> 4
print(bool(np.all(d.closed_loop_poles.real < 0)))  # -> True

# %% [markdown]
# ## S and KS against their bounds
#
# `||W_p S||_inf <= gamma` means `|S(jw)| <= gamma / |W_p(jw)|` at every frequency, and likewise
# `|K S| <= gamma / |W_u|`. The two plots show the shapes the weights ask for: S small at low
# frequency (integral-like tracking: |S| = 0.005 at 1 mrad/s), KS bounded everywhere.

# %%
S, KS = d.sensitivity()
Wp, Wu = settings.weights()
w = np.logspace(-3, 3, 400)  # [rad/s]


def magnitude(system):
    return np.abs(control.frequency_response(system, w).frdata[0, 0])


fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.5))
a1.loglog(w, magnitude(S), label="|S|")
a1.loglog(w, d.gamma / magnitude(Wp), "k--", label="gamma / |W_p|")
a2.loglog(w, magnitude(KS), label="|K S|")
a2.loglog(w, d.gamma / magnitude(Wu), "k--", label="gamma / |W_u|")
for ax, title in ((a1, "sensitivity S"), (a2, "control sensitivity K S")):
    ax.set(xlabel="w [rad/s]", title=title)
    ax.legend()
plt.show()
print(round(float(magnitude(S)[0]), 4))  # -> 0.0051
print(bool(np.all(magnitude(S) <= d.gamma / magnitude(Wp) * (1 + 1e-6))))  # -> True
print(round(float(magnitude(S).max()), 2))  # -> 1.39

# %% [markdown]
# The peak of |S| (1.39, a modulus margin of 1 / 1.39 = 0.72) sits where `gamma / |W_p|` has
# risen above 1, so the bound allows it.
#
# ## Table III's H-infinity row on the nonlinear arm

# %%
run = armlaws.simulate(robot, armlaws.FeedbackLinearization(robot.copy(), armlaws.Hinf(settings)),
                       armlaws.Step(1.0), duration=8.0, plant="paper")
shoulder = robot.joint_names.index("shoulder")
metrics = armlaws.step_metrics(run.trajectory.t, run.trajectory.q[:, shoulder], 1.0)
rows = table3_rows({"hinf": metrics})
print([r["paper"] for r in rows])  # -> [4.305, 5.06, 3.68, 1.9]
print([round(r["ours"], 3) for r in rows])  # -> [4.212, 5.155, 3.599, 1.938]
print(max(abs(r["relative_pct"]) for r in rows) < 2.5)  # -> True

# %% [markdown]
# Every figure within 2.2 % of the paper's (rise 0-100 %, peak, settling in the 5 % band,
# overshoot), with the paper's own weights. The slow rise (4.2 s) is what `W_p`'s corner asks
# for. The run in 3D:

# %%
display(inline(replay_html(robot, run.trajectory, fps=10, caption="the paper's H-infinity law, 1 rad steps")))

# %% [markdown]
# ## Exercises
#
# 1. Raise `wu` to 0.1 and to 1: how do gamma, the peak of |K S| and the rise time change?
# 2. Move W_p's corner: `wp_den=(1.0, 10.0, 0.1)`. Plot the new S against its bound and rerun the
#    step: which Table III figure moves the most?
# 3. Compute the delay margin of the sampled loop (`control.margin` on `G K` with a Pade delay).
#    Compare with the sensing study's delay margins (`docs/sensing.md`).
