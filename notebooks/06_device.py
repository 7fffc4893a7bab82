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
# # 6. On a device: the twin, and identification
#
# `armlaws run` closes the loop of a law in wall-clock time on a *device* over a serial line:
# the software twin (a process of its own, the same wire protocol as the real arm's bridge, on a
# pseudo-terminal), an ED-MK4 controller, or a microcontroller bridge on the real arm
# (`docs/hardware.md`). Then `armlaws identify` turns the arm's own logs into a model for eq. (10)
# (`docs/identification.md`). Both are command-line tools; this notebook calls them as a user
# would (`python -m armlaws.lab.cli` is the `armlaws` command).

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
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from IPython.display import display

import armlaws
from armlaws.sim.trajectory import Trajectory
from armlaws.viz.html_export import replay_html
from armlaws.viz.notebook import inline

work = Path(tempfile.mkdtemp(prefix="armlaws-course-"))  # the runs' folders


def armlaws_cli(*arguments):
    """Run an armlaws command; its last line of output."""
    done = subprocess.run([sys.executable, "-m", "armlaws.lab.cli", *arguments], capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(done.stderr.strip().splitlines()[-1])
    return done.stdout.strip().splitlines()[-1]


# %% [markdown]
# ## Half a second on the twin
#
# The paper's MPC, a 0.3 rad step on every joint, at 200 Hz in real time. The twin simulates the
# arm at 1 ms and answers in encoder counts; the runtime estimates the velocity (backward
# difference), applies eq. (10) at the sample and sends torques. A supervisor between the law and
# the device would stop the arm at a limit.

# %%
print(armlaws_cli("run", "--device", "twin", "--law", "mpc", "--amplitude", "0.3", "--duration", "0.5",
                  "--out", str(work / "twin")))
timing = json.loads((work / "twin" / "timing.json").read_text())
print(timing["periods"])  # -> 101
print(timing["deadline_misses"], "deadline misses")
metrics = json.loads((work / "twin" / "metrics.json").read_text())
print(metrics["device"]["estimator"]["estimator"])  # -> backward-difference

# %% [markdown]
# 101 periods of 5 ms (on an idle 2-core machine none is late; a loaded one may miss a few, and
# `timing.json` says when). The log is a
# trajectory like a simulation's; the same viewer replays it:

# %%
run = Trajectory.from_csv(work / "twin" / "trajectory.csv")
robot = armlaws.Robot.from_urdf()
shoulder = robot.joint_names.index("shoulder")
print(len(run.t), run.q_ref[-1, shoulder])  # -> 101 0.3
print("the shoulder at", round(float(run.q[-1, shoulder]), 3), "rad after 0.5 s")
display(inline(replay_html(robot, run, fps=20, caption="half a second on the twin, in real time")))

# %% [markdown]
# ## Identification on the simulated arm
#
# Every mass and inertia of the ED7220C model is an estimate. The study hides a "true" arm (masses
# and inertias scaled by up to 30 %, friction added) from the controller, excites it along an
# optimized trajectory, logs its encoder counts (with a count of noise), identifies the base
# parameters and checks the torque they predict on a fresh trajectory:

# %%
print(armlaws_cli("identify", "--study", "--quick", "--out", str(work / "study")))  # --quick: shorter step runs
report = (work / "study" / "identification.md").read_text().splitlines()
start = report.index("## Torque prediction on a fresh trajectory (NRMSE per joint)")
for line in report[start + 2:start + 8]:
    print(line)
shoulder_row = next(line for line in report[start:] if line.startswith("| shoulder |"))
print(shoulder_row)  # -> | shoulder | 0.53 % | 4.65 % | <= 5 % (met) |

# %% [markdown]
# The identified model predicts the shoulder's torque within 0.53 % (normalized RMS) where the
# estimates of the parameter file are 4.65 % off; `armlaws simulate --model
# STUDY/identified.toml` runs eq. (10) on it.
#
# ## Exercises
#
# 1. Make the line worse: `--twin-delay 0.0005 --twin-jitter 0.0002 --twin-corrupt 0.01`. What do
#    `timing.json` and `metrics.json`'s `link` counters say?
# 2. Drive the twin by voltage (`--command voltage --actuators robot`) and compare the shoulder's
#    response with the torque run.
# 3. Run the paper's MPC on the identified model (`armlaws.Experiment(law="mpc",
#    model=str(work / "study" / "identified.toml"))`) and on the estimates: how far apart are the step metrics?
