"""Which plant a run simulates, named: the same choice, default and start rule everywhere.

``Experiment(plant=...)``, ``simulate(robot, ..., plant=...)``, ``--plant`` on the command line,
``plant = "..."`` or ``[plant] preset = "..."`` in an experiment file and ``plant.preset`` in a
sweep all take one of the names of ``PLANTS``:

- ``"physical"`` (the default): the arm as modelled. Its URDF position limits are hard stops
  (``joint_limits = "enforce"``), each joint's torque is clipped at its URDF effort limit
  (``saturation = true``; its motors' envelope instead where the run models them) and self- and
  table collisions are reported (``collisions = "warn"``).
- ``"paper"``: the paper's idealized plant. Joints pass their limits, links pass through
  each other and torques come from ideal sources (``joint_limits = "off"``,
  ``collisions = "off"``, ``saturation = false``): what Table III needs.

The details are ``PlantSettings`` fields (perturbations, the restitution of the stops, the
table's height, ...), given as a table, on top of the named preset:
``plant={"preset": "paper", "friction_viscous": 0.05}``; a ``PlantSettings`` instance is used
as it is. Whatever the route, a run records which plant it ran (``name_of``: the preset whose
settings it has, or ``custom`` listing how it differs) and where it started.

The start rule is one too: a run starts at the ``q0`` it is given, else at the robot's default
start (``Robot.start``, ``armlaws.sim.model.start``: the ED7220C at q = 0, the paper's zero).
"""

from __future__ import annotations

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Check, OneOf, SettingError, setting
from armlaws.core.registry import Registry
from armlaws.sim.perturbations.settings import PlantSettings, build_plant, check_plant_keys
from armlaws.sim.plant import Plant

PLANTS = Registry("plant")
PLANTS.add("physical", None, changes={},
           help="the arm as modelled: joint stops enforced, torque limited to the effort limits, "
                "collisions reported (default)")
PLANTS.add("paper", None, changes={"joint_limits": "off", "collisions": "off", "saturation": False},
           help="the paper's idealized plant: joints pass their limits, links pass through each other, "
                "ideal torque sources")
DEFAULT_PLANT = "physical"
PRESET_KEY = "preset"  # the key naming the preset in a table of plant settings ([plant] preset = "paper")
# The command line's --plant: [plant] preset (armlaws.lab.cli.options reads these fields' metadata).
PRESET_FIELD = setting(DEFAULT_PLANT, check=OneOf(PLANTS), flag="--plant", metavar="|".join(PLANTS.names()),
                       help="which plant: " + "; ".join(f"{e.name}: {e.help}" for e in PLANTS.entries())
                            + "; the plant options go on top of it")


def _changes(name: str) -> dict:
    if not isinstance(name, str) or name not in PLANTS:
        raise ConfigError(f"plant={name!r}; expected one of {', '.join(PLANTS.names())}")
    return dict(PLANTS.entry(name).data["changes"])


def plant_settings(choice=None, **details) -> PlantSettings:
    """The ``PlantSettings`` of a plant choice.

    Parameters
    ----------
    choice : str or dict or PlantSettings, optional
        A name of ``PLANTS`` (default ``"physical"``); a table of ``PlantSettings`` fields, with
        an optional ``"preset"`` key naming the preset they go on top of; or settings as they are.
    **details
        ``PlantSettings`` fields on top of the preset (``seed=3``).

    Raises
    ------
    ConfigError
        An unknown name or key, or a refused value (the message names it).
    """
    if isinstance(choice, PlantSettings):
        if details:
            raise ConfigError(f"plant settings given twice: a PlantSettings and {', '.join(details)}")
        return choice
    if choice is None or isinstance(choice, str):
        table = {PRESET_KEY: DEFAULT_PLANT if choice is None else choice}
    elif isinstance(choice, dict):
        table = dict(choice)
    else:
        raise ConfigError(f"plant={choice!r} must be one of {', '.join(PLANTS.names())}, a table of "
                          "PlantSettings fields or a PlantSettings")
    table.update(details)
    check_plant_keys(table, "plant", "plant settings", extra=[PRESET_KEY])  # a plug-in's keys name it
    preset = table.pop(PRESET_KEY, DEFAULT_PLANT)
    return PlantSettings(**{**_changes(preset), **table})


