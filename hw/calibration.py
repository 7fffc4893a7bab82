"""Joint zero and direction: encoder counts <-> joint angles, from a settings file.

Per joint: ``counts = zero + direction * counts_per_rad * q`` with ``q`` [rad] in the model's
(the paper's DH) convention, ``zero`` [counts] the reading at q = 0 and ``direction`` +1 or -1
(the encoder counts up when q goes down). A calibration file is TOML, one table per joint::

    [joints.waist]
    zero = 120            # [counts] the reading at the model's q = 0
    direction = -1        # +1 or -1
    counts_per_rad = 2758.8
    switch = -2.30        # [rad] optional: the joint's angle where its limit switch closes

After the bridge firmware's HOME (``armlaws run --device serial:PORT --home``) each count is 0 at
its switch, so a joint with a ``switch`` angle counts ``zero = -rint(direction * counts_per_rad *
switch)`` at q = 0 (``Calibration.homed``), whatever its ``zero`` says; a joint without one keeps
its ``zero``, then the count at q = 0 measured from its switch.

A joint without a table keeps zero 0, direction +1 and the counts per radian of the robot's
parameter file (``Calibration.of_robot``: the ``[encoders]`` table, for the ED7220C estimates
from the open-source ED7220C simulator's encoder ranges, sourced in ``urdf/ed7220c.toml``), the
very figures ``simulate``'s ``counts_per_rad = "robot"`` uses; a robot without that table, or a
bare ``Calibration(joint_names)``, gets ``DEFAULT_COUNTS_PER_RAD`` on every joint.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armlaws.core.errors import ConfigError, JointNotFound
from armlaws.core.fields import Integer, Number, Optional, Settings, build, check_keys, setting
from armlaws.core.io.toml_file import read_toml
from armlaws.hw.protocol import COUNT_RANGE
from armlaws.sim.sensing.counts import robot_counts
from armlaws.sim.sensing.encoder_model import EncoderModel

DEFAULT_COUNTS_PER_RAD = 2758.6  # [counts/rad] the ED7220C base's estimate (urdf/ed7220c.toml [encoders])
MAX_FILE_BYTES = 1 << 20  # a calibration file is a few lines: anything larger is refused unread


@dataclass(frozen=True)
class JointCalibration(Settings):
    """One joint's encoder mapping (module docstring)."""

    label = "calibration"
    zero: int = setting(0, unit="counts", check=Integer(lo=-(2**31), hi=2**31 - 1),
                        help="the encoder's reading at the model's q = 0")
    direction: int = setting(1, unit="1", check=Integer(lo=-1, hi=1), help="+1: counts grow with q; -1: they fall")
    counts_per_rad: float = setting(DEFAULT_COUNTS_PER_RAD, unit="counts/rad",
                                    check=Number(lo=1e-3, hi=1e9), help="encoder resolution at the joint")
    switch: float | None = setting(None, unit="rad", check=Optional(Number(lo=-1e3, hi=1e3)),
                                   help="the joint's angle where its limit switch closes: homing zeroes "
                                        "the count there (default: none given)")

    def validate(self):
        if self.direction == 0:
            raise ConfigError("direction=0; expected +1 or -1")


