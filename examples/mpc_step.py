"""The paper's MPC on the ED7220C: a 1 rad step on every joint (Table III, Fig. 3).

Run: python examples/mpc_step.py [OUT_DIR]
"""

import sys
from pathlib import Path

from armlaws.ctrl import FeedbackLinearization
from armlaws.ctrl.mpc import MPC, MPCSettings
from armlaws.lab.experiment import joint_metrics
from armlaws.sim.loop import simulate
from armlaws.sim.model.robot import Robot
from armlaws.sim.references.joint import Step
from armlaws.viz.plots import save_response

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
robot = Robot.from_urdf()  # ED7220C, wrist roll locked: the paper's 4 joints
controller = FeedbackLinearization(robot.copy(), MPC(MPCSettings(n_p=100, n_c=20)))  # eq. (10) around MPC
run = simulate(robot, controller, Step(amplitude=1.0), duration=8.0, plant="paper")
metrics = joint_metrics(run.trajectory, Step(1.0), robot.limits.effort)
print({k: round(v, 3) for k, v in metrics["shoulder"].items() if isinstance(v, float)})
save_response(run.trajectory, out / "mpc_step.png", "MPC step")
