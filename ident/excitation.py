"""Excitation design: the Fourier coefficients that make the base parameters best identifiable.

The trajectory is ``armlaws.sim.references.excitation.FourierExcitation`` (L harmonics of
``base_frequency`` per joint, starting and ending each period at rest). Its free coefficients
(``sum_l a_jl = 0`` and ``sum_l l b_jl = 0`` are eliminated: a_j1 and b_j1 follow from the
others) are chosen by SLSQP (``scipy.optimize``) to minimize the condition number of the stacked
base regressor W_1 over ``samples`` points of one period, its columns scaled to unit norm (Swevers
et al. 1997; scaling makes the figure independent of the parameters' units), subject at every
point to

- the joint position limits less ``position_margin`` [rad],
- ``velocity_fraction`` of the URDF velocity limits,
- ``effort_fraction`` of the URDF effort limits for the torque the nominal model needs
  (``armlaws.sim.model.robot.Robot.inverse_dynamics``).

The optimum is then checked on a dense grid of ``collision_samples`` points, for the limits
(which the optimizer saw only at its samples) and for self- and table collisions
(``armlaws.sim.model.collision.CollisionModel``, the pairs a run would check); a design that
fails is shrunk towards the start by ``SHRINK`` until it passes, or refused in one line.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.optimize

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Boolean, Integer, Number, Settings, setting
from armlaws.core.io.atomic import write_text
from armlaws.core.io.toml_file import toml_value
from armlaws.core.progress import QUIET
from armlaws.ident.base import BaseParameters, base_parameters
from armlaws.ident.regressor import RegressorSettings, stacked
from armlaws.sim.model.collision import CollisionModel
from armlaws.sim.references.excitation import FourierExcitation

SHRINK = 0.85  # [1] factor on the coefficients of a design that collides, per try
SHRINK_TRIES = 12  # [1] 0.85^12 = 0.14 of the optimum's amplitude at most


@dataclass(frozen=True)
class ExcitationSettings(Settings):
    """What the excitation may do, and how hard the optimizer tries (module docstring)."""

    base_frequency: float = setting(0.1, unit="Hz", check=Number(lo=0.0, lo_open=True),
                                    help="the series' fundamental (default 0.1 Hz: one period is 10 s)")
    harmonics: int = setting(5, unit="1", check=Integer(lo=2, hi=20), help="harmonics per joint")
    samples: int = setting(100, unit="1", check=Integer(lo=10, hi=10000),
                           help="points of one period where the regressor and the limits are evaluated")
    position_margin: float = setting(0.1, unit="rad", check=Number(lo=0.0), help="kept from each position limit")
    velocity_fraction: float = setting(0.6, unit="1", check=Number(lo=0.0, hi=1.0, lo_open=True),
                                       help="share of the URDF velocity limit allowed")
    effort_fraction: float = setting(0.6, unit="1", check=Number(lo=0.0, hi=1.0, lo_open=True),
                                     help="share of the URDF effort limit the nominal model may need")
    amplitude: float = setting(0.3, unit="rad/s", check=Number(lo=0.0, lo_open=True),
                               help="scale of the seeded random starting coefficients")
    iterations: int = setting(60, unit="1", check=Integer(lo=0, hi=100000), help="SLSQP iterations at most")
    seed: int = setting(0, unit="1", check=Integer(lo=0), help="seed of the starting coefficients")
    collisions: bool = setting(True, check=Boolean(), help="refuse designs with self- or table contacts")
    collision_samples: int = setting(1000, unit="1", check=Integer(lo=10, hi=100000),
                                     help="points of one period where the final design's limits and contacts are "
                                          "checked")


@dataclass
class Design:
    """An optimized excitation."""

    reference: FourierExcitation
    condition_number: float  # [1] of the column-scaled W_1 at the design's samples
    start_condition_number: float  # [1] of the starting coefficients
    shrunk: int  # times the optimum was shrunk to clear contacts
    iterations: int


def _unpack(x, nv, L):
    """Free coefficients (nv, 2 (L - 1)) -> sine, cosine (nv, L) satisfying the rest conditions."""
    x = x.reshape(nv, 2, L - 1)
    a_rest, b_rest = x[:, 0], x[:, 1]
    l = np.arange(2, L + 1)
    a = np.column_stack([-a_rest.sum(axis=1), a_rest])
    b = np.column_stack([-(b_rest * l).sum(axis=1), b_rest])
    return a, b


def condition_number(robot, reference: FourierExcitation, base: BaseParameters, coulomb_speed: float,
                     samples: int) -> float:
    """cond of the column-scaled W_1 at ``samples`` points of one period [1] (inf if a column is zero)."""
    t = np.arange(samples) * reference.period / samples
    q, v, a = reference.sample_derivatives(t)
    W1 = base.columns(stacked(robot.model, q, v, a, coulomb_speed))
    norms = np.linalg.norm(W1, axis=0)
    if np.any(norms == 0):
        return float("inf")
    s = np.linalg.svd(W1 / norms, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")


def _limits(robot, settings):
    lim = robot.limits
    lo = np.where(np.isfinite(lim.lower), lim.lower + settings.position_margin, -np.inf)
    hi = np.where(np.isfinite(lim.upper), lim.upper - settings.position_margin, np.inf)
    return lo, hi, settings.velocity_fraction * lim.velocity, settings.effort_fraction * lim.effort


def constraint_values(robot, reference: FourierExcitation, settings: ExcitationSettings, t) -> np.ndarray:
    """The design's margins at times t [s], all >= 0 when it is inside the limits, shape (6 n nv,) [rad, rad/s, N m]."""
    lo, hi, vmax, effort = _limits(robot, settings)
    q, v, a = reference.sample_derivatives(t)
    tau = np.array([robot.inverse_dynamics(q[k], v[k], a[k]) for k in range(len(t))])
    parts = [q - lo, hi - q, vmax - v, vmax + v, effort - tau, effort + tau]
    return np.concatenate([np.where(np.isfinite(p), p, 1.0).ravel() for p in parts])


