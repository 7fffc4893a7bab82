"""Table III's step as the controller sees the arm: encoder counts, estimators, delays, the MK4 route.

Three parts, all on the paper's plant (no joint stops, no contacts) with eq. (10) evaluated at
the sample and held (``linearize_at = "control"``: a digital torque controller, the only kind
that can read an estimate; the paper's own row, eq. (10) between samples, is shown first):

1. ``SENSING``: Table III's four figures (shoulder) for MPC and H-infinity with (1) the true
   state, (2) the ED7220C's encoder counts (``urdf/ed7220c.toml``, ``counts_per_rad = "robot"``)
   and a backward difference, (3) counts and a filtered difference, (4) counts and the Kalman
   filter; and (5) counts and the Luenberger observer.
2. The delay margin of each law: the first delay of the command (computation plus actuation, on
   the 1 ms physics grid) at which the step's overshoot exceeds 25 %, and at which it does not
   settle (``unstable``), scanning up from 0 (``first_failures``, ``SCAN_GRID``), from the
   nonlinear loop (the scan's delays as the columns of batches) and from the linear loop of
   ``armlaws.ctrl.delay_loop`` (the same scan on its exact discrete model, unstable outside the
   unit circle, and python-control's phase margin over the crossover, PM / w_c).
3. The MK4 route: outer laws sending u_c as position set-points (in counts) to the arm's own
   PID servo at the ED-MK4's rate (one ``pa`` query and reply about 11 ms at 9600 bit/s, five
   joints about 55 ms: a 55 ms outer period, and the set-points of one poll sent during the next:
   one period of computation delay), with counts and a backward difference; the best step found.
"""

from __future__ import annotations

import contextlib
import functools
import math
from pathlib import Path

import numpy as np
import pinocchio as pin

try:
    from threadpoolctl import threadpool_limits
except ImportError:  # a dependency (pyproject.toml); an environment installed before it runs BLAS as set
    threadpool_limits = None

from armlaws.core.caps import samples
from armlaws.core.io.atomic import write_text
from armlaws.core.progress import QUIET
from armlaws.ctrl.computed_torque import FeedbackLinearization
from armlaws.ctrl.delay_loop import coupled_loop, delay_margin, delayed_loop, law_controller
from armlaws.ctrl.laws import make as make_law
from armlaws.ctrl.linear_loop import step_response
from armlaws.lab.experiment import (
    Experiment,
    build_reference,
    joint_metrics,
    load_robot,
    run,
    start_of,
)
from armlaws.lab.studies.paper import DEFINITIONS
from armlaws.lab.studies.study import Context, Written
from armlaws.sim import plant_choice
from armlaws.sim.loop import LoopSettings, simulate_columns
from armlaws.sim.plant_choice import plant_settings
from armlaws.viz.sensing_plot import save_sensing
from armlaws.viz.tables import write_csv

LAWS = {"mpc": 8.0, "hinf": 15.0}  # [s] simulated, as Table III's runs
JOINT = "shoulder"  # Table III's figures are the shoulder's (all joints respond alike)
FIGURES = tuple(DEFINITIONS.values())  # rise 0-100 %, peak, settling 5 %, overshoot
HELD = LoopSettings(linearize_at="control")
COUNTS = {"counts_per_rad": "robot"}
# name -> (title, plant fields, sensing fields, loop)
SENSING = {
    "paper": ("true state, eq. (10) between samples (the paper's loop)", {}, {}, LoopSettings()),
    "true": ("(1) true state", {}, {}, HELD),
    "backward": ("(2) counts + backward difference", COUNTS, {"estimator": "backward-difference"}, HELD),
    "filtered": ("(3) counts + filtered difference", COUNTS, {"estimator": "filtered-difference"}, HELD),
    "kalman": ("(4) counts + Kalman", COUNTS, {"estimator": "kalman"}, HELD),
    "luenberger": ("(5) counts + Luenberger", COUNTS, {"estimator": "luenberger"}, HELD),
}
TARGET_PCT, TARGET_PP = 5.0, 0.5  # the target: within 5 % (0.5 pp for overshoot) of the true state
OVERSHOOT_LIMIT = 25.0  # [%] the delay margin's first criterion
SMALL_STEP = 0.05  # [rad] a step small enough for the loop to stay near its linearization
DELAY_GRID = 0.001  # [s] the physics step: delays are searched on it
DELAY_MAX = {"mpc": 0.256, "hinf": 0.512}  # [s] upper ends of the searches
MK4_PERIOD = 0.055  # [s] five `pa` queries and replies at 9600 bit/s, about 11 ms each
MK4_OUTER = {  # outer law -> (law, law_params); PD: u_c = r + kp (r - q) - kd v sent as the set-point
    "set-point = reference": ("pd", {"kp": 0.0, "kd": 0.0}),
    "PD kp 0.5": ("pd", {"kp": 0.5, "kd": 0.0}),
    "PD kp 1, kd 0.2": ("pd", {"kp": 1.0, "kd": 0.2}),
    "PD kp 2, kd 0.5": ("pd", {"kp": 2.0, "kd": 0.5}),
    "the paper's MPC at 55 ms": ("mpc", {}),
    "the paper's H-infinity at 55 ms": ("hinf", {}),
}


