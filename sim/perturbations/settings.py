"""What acts on the simulated arm besides the controller, as one frozen setting, and the plant it builds.

``PlantSettings`` is assembled from the registry (``registry.PERTURBATIONS``): a ``seed``, then
every field of every effect's settings class, in registry order, with their units, defaults,
checks and options. Every perturbation is off by default; random ones draw from the generator
the ``Plant`` seeds with ``seed``, so the same settings and seed give the same trajectory.

``build_plant`` copies the robot first: model changes (payload, link scaling) reach the plant
only, never the controller's model. Effects act by stage (``perturbation.STAGES``): model
changes, then on the commanded torque the actuator (saturation), then the joint (friction,
disturbances); the sensors (the encoder) act on the measurement.
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict

import numpy as np

from armlaws.sim.fields import Integer, Settings, setting
from armlaws.sim.perturbations.perturbation import STAGES
from armlaws.sim.perturbations.registry import effects
from armlaws.sim.plant import Plant


class _PlantSettingsBase(Settings):
    """Methods of ``PlantSettings`` (its fields come from the registry)."""

    def active(self) -> list:
        """Names of the perturbations switched on, in registry order."""
        return [e.name for e in effects() if e.active(self)]

    def describe(self) -> dict:
        """JSON-serialisable settings and the list of active perturbations."""
        d = asdict(self)
        d = {k: (np.asarray(v).tolist() if isinstance(v, (np.ndarray, tuple, list))
                 and k != "disturbances" else v) for k, v in d.items()}
        d["disturbances"] = [asdict(x) | {"joints": list(x.joints)} for x in self.disturbances]
        d["active"] = self.active()
        return d


def _plant_settings_class():
    fields = [("seed", int, setting(0, unit="1", check=Integer(lo=0), flag="--seed",
                                    help="seed of the plant's random effects (default 0)"))]
    for effect in effects():
        for f in dataclasses.fields(effect.settings_class):
            default = dict(default=f.default) if f.default is not dataclasses.MISSING else \
                dict(default_factory=f.default_factory)
            fields.append((f.name, f.type, dataclasses.field(metadata=f.metadata, **default)))
    # __module__ in the namespace: pickling (sweep workers) finds the class here (3.10 and 3.11
    # have no module= argument)
    cls = dataclasses.make_dataclass("PlantSettings", fields, bases=(_PlantSettingsBase,), frozen=True,
                                     namespace={"__module__": __name__})
    cls.__doc__ = "Plant-side perturbations (all off by default): fields of every registered effect."
    return cls


PlantSettings = _plant_settings_class()


def build_plant(robot, settings=None) -> Plant:
    """The plant for ``robot`` under ``settings`` (``PlantSettings``; on a copy of the robot).

    Parameters
    ----------
    robot : armlaws.sim.model.robot.Robot
        The nominal arm (its effort limits are the ones saturation uses).
    settings : PlantSettings, optional
        Default: none of the perturbations.
    """
    settings = PlantSettings() if settings is None else settings
    on = [e for e in effects() if e.active(settings)]
    plant_robot = robot.copy()
    for effect in on:
        if effect.stage == "model":
            plant_robot = effect.model(plant_robot, settings)
    hooks = []
    for stage in STAGES[1:]:
        for effect in on:
            if effect.stage == stage:
                hooks += effect.hooks(plant_robot, settings)
    return Plant(plant_robot, hooks, seed=int(settings.seed))
