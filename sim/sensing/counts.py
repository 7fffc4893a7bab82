"""Encoder counts: what an incremental encoder on each joint reports, instead of q and v.

Per joint, with ``c`` counts per radian (``counts_per_rad``): the counter holds
``n = round(c q) + offset + round(s w) - lost`` (w standard normal, s = ``count_noise`` counts;
``lost``: counts the counter missed so far, one in the direction of motion with probability
``missed_counts`` per sample in which the joint moved, so the error accumulates as on a real
counter), and the controller reads ``q_meas = n / c`` [rad]. The velocity is not measured:
``v_meas`` is NaN unless ``measure_velocity`` (then the true v, as today's ``encoder`` effect
sees it), so a law must read an estimate (``armlaws.ctrl.estimators``).

``counts_per_rad = "robot"`` reads the ``[encoders]`` table of the robot's parameter file
(``urdf/ed7220c.toml`` for the ED7220C, whose figures are estimates with their source there).
Angles and counts convert through the one encoder model, ``armlaws.sim.sensing.encoder_model``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.core.fields import (
    Boolean,
    Check,
    Number,
    PerJoint,
    SettingError,
    Settings,
    per_joint,
    require,
    setting,
)
from armlaws.sim.model import parameter_file
from armlaws.sim.plant_effect import Perturbation, PlantEffect
from armlaws.sim.sensing.encoder_model import EncoderModel


class Counts(Perturbation):
    """Encoder counts per joint (module docstring).

    Parameters
    ----------
    counts_per_rad : array, shape (nv,)
        [counts/rad], each > 0.
    offset : array, shape (nv,)
        [counts] added to every reading.
    noise : array, shape (nv,)
        [counts] standard deviation of the reading noise (rounded to whole counts).
    missed : float
        [1] probability per sample and moving joint that the counter misses one count.
    measure_velocity : bool
        Report the true v (else NaN: not measured).
    """

    name = "counts"
    acts_on = "sensor"  # the measurement, not the torque (armlaws.sim.plant)

    def __init__(self, counts_per_rad, offset=0.0, noise=0.0, missed=0.0, measure_velocity=False):
        self.counts_per_rad = np.asarray(require("counts_per_rad", counts_per_rad,
                                                 PerJoint(Number(lo=0.0, lo_open=True)), "counts/rad"), float)
        self.offset = np.asarray(require("count_offset", offset, PerJoint(Number()), "counts"), float)
        self.noise = np.asarray(require("count_noise", noise, PerJoint(Number(lo=0.0)), "counts"), float)
        self.missed = require("missed_counts", missed, Number(lo=0.0, hi=1.0), "1")
        self.measure_velocity = bool(measure_velocity)
        self.encoder = EncoderModel(self.counts_per_rad)  # what the controller assumes: zero 0, direction +1
        self._rng = None

    def reset(self, rng):
        self._rng = np.random.default_rng(rng.integers(2**63))
        self._lost = None
        self._last = None

    def counts(self, q) -> np.ndarray:
        """The counter's reading [counts] at positions q [rad]; advances the noise and the losses."""
        if self._rng is None:
            raise ConfigError("encoder counts used before Plant.reset()")
        n = self.encoder.to_counts(q) + self.offset
        if self._lost is None:
            self._lost, self._last = np.zeros_like(n), n.copy()
        if self.missed > 0:
            moved = np.sign(n - self._last)
            self._lost = self._lost + moved * (self._rng.random(n.shape) < self.missed)
            self._last = n
        if np.any(self.noise > 0):
            n = n + np.round(self.noise * self._rng.standard_normal(n.shape))
        return n - self._lost

    def measure(self, k, t, q, v):
        q_meas = self.encoder.to_q(self.counts(q))
        return q_meas, (v if self.measure_velocity else np.full_like(v, np.nan))


class _CountsPerRad(Check):
    expected = 'counts per radian >= 0 (0: off), one or per joint, or "robot" (the robot parameter file\'s)'

    def __call__(self, value):
        if value == "robot":
            return value
        try:
            return PerJoint(Number(lo=0.0))(value)
        except SettingError:
            raise SettingError(self.expected) from None


def _counts_option(text: str):
    """``--counts-per-rad robot|C[,C...]``."""
    if text == "robot":
        return text
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        raise ConfigError(f"--counts-per-rad {text!r}: expected robot or counts per radian, one or per joint") \
            from None
    return values[0] if len(values) == 1 else values


def robot_counts(robot, required: bool = True) -> np.ndarray | None:
    """Counts per radian of ``robot``'s joints from the ``[encoders]`` table of its parameter file;
    without that table a ConfigError, or None if not ``required`` (a malformed table is an error
    either way)."""
    block = parameter_file.table(robot, "encoders")
    if block is None and not required:
        return None
    path = parameter_file.path_of(robot)
    if not isinstance(block, dict) or not isinstance(block.get("counts_per_rad"), dict):
        raise ConfigError(f"robot {robot.name} has no [encoders] counts_per_rad table in {path}; "
                          "give counts_per_rad as numbers")
    values = parameter_file.per_joint(block["counts_per_rad"], robot,
                                      f"{path}: [encoders] counts_per_rad has no value for {{joints}}")
    return per_joint(values, robot.nv, "counts_per_rad", "counts/rad")


def counts_per_rad_of(robot, value) -> np.ndarray:
    """``counts_per_rad`` setting -> (nv,) array [counts/rad] (``"robot"``: the parameter file's)."""
    if isinstance(value, str):
        return robot_counts(robot)
    return per_joint(value, robot.nv, "counts_per_rad", "counts/rad")


@dataclass(frozen=True)
class CountsSettings(Settings):
    counts_per_rad: object = setting(0.0, unit="counts/rad", check=_CountsPerRad(), flag="--counts-per-rad",
                                     metavar="robot|C[,C...]", parse=_counts_option,
                                     help="encoder counts per radian, one or per joint, or robot (the robot "
                                          "parameter file's [encoders]; default 0: the true q)")
    count_offset: object = setting(0.0, unit="counts", check=PerJoint(Number()), flag="--count-offset",
                                   help="offset added to every count reading, one or per joint (default 0)")
    count_noise: object = setting(0.0, unit="counts", check=PerJoint(Number(lo=0.0)), flag="--count-noise",
                                  help="std of the count reading noise, one or per joint (default 0)")
    missed_counts: float = setting(0.0, unit="1", check=Number(lo=0.0, hi=1.0), flag="--missed-counts",
                                   help="probability per sample that a moving joint's counter misses a count "
                                        "(default 0)")
    measure_velocity: bool = setting(False, check=Boolean(), flag="--measure-velocity",
                                     help="with counts, also report the true velocity (default: v not measured)")


class CountsEffect(PlantEffect):
    name = "counts"
    settings_class = CountsSettings
    stage = "sensor"

    def active(self, s):
        return isinstance(s.counts_per_rad, str) or bool(np.any(np.asarray(s.counts_per_rad, float) > 0))

    def hooks(self, robot, s):
        c = counts_per_rad_of(robot, s.counts_per_rad)
        if not np.all(c > 0):
            raise ConfigError(f"counts_per_rad={c.tolist()} must be > 0 on every joint once counts are on "
                              "[counts/rad]")
        nv = robot.nv
        return [Counts(c, per_joint(s.count_offset, nv, "count_offset", "counts"),
                       per_joint(s.count_noise, nv, "count_noise", "counts"), s.missed_counts, s.measure_velocity)]


EFFECT = CountsEffect()
