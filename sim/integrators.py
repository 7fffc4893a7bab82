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
from scipy.linalg.blas import daxpy

from armlaws.core.registry import Registry


def add_scaled(x, y, a: float) -> np.ndarray:
    """``y += a x`` in place, one BLAS ``daxpy`` call (numpy needs two: a multiply and an add,
    about 0.25 us each on a 4-vector). ``y`` must be a C-contiguous float64 array: daxpy
    silently returns a copy otherwise, which this refuses. BLAS may fuse the multiply and the
    add (one rounding instead of numpy's two): the result can differ from ``y + a * x`` in the
    last bit."""
    out = daxpy(x, y, a=a)
    if out is not y:
        raise TypeError(f"add_scaled needs y as a C-contiguous float64 array, got {y.dtype} "
                        f"{'contiguous' if y.flags.c_contiguous else 'strided'}")
    return y


def semi_implicit_euler(model, accel, q, v, dt):
    """Semi-implicit (symplectic) Euler: ``v += dt a(q, v); q = integrate(q, dt v)``.

    Order 1, and its energy error stays bounded for conservative systems.
    Returns the new ``(q, v)``; the inputs are not modified. When every joint is 1-DoF
    revolute or prismatic (nq == nv) the position update is ``q + dt v``, computed as the
    loop's hot path computes it (``add_scaled``); otherwise Pinocchio's ``integrate``.
    """
    v = add_scaled(accel(q, v), np.array(v, dtype=float), dt)
    if model.nq == model.nv:
        return add_scaled(v, np.array(q, dtype=float), dt), v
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
