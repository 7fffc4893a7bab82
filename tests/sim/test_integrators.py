"""Convergence orders and energy behaviour of the steppers on the unactuated arm."""

from __future__ import annotations

import numpy as np
import pytest

from armlaws.sim import integrators


def _swing(robot, stepper, dt, duration, q0):
    """Integrate the unactuated arm swinging under gravity (tau = 0)."""
    zero = np.zeros(robot.nv)

    def accel(q, v):
        return robot.forward_dynamics(q, v, zero)

    q, v = q0.copy(), np.zeros(robot.nv)
    for _ in range(int(round(duration / dt))):
        q, v = stepper(robot.model, accel, q, v, dt)
    return q, v


# The arm hanging at rest (shoulder +90 deg lowers it; wrist pitch -90 deg points the tool down).
HANG = np.array([0.0, np.pi / 2, 0.0, -np.pi / 2])
# A swing about it: far from the free arm's fast, chaotic whipping, so errors are asymptotic.
Q0 = HANG + np.array([0.0, 0.2, -0.2, 0.2])


@pytest.fixture(scope="module")
def reference_swing(ed7220c):
    return _swing(ed7220c, integrators.rk4, 1e-4, 0.4, Q0)


@pytest.mark.parametrize(("name", "order", "dts"), [
    ("semi-implicit", 1, (4e-3, 2e-3, 1e-3)),
    ("rk4", 4, (1e-2, 5e-3, 2.5e-3)),
])
def test_convergence_order(ed7220c, reference_swing, name, order, dts):
    q_ref, _ = reference_swing
    errors = [np.linalg.norm(_swing(ed7220c, integrators.get(name), dt, 0.4, Q0)[0] - q_ref) for dt in dts]
    observed = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(observed, order, atol=0.25)


def test_semi_implicit_energy_error_stays_bounded(ed7220c):
    """Symplectic Euler on the conservative, unactuated arm swinging about its hanging pose for
    10 s at 1 ms: the energy error stays within a few % of the swing energy, while explicit
    Euler, the same cost per step, gains energy steadily (20 times more at the end)."""
    dt, n = 1e-3, 10_000
    zero = np.zeros(ed7220c.nv)
    q_start = Q0

    def energy(q, v):
        return ed7220c.kinetic_energy(q, v) + ed7220c.potential_energy(q)

    def accel(q, v):
        return ed7220c.forward_dynamics(q, v, zero)

    def error_history(step):
        q, v = q_start.copy(), zero.copy()
        e = np.empty(n)
        for k in range(n):
            q, v = step(q, v)
            e[k] = energy(q, v)
        return np.abs(e - energy(q_start, zero))

    def explicit(q, v):
        return q + dt * v, v + dt * accel(q, v)

    err = error_history(lambda q, v: integrators.semi_implicit_euler(ed7220c.model, accel, q, v, dt))
    swing = energy(q_start, zero) - energy(HANG, zero)
    assert swing > 0.1  # [J], a real swing
    assert err.max() < 0.05 * swing
    assert error_history(explicit)[-1] > 20 * err.max()


def test_unknown_integrator():
    from armlaws.core.errors import ConfigError

    with pytest.raises(ConfigError, match="integrator='euler'; expected one of semi-implicit, rk4"):
        integrators.get("euler")


def test_semi_implicit_step_is_the_formula_and_leaves_its_inputs(ed7220c):
    """One step is v + dt a, then q + dt v_new (to round-off: BLAS may fuse multiply and add),
    and the caller's arrays are not modified."""
    q, v, dt = np.array([0.1, -0.2, 0.3, 0.4]), np.array([1.0, -2.0, 0.5, 0.0]), 1e-3
    a = np.array([3.0, 1.0, -4.0, 2.0])
    q_in, v_in = q.copy(), v.copy()
    q1, v1 = integrators.semi_implicit_euler(ed7220c.model, lambda qq, vv: a, q, v, dt)
    np.testing.assert_allclose(v1, v + dt * a, rtol=0, atol=1e-15)
    np.testing.assert_allclose(q1, q + dt * (v + dt * a), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(q, q_in)
    np.testing.assert_array_equal(v, v_in)


def test_add_scaled_updates_in_place_and_refuses_a_strided_target():
    y = np.array([1.0, 2.0, 3.0])
    out = integrators.add_scaled(np.array([1.0, 1.0, 1.0]), y, 0.5)
    assert out is y
    np.testing.assert_array_equal(y, [1.5, 2.5, 3.5])
    strided = np.zeros(6)[::2]  # daxpy would silently update a copy of it
    with pytest.raises(TypeError, match="C-contiguous float64"):
        integrators.add_scaled(np.ones(3), strided, 1.0)
    np.testing.assert_array_equal(strided, 0.0)
