"""Which reading of the paper's MPC produces Table III's MPC row.

The paper publishes the incremental MPC of eq. (7)-(9), (11) at Np = 100,
Nc = 20, 5 ms, but not R_bar = r_w I. This study scores readings of that
law against the MPC row of Table III, each with the documented r_w search of
``armlaws.lab.studies.paper`` (``search``: every r_w of ``r_w_grid()`` on the
linear closed loop, exact at the samples, least RMS log-ratio to the four
figures):

- ``second_order_fit``: how well one second-order step response fits a row;
- ``READINGS``: the readings tried (sampling time, horizons in other units,
  swapped horizons, MATLAB MPC Toolbox defaults, a mismatched controller
  model, a computation delay, a terminal weight, the positional form, the LQ
  limits), and ``control_horizon_scan`` (Nc = 1..20 at Np = 100);
- ``table3_readings``: the readings Table III shows side by side;
- ``overshoot_curves``: overshoot against rise time over r_w, with the
  incremental LQ limit's overshoot at the row's rise time;
- ``convergence``: how fast the finite-horizon gains approach the LQ limit.

Nothing here draws: ``armlaws.lab.studies.reproduce`` writes the files and
figures through ``armlaws.viz``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.optimize

from armlaws.core.errors import DesignError
from armlaws.ctrl.linear_joint import A_C, B_C, C_C, discretize
from armlaws.ctrl.mpc import MPCSettings, design, horizon, prediction
from armlaws.ctrl.mpc_lq import lq_limit
from armlaws.lab.studies.paper import DEFINITIONS, R_W_PER_DECADE, TABLE3, RwCandidate, search
from armlaws.sim.metrics import second_order_step, step_metrics

ROW = TABLE3["mpc"]
TIME_TOLERANCE = 0.05  # [1] the target for each time of the row
OVERSHOOT_TOLERANCE_PP = 0.5  # [percentage points]
LONG_HORIZON = 400  # [samples] reading (3): Np = Nc = 2 s at 5 ms, four times the published 0.5 s
STEP_DURATION = 10.0  # [s] of each linear step response scored

# Continuous models a controller might have predicted with (the plant stays the joint).
MODELS = {
    "joint": (A_C, B_C, C_C),  # 1/(s^2 + s + 1), eq. (12): the paper
    "double_integrator": (np.array([[0.0, 1.0], [0.0, 0.0]]), B_C, C_C),  # 1/s^2: eq. (10) without "- q' - q"
    "integrator_lag": (np.array([[0.0, 1.0], [0.0, -1.0]]), B_C, C_C),  # 1/(s (s + 1))
}


@dataclass(frozen=True)
class Reading:
    """One way of reading the paper's MPC, scored against Table III's MPC row.

    ``settings`` give the form, horizons, tail and sampling time (their r_w is
    replaced by each candidate's); the plant is always the linearized joint.
    """

    key: str
    group: str
    title: str
    settings: MPCSettings = MPCSettings()
    controller_model: str = "joint"  # key of MODELS the law predicts with
    delay: int = 0  # [samples] between computing u and applying it
    terminal_weight: float = 1.0  # [1] on the last predicted error
    limit: bool = False  # the LQ limit (Np = Nc -> inf) instead of the finite horizon
    fixed_r_w: float | None = None  # a published default instead of the search

    def loop_at(self):
        """``r_w -> ClosedLoop`` of this reading on the joint (DesignError when refused)."""
        s = self.settings
        plant = discretize(s.control_period)
        model = plant if self.controller_model == "joint" else discretize(
            s.control_period, *MODELS[self.controller_model])
        if self.limit:
            return lambda r_w: lq_limit(replace(s, r_w=r_w), model).closed_loop(plant, self.delay)
        pred = prediction(s.form, s.n_p, s.control_period, model)
        h = horizon(pred, s.n_c, hold_last=not s.incremental and s.beyond_nc == "hold",
                    terminal_weight=self.terminal_weight, spectral=True)
        return lambda r_w: design(replace(s, r_w=r_w), model, h).closed_loop(plant, self.delay)

    def law_params(self, r_w: float) -> dict:
        """``law_params`` of an Experiment running this reading on the arm (law "mpc", its loop at
        the default 5 ms, which passes the control period)."""
        s = self.settings
        if (self.limit or self.controller_model != "joint" or self.delay or self.terminal_weight != 1.0
                or s.control_period != PAPER.control_period):
            raise DesignError(f"reading {self.key!r} is not a setting of law 'mpc' at the loop's 5 ms")
        return {"n_p": s.n_p, "n_c": s.n_c, "r_w": r_w, "form": s.form, "beyond_nc": s.beyond_nc}


@dataclass(frozen=True)
class ReadingResult:
    """A reading's search: every candidate and the best one."""

    reading: Reading
    candidates: list = field(repr=False)  # of RwCandidate, best first
    extended: bool = False  # the search went on past an end of the grid

    @property
    def best(self) -> RwCandidate:
        return self.candidates[0]

    @property
    def found(self) -> bool:
        return np.isfinite(self.best.error)

    def row(self) -> dict:
        """The best candidate against the paper: figures, differences, offset, and whether it
        lies at an end of the r_w grid (then a wider grid could do better)."""
        grid = [c.r_w for c in self.candidates]
        edge = len(grid) > 1 and self.found and self.best.r_w in (min(grid), max(grid))
        return {**reading_row(self.reading, self.best), "grid_extended": self.extended, "at_grid_edge": edge}


def compare(metrics: dict | None) -> dict:
    """Table III's MPC figures of ``metrics`` and their differences from the paper.

    Returns ``{key: value, key + "_rel_pct": ..., "overshoot_pp": ..., "worst_time_pct",
    "within_target"}`` (None throughout when ``metrics`` is None).
    """
    out = {}
    worst = 0.0
    ok = metrics is not None
    for key, paper in ROW.items():
        value = None if metrics is None else metrics[DEFINITIONS[key]]
        out[key] = value
        if key == "overshoot_pct":
            out["overshoot_pp"] = None if value is None else value - paper
            ok = ok and value is not None and abs(value - paper) <= OVERSHOOT_TOLERANCE_PP
        else:
            rel = None if value is None else 100.0 * (value - paper) / paper
            out[key + "_rel_pct"] = rel
            ok = ok and rel is not None and abs(rel) <= 100.0 * TIME_TOLERANCE
            worst = max(worst, abs(rel)) if rel is not None else float("inf")
    out["worst_time_pct"] = None if metrics is None else worst
    out["within_target"] = bool(ok)
    return out


def reading_row(reading: Reading, candidate: RwCandidate) -> dict:
    s = reading.settings
    gain = candidate.steady_state_gain
    return {
        "key": reading.key, "group": reading.group, "reading": reading.title,
        "form": s.form, "n_p": "inf" if reading.limit else s.n_p, "n_c": "inf" if reading.limit else s.n_c,
        "beyond_nc": s.beyond_nc, "control_period_s": s.control_period,
        "r_w": candidate.r_w if np.isfinite(candidate.error) else None,
        "r_w_source": "published default" if reading.fixed_r_w is not None else "search",
        "fit_error": candidate.error if np.isfinite(candidate.error) else None,
        **compare(candidate.metrics),
        "steady_state_offset": None if gain is None else 1.0 - gain,
    }


EXTRA_DECADES = 2  # [1] how far a search goes on past an end of the grid where its best lies


def search_reading(reading: Reading, grid=None) -> ReadingResult:
    """The documented r_w search (``armlaws.lab.studies.paper.search``) for one reading.

    When the best r_w is an end of the grid, the search goes on past it for
    ``EXTRA_DECADES`` decades at the grid's density (``ReadingResult.extended``).
    """
    if reading.fixed_r_w is not None:
        grid = [reading.fixed_r_w]
    loop_at, period = reading.loop_at(), reading.settings.control_period
    candidates = search(loop_at, grid, period, STEP_DURATION)
    values = sorted(c.r_w for c in candidates)
    best = candidates[0]
    extended = False
    if np.isfinite(best.error) and len(values) > 1 and best.r_w in (values[0], values[-1]):
        ratio = values[-1] / values[-2] if best.r_w == values[-1] else values[0] / values[1]
        beyond = [float(f"{v:.6g}") for v in best.r_w * ratio ** np.arange(1, EXTRA_DECADES * R_W_PER_DECADE + 1)]
        candidates = sorted(candidates + search(loop_at, beyond, period, STEP_DURATION),
                            key=lambda c: (c.error, c.r_w))
        extended = True
    return ReadingResult(reading, candidates, extended)
# -- the readings ---------------------------------------------------------------------

PAPER = MPCSettings()  # Np = 100, Nc = 20, 5 ms, incremental (r_w replaced by the search)


def _readings() -> list:
    out = [Reading("paper", "published", "the paper's equations (incremental), Np = 100, Nc = 20, T = 5 ms",
                   PAPER)]
    for ms in (1, 2, 10, 20, 50, 100):
        out.append(Reading(f"T={ms}ms", "sampling time",
                           f"sampling time {ms} ms (Np = 100, Nc = 20 samples: Np T = {0.1 * ms:g} s)",
                           replace(PAPER, control_period=ms / 1000.0)))
    out += [
        Reading("ms-horizons", "horizon units", "Np = 100 ms, Nc = 20 ms at 5 ms (Np = 20, Nc = 4 samples)",
                replace(PAPER, n_p=20, n_c=4)),
        Reading("1ms-horizons", "horizon units",
                "horizons kept in time (0.5 s, 0.1 s) at the 1 ms physics step (Np = 500, Nc = 100)",
                replace(PAPER, n_p=500, n_c=100, control_period=0.001)),
        Reading("swapped", "swapped horizons",
                "Np = 20, Nc = 100 is not a horizon (Nc > Np); the nearest, Np = Nc = 20",
                replace(PAPER, n_p=20, n_c=20)),
        Reading("nc=np", "swapped horizons", "Np = Nc = 100", replace(PAPER, n_c=100)),
        Reading("matlab", "MATLAB MPC Toolbox",
                "Toolbox defaults: p = 10, m = 2, weights y 1, du 0.1 (r_w = 0.1^2)",
                replace(PAPER, n_p=10, n_c=2), fixed_r_w=0.01),
        Reading("matlab-horizons", "MATLAB MPC Toolbox", "Toolbox default horizons p = 10, m = 2, r_w searched",
                replace(PAPER, n_p=10, n_c=2)),
        Reading("matlab-weights", "MATLAB MPC Toolbox",
                "Toolbox default weights (r_w = 0.01) at Np = 100, Nc = 20", PAPER, fixed_r_w=0.01),
        Reading("model-1/s2", "controller model", "controller predicts with 1/s^2 (plant 1/(s^2+s+1))",
                PAPER, controller_model="double_integrator"),
        Reading("model-1/s(s+1)", "controller model", "controller predicts with 1/(s(s+1))",
                PAPER, controller_model="integrator_lag"),
        Reading("delay", "computation delay", "one-sample delay: u computed at k applied at k + 1",
                PAPER, delay=1),
    ]
    for w in (10.0, 100.0, 1000.0):
        out.append(Reading(f"terminal-{w:g}", "terminal weight",
                           f"terminal weight {w:g} on the last predicted error", PAPER, terminal_weight=w))
    out += [
        Reading("incremental-lq", "LQ limit", "the paper's incremental form, Np = Nc -> inf (DARE)",
                PAPER, limit=True),
        Reading("positional-hold", "positional form",
                "positional, Np = 100, Nc = 20, u held beyond Nc", replace(PAPER, form="positional")),
        Reading("positional-zero", "positional form",
                "positional, Np = 100, Nc = 20, u = 0 beyond Nc (the printed Phi)",
                replace(PAPER, form="positional", beyond_nc="zero")),
        Reading("positional-100", "positional form", "positional, Np = Nc = 100",
                replace(PAPER, form="positional", n_c=100)),
        Reading("positional-long", "positional form",
                f"positional, Np = Nc = {LONG_HORIZON} ({LONG_HORIZON * 0.005:g} s)",
                replace(PAPER, form="positional", n_p=LONG_HORIZON, n_c=LONG_HORIZON)),
        Reading("positional-lq", "LQ limit", "positional form, Np = Nc -> inf (DARE)",
                replace(PAPER, form="positional"), limit=True),
    ]
    return out


READINGS = tuple(_readings())
CONTROL_HORIZONS = tuple(range(1, 21))  # [samples] Nc scanned at Np = 100


def control_horizon_reading(n_c: int) -> Reading:
    return Reading(f"nc={n_c}", "control horizon", f"the paper's equations, Np = 100, Nc = {n_c}",
                   replace(PAPER, n_c=n_c))


def readings_tried(grid=None) -> dict:
    """key -> ReadingResult for every reading of ``READINGS``."""
    return {r.key: search_reading(r, grid) for r in READINGS}


def same_search(a: Reading, b: Reading) -> bool:
    """Whether readings ``a`` and ``b`` search the same law (all but their key, group and title equal)."""
    return replace(a, key=b.key, group=b.group, title=b.title) == b


def control_horizon_scan(grid=None, tried: dict | None = None) -> list:
    """ReadingResult for the paper's equations at Np = 100 and each Nc of ``CONTROL_HORIZONS``; a
    reading of ``tried`` (``readings_tried(grid)``'s) that searches the same law gives its candidates
    instead of a second search (Nc = 20 is the paper's reading)."""
    out = []
    for n_c in CONTROL_HORIZONS:
        reading = control_horizon_reading(n_c)
        done = next((r for r in (tried or {}).values() if same_search(r.reading, reading)), None)
        out.append(search_reading(reading, grid) if done is None else
                   ReadingResult(reading, done.candidates, done.extended))
    return out


# Table III's MPC readings (``table3_readings``): key -> name of its run (``table3.csv``) and title.
TABLE3_READINGS = {
    "paper": ("mpc", "(1) the paper's equations, published settings"),
    "positional": ("mpc_positional", "(2) positional form, published settings"),
    "positional_long": ("mpc_positional_long", "(3) positional form, long horizon"),
    "control_horizon": ("mpc_control_horizon", "(4) the paper's equations, Nc searched"),
}


def table3_readings(tried: dict, scan: list) -> dict:
    """The readings Table III shows, from the searches already made.

    (1) ``paper``: the paper's equations at the published settings; (2)
    ``positional``: the positional form at the published settings, the better
    of its two tails (u held or zero beyond Nc); (3) ``positional_long``: the
    positional form at Np = Nc = ``LONG_HORIZON``; (4) ``control_horizon``: the
    paper's equations at Np = 100 with the best Nc of the scan (not among the
    first readings: added because it reproduces the row too).
    """
    tails = [tried["positional-hold"], tried["positional-zero"]]
    return {
        "paper": tried["paper"],
        "positional": min(tails, key=lambda r: r.best.error),
        "positional_long": tried["positional-long"],
        "control_horizon": min(scan, key=lambda r: (r.best.error, r.reading.settings.n_c)),
    }


# -- the second-order consistency fit ------------------------------------------------------


def second_order_response(zeta: float, wn: float, t) -> np.ndarray:
    """Unit step response of ``wn^2 / (s^2 + 2 zeta wn s + wn^2)``, 0 < zeta < 1, at t [s]."""
    wd = wn * np.sqrt(1.0 - zeta * zeta)
    t = np.asarray(t, dtype=float)
    return 1.0 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / np.sqrt(1.0 - zeta * zeta) * np.sin(wd * t))


