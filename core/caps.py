"""Sizes a run may allocate, refused before allocating: named, documented, overridable.

- ``max_samples``: logged control samples of one run (and IK samples of one task path). A run
  of n samples keeps 5 arrays of (n, nv) float64 (q_ref, q, v, tau, u_c): the default 2,000,000
  (10,000 s at the paper's 5 ms) is 560 MB for a 7-joint arm; two sweep workers fit this
  machine's 24 GiB with room.
- ``max_sweep_points``: points of one sweep spec (grid combinations x draws), 1,000,000: a
  record per point is a few kB on disk and in the table.
- ``max_physics_steps``: physics steps of one run (duration / physics_dt), 200,000,000: about 20
  minutes of wall time at the loop's few microseconds per step.

Override with the environment variables ``ARMLAWS_MAX_SAMPLES``, ``ARMLAWS_MAX_SWEEP_POINTS``
and ``ARMLAWS_MAX_PHYSICS_STEPS`` (read when a check runs). A disturbance's noise bandwidth is
bounded by physics instead (``armlaws.sim.perturbations.disturbance``): above the physics step's
Nyquist frequency the plant cannot represent it.
"""

from __future__ import annotations

import os

from armlaws.core.errors import ConfigError

DEFAULTS = {"max_samples": 2_000_000, "max_sweep_points": 1_000_000, "max_physics_steps": 200_000_000}
ENVIRONMENT = {"max_samples": "ARMLAWS_MAX_SAMPLES", "max_sweep_points": "ARMLAWS_MAX_SWEEP_POINTS",
               "max_physics_steps": "ARMLAWS_MAX_PHYSICS_STEPS"}


def limit(name: str) -> int:
    """The limit ``name`` (``DEFAULTS``), from its environment variable when set."""
    variable = ENVIRONMENT[name]
    text = os.environ.get(variable)
    if text is None:
        return DEFAULTS[name]
    try:
        value = int(text)
    except ValueError:
        raise ConfigError(f"{variable}={text!r} must be an integer") from None
    if value < 1:
        raise ConfigError(f"{variable}={value} must be >= 1")
    return value


def check_physics_steps(duration: float, physics_dt: float) -> None:
    """ConfigError when a run of ``duration`` [s] at ``physics_dt`` [s] has too many physics steps."""
    steps = duration / physics_dt
    cap = limit("max_physics_steps")
    if not steps <= cap:  # also inf: a physics step of 5e-324 s
        raise ConfigError(f"duration={duration:g} s at physics_dt={physics_dt:g} s is {steps:,.0f} physics steps; "
                          f"the limit is {cap:,} ({ENVIRONMENT['max_physics_steps']} raises it)")


def samples(duration: float, control_period: float) -> int:
    """Logged samples of a run of ``duration`` [s] at ``control_period`` [s]: from t = 0 to t = duration."""
    return int(round(duration / control_period)) + 1


def check_samples(duration: float, control_period: float, what: str = "duration") -> int:
    """The number of samples, or ConfigError naming the size and the limit, before allocating."""
    n = samples(duration, control_period)
    cap = limit("max_samples")
    if n > cap:
        raise ConfigError(f"{what}={duration:g} s at control_period={control_period:g} s is {n:,} samples; "
                          f"the limit is {cap:,} ({ENVIRONMENT['max_samples']} raises it)")
    return n
