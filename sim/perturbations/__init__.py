"""Plant-side perturbations: saturation, friction, payload, link-mass error, torque
disturbances and encoder effects (all off by default, all seeded).

``build_plant(robot, PlantSettings(...))`` gives the ``armlaws.sim.plant.Plant`` of an
experiment; each effect is its own file, listed in ``registry.PERTURBATIONS``.
"""

from armlaws.sim.perturbations.disturbance import Disturbances, TorqueDisturbance
from armlaws.sim.perturbations.friction import Friction
from armlaws.sim.perturbations.link_mass import scale_links
from armlaws.sim.perturbations.payload import add_payload
from armlaws.sim.perturbations.registry import PERTURBATIONS
from armlaws.sim.perturbations.saturation import Saturation, scale_effort
from armlaws.sim.perturbations.settings import PlantSettings, build_plant
from armlaws.sim.plant_effect import Perturbation, PlantEffect, Scenario
from armlaws.sim.sensing.encoder import Encoder

__all__ = [
    "Disturbances", "Encoder", "Friction", "PERTURBATIONS", "Perturbation", "PlantEffect", "PlantSettings",
    "Saturation", "Scenario", "TorqueDisturbance", "add_payload", "build_plant", "scale_effort", "scale_links",
]