def figures(result) -> dict:
    m = result.metrics["joints"][JOINT]
    return {k: m[k] for k in FIGURES}


def sensing_experiment(law: str, config: str) -> Experiment:
    _, plant, sensing, loop = SENSING[config]
    return Experiment(law=law, reference="step", amplitude=1.0, duration=LAWS[law],
                      plant=plant_settings("paper", **plant), sensing=sensing, loop=loop)


def sensing_rows(cache: dict | None = None) -> list:
    """One row per law and configuration: the four figures, and their differences from (1);
    ``cache``: ``armlaws.lab.experiment.run``'s, shared by the runs."""
    rows = []
    for law in LAWS:
        base = None
        for config, (title, *_) in SENSING.items():
            result = run(sensing_experiment(law, config), cache=cache)
            f = figures(result)
            if config == "true":
                base = f
            row = {"law": law, "config": config, "title": title, **f, "diverged": result.error is not None,
                   "result": result}
            if base is not None and config != "true":
                row.update(_differences(f, base))
            rows.append(row)
    return rows


def _differences(f, base) -> dict:
    out = {}
    for k in FIGURES:
        if f[k] is None or base[k] is None:
            out[f"d_{k}"] = None
        elif k == "overshoot_pct":
            out[f"d_{k}"] = f[k] - base[k]  # [pp]
        else:
            out[f"d_{k}"] = 100.0 * (f[k] - base[k]) / base[k]  # [%]
    return out


def within_target(row) -> bool:
    return all(row.get(f"d_{k}") is not None and abs(row[f"d_{k}"]) <= (TARGET_PP if k == "overshoot_pct"
                                                                        else TARGET_PCT) for k in FIGURES)


# -- delay margins ------------------------------------------------------------------------


@functools.cache
def _law(law: str):
    """The law ``law`` of the delay scans at the loop's control period, designed once for all of
    them, nonlinear and linear, with gravity and without (an H-infinity design is a synthesis;
    the scans only read it, and neither law's design reads the arm's model)."""
    return make_law(law, control_period=HELD.control_period)


@functools.cache
def _delay_design(law: str, gravity: bool) -> tuple:
    """(the plant's robot, eq. (10)'s model of it, the law's design) of the delay scans, built
    once per law and gravity (all three are only read)."""
    robot = load_robot()
    if not gravity:
        robot.model.gravity = pin.Motion.Zero()
    model = robot.copy()  # the paper's plant: eq. (10)'s model is the plant's
    return robot, model, _law(law)


