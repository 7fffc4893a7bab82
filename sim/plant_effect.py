"""What a plant perturbation is: a hook on the torque or the measurement, and the effect that builds it.

- ``Perturbation``: a hook the ``Plant`` calls, on the commanded torque (saturation, friction,
  disturbances) or on the measured state (the encoder); the default methods change nothing. The
  loop steps N runs as (nv, N) columns (N = 1: a single run): a hook whose methods are
  elementwise in such arrays declares ``columns = True`` and says in ``stack`` how the hooks of
  several runs (None where a run has none of its kind: the identity) become one hook over their
  columns; the loop uses that stacked hook for one run and for many, so every column is computed
  by the operations of its single run. A hook without a column form keeps its run on its own.
- ``PlantEffect``: one family of perturbation as the registry knows it (``registry.PERTURBATIONS``):
  its settings fields (a frozen ``Settings`` dataclass, merged into ``PlantSettings``), when it
  is on, the model change or hooks it makes, the stage it acts at, and the robustness scenarios
  it contributes (``armlaws.lab.studies.robustness``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# the order the plant applies them in; the joints' motors (an ``Actuator``) act between "command" and
# "actuator": a command stage effect acts on what the controller sends, before the motors turn it into torque
STAGES = ("model", "command", "actuator", "joint", "sensor")


# where a hook acts (``Perturbation.acts_on``): on the torque reaching the joints, or on the measurement
ON_TORQUE, ON_SENSOR = "torque", "sensor"


class Perturbation:
    """A plant-side hook; the default methods change nothing.

    Arrays are (nv,) for a hook built for one run, (nv, N) for a stacked one (``stack``).
    """

    name = "perturbation"
    #: the hook's methods are elementwise on (nv, N) columns and ``stack`` merges hooks
    columns = False
    #: ON_TORQUE: the hook changes the torque; ON_SENSOR: the measurement
    acts_on = "torque"

    def reset(self, rng: np.random.Generator) -> None:
        """Start a run; random effects draw from ``rng`` (seeded by the plant)."""

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Torque [N m] reaching the joints given the commanded ``tau``."""
        return tau

    def measure(self, k: int, t: float, q: np.ndarray, v: np.ndarray):
        """What the encoders report at sample k (time t [s]), ``(q [rad], v [rad/s])``."""
        return q, v

    @classmethod
    def stack(cls, hooks: list, nv: int, samples: int, duration: float) -> Perturbation:
        """One hook of this class over the columns of ``hooks`` (reset already; None where a
        column has none of this kind: the identity there), for a run of ``samples`` control
        samples over ``duration`` [s] (random streams may be drawn ahead for it); only for
        ``columns = True``."""
        raise NotImplementedError(f"{cls.__name__} steps one run at a time")

    def scatter(self, columns) -> None:
        """After a run of a stacked hook: hand the member hooks of ``columns`` their records."""


@dataclass(frozen=True)
class Scenario:
    """A robustness case: plant settings (and an effort-limit factor) on the nominal step.

    ``plant`` is a ``PlantSettings``, or a table of its fields (kept as sorted ``(key, value)``
    pairs, so that a scenario is hashable).
    """

    name: str
    description: str
    plant: object = ()  # PlantSettings, or its fields set
    effort_scale: float = 1.0  # [1] factor on the URDF effort limits
    experiment: object = ()  # other Experiment fields set (e.g. actuators)

    def __post_init__(self):
        for name in ("plant", "experiment"):
            if isinstance(getattr(self, name), dict):
                object.__setattr__(self, name, tuple(sorted(getattr(self, name).items())))


class PlantEffect:
    """One family of plant perturbation (module docstring).

    Subclasses set ``name``, ``settings_class``, ``stage`` (one of ``STAGES``) and optionally
    ``scenarios``, and override ``active`` and ``model`` or ``hooks``. The methods read the
    effect's own fields from the run's ``PlantSettings``.
    """

    name = "effect"
    settings_class = None
    stage = "joint"
    scenarios: tuple = ()
    #: the effect stands for the joints' motors (a torque limit): left out where the run models
    #: them (an ``Actuator`` with ``limits_torque``), whose envelope is the limit then
    motors_replace = False

    def active(self, settings) -> bool:
        """Whether ``settings`` switch this effect on."""
        return False

    def model(self, robot, settings):
        """The plant's robot after this effect (a copy when changed); stage ``model`` only."""
        return robot

    def hooks(self, robot, settings) -> list:
        """The ``Perturbation`` hooks this effect adds to the plant of ``robot``."""
        return []