def second_order_figures(zeta: float, wn: float, samples: int = 20001) -> dict:
    """Table III's four figures of the second-order step, with the definitions of
    ``armlaws.lab.studies.paper`` (``step_metrics`` on a fine grid: 20000 samples over
    12 / (zeta wn), the settling time to a few 1e-4 s; rise, peak, overshoot in closed form)."""
    t = np.linspace(0.0, 12.0 / (zeta * wn), samples)
    m = step_metrics(t, second_order_response(zeta, wn, t), 1.0, 0.0)
    m.update(second_order_step(zeta, wn))
    return {key: m[DEFINITIONS[key]] for key in ROW}


def second_order_fit(row: dict) -> dict:
    """The (zeta, omega_n) whose step response best fits one Table III row (least RMS log-ratio).

    Parameters
    ----------
    row : dict
        Table III's four figures (``TABLE3["mpc"]``).

    Returns
    -------
    dict
        ``zeta``, ``omega_n_rad_s``, the fitted ``figures``, ``rel_pct`` per time,
        ``overshoot_pp``, ``rms_log_ratio``, ``worst_pct`` (the largest relative misfit
        of the four, overshoot included), and the shape ratios peak/rise and settle/rise
        of the row and of the fit.
    """
    def error(p):
        zeta, log_wn = p
        if not 0.05 < zeta < 0.99:
            return 1e3
        fig = second_order_figures(zeta, np.exp(log_wn), 4001)
        logs = [np.log(fig[k] / v) for k, v in row.items() if fig[k] is not None and fig[k] > 0]
        return float(np.sqrt(np.mean(np.square(logs)))) if len(logs) == len(row) else 1e3

    # start: zeta from the overshoot, omega_n from the rise time (closed forms)
    log_os = np.log(row["overshoot_pct"] / 100.0)
    zeta0 = -log_os / np.sqrt(np.pi ** 2 + log_os ** 2)
    wn0 = second_order_step(zeta0, 1.0)["rise_time_0_100_s"] / row["rise_time_s"]
    best = scipy.optimize.minimize(error, [zeta0, np.log(wn0)], method="Nelder-Mead",
                                   options={"xatol": 1e-6, "fatol": 1e-9, "maxiter": 2000})
    zeta, wn = float(best.x[0]), float(np.exp(best.x[1]))
    fig = second_order_figures(zeta, wn)
    rel = {k: 100.0 * (fig[k] - v) / v for k, v in row.items()}
    logs = [np.log(fig[k] / v) for k, v in row.items()]
    return {
        "zeta": zeta, "omega_n_rad_s": wn, "figures": fig,
        "rel_pct": {k: rel[k] for k in row if k != "overshoot_pct"},
        "overshoot_pp": fig["overshoot_pct"] - row["overshoot_pct"],
        "rms_log_ratio": float(np.sqrt(np.mean(np.square(logs)))),
        "worst_pct": float(max(abs(v) for v in rel.values())),
        "row_ratios": {"peak_over_rise": row["peak_time_s"] / row["rise_time_s"],
                       "settle_over_rise": row["settling_time_s"] / row["rise_time_s"]},
        "fit_ratios": {"peak_over_rise": fig["peak_time_s"] / fig["rise_time_s"],
                       "settle_over_rise": fig["settling_time_s"] / fig["rise_time_s"]},
    }