def _dense_problem(robot, reference, settings, t, monitor) -> str | None:
    """What is wrong with a design on the dense grid t [s] (a limit passed, a contact), or None."""
    margins = constraint_values(robot, reference, settings, t)
    if margins.min() < 0:
        kind, k, j = np.unravel_index(int(np.argmin(margins)), (6, len(t), robot.nv))
        what = ("position", "position", "velocity", "velocity", "effort", "effort")[kind]
        return f"{robot.joint_names[j]} passes its {what} limit at t = {t[k]:.2f} s"
    if monitor is not None:
        for q, tk in zip(reference.sample(t), t, strict=True):
            contacts = monitor.contacts(q)
            if contacts:
                (a, b), _ = contacts[0]
                return f"{a} and {b} touch at t = {tk:.2f} s"
    return None


def design(robot, settings: ExcitationSettings | None = None, regressor_settings: RegressorSettings | None = None,
           q_start=None, progress=QUIET) -> Design:
    """The optimized excitation of ``robot`` (module docstring), starting at rest at ``q_start``
    [rad] (default the robot's start). ``progress`` (``armlaws.core.progress``) counts the
    optimizer's iterations (``settings.iterations`` at most) and names the dense check."""
    settings = ExcitationSettings() if settings is None else settings
    regressor_settings = RegressorSettings() if regressor_settings is None else regressor_settings
    nv, L = robot.nv, settings.harmonics
    q_start = np.asarray(robot.start[0] if q_start is None else q_start, float)
    base = base_parameters(robot.model, robot.joint_names, regressor_settings.coulomb_speed)
    t = np.arange(settings.samples) * (1.0 / settings.base_frequency) / settings.samples
    names, f0 = robot.joint_names, settings.base_frequency

    def reference_of(x):
        a, b = _unpack(np.asarray(x, float), nv, L)
        return FourierExcitation(names, f0, q_start, a, b)

    def cost(x):
        return np.log(condition_number(robot, reference_of(x), base, regressor_settings.coulomb_speed,
                                       settings.samples))

    def margins(x):
        return constraint_values(robot, reference_of(x), settings, t)

    rng = np.random.default_rng(settings.seed)
    x0 = settings.amplitude * rng.standard_normal(nv * 2 * (L - 1)) / np.tile(np.arange(2, L + 1), 2 * nv)
    for _ in range(30):  # a start inside the limits: shrink the coefficients of each joint outside them
        m = margins(x0).reshape(6, settings.samples, nv)
        if np.all(m >= 0):
            break
        outside = np.any(m < 0, axis=(0, 1))
        x0 = (x0.reshape(nv, -1) * np.where(outside, 0.8, 1.0)[:, None]).ravel()
    else:
        raise ConfigError(f"no excitation inside the limits of {robot.name} near q_start={q_start.tolist()} rad "
                          "(position_margin too large?)")
    start_cond = float(np.exp(cost(x0)))
    x, iterations = x0, 0
    if settings.iterations:
        progress.stage("SLSQP on the condition number")
        result = scipy.optimize.minimize(cost, x0, method="SLSQP", constraints=[{"type": "ineq", "fun": margins}],
                                         options={"maxiter": settings.iterations, "ftol": 1e-6},
                                         callback=lambda xk: progress.advance())
        iterations = int(result.nit)
        if np.all(np.isfinite(result.x)) and np.all(margins(result.x) >= -1e-9) and result.fun <= cost(x0):
            x = result.x
    # between the design's samples the limits may be passed slightly, and contacts are not in the
    # optimization: check both on the dense grid, shrinking towards the start until they hold
    shrunk = 0
    progress.stage("the limits and contacts on the dense grid")
    monitor = CollisionModel(robot, q_start, "base") if settings.collisions else None
    dense = np.arange(settings.collision_samples) / settings.collision_samples / settings.base_frequency
    while True:
        problem = _dense_problem(robot, reference_of(x), settings, dense, monitor)
        if problem is None:
            break
        if shrunk == SHRINK_TRIES:
            raise ConfigError(f"no excitation found inside the limits and free of contacts: {problem} even at "
                              f"{SHRINK ** shrunk:.2f} of the optimum")
        x, shrunk = SHRINK * x, shrunk + 1
    reference = reference_of(x)
    return Design(reference, float(np.exp(cost(x))), start_cond, shrunk, iterations)


def write(design_: Design, path, robot_name: str) -> Path:
    """The excitation file of a design (``armlaws.sim.references.excitation``), written atomically."""
    table = design_.reference.to_table()
    lines = ["# Excitation trajectory for identification (armlaws.ident.excitation).",
             "# Follow it with: reference = \"excitation\", task = \"<this file>\" in an experiment file.",
             "# base_frequency [Hz], q_start [rad], sine and cosine coefficients [rad/s] per joint and harmonic.",
             "[excitation]", f"robot = {toml_value(robot_name)}"]
    lines += [f"{k} = {toml_value(v)}" for k, v in table.items()]
    lines += [f"condition_number = {toml_value(design_.condition_number)}", ""]
    return write_text(Path(path), "\n".join(lines))
