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
# # 3. The incremental MPC and Table III's MPC row
#
# Section III.A of the paper designs a receding-horizon MPC on the linearized joint of eq. (10),
# `q'' + q' + q = u_c`, sampled with a zero-order hold at T = 5 ms (eq. 7-8), in Wang's
# incremental form: the state is augmented with the output, the cost penalizes the moves
# `du = u(k) - u(k-1)` over Nc moves and Np predicted outputs (eq. 9), and u_c sums the moves
# (eq. 11), which gives the loop integral action.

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
from IPython.display import display

import armlaws
from armlaws.ctrl.linear_joint import discretize
from armlaws.ctrl.mpc import design
from armlaws.lab.studies.paper import table3_rows
from armlaws.viz.html_export import replay_html
from armlaws.viz.notebook import inline

robot = armlaws.Robot.from_urdf()

# %% [markdown]
# ## The model the MPC predicts with, eq. (7)-(8)
#
# `x = [q, q']`, `x(k+1) = A x(k) + B u(k)`, `y = C x`, A and B the zero-order hold of
# `[[0, 1], [-1, -1]]` and `[0, 1]` over T:

# %%
A, B, C = discretize(0.005)
print(A.round(6).tolist())  # -> [[0.999988, 0.004988], [-0.004988, 0.995]]
print(B.ravel().round(8).tolist())  # -> [1.248e-05, 0.0049875]

# %% [markdown]
# ## The gains, eq. (9)
#
# The paper's Np = 100 (0.5 s), Nc = 20. It does not publish R_bar = r_w I; r_w = 0.607202 is the
# value of the project's documented search (`armlaws.lab.studies.paper.search_r_w`: the linear
# loop's step response closest to Table III's MPC row). The first move of eq. (9)'s minimizer is
# `du(k) = K_y r(k) - K_mpc x(k)` with the incremental state `x = [dq, dq', q]`:

# %%
settings = armlaws.MPCSettings(n_p=100, n_c=20)
print(settings.r_w)  # -> 0.607202
d = design(settings)
print(round(d.K_y, 4), d.K_mpc.round(3).tolist())  # -> 1.2153 [79.168, 13.274, 1.215]
print(round(d.spectral_radius, 4))  # -> 0.9842

# %% [markdown]
# K_y equals the last gain (the one on q): at rest at the reference no move is made, so the loop
# settles with no steady-state error. The closed loop's eigenvalues are inside the unit circle
# (spectral radius 0.984), else the design would be refused.
#
# ## Table III's MPC row on the nonlinear arm
#
# A 1 rad step on every joint, the paper's plant, eq. (10) at every 1 ms physics step:

# %%
law = armlaws.MPC(settings)
run = armlaws.simulate(robot, armlaws.FeedbackLinearization(robot.copy(), law), armlaws.Step(1.0),
                       duration=8.0, plant="paper")
shoulder = robot.joint_names.index("shoulder")
metrics = armlaws.step_metrics(run.trajectory.t, run.trajectory.q[:, shoulder], 1.0)
for row in table3_rows({"mpc": metrics}):
    print(row["parameter"], row["paper"], round(row["ours"], 3))
print(round(metrics["overshoot_pct"], 2))  # -> 7.82

# %% [markdown]
# Rise 0.647 s against the paper's 0.77, peak 0.855 against 1.005, settling 1.049 against 0.68,
# overshoot 7.82 % against 4.5 %: at the published Np = 100, Nc = 20 the paper's equations do
# not give its row, whatever r_w (the project's tests check every r_w of the search). One of
# the readings that does reproduce it keeps the equations and shortens the control horizon to
# Nc = 5 (with its own r_w from the same search):

# %%
short = armlaws.MPC(armlaws.MPCSettings(n_p=100, n_c=5, r_w=0.112202))
run5 = armlaws.simulate(robot, armlaws.FeedbackLinearization(robot.copy(), short), armlaws.Step(1.0),
                        duration=8.0, plant="paper")
m5 = armlaws.step_metrics(run5.trajectory.t, run5.trajectory.q[:, shoulder], 1.0)
rows = table3_rows({"mpc_nc5": m5})
print([round(r["relative_pct"], 1) for r in rows])  # -> [0.6, 2.5, 0.9, 1.8]

# %% [markdown]
# Within 2.5 % of every figure of the row (rise, peak, settling, overshoot). The two runs and
# their u_c: the MPC's first move is large (u_c peaks at 12.5 rad for a 1 rad step, which eq.
# (10) turns into torque), then the sum of moves settles at the reference.

# %%
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3))
for r, label in ((run, "Nc = 20"), (run5, "Nc = 5")):
    ax1.plot(r.trajectory.t, r.trajectory.q[:, shoulder], label=label)
    ax2.plot(r.trajectory.t, r.trajectory.u_c[:, shoulder], label=label)
ax1.axhline(1.0, color="k", lw=0.5)
ax1.set(xlim=(0, 3), xlabel="t [s]", ylabel="q [rad]", title="shoulder, 1 rad step")
ax2.set(xlim=(0, 3), xlabel="t [s]", ylabel="u_c [rad]", title="the auxiliary input")
ax1.legend()
plt.show()
print(round(float(run.trajectory.u_c[:, shoulder].max()), 1))  # -> 12.5

# %%
display(inline(replay_html(robot, run.trajectory.truncated(401), fps=15,
                           caption="the paper's MPC (Np = 100, Nc = 20): the first 2 s of the 1 rad step")))

# %% [markdown]
# ## Exercises
#
# 1. The positional form (`form="positional"`, cost on u instead of du): run it at the same
#    horizons. Why does it keep a steady-state error (`design(...).steady_state_gain`)?
# 2. Sweep r_w over `np.logspace(-3, 1, 9)` at Nc = 20 and plot overshoot against rise time:
#    does any r_w give both of Table III's figures?
# 3. Put the MPC on the physical arm (`plant="physical"`): the shoulder's 1 rad step ends at its
#    35 degree stop. What happens to the elbow?