def _delay_batch(law: str, steps, variant: str = "arm") -> list:
    """Per delay of ``steps`` [physics steps]: (trajectory, per-joint metrics, error) of the step
    with that command delay (``actuation_delay``), the delays run as the columns of one batch
    (``armlaws.sim.loop.simulate_columns``: each column is its single run bit for bit). The
    variant's gravity off: plant and controller both on the arm with its gravity set to zero
    (the check of the explanation in ``markdown``)."""
    gravity, amplitude = VARIANTS[variant]
    robot, model, design = _delay_design(law, gravity)
    n = samples(LAWS[law], HELD.control_period)
    t = np.arange(n) * HELD.control_period
    plants, controllers, references, starts = [], [], [], []
    for step in steps:
        exp = Experiment(law=law, reference="step", amplitude=amplitude, duration=LAWS[law],
                         plant=plant_settings("paper", actuation_delay=step * DELAY_GRID), loop=HELD)
        reference = build_reference(exp, robot)
        q0, _ = start_of(exp, robot, reference)
        plants.append(plant_choice.build(robot, exp.plant, HELD.physics_dt, q0))
        controllers.append(FeedbackLinearization(model, design))
        references.append(reference)
        starts.append(np.asarray(q0, float))
    q_ref = np.stack([r.sample(t, q0) for r, q0 in zip(references, starts, strict=True)], axis=2)
    batch = simulate_columns(plants, controllers, q_ref, LAWS[law], HELD, q0=np.column_stack(starts), threads=1)
    return [(traj, joint_metrics(traj, reference, robot.limits.effort), error)
            for traj, reference, error in zip(batch.trajectories, references, batch.errors, strict=True)]


def _swing(q) -> float:
    """Peak-to-peak [rad] of ``q`` about its straight-line fit (a slow creep is not a swing)."""
    k = np.arange(len(q), dtype=float)
    return float(np.ptp(q - np.polyval(np.polyfit(k, q, 1), k)))


SETTLE_BAND = 0.05  # [1] of the step: Table III's settling band (5 %)
SUSTAINED = 0.9  # [1] a swing that keeps this share of itself over a quarter of the run does not decay
SWING_FLOOR = 1e-3  # [rad per rad of step] a smaller swing is settled whatever its trend


