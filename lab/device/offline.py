"""``simulate`` with a device's sensing and delay: the twin's plant stepped in this process, no line.

A run on the twin differs from ``simulate`` by what the wire and the host add: the law sees
encoder counts and an estimated velocity (``armlaws.lab.device.sensed``), and its command acts
some time after the sample it was computed from (the reply's time on the line, the computation,
the command's time on the line). ``offline_run`` steps the twin's own plant and integrator
(``armlaws.lab.device.twin.Twin``, no process, no pseudo-terminal, no clock) with both, at the
control instants exactly: the "simulate with the same sensing, delay and command settings" a
twin run is compared with. With no delay and the true state it is ``simulate`` with the torque
held over the period (``linearize_at="control"``; tests/lab/test_device_runtime.py).
"""

from __future__ import annotations

import numpy as np

from armlaws.core.caps import check_samples
from armlaws.lab import experiment
from armlaws.lab.device.calibration import Calibration
from armlaws.lab.device.law import controller_for
from armlaws.lab.device.sensed import Sensed
from armlaws.lab.device.twin import Twin, TwinSettings
from armlaws.sim.actuators.build import actuator
from armlaws.sim.perturbations import build_plant
from armlaws.sim.trajectory import Trajectory


def offline_run(exp, delay: float = 0.0, sensed: bool = True, calibration=None) -> Trajectory:
    """The log of ``exp`` (``lab.experiment.Experiment``) on the twin's plant, in this process.

    Parameters
    ----------
    exp : Experiment
        Its robot, plant, actuators, law, reference, duration and control period.
    delay : float
        [s] from a sample to the instant its command acts.
    sensed : bool
        The law sees counts and the backward difference (True) or the true state.
    calibration : Calibration, optional
        The encoders (default: the ED7220C's estimates).
    """
    robot = experiment.load_robot(exp.robot, exp.locked)
    period, dt = exp.loop.control_period, exp.loop.physics_dt
    n = check_samples(exp.duration, period)
    reference = experiment.build_reference(exp, robot)
    q0, _ = experiment.start_of(exp, robot, reference)
    controller = controller_for(exp, robot, reference)
    calibration = calibration or Calibration(robot.joint_names)
    if sensed:
        controller = Sensed(controller, calibration)
    plant = build_plant(robot, exp.plant, dt, q0, actuator=actuator(exp.actuators, robot, dt))
    twin = Twin(plant, q0, calibration, TwinSettings(physics_dt=dt, priority=0))
    twin.enabled = True
    t_log = np.arange(n) * period
    q_ref = reference.sample(t_log, q0)
    log_q, log_v, log_tau, log_u = (np.zeros((n, robot.nv)) for _ in range(4))
    controller.reset(q0, np.zeros(robot.nv))
    try:
        for k in range(n):
            t = k * period
            twin.advance(t)
            q, v = twin.q.copy(), twin.v.copy()
            u = controller.update(t, q, v, q_ref[k])
            tau = controller.torque_for(q, v, u)
            twin.pending.append((t + delay, tau))
            log_q[k], log_v[k], log_tau[k], log_u[k] = q, v, tau, u
    finally:
        twin.close()
    return Trajectory(robot.joint_names, t_log, q_ref, log_q, log_v, log_tau, log_u)
