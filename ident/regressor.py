"""The identification model, linear in its parameters: tau = Y(q, q', q'') phi.

The rigid-body part is Pinocchio's joint torque regressor (``computeJointTorqueRegressor``):
eq. (6)'s ``M(q) q'' + V(q, q') + g(q)`` equals ``Y_rb phi_rb``, with per moving body, in the
frame of the joint that moves it, Pinocchio's ten dynamic parameters

    [m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]

(mass [kg], first moments [kg m], inertia about the joint frame's origin [kg m^2]). Three columns
per joint follow, in this order over all joints: the armature ``I_a`` (reflected rotor inertia
N^2 J_m [kg m^2], column q''_j), viscous friction ``f_v`` [N m s/rad] (column q'_j) and Coulomb
friction ``f_c`` [N m] (column sat(q'_j / v_s), the plant's smoothed sign,
``armlaws.sim.perturbations.friction``; v_s = 0 is the exact sign). So the standard parameter
vector is

    phi = [phi_body_1, ..., phi_body_n, I_a (nv), f_v (nv), f_c (nv)],  shape (10 nv + 3 nv,).

For voltage commands (a PWM drive without current loop, ``armlaws.sim.actuators.dc_motor``) the
joint torque is ``tau_j = K_j (u_j - k_e,j N_j q'_j)`` with ``K_j = N_j eta_j k_t,j / R_j``
[N m/V]; written in voltage space the model stays linear,

    Y phi + D q' - K u = 0,   D_j = f_v,j + K_j k_e,j N_j,

with the viscous column standing for the total damping D (friction and back-EMF cannot be told
apart from one log) and one column ``-u_j`` per joint for K_j. The equation is homogeneous: one
gain (``reference_joint``'s K, from the actuator model) fixes the scale (``voltage_system``).
Stacked arrays are sample-major: row ``k nv + j`` is joint j at sample k.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from armlaws.core.caps import check_memory
from armlaws.core.errors import ConfigError
from armlaws.core.fields import Number, Settings, setting
from armlaws.sim.perturbations.friction import DEFAULT_SMOOTHING_SPEED

BODY = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")  # Pinocchio's order
JOINT = ("Ia", "fv", "fc")  # armature, viscous, Coulomb
UNITS = {"m": "kg", "mx": "kg m", "my": "kg m", "mz": "kg m", "Ia": "kg m^2", "fv": "N m s/rad", "fc": "N m",
         **{k: "kg m^2" for k in BODY[4:]}}


@dataclass(frozen=True)
class RegressorSettings(Settings):
    """What the identification model contains besides the rigid bodies."""

    coulomb_speed: float = setting(DEFAULT_SMOOTHING_SPEED, unit="rad/s", check=Number(lo=0.0),
                                   help="v_s of the Coulomb column sat(q'/v_s) (0: the exact sign; "
                                        "default the plant's friction model)")


def check_model(model) -> None:
    """ConfigError unless every joint has one degree of freedom (nq == nv, as eq. 10 needs)."""
    if model.nq != model.nv:
        raise ConfigError(f"identification needs 1-DoF joints (nq == nv); {model.name} has nq={model.nq}, "
                          f"nv={model.nv}")


def parameter_names(joint_names) -> list:
    """Names of phi's entries: ``m_<joint>`` ... ``Izz_<joint>``, then ``Ia_``, ``fv_``, ``fc_`` per joint."""
    names = [f"{p}_{j}" for j in joint_names for p in BODY]
    return names + [f"{p}_{j}" for p in JOINT for j in joint_names]


def unit_of(name: str) -> str:
    """The unit of a parameter named by ``parameter_names``."""
    return UNITS[name.split("_", 1)[0]]


def standard_parameters(model, viscous=0.0, coulomb=0.0) -> np.ndarray:
    """phi of a Pinocchio model [SI units], shape (13 nv,): its inertias, its armature, and the
    friction given (scalars or shape (nv,))."""
    check_model(model)
    nv = model.nv
    bodies = [np.asarray(model.inertias[j].toDynamicParameters(), float) for j in range(1, model.njoints)]
    return np.concatenate([*bodies, np.asarray(model.armature, float),
                           np.broadcast_to(np.asarray(viscous, float), (nv,)),
                           np.broadcast_to(np.asarray(coulomb, float), (nv,))])


