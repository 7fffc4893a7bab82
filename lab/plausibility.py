"""Implausible experiments: refused, or warned in one line each, before and after a run.

Before the run (``before_run``, from ``armlaws.lab.experiment.prepare``): a reference that leaves
a joint's limits is a warning saying which joint, where the reference goes and by how much beyond
which limit, in rad and in degrees; on a plant that enforces the limits (``plant.stops``), a
reference beyond a limit by more than the joint's whole range is refused (``ConfigError``): such a
value is almost always an angle meant in degrees (``--amplitude 30deg``). A duration that holds
fewer than two control periods is refused by ``Experiment.validate`` (``check_period``).

After the run (``after_run``): a step reference whose joint stays inside its limits and was still
converging, not settled within 2 %, when the run ended is a warning that the duration is shorter
than its step metrics need (they are None). The lines are recorded in ``metrics.json`` (``warnings``) and
printed by ``armlaws simulate`` as ``armlaws simulate: warning: ...``; ``armlaws run`` records and
prints them too (``armlaws.lab.device.logs``, from the device's first reading), and refuses a far
reference before the device is opened.
"""

from __future__ import annotations

import math

import numpy as np

from armlaws.core.errors import ConfigError

# reference samples checked against the limits, evenly over the run, ends included: a few hundred,
# not every period, since a task reference solves IK for each sample
MAX_SAMPLES = 257
MIN_PERIODS = 2  # control periods a run must hold: fewer is one sample after the start
CONVERGING = 1e-3  # [1] of the step: |error| shrank by more over the last tenth of the run: still converging
TOLERANCE = 1e-9  # [rad] a reference this close to a limit is at it, not beyond


def _angle(x: float) -> str:
    return f"{x:.4g} rad ({math.degrees(x):.4g} deg)"


def check_period(duration: float, control_period: float) -> None:
    """ConfigError when the duration [s] holds fewer than ``MIN_PERIODS`` control periods [s]
    (the issue's case: ``--control-period 5`` meant in milliseconds, against 8 s): such a run
    logs one or two samples and its metrics are None."""
    if not duration >= MIN_PERIODS * control_period:
        raise ConfigError(f"control_period={control_period:g} s is not shorter than half of duration={duration:g} s: "
                          f"the run would hold {duration / control_period:.3g} control periods (at least "
                          f"{MIN_PERIODS}); the period is in seconds (5 ms is 0.005, or 5ms on the command line)")


def beyond_limits(reference, q0, duration: float, lower, upper) -> list:
    """Per joint, (how far the reference goes above ``upper`` [rad], the highest value; how far
    below ``lower``, the lowest value), from ``MAX_SAMPLES`` samples over ``[0, duration]``."""
    t = np.linspace(0.0, duration, MAX_SAMPLES)
    q = reference.sample(t, q0)
    hi, lo = q.max(axis=0), q.min(axis=0)
    return [(float(hi[j] - upper[j]), float(hi[j]), float(lower[j] - lo[j]), float(lo[j]))
            for j in range(q.shape[1])]


def before_run(exp, robot, reference, q0, enforced: bool) -> tuple:
    """(the warning lines of a reference outside ``robot``'s joint limits, the names of those
    joints); ConfigError when ``enforced`` and it goes beyond one by more than the joint's range."""
    lower, upper = np.asarray(robot.limits.lower, float), np.asarray(robot.limits.upper, float)
    lines, beyond = [], set()
    for j, (above, high, below, low) in enumerate(beyond_limits(reference, q0, exp.duration, lower, upper)):
        if not (np.isfinite(lower[j]) and np.isfinite(upper[j])):
            continue  # a continuous joint
        span = upper[j] - lower[j]
        for excess, value, side, limit in ((above, high, "upper", upper[j]), (below, low, "lower", lower[j])):
            if not excess > TOLERANCE:
                continue
            line = (f"the {exp.reference} reference takes {robot.joint_names[j]} to {_angle(value)}, "
                    f"{_angle(excess)} beyond its {side} limit {_angle(limit)}")
            if enforced and excess > span:
                raise ConfigError(f"{line}: more than its whole range {_angle(span)}, on a plant that enforces "
                                  "the limits (an angle meant in degrees? write 30deg)")
            lines.append(line + " (it stops there)" if enforced else line)
            beyond.add(robot.joint_names[j])
    return lines, beyond


def after_run(exp, trajectory, joints: dict, beyond: set, reference_is_step: bool) -> list:
    """The warning line of a step run that ended while a joint inside its limits (not in
    ``beyond``) was still converging: not settled within 2 %, and its error shrank by more than
    ``CONVERGING`` of the step over the last tenth of the run (a joint held off by friction or a
    contact does not: the duration is not the cause there)."""
    n = len(trajectory)
    if not reference_is_step or n < 2:
        return []
    error = np.abs(trajectory.q_ref[-1] - trajectory.q)  # (n, nv) [rad]
    earlier = error[max(0, n - 1 - max(1, n // 10))]
    step = np.abs(trajectory.q_ref[-1] - trajectory.q[0])
    short = [name for j, name in enumerate(trajectory.joint_names)
             if step[j] > 0 and name not in beyond and joints[name].get("settling_time_2pct_s") is None
             and earlier[j] - error[-1, j] > CONVERGING * step[j]]
    if not short:
        return []
    return [f"duration={exp.duration:g} s ended while {', '.join(short)} was still converging to the step, not settled "
            "within 2 %: the step metrics (settling, and rise or overshoot if not reached) are None; a longer "
            "duration gives them"]
