"""The controller a run on a device uses, built as ``simulate`` builds it.

For torque (and voltage) commands: feedback linearization (eq. 10) around the experiment's
auxiliary law (``armlaws.lab.experiment.build_controller``), its model knowing the motors'
reflected inertia when the experiment has motors and ``armature_in_controller`` (as
``lab.experiment.run`` does). For position set-points: the reference itself
(``armlaws.lab.device.setpoint``).
"""

from __future__ import annotations

from armlaws.lab.device.setpoint import ReferenceSetpoints
from armlaws.lab.experiment import build_controller
from armlaws.sim.actuators.build import actuator


def controller_for(exp, robot, reference, kind: str = "torque"):
    """The controller of ``exp`` (``lab.experiment.Experiment``) on ``robot`` for commands of ``kind``."""
    if kind == "position":
        return ReferenceSetpoints()
    model = robot.copy()
    motors = actuator(exp.actuators, robot, exp.loop.physics_dt)
    if motors is not None and exp.armature_in_controller:
        model.model.armature = motors.armature()  # eq. (10) with N^2 J_m on M's diagonal
    return build_controller(exp, model, reference)
