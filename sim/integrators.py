"""Time steppers for the arm's equations of motion, and their registry (``INTEGRATORS``).

Each stepper ``step(model, accel, q, v, dt) -> (q, v)`` advances the state by ``dt`` [s] given
``accel(q, v) -> a``, the joint accelerations [rad/s^2] of the closed loop at a state. The
loop (``armlaws.sim.loop``) steps whatever the registry names; an entry marked
``inline=True`` (semi-implicit Euler) is the one its hot path writes out, for speed, and the
tests check that the two agree. Adding an integrator is a function here and one line below.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from armlaws.sim.registry import Registry


def position_update(model):
    """``q_next = f(q, dv)``: plain addition when every joint is a 1-DoF
    revolute or prismatic joint (nq == nv), Pinocchio's ``integrate`` otherwise."""
    if model.nq == model.nv:
        return np.add
    return lambda q, dq: pin.integrate(model, q, dq)


def semi_implicit_euler(model, accel, q, v, dt):
    """Semi-implicit (symplectic) Euler: ``v += dt a(q, v); q = integrate(q, dt v)``.

    Order 1, and its energy error stays bounded for conservative systems.
    Returns the new ``(q, v)``; the inputs are not modified.
    """
    v = v + dt * accel(q, v)
    return pin.integrate(model, q, dt * v), v


def rk4(model, accel, q, v, dt):
    """Classical fourth-order Runge-Kutta, the accuracy reference (order 4)."""

    def shift(dq):
        return pin.integrate(model, q, dq)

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
