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
# # 1. The ED7220C and its model
#
# The course follows J. Iqbal, "Modern Control Laws for an Articulated Robotic Arm: Modeling and
# Simulation" (ETASR 9(2), 2019) on the ED7220C educational arm. This first notebook builds the
# arm as the paper does: its kinematics from Table I (modified Denavit-Hartenberg, eq. 1-2) and
# its dynamics, eq. (6): `tau = M(q) q'' + V(q, q') + g(q)`.

# %% [markdown]
# On a hosted notebook service (Colab, Binder, Kaggle) the next cell installs armlaws with the
# course's extra; where armlaws is already installed (a local Jupyter, the tests) it does nothing.

# %%
import importlib.util
import subprocess
import sys

if importlib.util.find_spec("armlaws") is None:  # a fresh hosted kernel: install the project first
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "armlaws[notebooks]"], check=True)

# %% [markdown]
# ## The arm
#
# `Robot.from_urdf()` loads the bundled URDF, generated from `urdf/ed7220c.toml` (every length,
# mass and limit with its source). The wrist roll is locked, as in the paper: four joints.

# %%
import numpy as np
from IPython.display import display

import armlaws
from armlaws.viz.html_export import view_html
from armlaws.viz.notebook import inline

robot = armlaws.Robot.from_urdf()
print(robot.joint_names)  # -> ['waist', 'shoulder', 'elbow', 'wrist_pitch']
print(robot.limits.upper.round(3))  # -> [2.705 0.611 2.269 2.269]

# %% [markdown]
# The shoulder may rise 130 degrees but lower only 35: in the paper's frames a positive shoulder
# angle lowers the arm, so its range is [-130, +35] degrees. The arm in 3D at a configuration
# (meshcat's viewer, inline: it works offline):

# %%
q = np.array([0.4, -0.6, 0.9, 0.5])  # [rad]
display(inline(view_html(robot, q, caption="the ED7220C at q = (0.4, -0.6, 0.9, 0.5) rad")))

# %% [markdown]
# ## Table I and forward kinematics, eq. (1)-(2)
#
# Table I gives per joint `alpha_{i-1}`, `a_{i-1}`, `d_i`; eq. (1) is Craig's modified DH
# transform `RotX(alpha) TransX(a) RotZ(theta) TransZ(d)`. The tool frame is their product.
# Table I prints `d_1 = "1"`: eq. (1) shows it is the base height l1 = 0.385 m.

# %%
from armlaws.sim.kinematics.analytic import Geometry

g = Geometry.from_robot(robot)
print(g.l1, g.l2, g.l3, g.l4)  # -> 0.385 0.22 0.22 0.155

TABLE_I = [(0.0, 0.0, g.l1), (-np.pi / 2, 0.0, 0.0), (0.0, g.l2, 0.0), (0.0, g.l3, 0.0),
           (-np.pi / 2, 0.0, 0.0), (0.0, 0.0, g.l4)]  # (alpha_{i-1} [rad], a_{i-1} [m], d_i [m])


def mdh(alpha, a, theta, d):
    """eq. (1): RotX(alpha) TransX(a) RotZ(theta) TransZ(d)."""
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array([[ct, -st, 0.0, a], [st * ca, ct * ca, -sa, -sa * d],
                     [st * sa, ct * sa, ca, ca * d], [0.0, 0.0, 0.0, 1.0]])


def paper_fk(q4):
    """eq. (2): the product of Table I's transforms; the locked wrist roll and theta_6 at 0."""
    T = np.eye(4)
    for (alpha, a, d), theta in zip(TABLE_I, [*q4, 0.0, 0.0], strict=True):
        T = T @ mdh(alpha, a, theta, d)
    return T


print(paper_fk(np.zeros(4))[:3, 3].round(3))  # -> [0.44 0. 0.23]
rng = np.random.default_rng(0)
worst = max(np.abs(robot.frame_placement(x, "tool") - paper_fk(x)).max()
            for x in rng.uniform(-np.pi, np.pi, (200, 4)))
print(worst < 1e-12)  # -> True

# %% [markdown]
# At q = 0 (the paper's zero) the arm is stretched horizontally and the tool points down: the
# tool is at (l2 + l3, 0, l1 - l4) = (0.44, 0, 0.23) m. Pinocchio's forward kinematics of the URDF
# agrees with the Table I product to 1e-12 m at 200 random configurations.
#
# ## Dynamics, eq. (6)
#
# Pinocchio's CRBA gives M(q), its RNEA the whole right-hand side: `rnea(q, v, a) = M a + V + g`.
# At the paper's zero the waist carries no gravity load (its axis is vertical), the shoulder the
# most, and the wrist pitch none (the tool hangs straight down) [N m]:

# %%
q0 = np.zeros(4)
print(robot.gravity(q0).round(2))  # -> [ 0. -8.63 -3.02 0. ]
M = robot.mass_matrix(q0)
print(np.allclose(M, M.T), np.linalg.eigvalsh(M).min() > 0)  # -> True True
qs, vs, accs = rng.uniform(-2, 2, (3, 4))
tau = robot.inverse_dynamics(qs, vs, accs)
print(np.allclose(tau, robot.mass_matrix(qs) @ accs + robot.coriolis(qs, vs) + robot.gravity(qs)))  # -> True

# %% [markdown]
# V(q, q') is quadratic in the speeds (doubling q' quadruples it) and vanishes at rest; the
# kinetic energy is `0.5 q'^T M q'`, the sum of eq. (4) over the links.

# %%
print(np.allclose(robot.coriolis(qs, 2 * vs), 4 * robot.coriolis(qs, vs)))  # -> True
print(round(robot.kinetic_energy(qs, vs) - 0.5 * vs @ robot.mass_matrix(qs) @ vs, 12))  # -> 0.0

# %% [markdown]
# ## Exercises
#
# 1. Lock nothing (`armlaws.Robot.from_urdf(locked=())`) and check the five-joint tool frame
#    against the full Table I product (theta_5 is the wrist roll).
# 2. Where is the shoulder's gravity torque largest over its range? Plot `robot.gravity(q)[1]`
#    for the shoulder from -130 to +35 degrees with the other joints at 0.
# 3. How far does the diagonal of M(q) change over the elbow's range? Which joint's inertia
#    changes the most, and why?