def unstable(q, target: float, step: float = 1.0) -> bool:
    """The step does not settle: its response ``q`` [rad] (n_steps,) is non-finite; or somewhere
    in the last quarter of the run it is outside the settling band (5 % of ``step`` [rad]) about
    ``target`` [rad] (a swing too large, or too slow to decay, to settle within the run); or its
    swing about a straight line there is at least SUSTAINED (0.9) of the swing over the quarter
    before and above 1 mrad per radian of step (a small growing or sustained oscillation). A slow
    creep inside the band is neither: H-infinity's approach to its target is settled."""
    if not np.all(np.isfinite(q)):
        return True
    n = len(q)
    last = q[3 * n // 4:]
    if np.max(np.abs(last - target)) > SETTLE_BAND * abs(step):
        return True
    late, before = _swing(last), _swing(q[n // 2:3 * n // 4])
    return bool(late >= SUSTAINED * before and late > SWING_FLOOR * abs(step))


_CACHE: dict = {}


# name -> (gravity, step amplitude [rad]): the nonlinear loops whose delay margins are scanned
VARIANTS = {"arm": (True, 1.0), "no_gravity": (False, 1.0), "small_step": (True, SMALL_STEP),
            "small_no_gravity": (False, SMALL_STEP)}


# The nonlinear variants scanned per law. H-infinity's small steps are left out: its slow coupled modes
# (periods of about 10 s under gravity stiffness) cannot be judged within its 15 s run.
NONLINEAR_VARIANTS = {"mpc": tuple(VARIANTS), "hinf": ("arm", "no_gravity")}


def nonlinear_batch(law: str, steps, variant: str = "arm", criteria=None) -> list:
    """Per delay of ``steps`` [physics steps]: {joint: (overshoot [%] or None, unstable)} of the
    nonlinear step with that command delay, and the arm's under the key None (its largest
    overshoot, unstable if any joint is), the delays run as one batch (``_delay_batch``; a run
    gives both criteria's figures, so ``criteria`` changes nothing)."""
    out = []
    gravity, amplitude = VARIANTS[variant]
    full = samples(LAWS[law], HELD.control_period)
    for traj, joints, error in _delay_batch(law, steps, variant):
        cut = error is not None or len(traj) != full
        verdicts = {j: (joints[j]["overshoot_pct"], cut or unstable(traj.q[:, i], traj.q_ref[-1, i], amplitude))
                    for i, j in enumerate(traj.joint_names)}
        overshoots = [o for o, _ in verdicts.values()]
        verdicts[None] = (None if any(o is None for o in overshoots) else max(overshoots),
                          any(bad for _, bad in verdicts.values()))
        out.append(verdicts)
    return out


def nonlinear_verdicts(law: str, delay: float, joint: str | None = JOINT, variant: str = "arm") -> tuple:
    """(overshoot [%] or None, unstable) of the nonlinear step with command delay ``delay`` [s]:
    ``joint``'s, or with ``joint=None`` the arm's (the largest overshoot, unstable if any joint is)."""
    return nonlinear_batch(law, [round(delay / DELAY_GRID)], variant)[0][joint]


@functools.cache
def gravity_stiffness(amplitude: float) -> np.ndarray:
    """K = M^-1 dg/dq [1/s^2], shape (nv, nv), where the step ends (start + ``amplitude`` on every
    joint): the spring a delayed gravity compensation leaves (``armlaws.ctrl.delay_loop``). Computed
    once per amplitude (the linear scans ask for it at every delay) and read-only."""
    robot = load_robot()
    model, data = robot.model, robot.model.createData()
    q = np.asarray(robot.start[0], float) + amplitude
    G = pin.computeGeneralizedGravityDerivatives(model, data, q)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle
    K = np.linalg.solve(M, G)
    K.setflags(write=False)
    return K


@functools.cache
def _linear_law(law: str):
    """The linear form of the law ``law`` (``armlaws.ctrl.delay_loop.law_controller``) of ``_law``,
    made once: the scans ask for it at every delay."""
    return law_controller(_law(law))


def _linear_loop(law: str, delay: float, variant: str) -> tuple:
    """``(A, b, C)`` of the linear loop with command delay ``delay`` [s] (``linear_verdicts``)."""
    ctrl = _linear_law(law)
    if variant == "joint_model":
        A, b, c = delayed_loop(ctrl, HELD.control_period, delay)
        return A, b, c[None, :]
    gravity, amplitude = VARIANTS[variant]
    return coupled_loop(ctrl, HELD.control_period, delay, gravity_stiffness(amplitude) * gravity)


def linear_verdicts(law: str, delay: float, joint: str | None = JOINT, variant: str = "arm",
                    overshoot: bool = True) -> tuple:
    """(overshoot [%], unstable) of the linear loop (``armlaws.ctrl.delay_loop``): the linearized
    joint for ``variant="joint_model"``, else all joints coupled by the gravity stiffness where the
    variant's step ends (``coupled_loop``); the largest overshoot of any joint, inf for an unstable
    loop, None when not asked for (``overshoot=False``: the eigenvalues only)."""
    key = ("linear", law, round(delay / DELAY_GRID), variant)
    if key not in _CACHE:
        A, _, _ = _linear_loop(law, delay, variant)
        _CACHE[key] = {"unstable": float(np.max(np.abs(np.linalg.eigvals(A)))) >= 1.0}
    found = _CACHE[key]
    if found["unstable"]:
        return math.inf, True
    if overshoot and "overshoot" not in found:
        A, b, C = _linear_loop(law, delay, variant)
        n = samples(LAWS[law], HELD.control_period)
        y = np.array([step_response(A, b, row, n) for row in C])
        found["overshoot"] = max(0.0, 100.0 * (float(np.max(y)) - 1.0)) if np.all(np.isfinite(y)) else math.inf
    return found.get("overshoot"), False


def linear_batch(law: str, steps, variant: str, criteria=("overshoot", "stable")) -> list:
    """``linear_verdicts`` per delay of ``steps`` [physics steps], under the key None (the arm's);
    the step responses only while ``criteria`` has "overshoot"."""
    return [{None: linear_verdicts(law, step * DELAY_GRID, None, variant, "overshoot" in criteria)}
            for step in steps]


# The scan's grid, (up to [ms], step [ms]): every physics step (1 ms) to 64 ms, then 2, 4 and 8 ms
# steps: above 64 ms a figure is within 3.2 % of the delay (one step) of the grid's first failure
SCAN_GRID = ((64, 1), (128, 2), (256, 4), (512, 8))
SCAN_BATCH = 32  # [delays] run as the columns of one batch of the nonlinear scan


def scan_steps(top: float) -> list:
    """The scan's delays [physics steps] from 0 up to ``top`` [s], ``SCAN_GRID``'s spacing."""
    steps, at = [], 0
    last = int(round(top / DELAY_GRID))
    for up_to, step in SCAN_GRID:
        while at < min(up_to, last):
            steps.append(at)
            at += step
    return steps + [last]


def passes(criterion: str, verdict: tuple) -> bool:
    """``verdict`` (overshoot [%] or None, unstable) passes ``criterion``: "stable" (it settles)
    or "overshoot" (it settles and overshoots at most 25 %)."""
    overshoot, bad = verdict
    if criterion == "stable":
        return not bad
    return not bad and overshoot is not None and overshoot <= OVERSHOOT_LIMIT


CRITERIA = ("overshoot", "stable")


def first_failures(batch, law: str, readings, variant: str) -> dict:
    """(criterion, reading) -> the first delay [s] of the scan up from 0 (``scan_steps``) at which
    ``reading`` (a joint, or None: the arm) fails ``criterion``, inf if none does up to
    ``DELAY_MAX``. ``batch(law, steps, variant, criteria)`` gives the verdicts of a run of delays
    for the criteria still open (``nonlinear_batch``, ``linear_batch``); the scan runs
    ``SCAN_BATCH`` delays at a time and stops once every reading has failed both criteria. Every
    delay of the grid below a figure passed."""
    grid = scan_steps(DELAY_MAX[law])
    first = {(c, r): math.inf for c in CRITERIA for r in readings}
    for k in range(0, len(grid), SCAN_BATCH):
        chunk = grid[k:k + SCAN_BATCH]
        still = tuple(c for c in CRITERIA if any(math.isinf(first[(c, r)]) for r in readings))
        for step, verdicts in zip(chunk, batch(law, chunk, variant, still), strict=True):
            for (criterion, reading), at in first.items():
                if math.isinf(at) and criterion in still and not passes(criterion, verdicts[reading]):
                    first[(criterion, reading)] = step * DELAY_GRID
        if not any(math.isinf(at) for at in first.values()):
            break
    return first


DELAY_JOINTS = ("waist", "shoulder")  # the waist carries no gravity load; the shoulder the most


def one_blas_thread():
    """A context in which numpy's BLAS and LAPACK run on one thread (threadpoolctl), else nothing
    changes. The linear scans' eigenvalues and products are of matrices of at most a few hundred
    rows, where a second BLAS thread only waits: on a loaded 2-core machine one thread ran the
    H-infinity scans 9x faster (2.2 s against 19.9 s)."""
    if threadpool_limits is None:
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


def delay_rows() -> list:
    """Per law and criterion: the first failing delays of the scans up from 0 (``first_failures``)
    of the nonlinear loop (per joint and per variant) and of the linear loop (the linearized joint,
    and with each joint's gravity stiffness), and python-control's PM / w_c of the linearized joint."""
    with one_blas_thread():
        return [_delay_row(law) for law in LAWS]


def _delay_row(law: str) -> dict:
    """``delay_rows``'s row of ``law``."""
    margin = delay_margin(_linear_law(law), HELD.control_period)
    row = {"law": law, "pm_over_wc_s": margin["delay_margin_s"],
           "phase_margin_deg": margin["phase_margin_deg"], "crossover_rad_s": margin["crossover_rad_s"]}
    for variant in VARIANTS:
        if variant not in NONLINEAR_VARIANTS[law]:
            row.update({f"{c}_{variant}_s": None for c in CRITERIA})
            continue
        readings = (*DELAY_JOINTS, None) if variant == "arm" else (None,)
        first = first_failures(nonlinear_batch, law, readings, variant)
        for (criterion, reading), at in first.items():
            row[f"{criterion}_{variant if reading is None else reading}_s"] = at
    for variant in ("joint_model", "arm", "small_step"):
        first = first_failures(linear_batch, law, (None,), variant)
        row.update({f"{c}_linear_{variant}_s": first[(c, None)] for c in CRITERIA})
    return row


# -- the MK4 route ------------------------------------------------------------------------


def mk4_experiment(params: dict, law: str = "pd") -> Experiment:
    return Experiment(law=law, law_params=params, reference="step", amplitude=1.0, duration=LAWS["mpc"],
                      plant=plant_settings("paper", **COUNTS),
                      loop=LoopSettings(control_period=MK4_PERIOD, linearize_at="control"),
                      sensing={"estimator": "backward-difference", "interface": "position",
                               "computation_delay": MK4_PERIOD})


def mk4_rows(cache: dict | None = None) -> list:
    """One row per outer law of ``MK4_OUTER``; ``cache``: ``armlaws.lab.experiment.run``'s."""
    rows = []
    for name, (law, params) in MK4_OUTER.items():
        result = run(mk4_experiment(params, law), cache=cache)
        rows.append({"outer_law": name, **figures(result), "diverged": result.error is not None,
                     "result": result})
    return rows


def best_mk4(rows) -> dict:
    """The outer law with the shortest settling time (5 %) among those that settle with at most 25 %
    overshoot."""
    settled = [r for r in rows if r["settling_time_5pct_s"] is not None and not r["diverged"]
               and r["overshoot_pct"] <= OVERSHOOT_LIMIT]
    return min(settled, key=lambda r: r["settling_time_5pct_s"]) if settled else None


def study(progress=QUIET, cache: dict | None = None) -> dict:
    """Everything ``write`` reports: the sensing table, the delay margins, the MK4 route (each a
    stage of ``progress``, ``armlaws.core.progress``); ``cache``: ``armlaws.lab.experiment.run``'s,
    shared by the runs of the table and the route."""
    cache = {} if cache is None else cache
    out = {}
    for key, text, part in (("sensing", "the sensing table", lambda: sensing_rows(cache)),
                            ("delays", "the delay margins", delay_rows),
                            ("mk4", "the MK4 route", lambda: mk4_rows(cache))):
        progress.stage(f"sensing: {text}")
        out[key] = part()
    return out


# -- the report -----------------------------------------------------------------------------

TITLES = {"mpc": "MPC", "hinf": "H-infinity"}


def _fmt(x, digits=3) -> str:
    if x is None:
        return "—"
    if isinstance(x, float) and math.isinf(x):
        return "> max"
    return f"{x:.{digits}g}"


def _ms(x) -> str:
    return "not run" if x is None else ("> max" if math.isinf(x) else f"{1000 * x:.0f}")


def _diff(row, k) -> str:
    d = row.get(f"d_{k}")
    if d is None:
        return ""
    return f" ({d:+.2f} pp)" if k == "overshoot_pct" else f" ({d:+.1f} %)"


AGREE_PCT = 10.0  # [%] the target: nonlinear and linear delay margins agree within this


def _agreement(a, b) -> str:
    """How nonlinear margin ``a`` and linear margin ``b`` [s] compare: within 10 %, within the 1 ms
    grid (a margin of a few ms), or not."""
    if not (math.isfinite(a) and math.isfinite(b)):
        return "differ"
    if b > 0 and abs(a - b) <= AGREE_PCT / 100.0 * b:
        return f"agree ({100 * (a - b) / b:+.0f} %)"
    if abs(a - b) <= DELAY_GRID + 1e-12:
        return "agree within the 1 ms grid"
    return "differ" + (f" ({100 * (a - b) / b:+.0f} %)" if b > 0 else "")


def delay_verdict(rows) -> str:
    """What the delay table says, from its numbers: which nonlinear and linear margins agree."""
    parts = []
    for r in rows:
        pairs = [("the 1 rad step", r["stable_arm_s"], "the linearized joint", r["stable_linear_joint_model_s"]),
                 ("the 1 rad step", r["stable_arm_s"], "the joints coupled by gravity stiffness",
                  r["stable_linear_arm_s"]),
                 ("the small step", r["stable_small_step_s"], "the joints coupled by gravity stiffness",
                  r["stable_linear_small_step_s"]),
                 ("the small step without gravity", r["stable_small_no_gravity_s"], "the linearized joint",
                  r["stable_linear_joint_model_s"])]
        said = [f"{nl_name} {_ms(nl)} ms vs {lin_name} {_ms(lin)} ms: {_agreement(nl, lin)}"
                for nl_name, nl, lin_name, lin in pairs if nl is not None]
        parts.append(f"- {TITLES[r['law']]} (first delay that does not settle, nonlinear, vs first unstable, "
                     f"linear; within {AGREE_PCT:g} %): " + "; ".join(said) + ".")
    return "\n".join(parts)


def markdown(s: dict) -> str:
    """sensing.md: the three tables and what they say, every number from ``s``."""
    lines = ["# Table III's step as the controller sees the arm", "",
             "The paper's plant (no joint stops, no contacts), 1 rad step on every joint, shoulder figures "
             "(rise 0-100 %, peak, settling 5 %, overshoot). Rows (1)-(4): eq. (10) evaluated at the sample "
             "and held over the 5 ms period (`linearize_at = \"control\"`), the only loop that can read an "
             "estimate; the first row is the paper's loop. Counts: the ED7220C's estimated resolution "
             "(`urdf/ed7220c.toml`, shoulder 2087 counts/rad). Differences from row (1): relative for times, "
             "percentage points for overshoot.", ""]
    lines += ["| law | sensing | t_r [s] | t_p [s] | t_s [s] | OS [%] |", "|---|---|---|---|---|---|"]
    for r in s["sensing"]:
        cells = [f"{_fmt(r[k], 4)}{_diff(r, k)}" for k in FIGURES]
        lines.append(f"| {TITLES[r['law']]} | {r['title']} | " + " | ".join(cells) + " |")
    lines.append("")
    for law in LAWS:
        kalman = next(r for r in s["sensing"] if r["law"] == law and r["config"] == "kalman")
        verdict = "within" if within_target(kalman) else "NOT within"
        lines.append(f"- {TITLES[law]}, counts + Kalman: {verdict} {TARGET_PCT:g} % ({TARGET_PP} pp for overshoot) "
                     "of the true state.")
    grid = ", ".join(f"{step} ms steps to {up_to} ms" for up_to, step in SCAN_GRID)
    lines += ["", "## Delay margins", "",
              "The first delay of the command (computation plus actuation, one torque delay on the 1 ms "
              f"physics grid, `actuation_delay`) at which the step overshoots more than {OVERSHOOT_LIMIT:g} %, "
              "and at which it does not settle, per law, scanning up from 0: every delay of the scan below a "
              f"figure passed. The scan's delays: {grid} (a figure is within one step of the scan of where "
              "its criterion starts failing: at most 3.2 % above 64 ms). Does not settle: the run diverged, "
              f"or in the last quarter of the run the response leaves the {100 * SETTLE_BAND:g} % band about its "
              "target (Table III's settling band: a swing too large, or too slow to decay, to settle within "
              f"the run), or its swing about a straight line there keeps at least {SUSTAINED:g} of its swing "
              f"over the quarter before (above {1000 * SWING_FLOOR:g} mrad per rad of step: a small sustained or "
              "growing oscillation); a slow creep inside the band, as H-infinity's approach to its target, "
              "settles. Nonlinear: per joint (the waist carries no gravity load, the shoulder the most) and "
              f"for the arm (the first joint to fail), the scan's delays run {SCAN_BATCH} at a time as the "
              "columns of one batch (each column its single run bit for bit). Linear: the exact discrete "
              "loop of `armlaws.ctrl.delay_loop` (the joint `q'' = a`, the command `a = u_c - v - q` held "
              "and delayed), unstable when an eigenvalue is on or outside the unit circle, on the same scan; "
              "and python-control's phase margin PM over the crossover w_c of the same loop broken at the "
              "command (the largest delay it tolerates, not a scan).", "",
              "Nonlinear (the arm, 1 ms physics): the 1 rad step per joint and for the whole arm, then the "
              f"whole arm without gravity (plant and eq. (10) both), with a {SMALL_STEP:g} "
              "rad step, and both. Linear (`armlaws.ctrl.delay_loop`): the linearized joint of the laws' design, "
              "then all joints coupled by the gravity stiffness K = M^-1 dg/dq where the step ends (a "
              "delayed command carries eq. (10)'s gravity compensation from where the arm was: "
              "`q'' = a(t - tau) + K (q(t - tau) - q(t))`); python-control's PM / w_c is the linearized "
              "joint's. Delays in ms.", ""]
    heads = ("| law | waist | shoulder | arm | arm, no gravity | arm, small step | arm, small, no gravity "
             "| linear: joint model | linear, K (1 rad) | linear, K (small) | PM / w_c (PM, w_c) |")
    for criterion, title in (("overshoot", f"overshoots more than {OVERSHOOT_LIMIT:g} %"),
                             ("stable", "does not settle (linear: is unstable)")):
        lines += [f"First delay at which the step {title}:", "", heads, "|---" * 11 + "|"]
        for r in s["delays"]:
            keys = [*DELAY_JOINTS, *VARIANTS, "linear_joint_model", "linear_arm", "linear_small_step"]
            lines.append(f"| {TITLES[r['law']]} | " + " | ".join(_ms(r[f"{criterion}_{k}_s"]) for k in keys)
                         + f" | {_ms(r['pm_over_wc_s'])} ({r['phase_margin_deg']:.1f} deg, "
                           f"{r['crossover_rad_s']:.3g} rad/s) |")
        lines.append("")
    lines += [delay_verdict(s["delays"]), "",
              "Why the 1 rad step's margin is not the linearized joint's: the linear loop of the laws' design "
              "assumes eq. (10) cancels the arm's dynamics exactly. A delayed command cancels them as they "
              "were tau earlier: gravity leaves the spring K (q(t - tau) - q(t)) (its diagonal where the 1 rad "
              "step ends: " + ", ".join(f"{k:.0f}" for k in np.diag(gravity_stiffness(1.0))) + " 1/s^2 per "
              "joint) against the unit stiffness of "
              "`q'' + q' + q = u_c`, and during the large, fast transient M(q) and V(q, q') are those of "
              "where the arm was. The columns without gravity and with a small step take these away one by "
              "one. Not settling within the run is stricter than losing stability: a swing that decays too "
              "slowly to enter the 5 % band by the last quarter of the run fails it, so a nonlinear figure "
              "can fall below the linear loop's stability margin. H-infinity's small "
              "steps are not run: under gravity stiffness its slow coupled modes have periods of about 10 s, "
              "longer than a quarter of its 15 s run, so they cannot be judged there (the linear loop's "
              "eigenvalues can). A figure of 1-3 ms is at the resolution of the 1 ms grid.", ""]
    lines += ["## The MK4 route", "",
              f"Outer laws sending u_c as position set-points, in whole counts, at the ED-MK4's rate "
              f"({1000 * MK4_PERIOD:g} ms: five `pa` queries and replies at 9600 bit/s, about 11 ms each; "
              "the set-points of one poll sent during the next, one period of computation delay), to the "
              "arm's own PID servo (1 ms, bandwidth 20 rad/s, estimated gains), with counts and a backward "
              "difference.", "",
              "| outer law | t_r [s] | t_p [s] | t_s [s] | OS [%] | run |", "|---|---|---|---|---|---|"]
    for r in s["mk4"]:
        lines.append(f"| {r['outer_law']} | " + " | ".join(_fmt(r[k], 4) for k in FIGURES)
                     + f" | {'diverged' if r['diverged'] else 'ran'} |")
    best = best_mk4(s["mk4"])
    text = (f"{best['outer_law']}, settling in {best['settling_time_5pct_s']:.3g} s with "
            f"{best['overshoot_pct']:.3g} % overshoot." if best else "none settles.")
    lines += ["", f"Best (shortest settling, at most {OVERSHOOT_LIMIT:g} % overshoot): " + text, ""]
    return "\n".join(lines)


def write(out, s: dict | None = None, progress=QUIET, cache: dict | None = None) -> dict:
    """Run the study (unless given; ``cache``: ``study``'s) and write ``sensing.md``, ``sensing.csv``
    and ``sensing.png``."""
    out = Path(out)
    s = study(progress, cache) if s is None else s
    write_text(out / "sensing.md", markdown(s))
    keys = ["law", "config", "title", *FIGURES, *(f"d_{k}" for k in FIGURES)]
    write_csv(s["sensing"], keys, out / "sensing.csv")
    save_sensing(s, out / "sensing.png", TITLES, JOINT)
    return s


def _figures_only(row: dict) -> dict:
    """A row without its run (the ``Result`` the figure is drawn from), as the summary holds it."""
    return {k: v for k, v in row.items() if k != "result"}


def reproduced(ctx: Context) -> Written:
    """The study as ``armlaws reproduce`` runs it (``armlaws.lab.studies.registry``)."""
    s = write(ctx.out, progress=ctx.progress, cache=ctx.cache)
    best = best_mk4(s["mk4"])
    return Written(["sensing.md", "sensing.csv", "sensing.png"],
                   {"sensing": {"rows": [_figures_only(r) for r in s["sensing"]],
                                "mk4_best": None if best is None else _figures_only(best)}},
                   "The arm as its controller sees it",
                   ["Encoder counts, estimators, delays and the ED-MK4's set-points: `sensing.md`."])