def name_of(settings: PlantSettings) -> str:
    """The preset ``settings`` has (``"physical"``, ``"paper"``), or ``"custom (key=value, ...)"``
    listing where it differs from the default preset; perturbations are listed elsewhere
    (``PlantSettings.active``)."""
    default = PlantSettings()
    keys = sorted(_preset_keys())
    for name in PLANTS.names():
        preset = {k: getattr(default, k) for k in keys} | _changes(name)
        if all(getattr(settings, k) == v for k, v in preset.items()):
            return name
    diffs = [f"{k}={getattr(settings, k)}" for k in keys if getattr(settings, k) != getattr(default, k)]
    return f"custom ({', '.join(diffs)})"


def _preset_keys() -> set:
    """The fields some preset sets (joint_limits, collisions)."""
    return {k for name in PLANTS.names() for k in _changes(name)}


def describe(settings: PlantSettings) -> str:
    """One line: which plant, and what it does at the stops, the torque limits and contacts."""
    return (f"plant {name_of(settings)}: joint limits {settings.joint_limits}, "
            f"torque limits {'on' if settings.saturation else 'off'}, collisions {settings.collisions}")


class PlantChoice(Check):
    """An ``Experiment.plant`` value: a name of ``PLANTS``, a table of ``PlantSettings`` fields
    (optionally with ``preset``), or ``PlantSettings``; normalized to ``PlantSettings``."""

    @property
    def expected(self) -> str:
        return f"one of {', '.join(PLANTS.names())}, or a table of PlantSettings fields"

    def __call__(self, value):
        if isinstance(value, PlantSettings):
            return value
        if not isinstance(value, (str, dict)):
            raise SettingError(self.expected)
        if isinstance(value, str) and value not in PLANTS:
            raise SettingError(self.expected)
        return plant_settings(value)


def start(robot, q0=None) -> tuple:
    """``(q0 [rad] shape (nq,), where it came from)``: ``q0`` if given, else the robot's default
    start (``Robot.start``)."""
    if q0 is None:
        q, source = robot.start
        return np.array(q, dtype=float), source
    q = np.array(q0, dtype=float)
    if q.shape != (robot.nq,):
        raise ConfigError(f"q0 has shape {q.shape}; expected ({robot.nq},), one value per joint of "
                          f"{', '.join(robot.joint_names)} [rad]")
    return q, "q0 as given"


def arm_and_start(arm, choice=None, q0=None, physics_dt: float = 0.001) -> tuple:
    """``(Plant, q0 [rad] shape (nq,), start source)`` of ``simulate``'s arm argument.

    Parameters
    ----------
    arm : armlaws.sim.model.robot.Robot or armlaws.sim.plant.Plant
        A Robot becomes the plant ``choice`` names (built by ``build_plant`` on a copy of it);
        a Plant is simulated as it is, and then ``choice`` must be None.
    choice : str or dict or PlantSettings, optional
        As for ``plant_settings``; default ``"physical"``.
    q0 : array, shape (nq,), optional
        [rad] the start; default the robot's default start (``start``).
    physics_dt : float
        [s] the physics step (the joint stops count time in steps).
    """
    if isinstance(arm, Plant):
        if choice is not None:
            raise ConfigError(f"plant={choice!r} applies to a Robot; this arm is already a Plant "
                              "(build it with armlaws.sim.plant_choice.build)")
        q, source = start(arm.robot, q0)
        return arm, q, source
    q, source = start(arm, q0)
    return build(arm, plant_settings(choice), physics_dt, q), q, source


def build(robot, settings: PlantSettings, physics_dt: float = 0.001, q_start=None, **kwargs) -> Plant:
    """``build_plant`` (``armlaws.sim.perturbations.settings``), with the plant's name recorded on
    it (``Plant.name``)."""
    plant = build_plant(robot, settings, physics_dt, q_start, **kwargs)
    plant.name = name_of(settings)
    return plant
