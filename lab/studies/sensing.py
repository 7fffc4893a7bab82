"""Table III's step as the controller sees the arm: encoder counts, estimators, delays, the MK4 route.

Three parts, all on the paper's plant (no joint stops, no contacts) with eq. (10) evaluated at
the sample and held (``linearize_at = "control"``: a digital torque controller, the only kind
that can read an estimate; the paper's own row, eq. (10) between samples, is shown first):

1. ``SENSING``: Table III's four figures (shoulder) for MPC and H-infinity with (1) the true
   state, (2) the ED7220C's encoder counts (``urdf/ed7220c.toml``, ``counts_per_rad = "robot"``)
   and a backward difference, (3) counts and a filtered difference, (4) counts and the Kalman
   filter; and (5) counts and the Luenberger observer.
2. The delay margin of each law: the largest delay of the command (computation plus actuation,
   on the 1 ms physics grid) before the step's overshoot exceeds 25 %, and before the loop loses
   stability, from the nonlinear loop (bisection on the grid) and from the linear loop of
   ``armlaws.ctrl.delay_loop`` (the same sweep on its exact discrete model, and python-control's
   phase margin over the crossover, PM / w_c).
3. The MK4 route: outer laws sending u_c as position set-points (in counts) to the arm's own
   PID servo at the ED-MK4's rate (one ``pa`` query and reply about 11 ms at 9600 bit/s, five
   joints about 55 ms: a 55 ms outer period, and the set-points of one poll sent during the next:
   one period of computation delay), with counts and a backward difference; the best step found.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from armlaws.core.errors import SimulationDiverged
from armlaws.core.io.atomic import write_text
from armlaws.core.progress import QUIET
from armlaws.ctrl.delay_loop import coupled_loop, delay_margin, delayed_loop, law_controller
from armlaws.ctrl.laws import make as make_law
from armlaws.ctrl.linear_loop import step_response
from armlaws.lab.experiment import (
    Experiment,
    build_controller,
    build_reference,
    joint_metrics,
    load_robot,
    run,
    start_of,
)
from armlaws.lab.studies.paper import DEFINITIONS
from armlaws.lab.studies.study import Context, Written
from armlaws.sim import plant_choice
from armlaws.sim.loop import LoopSettings, simulate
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


def sensing_rows() -> list:
    """One row per law and configuration: the four figures, and their differences from (1)."""
    rows = []
    for law in LAWS:
        base = None
        for config, (title, *_) in SENSING.items():
            result = run(sensing_experiment(law, config))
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


def _delay_run(law: str, delay: float, gravity: bool = True, amplitude: float = 1.0):
    """(trajectory, per-joint metrics, error) of the step with command delay ``delay`` [s]; without
    ``gravity``, plant and controller both on the arm with its gravity set to zero (the check of
    the explanation in ``markdown``)."""
    exp = Experiment(law=law, reference="step", amplitude=amplitude, duration=LAWS[law],
                     plant=plant_settings("paper", actuation_delay=delay), loop=HELD)
    if gravity:
        result = run(exp)
        return result.trajectory, result.metrics["joints"], result.error
    robot = load_robot()
    robot.model.gravity = pin.Motion.Zero()
    reference = build_reference(exp, robot)
    q0, _ = start_of(exp, robot, reference)
    controller = build_controller(exp, robot.copy(), reference)
    plant = plant_choice.build(robot, exp.plant, exp.loop.physics_dt, q0)
    error = None
    try:
        trajectory = simulate(plant, controller, reference, exp.duration, exp.loop, q0=q0).trajectory
    except SimulationDiverged as exc:
        trajectory, error = exc.trajectory, exc
    return trajectory, joint_metrics(trajectory, reference, robot.limits.effort), error


def _swing(q) -> float:
    """Peak-to-peak [rad] of ``q`` about its straight-line fit (a slow creep is not a swing)."""
    k = np.arange(len(q), dtype=float)
    return float(np.ptp(q - np.polyval(np.polyfit(k, q, 1), k)))


def unstable(q, scale: float = 1.0) -> bool:
    """The response does not settle: non-finite, or its swing about a straight line over the last
    quarter of the run is at least SUSTAINED (0.9) of the swing over the quarter before and above 1 mrad (a
    growing or sustained oscillation; H-infinity's slow creep to its target is not one); 1 mrad per
    radian of step (``scale``)."""
    if not np.all(np.isfinite(q)):
        return True
    n = len(q)
    late, before = _swing(q[3 * n // 4:]), _swing(q[n // 2:3 * n // 4])
    return bool(late >= SUSTAINED * before and late > 1e-3 * scale)


SUSTAINED = 0.9  # [1] a swing that keeps this share of itself over a quarter of the run does not decay
_CACHE: dict = {}


# name -> (gravity, step amplitude [rad]): the nonlinear loops whose delay margins are searched
VARIANTS = {"arm": (True, 1.0), "no_gravity": (False, 1.0), "small_step": (True, SMALL_STEP),
            "small_no_gravity": (False, SMALL_STEP)}


# The nonlinear variants searched per law. H-infinity's small steps are left out: its slow coupled modes
# (periods of about 10 s under gravity stiffness) cannot be judged within its 15 s run.
NONLINEAR_VARIANTS = {"mpc": tuple(VARIANTS), "hinf": ("arm", "no_gravity")}


def nonlinear_verdicts(law: str, delay: float, joint: str | None = JOINT, variant: str = "arm") -> tuple:
    """(overshoot [%] or None, unstable) of the nonlinear step with command delay ``delay`` [s]:
    ``joint``'s, or with ``joint=None`` the arm's (the largest overshoot, unstable if any joint is)."""
    key = (law, round(delay / DELAY_GRID), variant)
    if key not in _CACHE:  # the searches (criteria, joints) share their runs
        gravity, amplitude = VARIANTS[variant]
        traj, joints, error = _delay_run(law, delay, gravity, amplitude)
        full = len(traj) == int(round(LAWS[law] / HELD.control_period)) + 1
        _CACHE[key] = {j: (joints[j]["overshoot_pct"],
                           error is not None or not full or unstable(traj.q[:, i], amplitude))
                       for i, j in enumerate(traj.joint_names)}
    verdicts = _CACHE[key]
    if joint is not None:
        return verdicts[joint]
    overshoots = [o for o, _ in verdicts.values()]
    worst = None if any(o is None for o in overshoots) else max(overshoots)
    return worst, any(bad for _, bad in verdicts.values())


def gravity_stiffness(amplitude: float) -> np.ndarray:
    """K = M^-1 dg/dq [1/s^2], shape (nv, nv), where the step ends (start + ``amplitude`` on every
    joint): the spring a delayed gravity compensation leaves (``armlaws.ctrl.delay_loop``)."""
    robot = load_robot()
    model, data = robot.model, robot.model.createData()
    q = np.asarray(robot.start[0], float) + amplitude
    G = pin.computeGeneralizedGravityDerivatives(model, data, q)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle
    return np.linalg.solve(M, G)


@functools.cache
def _linear_law(law: str):
    """The linear form of the law ``law`` (``armlaws.ctrl.delay_loop.law_controller``), designed
    once: an H-infinity design is a synthesis, and the searches ask for it about a hundred times."""
    return law_controller(make_law(law))


def linear_verdicts(law: str, delay: float, joint: str | None = JOINT, variant: str = "arm") -> tuple:
    """(overshoot [%], unstable) of the linear loop (``armlaws.ctrl.delay_loop``): the linearized
    joint for ``variant="joint_model"``, else all joints coupled by the gravity stiffness where the
    variant's step ends (``coupled_loop``); the largest overshoot of any joint."""
    key = ("linear", law, round(delay / DELAY_GRID), variant)
    if key not in _CACHE:
        ctrl = _linear_law(law)
        n = int(round(LAWS[law] / HELD.control_period)) + 1
        if variant == "joint_model":
            A, b, c = delayed_loop(ctrl, HELD.control_period, delay)
            C = c[None, :]
        else:
            gravity, amplitude = VARIANTS[variant]
            A, b, C = coupled_loop(ctrl, HELD.control_period, delay, gravity_stiffness(amplitude) * gravity)
        y = np.array([step_response(A, b, row, n) for row in C])
        rho = float(np.max(np.abs(np.linalg.eigvals(A))))
        overshoot = max(0.0, 100.0 * (float(np.max(y)) - 1.0)) if np.all(np.isfinite(y)) else math.inf
        _CACHE[key] = (overshoot, rho >= 1.0)
    return _CACHE[key]


def largest_delay(verdict, law: str, criterion: str, joint: str | None = JOINT, variant: str = "arm") -> float:
    """The largest delay on the 1 ms grid that passes ``criterion`` ("overshoot": at most 25 %,
    "stable"), by bisection on [0, DELAY_MAX] (the criteria fail from one delay on: checked at
    the ends)."""
    def ok(steps):
        overshoot, bad = verdict(law, steps * DELAY_GRID, joint, variant)
        if criterion == "stable":
            return not bad
        return not bad and overshoot is not None and overshoot <= OVERSHOOT_LIMIT

    lo, hi = 0, int(round(DELAY_MAX[law] / DELAY_GRID))
    if not ok(lo):
        return 0.0
    if ok(hi):
        return math.inf
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo * DELAY_GRID


DELAY_JOINTS = ("waist", "shoulder")  # the waist carries no gravity load; the shoulder the most


def delay_rows() -> list:
    """Per law and criterion: the largest delays from the nonlinear loop (per joint and per variant)
    and from the linear loop (the linearized joint, and with each joint's gravity stiffness), and
    python-control's PM / w_c of the linearized joint."""
    rows = []
    for law in LAWS:
        margin = delay_margin(_linear_law(law), HELD.control_period)
        row = {"law": law, "pm_over_wc_s": margin["delay_margin_s"],
               "phase_margin_deg": margin["phase_margin_deg"], "crossover_rad_s": margin["crossover_rad_s"]}
        for criterion in ("overshoot", "stable"):
            for joint in DELAY_JOINTS:
                row[f"{criterion}_{joint}_s"] = largest_delay(nonlinear_verdicts, law, criterion, joint)
            for variant in VARIANTS:
                row[f"{criterion}_{variant}_s"] = (largest_delay(nonlinear_verdicts, law, criterion, None, variant)
                                                   if variant in NONLINEAR_VARIANTS[law] else None)
            for variant in ("joint_model", "arm", "small_step"):
                row[f"{criterion}_linear_{variant}_s"] = largest_delay(linear_verdicts, law, criterion, None,
                                                                         variant)
        rows.append(row)
    return rows


# -- the MK4 route ------------------------------------------------------------------------


def mk4_experiment(params: dict, law: str = "pd") -> Experiment:
    return Experiment(law=law, law_params=params, reference="step", amplitude=1.0, duration=LAWS["mpc"],
                      plant=plant_settings("paper", **COUNTS),
                      loop=LoopSettings(control_period=MK4_PERIOD, linearize_at="control"),
                      sensing={"estimator": "backward-difference", "interface": "position",
                               "computation_delay": MK4_PERIOD})


def mk4_rows() -> list:
    rows = []
    for name, (law, params) in MK4_OUTER.items():
        result = run(mk4_experiment(params, law))
        rows.append({"outer_law": name, **figures(result), "diverged": result.error is not None,
                     "result": result})
    return rows


def best_mk4(rows) -> dict:
    """The outer law with the shortest settling time (5 %) among those that settle with at most 25 %
    overshoot."""
    settled = [r for r in rows if r["settling_time_5pct_s"] is not None and not r["diverged"]
               and r["overshoot_pct"] <= OVERSHOOT_LIMIT]
    return min(settled, key=lambda r: r["settling_time_5pct_s"]) if settled else None


def study(progress=QUIET) -> dict:
    """Everything ``write`` reports: the sensing table, the delay margins, the MK4 route (each a
    stage of ``progress``, ``armlaws.core.progress``)."""
    out = {}
    for key, text, part in (("sensing", "the sensing table", sensing_rows), ("delays", "the delay margins", delay_rows),
                            ("mk4", "the MK4 route", mk4_rows)):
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
        parts.append(f"- {TITLES[r['law']]} (stability, within {AGREE_PCT:g} %): " + "; ".join(said) + ".")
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
    lines += ["", "## Delay margins", "",
              "The largest delay of the command (computation plus actuation, one torque delay on the 1 ms "
              f"physics grid, `actuation_delay`) before the step overshoots {OVERSHOOT_LIMIT:g} %, and before "
              "it stops settling (a swing that does not decay), per law. Nonlinear: bisection on the grid, "
              "per joint (the waist carries no gravity load, the shoulder the most). Linear: the exact "
              "discrete loop of `armlaws.ctrl.delay_loop` (the joint `q'' = a`, the command "
              "`a = u_c - v - q` held and delayed), and python-control's phase margin PM over the "
              "crossover w_c of the same loop broken at the command.", "",
              "Nonlinear (the arm, 1 ms physics): the 1 rad step per joint and for the whole arm (the first "
              f"joint to fail), then the whole arm without gravity (plant and eq. (10) both), with a {SMALL_STEP:g} "
              "rad step, and both. Linear (`armlaws.ctrl.delay_loop`): the linearized joint of the laws' design, "
              "then all joints coupled by the gravity stiffness K = M^-1 dg/dq where the step ends (a "
              "delayed command carries eq. (10)'s gravity compensation from where the arm was: "
              "`q'' = a(t - tau) + K (q(t - tau) - q(t))`); python-control's PM / w_c is the linearized "
              "joint's. Delays in ms.", ""]
    heads = ("| law | waist | shoulder | arm | arm, no gravity | arm, small step | arm, small, no gravity "
             "| linear: joint model | linear, K (1 rad) | linear, K (small) | PM / w_c (PM, w_c) |")
    for criterion, title in (("overshoot", f"at most {OVERSHOOT_LIMIT:g} % overshoot"), ("stable", "settles")):
        lines += [f"Largest delay at which the step {title}:", "", heads, "|---" * 11 + "|"]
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
              "one. The nonlinear criterion compares the swings of the last two quarters of the run; "
              "H-infinity's small steps are not run: under gravity stiffness its slow coupled modes have "
              "periods of about 10 s, longer than a quarter of its 15 s run, so they cannot be judged there "
              "(the linear loop's eigenvalues can). A figure of 1-2 ms is at the resolution of the 1 ms "
              "grid.", ""]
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


def write(out, s: dict | None = None, progress=QUIET) -> dict:
    """Run the study (unless given) and write ``sensing.md``, ``sensing.csv`` and ``sensing.png``."""
    out = Path(out)
    s = study(progress) if s is None else s
    write_text(out / "sensing.md", markdown(s))
    keys = ["law", "config", "title", *FIGURES, *(f"d_{k}" for k in FIGURES)]
    write_csv(s["sensing"], keys, out / "sensing.csv")
    save_sensing(s, out / "sensing.png", TITLES, JOINT)
    return s


def reproduced(ctx: Context) -> Written:
    """The study as ``armlaws reproduce`` runs it (``armlaws.lab.studies.registry``)."""
    s = write(ctx.out, progress=ctx.progress)
    best = best_mk4(s["mk4"])
    return Written(["sensing.md", "sensing.csv", "sensing.png"],
                   {"sensing": {"rows": s["sensing"], "mk4_best": best}},
                   "The arm as its controller sees it",
                   ["Encoder counts, estimators, delays and the ED-MK4's set-points: `sensing.md`."])

