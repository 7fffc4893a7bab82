"""Plant-side perturbations: saturation, friction, payload, link-mass error,
torque disturbances and encoder effects (all off by default, all seeded).

``build_plant(robot, PlantSettings(...))`` gives the ``sim.plant.Plant`` of an
experiment; each family is its own file.
"""

from armlaws.sim.perturbations.disturbance import Disturbances, TorqueDisturbance
from armlaws.sim.perturbations.encoder import Encoder
from armlaws.sim.perturbations.friction import Friction
from armlaws.sim.perturbations.model_changes import add_payload, scale_links
from armlaws.sim.perturbations.saturation import Saturation, scale_effort
from armlaws.sim.perturbations.settings import PlantSettings, build_plant

__all__ = [
    "Disturbances", "Encoder", "Friction", "PlantSettings", "Saturation", "TorqueDisturbance",
    "add_payload", "build_plant", "scale_effort", "scale_links",
]