class Calibration:
    """The mapping of every joint (module docstring); arrays of shape (nv,).

    Parameters
    ----------
    joint_names : list of str
    joints : dict of str to JointCalibration, optional
        Joints not named keep the defaults.
    counts_per_rad : array, shape (nv,), optional
        [counts/rad] the defaults' resolution per joint (default ``DEFAULT_COUNTS_PER_RAD``).
    """

    def __init__(self, joint_names, joints=None, counts_per_rad=None):
        joints = dict(joints or {})
        self.joint_names = list(joint_names)
        for name in joints:
            if name not in self.joint_names:
                raise JointNotFound(name, self.joint_names)
        if counts_per_rad is None:
            counts_per_rad = [DEFAULT_COUNTS_PER_RAD] * len(self.joint_names)
        self.default_counts = dict(zip(self.joint_names, map(float, counts_per_rad), strict=True))
        rows = [joints.get(j) or JointCalibration(counts_per_rad=self.default_counts[j]) for j in self.joint_names]
        self.joints = rows
        self.encoder = EncoderModel([r.counts_per_rad for r in rows], [r.zero for r in rows],
                                    [r.direction for r in rows])
        self.zero, self.scale = self.encoder.zero, self.encoder.scale  # [counts], [counts/rad]

    @classmethod
    def of_robot(cls, robot, path=None) -> Calibration:
        """``robot``'s encoders (its parameter file's ``[encoders]``), with the file at ``path``
        (module docstring) over them if given."""
        counts = robot_counts(robot, required=False)
        calibration = cls(robot.joint_names, counts_per_rad=counts) if path is None else \
            cls.from_file(path, robot.joint_names, counts)
        calibration.check_range(robot.limits.lower, robot.limits.upper)
        return calibration

    def check_range(self, lower, upper) -> None:
        """ConfigError in one line unless every joint's counts over its range [rad] (its finite
        limits) fit the STATE frame's int32: a zero near the edge of the range would overflow
        once the joint moves."""
        low, high = COUNT_RANGE
        lower, upper = np.asarray(lower, float), np.asarray(upper, float)
        ends = [self.encoder.to_counts(np.where(np.isfinite(x), x, 0.0)) for x in (lower, upper)]
        for j, name in enumerate(self.joint_names):
            reach = np.array([e[j] for e, x in zip(ends, (lower, upper), strict=True) if np.isfinite(x[j])])
            if np.any((reach < low) | (reach > high)):
                raise ConfigError(f"calibration of {name}: zero={int(self.zero[j])} counts puts its range "
                                  f"[{float(lower[j]):g}, {float(upper[j]):g}] rad at {reach.min():.0f} to "
                                  f"{reach.max():.0f} counts, outside the int32 a STATE carries ({low} to {high})")

    @classmethod
    def from_file(cls, path, joint_names, counts_per_rad=None) -> Calibration:
        """Read a calibration file (module docstring) over the defaults ``counts_per_rad``
        [counts/rad] per joint; ConfigError in one line if it is not one."""
        path = Path(path)
        if not path.is_file():
            what = "is a folder" if path.is_dir() else "is not a regular file" if path.exists() else "does not exist"
            raise ConfigError(f"calibration file {str(path)!r} {what}")
        if path.stat().st_size > MAX_FILE_BYTES:
            raise ConfigError(f"calibration file {str(path)!r} is larger than {MAX_FILE_BYTES} bytes")
        data = read_toml(path, "calibration file")
        check_keys(data, ("joints",), "", str(path))
        tables = data.get("joints", {})
        if not isinstance(tables, dict):
            raise ConfigError(f"{path}: joints must be a table of [joints.<name>] tables")
        defaults = cls(joint_names, counts_per_rad=counts_per_rad).default_counts
        joints = {}
        for name, table in tables.items():
            if name not in joint_names:
                raise ConfigError(f"{path}: {JointNotFound(name, joint_names)}")
            if not isinstance(table, dict):
                raise ConfigError(f"{path}: joints.{name} must be a table (zero, direction, counts_per_rad, switch)")
            table = {"counts_per_rad": defaults[name], **table}
            joints[name] = build(JointCalibration, table, f"joints.{name}", str(path))
        return cls(joint_names, joints, counts_per_rad)

    def homed(self) -> Calibration:
        """The mapping after the firmware's HOME zeroed every count at its switch: each joint with a
        ``switch`` angle [rad] gets ``zero = -rint(direction * counts_per_rad * switch)`` (its count
        is 0 at the switch), the others keep their ``zero`` (module docstring)."""
        rows, (low, high) = {}, COUNT_RANGE
        for name, row in zip(self.joint_names, self.joints, strict=True):
            if row.switch is not None:
                zero = -int(np.rint(row.direction * row.counts_per_rad * row.switch))
                if not low <= zero <= high:
                    raise ConfigError(f"calibration of {name}: switch={row.switch:g} rad at {row.counts_per_rad:g} "
                                      f"counts/rad puts its zero at {zero} counts, outside the int32 a STATE carries")
                row = dataclasses.replace(row, zero=zero)
            rows[name] = row
        return Calibration(self.joint_names, rows, [self.default_counts[j] for j in self.joint_names])

    def to_q(self, counts) -> np.ndarray:
        """Counts -> joint angles [rad], shape (nv,) or (n, nv) (``EncoderModel.to_q``)."""
        return self.encoder.to_q(counts)

    def to_counts(self, q) -> np.ndarray:
        """Joint angles [rad] -> whole counts (``EncoderModel.to_counts``)."""
        return self.encoder.to_counts(q)

    def resolution(self) -> np.ndarray:
        """[rad] one count, per joint."""
        return self.encoder.resolution()

    def describe(self) -> dict:
        return {j: {"zero": r.zero, "direction": r.direction, "counts_per_rad": r.counts_per_rad,
                    **({} if r.switch is None else {"switch": r.switch})}
                for j, r in zip(self.joint_names, self.joints, strict=True)}