def coulomb_column(v, coulomb_speed: float) -> np.ndarray:
    """sat(v / v_s) (sign(v) for v_s = 0), the shape of v [rad/s]."""
    v = np.asarray(v, float)
    return np.sign(v) if coulomb_speed == 0 else np.clip(v / coulomb_speed, -1.0, 1.0)


def regressor(model, data, q, v, a, coulomb_speed: float = DEFAULT_SMOOTHING_SPEED) -> np.ndarray:
    """Y at one state: ``Y @ phi`` is the joint torque [N m], shape (nv, 13 nv).

    Parameters
    ----------
    model, data : pinocchio.Model, pinocchio.Data
    q, v, a : array, shape (nv,)
        [rad], [rad/s], [rad/s^2].
    coulomb_speed : float
        [rad/s] v_s of the Coulomb column.
    """
    nv = model.nv
    q, v, a = (np.asarray(x, float) for x in (q, v, a))
    Y = np.zeros((nv, 13 * nv))
    Y[:, :10 * nv] = pin.computeJointTorqueRegressor(model, data, q, v, a)
    i = np.arange(nv)
    Y[i, 10 * nv + i] = a
    Y[i, 11 * nv + i] = v
    Y[i, 12 * nv + i] = coulomb_column(v, coulomb_speed)
    return Y


def stacked(model, q, v, a, coulomb_speed: float = DEFAULT_SMOOTHING_SPEED) -> np.ndarray:
    """The regressors of n samples stacked sample-major, shape (n nv, 13 nv).

    Parameters
    ----------
    q, v, a : array, shape (n, nv)
        [rad], [rad/s], [rad/s^2] per sample.
    """
    check_model(model)
    q, v, a = (np.atleast_2d(np.asarray(x, float)) for x in (q, v, a))
    n, nv = q.shape
    if nv != model.nv or v.shape != q.shape or a.shape != q.shape:
        raise ConfigError(f"q, v and a must have shape (n, {model.nv}); got {q.shape}, {v.shape}, {a.shape}")
    # the stacked regressor, and the copies a fit makes of it (base columns, weighted rows): refused
    # in one line before any is allocated when the memory cannot hold them
    check_memory(3 * n * nv * 13 * nv * 8, f"the regressor of {n:,} samples of {nv} joints (and a fit's copies)")
    data = model.createData()
    W = np.empty((n * nv, 13 * nv))
    for k in range(n):
        W[k * nv:(k + 1) * nv] = regressor(model, data, q[k], v[k], a[k], coulomb_speed)
    return W


def joint_of_row(n: int, nv: int) -> np.ndarray:
    """The joint index of each stacked row, shape (n nv,)."""
    return np.tile(np.arange(nv), n)


def voltage_system(W, u, gain_reference: float, reference_joint: int = 0):
    """The voltage-space system ``A x = b`` of a stacked torque regressor (module docstring).

    Parameters
    ----------
    W : array, shape (n nv, 13 nv)
        ``stacked`` regressor; its viscous columns stand for the total damping D.
    u : array, shape (n, nv)
        [V] the commanded voltages.
    gain_reference : float
        [N m/V] K of ``reference_joint``, known (the actuator model: N eta k_t / R).
    reference_joint : int

    Returns
    -------
    A : array, shape (n nv, 13 nv + nv - 1)
        ``[W, -u_j columns of the other joints]``.
    b : array, shape (n nv,)
        ``K_ref u_ref`` on the reference joint's rows, 0 elsewhere.
    """
    u = np.atleast_2d(np.asarray(u, float))
    n, nv = u.shape
    if W.shape[0] != n * nv:
        raise ConfigError(f"u has {n} samples of {nv} joints; the regressor has {W.shape[0]} rows")
    rows = joint_of_row(n, nv)
    others = [j for j in range(nv) if j != reference_joint]
    U = np.zeros((n * nv, len(others)))
    flat = u.reshape(-1)
    for c, j in enumerate(others):
        U[rows == j, c] = -flat[rows == j]
    b = np.where(rows == reference_joint, gain_reference * flat, 0.0)
    return np.hstack([W, U]), b
