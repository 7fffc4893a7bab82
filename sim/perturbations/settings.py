"""What acts on the simulated arm besides the controller, as one frozen setting,
and the plant it builds.

Every perturbation is off by default; random ones draw from the generator the
``Plant`` seeds with ``seed``, so the same settings and seed give the same
trajectory. ``build_plant`` copies the robot first: the model changes
(payload, link scaling) reach the plant only, never the controller's model.
Hooks act in this order on the commanded torque: saturation (the actuator),
then friction and disturbances (at the joint); the encoder acts on the
measurement.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from armlaws.sim.errors import ConfigError
from armlaws.sim.perturbations.disturbance import Disturbances, TorqueDisturbance
from armlaws.sim.perturbations.encoder import Encoder
from armlaws.sim.perturbations.friction import DEFAULT_SMOOTHING_SPEED, Friction
from armlaws.sim.perturbations.model_changes import add_payload, scale_links
from armlaws.sim.perturbations.saturation import Saturation, per_joint
from armlaws.sim.plant import Plant


@dataclass(frozen=True)
class PlantSettings:
    """Plant-side perturbations (all off by default)."""

    seed: int = 0  # [1] seed of the plant's random generator
    saturation: bool = False  # clip torque at the (scaled) effort limits
    viscous: object = 0.0  # [N m s/rad] viscous friction b, scalar or per joint
    coulomb: object = 0.0  # [N m] Coulomb friction f_c, scalar or per joint
    coulomb_speed: float = DEFAULT_SMOOTHING_SPEED  # [rad/s] smoothing of sign(v)
    payload: float = 0.0  # [kg] point mass at payload_frame
    payload_frame: str = "tool"  # frame carrying the payload
    link_mass_scale: object = 1.0  # [1] factor on each moving body's mass and inertia
    disturbances: tuple = ()  # TorqueDisturbance, applied together
    q_noise: object = 0.0  # [rad] encoder position noise (std)
    v_noise: object = 0.0  # [rad/s] velocity noise (std)
    q_resolution: float = 0.0  # [rad] encoder quantum; 0: none
    v_resolution: float = 0.0  # [rad/s] velocity quantum; 0: none

    def __post_init__(self):
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ConfigError(f"seed={self.seed!r} must be an integer >= 0")
        ds = tuple(d if isinstance(d, TorqueDisturbance) else TorqueDisturbance(**d)
                   for d in self.disturbances)
        object.__setattr__(self, "disturbances", ds)
        if not (np.isfinite(self.payload) and self.payload >= 0):
            raise ConfigError(f"payload={self.payload!r} must be finite and >= 0 [kg]")

    def active(self) -> list:
        """Names of the perturbations switched on."""
        out = []
        if self.saturation:
            out.append("saturation")
        if np.any(np.asarray(self.viscous, float) != 0) or np.any(np.asarray(self.coulomb, float) != 0):
            out.append("friction")
        if self.payload > 0:
            out.append("payload")
        if np.any(np.asarray(self.link_mass_scale, float) != 1.0):
            out.append("link_mass_scale")
        if self.disturbances:
            out.append("disturbances")
        if (np.any(np.asarray(self.q_noise, float) > 0) or np.any(np.asarray(self.v_noise, float) > 0)
                or self.q_resolution > 0 or self.v_resolution > 0):
            out.append("encoder")
        return out

    def describe(self) -> dict:
        """JSON-serialisable settings and the list of active perturbations."""
        d = asdict(self)
        d = {k: (np.asarray(v).tolist() if isinstance(v, (np.ndarray, tuple, list))
                 and k != "disturbances" else v) for k, v in d.items()}
        d["disturbances"] = [asdict(x) | {"joints": list(x.joints)} for x in self.disturbances]
        d["active"] = self.active()
        return d


def build_plant(robot, settings: PlantSettings = PlantSettings()) -> Plant:
    """The plant for ``robot`` under ``settings`` (on a copy of the robot).

    Parameters
    ----------
    robot : sim.robot.Robot
        The nominal arm (its effort limits are the ones saturation uses).
    settings : PlantSettings
    """
    nv = robot.nv
    plant_robot = robot.copy()
    if np.any(np.asarray(settings.link_mass_scale, float) != 1.0):
        plant_robot = scale_links(plant_robot, settings.link_mass_scale)
    if settings.payload > 0:
        plant_robot = add_payload(plant_robot, settings.payload, settings.payload_frame)
    hooks = []
    if settings.saturation:
        hooks.append(Saturation(plant_robot.limits.effort))
    viscous = per_joint(settings.viscous, nv, "viscous", "N m s/rad")
    coulomb = per_joint(settings.coulomb, nv, "coulomb", "N m")
    if np.any(viscous != 0) or np.any(coulomb != 0):
        hooks.append(Friction(viscous, coulomb, settings.coulomb_speed))
    if settings.disturbances:
        hooks.append(Disturbances(settings.disturbances, plant_robot.joint_names))
    if "encoder" in settings.active():
        hooks.append(Encoder(per_joint(settings.q_noise, nv, "q_noise", "rad"),
                             per_joint(settings.v_noise, nv, "v_noise", "rad/s"),
                             settings.q_resolution, settings.v_resolution))
    return Plant(plant_robot, hooks, seed=int(settings.seed))
