"""Auxiliary laws by name, with their parameters, for the CLI, sweeps and configs.

``make("mpc", control_period=0.005, n_p=100)`` builds a law; every parameter
has a name, a unit and a default from the law's settings class. Unknown law
names and unknown parameters raise ``ConfigError`` naming them.
"""

from __future__ import annotations

import dataclasses

from armlaws.ctrl.auxiliary import AuxiliaryLaw
from armlaws.sim.errors import ConfigError


def _pd():
    from armlaws.ctrl.pd import PD, PDSettings

    return PD, PDSettings


def _mpc():
    from armlaws.ctrl.mpc import MPC, MPCSettings

    return MPC, MPCSettings


def _hinf():
    from armlaws.ctrl.hinf import Hinf, HinfSettings

    return Hinf, HinfSettings


def _mpc_qp():
    from armlaws.ctrl.mpc_qp import MPCQP, MPCQPSettings

    return MPCQP, MPCQPSettings


# name -> loader of (law class, settings class); loaded lazily so that
# importing ctrl does not import python-control or slycot.
LAWS = {"pd": _pd, "mpc": _mpc, "hinf": _hinf, "mpc-qp": _mpc_qp}


def register(name: str, loader) -> None:
    """Add a law: ``loader()`` returns (law class, settings dataclass)."""
    LAWS[name] = loader


def parameters(name: str) -> dict:
    """The parameters of a law and their defaults."""
    _, settings_cls = _lookup(name)
    return {f.name: f.default for f in dataclasses.fields(settings_cls)}


def _lookup(name):
    if name not in LAWS:
        raise ConfigError(f"law={name!r}; expected one of {', '.join(LAWS)}")
    return LAWS[name]()


def make(name: str, control_period: float = 0.005, model=None, **params) -> AuxiliaryLaw:
    """Build the auxiliary law ``name`` with settings ``params``.

    Parameters
    ----------
    name : str
        One of ``LAWS``.
    control_period : float
        [s], passed to laws whose design depends on it.
    model : sim.robot.Robot, optional
        The controller's model, passed to laws that need it (``needs_model``,
        e.g. ``mpc-qp`` for M(q) and the effort limits).
    **params
        Fields of the law's settings dataclass; None values are ignored.
    """
    law_cls, settings_cls = _lookup(name)
    fields = {f.name for f in dataclasses.fields(settings_cls)}
    params = {k: v for k, v in params.items() if v is not None}
    unknown = sorted(set(params) - fields)
    if unknown:
        raise ConfigError(
            f"law {name!r} has no parameter {', '.join(unknown)}; it takes {', '.join(sorted(fields))}"
        )
    if "control_period" in fields:
        params.setdefault("control_period", control_period)
    if getattr(law_cls, "needs_model", False):
        return law_cls(settings_cls(**params), model=model)
    return law_cls(settings_cls(**params))
