"""Experiment files: an ``Experiment`` written as TOML (``armlaws simulate --config exp.toml``).

Every key is an ``Experiment`` field; three of them are tables::

    law = "mpc-qp"            # ctrl.laws.LAWS
    reference = "step"        # "step", "ramp" or "sine"
    amplitude = [2.0, -1.0, 1.5, 1.5]   # [rad], one value or one per joint
    duration = 3.0            # [s]
    effort_scale = 0.3        # [1] factor on the URDF effort limits

    [law_params]              # fields of the law's settings class (units there)
    solver = "proxqp"
    rate_limit = 20.0         # [rad/s]

    [loop]                    # sim.loop.LoopSettings
    control_period = 0.005    # [s]

    [plant]                   # sim.perturbations.PlantSettings
    seed = 1
    saturation = true
    payload = 1.0             # [kg] at the tool

    [[plant.disturbances]]    # sim.perturbations.TorqueDisturbance, one table each
    kind = "pulse"
    joints = ["shoulder"]
    start = 1.0               # [s]
    duration = 0.1            # [s]
    magnitude = 5.0           # [N m]

A task-space reference (``reference = "line"``, ...) takes its description
from the same file: a ``[task]`` table and ``[line]``, ``[circle]``,
``[waypoints]`` or ``[quintic]`` (``sim.cartesian.load_task``). An unknown
key anywhere else is a ``ConfigError`` naming it (``plant.viscus``) and the
keys expected there. Command-line options override the file
(``merge``): a table given on both sides is merged key by key.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from armlaws.sim.errors import ConfigError

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

TABLES = ("law_params", "loop", "plant")


def _field_names(cls) -> list:
    return [f.name for f in dataclasses.fields(cls)]


def _check_keys(table: dict, allowed, where: str, source: str) -> None:
    for key in table:
        if key not in allowed:
            name = f"{where}.{key}" if where else key
            raise ConfigError(f"{source}: unknown key {name!r}; expected one of "
                              f"{', '.join(sorted(allowed))}")


def read(path) -> dict:
    """The TOML file at ``path`` as a dict; ConfigError if missing or malformed."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"config file {str(path)!r} cannot be read: {exc.strerror}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None


def merge(base: dict, override: dict) -> dict:
    """``base`` with ``override`` on top; the tables of ``TABLES`` merge key by key."""
    out = dict(base)
    for key, value in override.items():
        if key in TABLES and isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = {**out[key], **value}
        else:
            out[key] = value
    return out


def experiment_from_dict(data: dict, source: str = "config"):
    """Build an ``Experiment`` from a (TOML-shaped) dict; unknown keys are ConfigErrors."""
    from armlaws.ctrl.laws import parameters
    from armlaws.lab.experiment import Experiment
    from armlaws.sim.loop import LoopSettings
    from armlaws.sim.perturbations import PlantSettings, TorqueDisturbance
    from armlaws.sim.references.cartesian import KINDS

    # A task-space reference's description (sim.cartesian.load_task) may live in the
    # same file: its [task] table and one table per path kind.
    task_tables = {k: data[k] for k in ("task", *KINDS) if isinstance(data.get(k), dict)}
    data = {k: v for k, v in data.items() if k not in task_tables}
    _check_keys(data, _field_names(Experiment), "", source)
    kwargs = {k: v for k, v in data.items() if k not in TABLES}
    if task_tables:
        kwargs["task"] = task_tables
    for key in TABLES:
        if key in data and not isinstance(data[key], dict):
            raise ConfigError(f"{source}: {key!r} must be a table ([{key}])")
    if "locked" in kwargs and kwargs["locked"] is not None:
        kwargs["locked"] = tuple(kwargs["locked"])

    law = kwargs.get("law", "pd")
    law_params = dict(data.get("law_params", {}))
    _check_keys(law_params, parameters(law), "law_params", source)
    kwargs["law_params"] = law_params

    loop = data.get("loop", {})
    _check_keys(loop, _field_names(LoopSettings), "loop", source)
    kwargs["loop"] = LoopSettings(**loop)

    plant = dict(data.get("plant", {}))
    _check_keys(plant, _field_names(PlantSettings), "plant", source)
    disturbances = plant.get("disturbances", ())
    if isinstance(disturbances, dict):
        disturbances = [disturbances]
    checked = []
    for i, d in enumerate(disturbances):
        if isinstance(d, TorqueDisturbance):
            checked.append(d)
            continue
        if not isinstance(d, dict):
            raise ConfigError(f"{source}: plant.disturbances[{i}] must be a table ([[plant.disturbances]])")
        _check_keys(d, _field_names(TorqueDisturbance), f"plant.disturbances[{i}]", source)
        checked.append(TorqueDisturbance(**{k: tuple(v) if k == "joints" else v
                                            for k, v in d.items()}))
    plant["disturbances"] = tuple(checked)
    kwargs["plant"] = PlantSettings(**plant)
    try:
        return Experiment(**kwargs)
    except TypeError as exc:  # a value of the wrong kind for a field
        raise ConfigError(f"{source}: {exc}") from None


def load_experiment(path, overrides: dict | None = None):
    """The experiment of the TOML file ``path``, with ``overrides`` (e.g. from the CLI) on top."""
    data = read(path)
    return experiment_from_dict(merge(data, overrides or {}), source=str(path))
