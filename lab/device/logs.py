"""The files of a run on a device, in ``simulate``'s format: ``trajectory.csv``, ``metrics.json``,
``response.png`` (``armlaws.lab.outputs.write_run``), plus ``timing.json``.

``metrics.json`` has ``simulate``'s keys (robot, law, reference, periods, per-joint figures with
Table III's step metrics, tool path) and ``device``, ``stop``, ``supervisor`` and ``timing``
(the summary; every period's figures are in ``timing.json``).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from armlaws.core.io import strict_json
from armlaws.core.io.atomic import write_text
from armlaws.hw.runtime import EXIT_DONE, EXIT_STATUSES
from armlaws.lab import plausibility, provenance
from armlaws.lab.experiment import Result, joint_metrics
from armlaws.lab.outputs import write_run
from armlaws.sim.contact import pick_place
from armlaws.sim.kinematics import tool as tool_tracking
from armlaws.sim.references.joint import Step
from armlaws.sim.references.pick_place import PickPlace


def device_result(exp, robot, controller, reference, run, device_info: dict, contact=None) -> Result:
    """A ``lab.experiment.Result`` of a device run, for ``write_run`` and its readers; ``contact``
    the twin's record at the run's periods (``armlaws.lab.device.contact_record.ContactRecord``):
    its columns join the trajectory's and a pick-and-place task's metrics are measured on it, as
    ``simulate``'s are."""
    trajectory = run.trajectory
    if contact is not None:
        trajectory = dataclasses.replace(trajectory, contact=contact.columns)
    simulated = float(trajectory.t[-1]) if len(trajectory) else 0.0
    law = getattr(controller, "law", controller)
    timing = {k: v for k, v in run.timing.items() if k != "per_period"}
    metrics = {
        "robot": robot.name,
        "urdf": str(robot.urdf_path),
        "joints_locked": list(robot.locked),
        "law": getattr(law, "name", exp.law),
        "law_design": law.describe(),
        "reference": exp.reference,
        "control_period_s": exp.loop.control_period,
        "duration_s": exp.duration,
        "simulated_s": simulated,
        "wall_time_s": run.wall_time,
        "real_time_factor": simulated / run.wall_time if run.wall_time > 0 else None,
        "diverged": None,
        "stopped": run.reason,
        "start": {"q0_rad": np.asarray(run.q0, float).tolist(), "source": "the device's first reading"},
        "effort_scale": np.asarray(exp.effort_scale, dtype=float).tolist(),
        "joints": joint_metrics(trajectory, reference, robot.limits.effort),
        "experiment": provenance.experiment_record(exp),  # every setting, resolved (as simulate's)
        "provenance": provenance.provenance(exp, robot),
        "device": {**device_info, "link": run.counters},
        "stop": {"status": run.status, "meaning": EXIT_STATUSES.get(run.status), "reason": run.reason,
                 "monotonic_s": run.stopped_at},
        "supervisor": run.supervisor,
        "timing": timing,
    }
    # armlaws.lab.plausibility's lines, as simulate records them: the reference against the limits
    # from the device's first reading (the run's start), and a step run too short for its metrics
    notes, beyond = plausibility.before_run(exp, robot, reference, run.q0, enforced=False)
    metrics["warnings"] = notes + plausibility.after_run(exp, trajectory, metrics["joints"], beyond,
                                                         isinstance(reference, Step) and run.status == EXIT_DONE)
    tool_path = tool_tracking.track(robot, trajectory, reference) if len(trajectory) else None
    metrics["tool"] = tool_tracking.metrics(tool_path) if tool_path is not None else None
    if contact is not None and isinstance(reference, PickPlace) and len(trajectory):
        # measured as simulate's, on where the arm was (the twin's truth); the slip also as the
        # host's encoders saw the tool (their counts, the estimator's positions)
        metrics["pick_place"] = pick_place.metrics(robot, reference, contact,
                                                   dataclasses.replace(trajectory, q=contact.true_q))
        seen = pick_place.metrics(robot, reference, contact, trajectory)
        metrics["pick_place"]["slip_through_encoders_m"] = seen["slip_m"]
    return Result(exp, robot, controller, trajectory, run.wall_time, metrics, None, tool_path, [])


def write_device_run(result: Result, run, out, title: str = "") -> list:
    """Write the run's files into ``out``; returns them."""
    out = Path(out)
    files = write_run(result, out, title)
    files.append(write_text(out / "timing.json", strict_json.dumps(run.timing, indent=1) + "\n"))
    return files
