"""The ``[sensing]`` table of an experiment: estimator, computation delay and command interface,
and how ``run`` builds the controller and the plant input from it.

``SensingSettings`` is assembled from the registries, like ``PlantSettings``: ``estimator``,
``computation_delay`` and ``interface`` (the command interface), then every field of every estimator's and command's
settings class (``armlaws.ctrl.estimators.registry.ESTIMATORS``,
``armlaws.ctrl.commands.registry.COMMAND_KINDS``). The sensor itself (encoder counts), the measurement
delay and the actuation delay are plant effects (``[plant]``: ``counts_per_rad``,
``measurement_delay``, ``actuation_delay``, ``delay_jitter``). With the defaults (``true``, no
delay, ``torque``) nothing is wrapped: runs are those of before, bit for bit.

A computation delay of d whole control periods is the controller's queue of d samples
(``armlaws.ctrl.sensed``); the rest of it (a set time within a period) delays the command on the
physics grid, added to the plant's ``actuation_delay``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Number, OneOf, Settings, field_names, setting
from armlaws.ctrl.commands.registry import COMMAND_KINDS
from armlaws.ctrl.commands.registry import classes as command_classes
from armlaws.ctrl.commands.registry import kind as command_kind
from armlaws.ctrl.estimators.registry import ESTIMATORS
from armlaws.ctrl.estimators.registry import classes as estimator_classes
from armlaws.ctrl.estimators.registry import make as make_estimator
from armlaws.ctrl.stack import ControllerStack
from armlaws.sim.sensing.counts import counts_per_rad_of

TIME_TOLERANCE = 1e-9  # [s]

CORE = [
    ("estimator", str, setting("true", check=OneOf(ESTIMATORS), flag="--estimator",
                               help="what the law reads: the measured state (true, default) or an estimate")),
    ("computation_delay", float, setting(0.0, unit="s", check=Number(lo=0.0), flag="--computation-delay",
                                         help="u_c computed at a sample acts this much later: whole control "
                                              "periods as samples, the rest on the physics grid (default 0)")),
    ("interface", str, setting("torque", check=OneOf(COMMAND_KINDS), flag="--command",
                             help="what the controller sends: torque (default), voltage, position set-points")),
]


class _SensingBase(Settings):
    def is_default(self) -> bool:
        """True when nothing is wrapped: the measured state, no delay, eq. (10)'s torque sent as it is."""
        return self.estimator == "true" and self.computation_delay == 0 and command_kind(self.interface).sends_torque

    def delay_split(self, control_period: float) -> tuple:
        """(whole control periods [samples], the rest [s]) of the computation delay."""
        d = self.computation_delay / control_period
        whole = math.floor(d + 1e-9)
        rest = max(0.0, self.computation_delay - whole * control_period)
        return whole, (rest if rest > TIME_TOLERANCE else 0.0)


def _sensing_settings_class():
    fields = list(CORE)
    seen = {name for name, *_ in CORE}
    for cls in estimator_classes() + command_classes():
        for f in dataclasses.fields(cls.settings_class):
            if f.name in seen:
                continue
            seen.add(f.name)
            fields.append((f.name, f.type, dataclasses.field(default=f.default, metadata=f.metadata)))
    cls = dataclasses.make_dataclass("SensingSettings", fields, bases=(_SensingBase,), frozen=True,
                                     namespace={"__module__": __name__})
    cls.__doc__ = "Estimator, computation delay and command interface (defaults: today's controller)."
    return cls


SensingSettings = _sensing_settings_class()


def check_experiment(exp) -> None:
    """Rules across the experiment's tables: ConfigError naming the settings that clash."""
    s, plant = exp.sensing, exp.plant
    counts = "counts" in plant.active()
    if s.estimator == "true" and counts and not plant.measure_velocity:
        raise ConfigError("estimator 'true' reads the measured velocity, which encoder counts do not give: "
                          "choose an estimator (--estimator) or measure_velocity")
    if s.estimator != "true" and exp.loop.linearize_at == "physics":
        raise ConfigError(f"estimator {s.estimator!r} knows the state at the samples only, so eq. (10) cannot be "
                          "evaluated between them: use linearize_at = \"control\" (--linearize-at control)")
    for name, value in (("sensing.computation_delay", s.computation_delay),
                        ("plant.measurement_delay", plant.measurement_delay),
                        ("plant.actuation_delay", plant.actuation_delay),
                        ("plant.delay_jitter", plant.delay_jitter)):
        if value >= exp.duration:
            raise ConfigError(f"{name}={value!r} s must be shorter than the run (duration={exp.duration!r} s)")
    command_kind(s.interface).check(exp.actuators is not None, exp.loop.physics_dt, s)


def plant_settings(exp):
    """The experiment's plant settings with the sub-period part of the computation delay added
    to the actuation delay."""
    _, rest = exp.sensing.delay_split(exp.loop.control_period)
    if rest == 0.0:
        return exp.plant
    return dataclasses.replace(exp.plant, actuation_delay=exp.plant.actuation_delay + rest)


def counts_of(exp, robot) -> np.ndarray:
    """[counts/rad] per joint of the experiment's sensor (zeros: no counts)."""
    value = exp.plant.counts_per_rad
    if isinstance(value, str) or np.any(np.asarray(value, float) > 0):
        return counts_per_rad_of(robot, value)
    return np.zeros(robot.nv)


def controller_stack(exp, controller, robot, motors, sensor=None):
    """The controller stack (``armlaws.ctrl.stack``) of ``controller`` (eq. 10 around the law) with
    the experiment's estimator, computation delay and command kind.

    ``sensor`` is None for ``simulate``: the plant's encoder (``[plant] counts_per_rad``) and the
    experiment's estimator, and ``controller`` itself when the sensing settings are the defaults
    (runs bit for bit as without a stack). On a device it is ``(counts_per_rad, estimator)``: the
    device's encoders [counts/rad] (nv,) and the estimator's name, and the stack is always built.
    """
    s = exp.sensing
    if sensor is None and s.is_default():
        return controller
    counts, name = (counts_of(exp, robot), s.estimator) if sensor is None else sensor
    counts = np.asarray(counts, dtype=float)
    quantum = np.where(counts > 0, 1.0 / np.where(counts > 0, counts, 1.0), 0.0)
    params = {k: getattr(s, k) for k in field_names(type(s))}
    estimator = None if name == "true" else make_estimator(name, exp.loop.control_period, quantum, **params)
    whole, _ = s.delay_split(exp.loop.control_period)
    kind = command_kind(s.interface)
    command = None if kind.sends_torque else kind.for_run(motors, counts)
    return ControllerStack(controller, estimator, whole, command)


def plant_input(exp, robot, motors, q0, counts_per_rad=None):
    """What the plant takes the command with (the command kind's plant half): ``motors`` (a
    torque, or None: ideal torque sources), the motors driven by a voltage, or the arm's own
    position servo reading the encoders' ``counts_per_rad`` [counts/rad] (nv,) (default: the
    experiment's sensor, ``[plant] counts_per_rad``)."""
    counts = counts_of(exp, robot) if counts_per_rad is None else np.asarray(counts_per_rad, dtype=float)
    return command_kind(exp.sensing.interface).plant_input(robot, motors, q0, exp.sensing, counts)
