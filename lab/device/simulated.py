"""``simulate`` as a device run sensed it: the experiment with the device's encoders, estimator and delay.

A run on a device differs from ``simulate`` by what the wire and the host add: the law sees the
encoder counts (``armlaws.hw.calibration``) and an estimated velocity, and its command
acts some time after the sample it was computed from (the reply's time on the line, the
computation, the command's time on the line; the twin measures it per command and logs it:
``armlaws.emu.twin.delays_of_log``). ``as_sensed`` is the experiment ``simulate`` runs
with the same: ``[plant] counts_per_rad`` the calibration's, ``[sensing] estimator`` the run's and
``computation_delay`` the measured delay, on a physics grid fine enough to hold it (a delay acts
from the next physics step: ``armlaws.lab.sensing``). It is what a run on the twin is compared
with: ``simulate`` "with the same sensing, delay and command settings".

A device run logs what its encoders read, whole counts, while ``simulate`` logs the arm's true
state; near a step's peak the arm moves less than a count for tens of milliseconds, so a peak
time read from counts comes earlier than the true one (by up to a tenth of a second at the
ED7220C's wrist pitch, 1090 counts/rad). ``figures_through`` reads a simulated run's step
figures through the same encoders, so the two are compared alike.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.lab import experiment


def as_sensed(exp, calibration, estimator: str = "backward-difference", delay: float = 0.0,
              physics_dt: float | None = None):
    """``exp`` (``lab.experiment.Experiment``) seen through ``calibration``'s encoders and ``estimator``,
    each command acting ``delay`` [s] after its sample, integrated every ``physics_dt`` [s]
    (default: the experiment's)."""
    if estimator == "true":
        raise ConfigError("a device reports encoder counts, not velocities: the estimator cannot be 'true'")
    counts = [float(c) for c in 1.0 / np.asarray(calibration.resolution(), dtype=float)]
    loop = exp.loop if physics_dt is None else dataclasses.replace(exp.loop, physics_dt=physics_dt)
    sensing = dataclasses.replace(exp.sensing, estimator=estimator, computation_delay=float(delay))
    return dataclasses.replace(exp, plant=dataclasses.replace(exp.plant, counts_per_rad=counts), sensing=sensing,
                               loop=dataclasses.replace(loop, linearize_at="control"))


def figures_through(result, calibration) -> dict:
    """The per-joint figures (``lab.experiment.joint_metrics``) of ``result`` (what
    ``lab.experiment.run`` returns) with its positions read through ``calibration``'s encoders,
    to whole counts and back [rad]."""
    trajectory = result.trajectory
    seen = dataclasses.replace(trajectory, q=calibration.to_q(calibration.to_counts(trajectory.q)))
    reference = experiment.build_reference(result.experiment, result.robot)
    return experiment.joint_metrics(seen, reference, result.robot.limits.effort)