# -- overshoot against rise time -------------------------------------------------------------


def curve(result: ReadingResult) -> tuple:
    """(rise times [s], overshoots [%], r_w) over the grid, sorted by r_w, stable designs that
    reach the reference only."""
    pts = sorted((c.r_w, c.metrics["rise_time_0_100_s"], c.metrics["overshoot_pct"])
                 for c in result.candidates if c.metrics is not None and c.metrics["rise_time_0_100_s"] is not None)
    if not pts:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    r_w, tr, os_ = (np.array(x) for x in zip(*pts, strict=True))
    return tr, os_, r_w


def overshoot_at_rise_time(result: ReadingResult, rise_time: float = ROW["rise_time_s"]) -> list:
    """Overshoots [%] where the reading's curve (over r_w) crosses ``rise_time`` [s],
    linearly interpolated between neighbouring r_w; empty if it never does."""
    tr, os_, _ = curve(result)
    out = []
    for i in range(len(tr) - 1):
        a, b = tr[i] - rise_time, tr[i + 1] - rise_time
        if a == 0.0:
            out.append(float(os_[i]))
        elif a * b < 0.0:
            w = a / (a - b)
            out.append(float(os_[i] + w * (os_[i + 1] - os_[i])))
    return out


def overshoot_curves(tried: dict, scan: list, table: dict) -> dict:
    """label -> (rise times, overshoots) for the figure: both forms at the published settings,
    the long horizon, both LQ limits and the best control horizon."""
    picks = {
        "incremental, Np = 100, Nc = 20 (paper)": tried["paper"],
        "incremental, LQ limit": tried["incremental-lq"],
        f"incremental, Np = 100, Nc = {table['control_horizon'].reading.settings.n_c}":
            table["control_horizon"],
        "positional, Np = 100, Nc = 20, u = 0 beyond Nc": tried["positional-zero"],
        "positional, Np = 100, Nc = 20, u held": tried["positional-hold"],
        f"positional, Np = Nc = {LONG_HORIZON}": tried["positional-long"],
        "positional, LQ limit": tried["positional-lq"],
    }
    return {label: curve(result)[:2] for label, result in picks.items()}


