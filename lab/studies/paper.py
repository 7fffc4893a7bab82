"""The paper's published results and how ours compare (Table III, section IV).

Table III reports, for a step, rise time, peak time, settling time (+-5 % of
the desired joint angle) and overshoot. Its settling times are shorter than
its rise times for both laws. That is consistent only with these definitions
(used throughout the comparison):

- rise time: 0-100 %, the first time the joint reaches the reference;
- settling time: the last entry into the +-5 % band around the reference,
  which, with an overshoot under 5 % (1.9 % and 4.5 % in Table III), is the
  first time the joint reaches 95 %, before it reaches 100 %;
- overshoot: in % of the step; peak time: time of the maximum.

With the 10-90 % rise time instead, the H-infinity figure (4.305 s) would be
about 2.4 s on the paper's own weights, so the table cannot mean it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.ctrl.mpc import MPCSettings, design
from armlaws.sim.errors import DesignError
from armlaws.sim.metrics import step_metrics

# Table III of the paper, step input.
TABLE3 = {
    "hinf": {"rise_time_s": 4.305, "peak_time_s": 5.06, "settling_time_s": 3.68, "overshoot_pct": 1.9},
    "mpc": {"rise_time_s": 0.77, "peak_time_s": 1.005, "settling_time_s": 0.68, "overshoot_pct": 4.5},
}
# Table III's parameter -> our metric of the same meaning (module docstring).
DEFINITIONS = {
    "rise_time_s": "rise_time_0_100_s",
    "peak_time_s": "peak_time_s",
    "settling_time_s": "settling_time_5pct_s",
    "overshoot_pct": "overshoot_pct",
}
LABELS = {
    "rise_time_s": "Rise time t_r [s] (0-100 %)",
    "peak_time_s": "Peak time t_p [s]",
    "settling_time_s": "Settling time t_s [s] (+-5 %)",
    "overshoot_pct": "Overshoot %OS",
}


def table3_rows(ours: dict) -> list:
    """Table III beside ours.

    Parameters
    ----------
    ours : dict
        law ("hinf", "mpc") -> step metrics of one joint (``armlaws.sim.metrics.step_metrics``).

    Returns
    -------
    list of dict
        One row per parameter and law: ``parameter``, ``law``, ``paper``, ``ours``,
        ``difference`` (ours - paper, in the parameter's unit) and ``relative_pct``.
    """
    rows = []
    for law in ("hinf", "mpc"):
        for key, paper in TABLE3[law].items():
            value = ours[law][DEFINITIONS[key]]
            rows.append({
                "parameter": key, "law": law, "paper": paper, "ours": value,
                "difference": None if value is None else value - paper,
                "relative_pct": None if value is None else 100.0 * (value - paper) / paper,
            })
    return rows


def fit_error(metrics: dict, law: str = "mpc") -> float:
    """RMS of log(ours / paper) over Table III's four figures for one law.

    A log ratio treats "twice too fast" and "twice too slow" alike, which a
    relative error does not; inf when a figure is undefined.
    """
    logs = []
    for key, paper in TABLE3[law].items():
        value = metrics[DEFINITIONS[key]]
        if value is None or value <= 0:
            return float("inf")
        logs.append(np.log(value / paper))
    return float(np.sqrt(np.mean(np.square(logs))))


@dataclass(frozen=True)
class RwCandidate:
    r_w: float
    metrics: dict | None  # None when the design is refused (unstable)
    error: float  # fit_error, inf when refused


def search_r_w(grid=None, n_p: int = 100, n_c: int = 20, control_period: float = 0.005,
               duration: float = 10.0) -> list:
    """Search the MPC weight r_w that best reproduces Table III's MPC row.

    Each candidate's linear closed loop (exact at the samples, what the
    feedback-linearized arm follows) is simulated for a unit step and scored
    by ``fit_error``. The default grid is 241 log-spaced values over
    [1e-3, 1e1] (60 per decade), rounded to 6 decimals.

    Returns
    -------
    list of RwCandidate, best first.
    """
    grid = np.round(np.logspace(-3, 1, 241), 6) if grid is None else np.asarray(grid, dtype=float)
    n = int(round(duration / control_period)) + 1
    t = np.arange(n) * control_period
    out = []
    for r_w in grid:
        try:
            d = design(MPCSettings(n_p=n_p, n_c=n_c, r_w=float(r_w), control_period=control_period))
        except DesignError:
            out.append(RwCandidate(float(r_w), None, float("inf")))
            continue
        m = step_metrics(t, d.step_response(n), 1.0, 0.0)
        out.append(RwCandidate(float(r_w), m, fit_error(m, "mpc")))
    return sorted(out, key=lambda c: c.error)
