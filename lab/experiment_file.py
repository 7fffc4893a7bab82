"""Experiment files: an ``Experiment`` written as TOML (``armlaws simulate --config exp.toml``).

Every key is an ``Experiment`` field; three of them are tables::

    law = "mpc-qp"            # armlaws.ctrl.laws.LAWS
    reference = "step"        # armlaws.sim.references.registry.REFERENCES
    amplitude = [2.0, -1.0, 1.5, 1.5]   # [rad], one value or one per joint
    duration = 3.0            # [s]
    effort_scale = 0.3        # [1] factor on the URDF effort limits

    [law_params]              # fields of the law's settings class (units there)
    solver = "proxqp"
    rate_limit = 20.0         # [rad/s]

    [loop]                    # armlaws.sim.loop.LoopSettings
    control_period = 0.005    # [s]

    [plant]                   # armlaws.sim.plant_choice: a preset, then PlantSettings fields
    preset = "physical"       # the default; "paper": the paper's idealized plant
    seed = 1
    saturation = true
    payload = 1.0             # [kg] at the tool

    [[plant.disturbances]]    # armlaws.sim.perturbations.TorqueDisturbance, one table each
    kind = "pulse"
    joints = ["shoulder"]
    start = 1.0               # [s]
    duration = 0.1            # [s]
    magnitude = 5.0           # [N m]

A task-space reference (``reference = "line"``, ...) takes its description from the same file:
a ``[task]`` table and ``[line]``, ``[circle]``, ``[waypoints]`` or ``[quintic]``
(``armlaws.sim.references.tasks``). Keys and values are checked by the settings classes'
fields (``armlaws.core.fields``): an unknown key is a ``ConfigError`` naming it
(``plant.viscus``) and the keys expected there; a value of the wrong type or out of range
names the table, the key and what it must be. Command-line options override the file
(``merge``): a table given on both sides is merged key by key. ``plant = "paper"`` is short for
``[plant] preset = "paper"``.
"""

from __future__ import annotations

from armlaws.core.errors import ConfigError, did_you_mean
from armlaws.core.fields import build, check_keys, field_names
from armlaws.core.io.toml_file import read_toml
from armlaws.ctrl.laws import LAWS, check_params, parameters
from armlaws.lab.experiment import Experiment
from armlaws.lab.sensing import SensingSettings
from armlaws.sim.loop import LoopSettings
from armlaws.sim.perturbations import TorqueDisturbance
from armlaws.sim.perturbations.settings import check_plant_keys
from armlaws.sim.plant_choice import PRESET_KEY, plant_settings
from armlaws.sim.references.tasks import KINDS

TABLES = ("law_params", "loop", "plant", "sensing")


def read(path) -> dict:
    """The TOML file at ``path`` as a dict; ConfigError if missing or malformed."""
    return read_toml(path, "config file")


def _plant_as_table(data: dict) -> dict:
    """``plant = "paper"`` -> ``[plant] preset = "paper"``: one shape to merge and check."""
    if isinstance(data, dict) and isinstance(data.get("plant"), str):
        return {**data, "plant": {PRESET_KEY: data["plant"]}}
    return data


def merge(base: dict, override: dict) -> dict:
    """``base`` with ``override`` on top; the tables of ``TABLES`` merge key by key."""
    base, override = _plant_as_table(base), _plant_as_table(override)
    out = dict(base)
    for key, value in override.items():
        if key in TABLES and isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = {**out[key], **value}
        else:
            out[key] = value
    return out


def _prefixed(source):
    return (lambda text: f"{source}: {text}") if source else (lambda text: text)


def experiment_from_dict(data: dict, source: str | None = "config"):
    """Build an ``Experiment`` from a (TOML-shaped) dict; unknown keys and refused values are
    ConfigErrors starting with ``source`` (the file; None for no prefix)."""
    say = _prefixed(source)
    where = source or "the experiment"
    if not isinstance(data, dict):
        raise ConfigError(say("an experiment must be a table of keys"))
    data = _plant_as_table(data)
    # A task-space reference's description (armlaws.sim.references.tasks) may live in the
    # same file: its [task] table and one table per path kind.
    task_tables = {k: data[k] for k in ("task", *KINDS) if isinstance(data.get(k), dict)}
    data = {k: v for k, v in data.items() if k not in task_tables}
    check_keys(data, field_names(Experiment), "", where)
    kwargs = {k: v for k, v in data.items() if k not in TABLES}
    if task_tables:
        kwargs["task"] = task_tables
    for key in TABLES:
        if key in data and not isinstance(data[key], dict):
            raise ConfigError(say(f"{key!r} must be a table ([{key}])"))

    law = kwargs.get("law", "pd")
    if not isinstance(law, str) or law not in LAWS:
        raise ConfigError(say(f"law={law!r}; expected one of {LAWS.expected()}" + did_you_mean(law, LAWS.names())))
    law_params = dict(data.get("law_params", {}))
    check_keys(law_params, parameters(law), "law_params", where)
    try:
        check_params(law, law_params)
    except ConfigError as exc:
        raise ConfigError(f"{source}: [law_params] {exc}" if source else str(exc)) from None
    kwargs["law_params"] = law_params

    kwargs["loop"] = _build(LoopSettings, data.get("loop", {}), "loop", where, source)
    plant = dict(data.get("plant", {}))
    disturbances = plant.get("disturbances", ())
    if isinstance(disturbances, dict) and not disturbances:  # not a default 1 N m pulse on every joint
        raise ConfigError(say("[plant] disturbances = {} is an empty table; give one "
                              "[[plant.disturbances]] table per disturbance (with its kind), or [] for none"))
    if isinstance(disturbances, dict):
        disturbances = [disturbances]
    if isinstance(disturbances, (list, tuple)):
        for i, d in enumerate(disturbances):
            if isinstance(d, dict):
                check_keys(d, field_names(TorqueDisturbance), f"plant.disturbances[{i}]", where)
            elif not isinstance(d, TorqueDisturbance):
                raise ConfigError(say(f"plant.disturbances[{i}] must be a table ([[plant.disturbances]])"))
    check_plant_keys(plant, "plant", where, extra=[PRESET_KEY])  # a plug-in's keys name it
    try:
        kwargs["plant"] = plant_settings(plant)
    except ConfigError as exc:
        raise ConfigError(f"{source}: [plant] {exc}" if source else str(exc)) from None
    kwargs["sensing"] = _build(SensingSettings, data.get("sensing", {}), "sensing", where, source)
    try:
        return Experiment(**kwargs)
    except ConfigError as exc:
        raise ConfigError(say(str(exc))) from None


def _build(cls, table, name, where, source):
    """``cls`` from a table: with a source, refusals name it and the table
    (``exp.toml: [plant] payload=...``); without (the command line), the field alone."""
    if source is None:
        check_keys(table, field_names(cls), name, where)
        return cls(**table)
    return build(cls, table, name, source)


def load_experiment(path, overrides: dict | None = None):
    """The experiment of the TOML file ``path``, with ``overrides`` (e.g. from the CLI) on top."""
    data = read(path)
    return experiment_from_dict(merge(data, overrides or {}), source=str(path))
