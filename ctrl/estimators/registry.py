"""The state estimators by name: one table (``ESTIMATORS``) for settings, options and studies.

Each entry's object is an ``Estimator`` subclass with a ``settings_class``; their fields become
fields of the experiment's ``[sensing]`` table (``armlaws.lab.sensing.SensingSettings``) and
``simulate`` options. Adding an estimator is one file and one line here.
"""

from __future__ import annotations

import numpy as np

from armlaws.core.fields import check_keys, field_names
from armlaws.core.registry import Registry

ESTIMATORS = Registry("estimator")
ESTIMATORS.add("true", "armlaws.ctrl.estimators.true_state:TrueState",
               help="the measured q and v as they are (today's behaviour)")
ESTIMATORS.add("backward-difference", "armlaws.ctrl.estimators.backward_difference:BackwardDifference",
               help="v from the difference of the last two positions")
ESTIMATORS.add("filtered-difference", "armlaws.ctrl.estimators.filtered_difference:FilteredDifference",
               help="the backward difference through a Butterworth low-pass filter")
ESTIMATORS.add("kalman", "armlaws.ctrl.estimators.kalman:Kalman",
               help="steady-state Kalman filter (DARE) on q'' + q' + q = u_c, per joint")
ESTIMATORS.add("luenberger", "armlaws.ctrl.estimators.luenberger:Luenberger",
               help="observer with placed poles on q'' + q' + q = u_c, per joint")


def classes() -> list:
    """Every estimator class, in registry order."""
    return [ESTIMATORS.load(name) for name in ESTIMATORS.names()]


def make(name: str, control_period: float, q_quantum, **params):
    """The estimator ``name`` at ``control_period`` [s] for a sensor of quantum ``q_quantum``
    [rad] per joint (shape (nv,)), with the fields of its settings class from ``params``
    (other keys ignored: ``params`` may be a whole ``[sensing]`` table)."""
    cls = ESTIMATORS.load(ESTIMATORS.entry(name).name)
    own = field_names(cls.settings_class)
    settings = {k: v for k, v in params.items() if k in own}
    check_keys(settings, own, "sensing", f"estimator {name}")
    return cls(cls.settings_class(**settings), control_period, np.atleast_1d(np.asarray(q_quantum, float)))
