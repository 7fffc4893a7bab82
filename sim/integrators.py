"""Time steppers for the arm's equations of motion, and their registry (``INTEGRATORS``).

Each stepper ``step(model, accel, q, v, dt) -> (q, v)`` advances the state by ``dt`` [s] given
``accel(q, v) -> a``, the joint accelerations [rad/s^2] of the closed loop at a state. The
loop (``armlaws.sim.loop``) steps whatever the registry names; an entry marked
``inline=True`` (semi-implicit Euler) is the one its hot path writes out (and compiles), for
speed, and the tests check that they agree bit for bit. Steppers take (nv,) vectors or (nv, N)
columns of 1-DoF joints alike. Adding an integrator is a function here and one line below.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from armlaws.core.registry import Registry


def _position(model, q, dq):
    """q moved by dq: a plain add for 1-DoF joints (nq == nv; also on (nv, N) columns),
    Pinocchio's ``integrate`` otherwise."""
    if model.nq == model.nv:
        return q + dq
    return pin.integrate(model, q, dq)


def semi_implicit_euler(model, accel, q, v, dt):
    """Semi-implicit (symplectic) Euler: ``v += dt a(q, v); q = integrate(q, dt v)``.

    Order 1, and its energy error stays bounded for conservative systems.
    Returns the new ``(q, v)``; the inputs are not modified. The arithmetic is numpy's
    elementwise ``dt * a`` then an add (two IEEE-754 roundings), as the loop's written-out
    stepper and the compiled step compute it (``armlaws.sim.stepping``).
    """
    v = np.asarray(v, dtype=float) + dt * accel(q, v)
    return _position(model, np.asarray(q, dtype=float), dt * v), v


def rk4(model, accel, q, v, dt):
    """Classical fourth-order Runge-Kutta, the accuracy reference (order 4)."""

    def shift(dq):
        return _position(model, q, dq)

    a1 = accel(q, v)
    v2 = v + 0.5 * dt * a1
    a2 = accel(shift(0.5 * dt * v), v2)
    v3 = v + 0.5 * dt * a2
    a3 = accel(shift(0.5 * dt * v2), v3)
    v4 = v + dt * a3
    a4 = accel(shift(dt * v3), v4)
    dq = dt / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
    return shift(dq), v + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)


INTEGRATORS = Registry("integrator")
INTEGRATORS.add("semi-implicit", semi_implicit_euler, inline=True,
                help="semi-implicit (symplectic) Euler, order 1: the paper's plant stepping (default)")
INTEGRATORS.add("rk4", rk4, help="classical Runge-Kutta, order 4: the accuracy reference")


def get(name: str):
    """The stepper called ``name``; ConfigError listing ``INTEGRATORS`` otherwise."""
    return INTEGRATORS.load(name)
