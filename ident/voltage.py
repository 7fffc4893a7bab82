"""Identification from voltage commands: the motor gains through the regressor written in voltage space.

A drive without current loop (PWM through an H-bridge, ``armlaws.sim.actuators.dc_motor``) gives
the joint ``tau_j = K_j (u_j - k_e,j N_j q'_j)``, ``K_j = N_j eta_j k_t,j / R_j`` [N m/V]. With
the identification model ``tau = Y phi`` (``regressor``), the log's voltages u satisfy

    Y phi + D q' - K u = 0,   D_j = f_v,j + K_j k_e,j N_j  (friction and back-EMF damping),

linear in (phi, D, K) and homogeneous: one gain, ``K_ref`` of ``reference_joint``, comes from the
motor data and fixes the scale (``regressor.voltage_system``). The base parameters of Y are
those of the torque model (``base``; the viscous base parameters stand for D), the other joints'
gains are fitted beside them by weighted least squares, and the rigid-body part is made
physically consistent as for torque logs (``fit.consistent``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.ident.base import base_parameters
from armlaws.ident.errors import FitDiverged, NotIdentifiable
from armlaws.ident.fit import (
    Fit,
    FitSettings,
    check_data,
    check_motion,
    consistent,
    least_squares,
    rank_check,
    torque_nrmse,
)
from armlaws.ident.regressor import joint_of_row, stacked, standard_parameters, voltage_system


@dataclass
class VoltageFit:
    """A voltage-log identification: the torque model (its ``f_v`` entries are the total damping D)
    and the motor gains."""

    torque: Fit
    gains: np.ndarray  # [N m/V] K_j, shape (nv,); K_ref as given
    gains_std: np.ndarray  # [N m/V], 0 for the reference joint
    reference_joint: int


def fit_voltage(model, joint_names, q, v, a, u, gain_reference: float, reference_joint: int = 0,
                settings: FitSettings | None = None, coulomb_speed: float = 0.05, prior=None) -> VoltageFit:
    """Identify the model and the motor gains from filtered samples of a voltage log.

    Parameters
    ----------
    q, v, a : array, shape (n, nv)
        [rad], [rad/s], [rad/s^2].
    u : array, shape (n, nv)
        [V] the commanded voltages.
    gain_reference : float
        [N m/V] K of ``reference_joint`` (the motor data: N eta k_t / R).
    """
    settings = FitSettings() if settings is None else settings
    nv = model.nv
    q, v, a, u = (np.atleast_2d(np.asarray(x, float)) for x in (q, v, a, u))
    n = check_data(q, v, a, u, nv)
    if not (np.isfinite(gain_reference) and gain_reference > 0):
        raise ConfigError(f"gain_reference={float(gain_reference)!r} must be finite and positive [N m/V]")
    if not 0 <= reference_joint < nv:
        raise ConfigError(f"reference_joint={reference_joint} must be in [0, {nv - 1}]")
    check_motion(q, joint_names, settings.min_motion)
    base = base_parameters(model, joint_names, coulomb_speed)
    r = base.size + nv - 1
    if n * nv < settings.rows_per_parameter * r:
        raise NotIdentifiable(f"the log is too short: {n * nv} equations for {r} parameters (base parameters and "
                              f"motor gains); at least {-(-settings.rows_per_parameter * r // nv)} samples are needed")
    W1 = base.columns(stacked(model, q, v, a, coulomb_speed))
    A, b = voltage_system(W1, u, gain_reference, reference_joint)
    others = [j for j in range(nv) if j != reference_joint]
    for c, j in enumerate(others):
        if not np.any(A[:, base.size + c]):
            raise NotIdentifiable(f"the voltage of joint {joint_names[j]!r} is zero throughout: its gain is not "
                                  "identifiable")
    rank_check(A[:, :base.size], base)
    rows = joint_of_row(n, nv)
    # the torque's RMS a noise-free joint's floor is taken from is the first fit's: b is Y phi + D q'
    x, std, sigma, Aw = least_squares(A, b, rows, nv, "joint", floor_of="fit")
    if not np.all(np.isfinite(x)):
        raise FitDiverged("the least-squares parameters and gains are not finite")
    values, gains_other = x[:base.size], x[base.size:]
    if np.any(gains_other <= 0):
        j = others[int(np.argmin(gains_other))]
        raise FitDiverged(f"the fitted gain of joint {joint_names[j]!r} is {gains_other.min():.3g} N m/V, not "
                          "positive: the voltage log does not determine the motors")
    prior = standard_parameters(model) if prior is None else np.asarray(prior, float)
    standard, realizable, cuts = consistent(base, values, prior, nv, settings, Aw[:, :base.size])
    gains = np.insert(gains_other, reference_joint, gain_reference)
    gains_std = np.insert(std[base.size:], reference_joint, 0.0)
    tau = u * gains  # the torque the drive delivered before back-EMF: K u = Y phi + D q'
    predicted = (stacked(model, q, v, a, coulomb_speed) @ standard).reshape(n, nv)
    torque = Fit(list(joint_names), base, values, std[:base.size], standard, sigma, torque_nrmse(predicted, tau),
                 realizable, cuts, n, coulomb_speed)
    return VoltageFit(torque, gains, gains_std, reference_joint)