# -- convergence to the LQ limit ---------------------------------------------------------------

CONVERGENCE_HORIZONS = (100, 150, 200, 300, 400, 500, 600)  # [samples] Np = Nc


def convergence(settings: MPCSettings, horizons=CONVERGENCE_HORIZONS) -> dict:
    """Relative error of the finite-horizon first-move gains (Np = Nc = N) against the LQ limit.

    Returns
    -------
    dict
        ``rows`` (N, error of K_y, error of K_mpc (max over entries, relative to max |K_mpc|),
        or "refused"), ``spectral_radius`` rho of the limit's loop, and the measured rates per
        sample: a least-squares fit of log(error) against N over the horizons whose design is
        stable, to compare with rho (K_y) and rho^2 (K_mpc).
    """
    limit = lq_limit(settings)
    rows = []
    for n in horizons:
        try:
            d = design(replace(settings, n_p=n, n_c=n))
        except DesignError:
            rows.append({"n": n, "K_y_error": None, "K_mpc_error": None, "status": "refused (unstable)"})
            continue
        rows.append({
            "n": n,
            "K_y_error": abs(d.K_y - limit.K_y) / abs(limit.K_y),
            "K_mpc_error": float(np.max(np.abs(d.K_mpc - limit.K_mpc)) / np.max(np.abs(limit.K_mpc))),
            "status": "ok",
        })
    ok = [r for r in rows if r["status"] == "ok" and r["K_mpc_error"] > 0 and r["K_y_error"] > 0]

    def rate(key):
        if len(ok) < 2:
            return None
        n = np.array([r["n"] for r in ok], dtype=float)
        slope = np.polyfit(n, np.log([r[key] for r in ok]), 1)[0]
        return float(np.exp(slope))

    return {"form": settings.form, "r_w": settings.r_w, "rows": rows,
            "spectral_radius": limit.spectral_radius, "K_y_rate": rate("K_y_error"),
            "K_mpc_rate": rate("K_mpc_error")}
