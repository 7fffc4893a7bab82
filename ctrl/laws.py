"""The auxiliary laws by name: one table (``LAWS``) for the CLI, experiment files, sweeps and errors.

``make("mpc", control_period=0.005, n_p=100)`` builds a law. Each law class names its settings
dataclass (``settings_class``), whose fields carry unit, default, help and checks
(``armlaws.core.fields``); the command-line options and experiment-file keys of a law are read
from it. Adding a law in this package is one file (the class and its settings) and one line
below; a law in another package registers itself through the entry-point group
``armlaws.laws`` (docs/extending.md, "A law").
"""

from __future__ import annotations

from armlaws.core.errors import ConfigError
from armlaws.core.fields import field_info
from armlaws.core.registry import PluginError, Registry
from armlaws.ctrl.auxiliary import AuxiliaryLaw
from armlaws.ctrl.commands.registry import kind as command_kind

LAWS = Registry("law", entry_points="armlaws.laws")
LAWS.add("pd", "armlaws.ctrl.pd:PD", help="PD baseline on the linearized joints")
LAWS.add("mpc", "armlaws.ctrl.mpc:MPC", help="the paper's MPC, eq. (7)-(9), (11)")
LAWS.add("hinf", "armlaws.ctrl.hinf:Hinf", help="the paper's H-infinity S/KS law, eq. (16)-(17)")
LAWS.add("mpc-qp", "armlaws.ctrl.mpc_qp:MPCQP", help="eq. (9)'s cost as a QP with torque, rate and joint limits")


def law_class(name: str):
    """The class of law ``name``; ConfigError for an unknown name or a broken plug-in (one the
    command line refused for a clashing flag included: ``LAWS.broken``)."""
    if name in LAWS.broken:
        raise PluginError(LAWS.broken[name])
    cls = LAWS.load(name)
    entry = LAWS.entry(name)
    if not (isinstance(cls, type) and issubclass(cls, AuxiliaryLaw)) or getattr(cls, "settings_class", None) is None:
        message = (f"plug-in law {name!r} from {entry.distribution} ({entry.target}) is not an "
                   "AuxiliaryLaw subclass with a settings_class")
        LAWS.broken[name] = message
        raise PluginError(message)
    return cls


def settings_class(name: str):
    """The settings dataclass of law ``name``."""
    return law_class(name).settings_class


def summary(name: str) -> str:
    """One line on law ``name``: the registry's help, or a plug-in class's first docstring line."""
    entry = LAWS.entry(name)
    if entry.help:
        return entry.help
    doc = (law_class(name).__doc__ or "").strip().splitlines()
    return doc[0] if doc else f"law {name} ({entry.distribution})"


def parameters(name: str) -> dict:
    """The parameters of a law and their defaults."""
    return {n: default for n, default, _ in field_info(settings_class(name))}


def check_params(name: str, params: dict):
    """The settings of law ``name`` built from ``params`` (None values ignored): ConfigError for a
    parameter the law does not have or a value its settings refuse."""
    fields = set(parameters(name))
    params = {k: v for k, v in params.items() if v is not None}
    unknown = sorted(set(params) - fields)
    if unknown:
        raise ConfigError(
            f"law {name!r} has no parameter {', '.join(unknown)}; it takes {', '.join(sorted(fields))}"
        )
    return settings_class(name)(**params)


def make(name: str, control_period: float = 0.005, model=None, **params) -> AuxiliaryLaw:
    """Build the auxiliary law ``name`` with settings ``params``.

    Parameters
    ----------
    name : str
        One of ``LAWS``.
    control_period : float
        [s], passed to laws whose design depends on it.
    model : armlaws.sim.model.robot.Robot, optional
        The controller's model, passed to laws that need it (``needs_model``,
        e.g. ``mpc-qp`` for M(q) and the effort limits).
    **params
        Fields of the law's settings dataclass; None values are ignored.
    """
    law_cls = law_class(name)
    params = {k: v for k, v in params.items() if v is not None}
    if "control_period" in parameters(name):
        params.setdefault("control_period", control_period)
    settings = check_params(name, params)
    if getattr(law_cls, "needs_model", False):
        return law_cls(settings, model=model)
    return law_cls(settings)


def resolved_params(name: str, params: dict, command: str = "torque") -> dict:
    """``params`` for the law ``name`` as a run of command kind ``command`` uses them: when the kind
    sends u_c to the arm's own servo (``servoes``: ``position``), the law's ``servo_defaults`` for
    what ``params`` leaves unset (absent or None), since its other defaults are designed on eq. (10)'s
    plant (``AuxiliaryLaw.servo_defaults``)."""
    params = dict(params)
    if command_kind(command).servoes:
        for key, value in law_class(name).servo_defaults.items():
            if params.get(key) is None:
                params[key] = value
    return params
