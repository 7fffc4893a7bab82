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

from dataclasses import dataclass, replace

import numpy as np

from armlaws.core.errors import DesignError
from armlaws.ctrl.mpc import MPCSettings, design, horizon_of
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
        name -> step metrics of one joint (``armlaws.sim.metrics.step_metrics``); "hinf" is
        compared with Table III's H-infinity row, any other name ("mpc", or a reading of the
        MPC such as "mpc_positional") with its MPC row.

    Returns
    -------
    list of dict
        One row per parameter and name: ``parameter``, ``law`` (Table III's column: "hinf"
        or "mpc"), ``reading`` (the name), ``paper``, ``ours``, ``difference`` (ours -
        paper, in the parameter's unit) and ``relative_pct``.
    """
    rows = []
    for name, metrics in ours.items():
        law = "hinf" if name == "hinf" else "mpc"
        for key, paper in TABLE3[law].items():
            value = metrics[DEFINITIONS[key]]
            rows.append({
                "parameter": key, "law": law, "reading": name, "paper": paper, "ours": value,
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


# The documented r_w grid: 60 log-spaced values per decade over [1e-5, 1e1] (361 values),
# rounded to 6 significant digits. Below 1e-3 the paper's incremental design is refused
# (unstable at Np = 100, Nc = 20); the positional form's best lie around a few 1e-3.
R_W_DECADES = (-5, 1)
R_W_PER_DECADE = 60


def r_w_grid() -> np.ndarray:
    """The r_w values every search tries, shape (361,), increasing."""
    lo, hi = R_W_DECADES
    values = np.logspace(lo, hi, (hi - lo) * R_W_PER_DECADE + 1)
    return np.array([float(f"{v:.6g}") for v in values])


@dataclass(frozen=True)
class RwCandidate:
    r_w: float
    metrics: dict | None  # None when the design is refused (unstable)
    error: float  # fit_error, inf when refused
    steady_state_gain: float | None = None  # y(inf) / r of the linear loop [1]


def score(loop, control_period: float, duration: float = 10.0) -> tuple:
    """(step metrics, fit_error) of a linear closed loop (``armlaws.ctrl.linear_loop``)."""
    n = int(round(duration / control_period)) + 1
    t = np.arange(n) * control_period
    m = step_metrics(t, loop.step_response(n), 1.0, 0.0)
    return m, fit_error(m, "mpc")


def search(loop_at, grid=None, control_period: float = 0.005, duration: float = 10.0) -> list:
    """The documented search: every r_w of ``grid`` (default ``r_w_grid()``) scored by ``fit_error``.

    Parameters
    ----------
    loop_at : callable
        ``r_w -> ClosedLoop`` (``armlaws.ctrl.linear_loop``), raising DesignError when the
        design is refused; a loop that is not stable is refused too.
    control_period : float
        [s] sampling time of the loop.
    duration : float
        [s] simulated time of each unit step.

    Returns
    -------
    list of RwCandidate, best first (ties: smaller r_w first).
    """
    grid = r_w_grid() if grid is None else np.asarray(grid, dtype=float)
    out = []
    for r_w in grid:
        try:
            loop = loop_at(float(r_w))
            if loop.spectral_radius >= 1.0:
                raise DesignError(f"closed loop unstable at r_w={r_w}")
        except DesignError:
            out.append(RwCandidate(float(r_w), None, float("inf")))
            continue
        m, error = score(loop, control_period, duration)
        out.append(RwCandidate(float(r_w), m, error, loop.steady_state_gain))
    return sorted(out, key=lambda c: (c.error, c.r_w))


def search_r_w(grid=None, n_p: int = 100, n_c: int = 20, control_period: float = 0.005,
               duration: float = 10.0, **settings) -> list:
    """Search the MPC weight r_w that best reproduces Table III's MPC row.

    Each candidate's linear closed loop (exact at the samples, what the
    feedback-linearized arm follows) is simulated for a unit step and scored
    by ``fit_error`` (``search``). The grid is ``r_w_grid()``: 361
    log-spaced values over [1e-5, 1e1] (60 per decade).

    Parameters
    ----------
    n_p, n_c : int
        [samples] horizons.
    control_period : float
        [s]
    **settings
        Other ``MPCSettings`` fields (``form``, ``beyond_nc``).

    Returns
    -------
    list of RwCandidate, best first.
    """
    base = MPCSettings(n_p=n_p, n_c=n_c, control_period=control_period, **settings)
    precomputed = horizon_of(base, spectral=True)
    return search(lambda r_w: design(replace(base, r_w=r_w), precomputed=precomputed).closed_loop(),
                  grid, control_period, duration)
