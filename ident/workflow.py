"""The whole identification of a torque log in one function: filter, differentiate, fit.

``identify(robot, t, q, tau)`` filters q with a zero-phase filter (``filtering``; tau too when
it is a measurement), differentiates q twice, drops the ends, and fits (``fit``). Each step's
refusal is one line (``NotIdentifiable``); a failed fit raises ``FitDiverged``.
``identify_voltage`` does the same for a voltage log, with the motor gains.
"""

from __future__ import annotations

import numpy as np

from armlaws.ident import filtering
from armlaws.ident.filtering import FilterSettings
from armlaws.ident.fit import Fit, FitSettings, check_motion, fit
from armlaws.ident.regressor import RegressorSettings, check_model
from armlaws.ident.voltage import VoltageFit, fit_voltage


def identify(robot, t, q, tau, filter_settings: FilterSettings | None = None, fit_settings: FitSettings | None = None,
             regressor_settings: RegressorSettings | None = None) -> Fit:
    """Identify ``robot``'s model (its inertias are the prior) from a torque log.

    Parameters
    ----------
    robot : armlaws.sim.model.robot.Robot
    t : array, shape (n,)
        [s] uniformly sampled times.
    q : array, shape (n, nv)
        [rad] measured positions (e.g. encoder counts / counts per radian).
    tau : array, shape (n, nv)
        [N m] joint torques (the torque command of an ideal source, or measured).
    """
    filter_settings = FilterSettings() if filter_settings is None else filter_settings
    fit_settings = FitSettings() if fit_settings is None else fit_settings
    regressor_settings = RegressorSettings() if regressor_settings is None else regressor_settings
    check_model(robot.model)
    q, tau = np.asarray(q, float), np.asarray(tau, float)
    check_motion(q, robot.joint_names, fit_settings.min_motion)  # before filtering: names the joint
    qf, v, a = filtering.differentiate(t, q, filter_settings)
    tau_f = filtering.smooth(t, tau, filter_settings) if filter_settings.filter_torque else tau
    keep = filtering.kept(t, filter_settings)
    return fit(robot.model, robot.joint_names, qf[keep], v[keep], a[keep], tau_f[keep], fit_settings,
               regressor_settings.coulomb_speed)


def identify_voltage(robot, t, q, u, gain_reference: float, reference_joint: int = 0,
                     filter_settings: FilterSettings | None = None, fit_settings: FitSettings | None = None,
                     regressor_settings: RegressorSettings | None = None) -> VoltageFit:
    """``identify`` for a voltage log: u [V] (n, nv) commanded, ``gain_reference`` [N m/V] the K of
    ``reference_joint`` (``armlaws.ident.voltage``)."""
    filter_settings = FilterSettings() if filter_settings is None else filter_settings
    fit_settings = FitSettings() if fit_settings is None else fit_settings
    regressor_settings = RegressorSettings() if regressor_settings is None else regressor_settings
    check_model(robot.model)
    q, u = np.asarray(q, float), np.asarray(u, float)
    check_motion(q, robot.joint_names, fit_settings.min_motion)
    qf, v, a = filtering.differentiate(t, q, filter_settings)
    uf = filtering.smooth(t, u, filter_settings) if filter_settings.filter_torque else u
    keep = filtering.kept(t, filter_settings)
    return fit_voltage(robot.model, robot.joint_names, qf[keep], v[keep], a[keep], uf[keep], gain_reference,
                       reference_joint, fit_settings, regressor_settings.coulomb_speed)
