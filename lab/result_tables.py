"""Finished runs as tables and plots: the trajectory as a DataFrame, the metrics of many runs as one.

``Result.to_frame()`` is the logged trajectory (``armlaws.sim.trajectory``) as a pandas
DataFrame, one row per control sample: ``t [s]``, then per joint ``q_<joint> [rad]``,
``dq_<joint> [rad/s]``, ``q_ref_<joint> [rad]``, ``tau_<joint> [N m]`` (as the actuators
delivered it), ``u_c_<joint> [rad]`` (eq. (10)'s auxiliary signal), then the event columns.

``metrics_table(results)`` is one row per run and joint: the run's name, the joint, every step
metric (``armlaws.lab.experiment.METRIC_KEYS``, with their units in the keys), the tracking errors,
the effort limit and, for each metric that is None, why (``reasons``): a metric is undefined
for a reason a reader should not have to guess (the joint stopped at its limit, it never reached
the reference, it never settled, the reference is no step, the run ended early).

pandas is optional (the ``frames`` extra: ``pip install 'armlaws[frames]'``), imported when a
table is made; without it the error says what to install, in one line.
"""

from __future__ import annotations

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.sim.trajectory import UNITS
from armlaws.viz.plots import response_figure, save_figure

# trajectory quantity -> its column prefix in a frame (the Trajectory's own names but v: dq)
FRAME_NAMES = {"q": "q", "v": "dq", "q_ref": "q_ref", "tau": "tau", "u_c": "u_c"}
# metrics that need the joint to reach the reference (the 0-100 % rise) or to pass it (the peak)
NEEDS_REACHING = ("rise_time_10_90_s", "rise_time_0_100_s", "peak_time_s")
NEEDS_SETTLING = ("settling_time_5pct_s", "settling_time_2pct_s")
# per-joint metrics every run has (armlaws.lab.experiment.joint_metrics); the others are a step's
NOT_STEP = ("max_abs_torque_Nm", "rms_error_rad", "max_error_rad", "effort_limit_Nm")


def pandas():
    """The pandas module, or a one-line ModuleNotFoundError saying how to install it."""
    try:
        import pandas as pd  # optional (the frames extra): only when a table is made
    except ModuleNotFoundError:
        raise ModuleNotFoundError("tables of results need pandas: pip install 'armlaws[frames]' "
                                  "(or pip install pandas)") from None
    return pd


def trajectory_frame(trajectory):
    """The trajectory as a DataFrame (module docstring), one row per logged sample."""
    pd = pandas()
    columns = {f"t [{UNITS['t']}]": np.asarray(trajectory.t, dtype=float)}
    for j, joint in enumerate(trajectory.joint_names):
        for quantity, prefix in FRAME_NAMES.items():
            columns[f"{prefix}_{joint} [{UNITS[quantity]}]"] = np.asarray(getattr(trajectory, quantity))[:, j]
    for name, column in trajectory.events.items():
        columns[name] = np.asarray(column)
    return pd.DataFrame(columns)


def reasons(result) -> dict:
    """``{joint: {metric: why it is None}}`` for every None metric of ``result`` (a ``Result``)."""
    m = result.metrics
    out = {}
    ended = m.get("diverged") or m.get("stopped")
    stops = (m.get("joint_limits") or {}).get("joints", {})
    for joint, row in m["joints"].items():
        why = {}
        at_stop = stops.get(joint, {}).get("time_at_stop_s", 0.0) > 0.0
        for key, value in row.items():
            if value is not None:
                continue
            if not len(result.trajectory):
                why[key] = "the run logged no sample"
            elif row.get("steady_state_error_rad") is None and key not in NOT_STEP:
                why[key] = "no step on this joint (a reference that is no step, or a step to its start)"
            elif key in NEEDS_REACHING and row.get("rise_time_0_100_s") is None:
                why[key] = ("stopped at its limit, never reached the reference" if at_stop
                            else "never reached the reference" + (f" before the run ended ({ended})" if ended else ""))
            elif key == "peak_time_s":
                why[key] = "no overshoot: the response never passed the reference"
            elif key in NEEDS_SETTLING:
                band = "5 %" if "5pct" in key else "2 %"
                why[key] = (f"stopped at its limit, outside the {band} band at the end" if at_stop
                            else f"still outside the {band} band at the end of the run")
            else:
                why[key] = "undefined for this run"
        out[joint] = why
    return out


def metrics_rows(results, names=None) -> list:
    """One dict per run and joint (``metrics_table``'s rows), without pandas."""
    results = list(results)
    if names is None:
        names = [f"{r.experiment.law} on {r.metrics['plant']}" for r in results]
    names = list(names)
    if len(names) != len(results):
        raise ConfigError(f"names has {len(names)} entries for {len(results)} results; expected one per result")
    rows = []
    for name, result in zip(names, results, strict=True):
        why = reasons(result)
        limits = (result.metrics.get("torque_limits") or {}).get("joints", {})
        for joint, metrics in result.metrics["joints"].items():
            row = {"run": name, "joint": joint, **metrics}
            row["time_at_torque_limit_s"] = limits[joint]["time_at_limit_s"] if joint in limits else None
            row["why_none"] = _grouped(why[joint])
            rows.append(row)
    return rows


def _grouped(why: dict) -> str | None:
    """``{metric: reason}`` as one text, the metrics of one reason together:
    ``"rise_time_10_90_s, peak_time_s: never reached the reference"``; None when empty."""
    by_reason = {}
    for key, reason in why.items():
        by_reason.setdefault(reason, []).append(key)
    return "; ".join(f"{', '.join(keys)}: {reason}" for reason, keys in by_reason.items()) or None


def metrics_table(results, names=None):
    """The metrics of one or many runs as one DataFrame, one row per run and joint.

    Parameters
    ----------
    results : Result or sequence of Result
    names : sequence of str, optional
        One per result, the ``run`` column; default ``"<law> on <plant>"``.

    Returns
    -------
    pandas.DataFrame
        Columns ``run``, ``joint``, the per-joint metrics (units in their names),
        ``time_at_torque_limit_s`` (None on a plant without the effort-limit clip) and
        ``why_none``: the None metrics of the row with why (``reasons``), ``"metric, ...: why"``.
    """
    if hasattr(results, "trajectory"):  # one Result
        results = [results]
    return pandas().DataFrame(metrics_rows(results, names))


def plot(result, path=None):
    """The run's response figure (each joint against its reference, and its torque): the
    matplotlib Figure of ``armlaws.viz.plots.response_figure``; written as PNG to ``path`` if given."""
    fig = response_figure(result.trajectory, title=f"{result.experiment.law} on {result.metrics['plant']}",
                          tool_path=result.tool_path)
    if path is not None:
        save_figure(fig, path)
    return fig
