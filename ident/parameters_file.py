"""The identified parameter file (TOML), and a copy of a robot's model that uses it.

One table per joint, for the body that joint moves (in the joint's frame, as Pinocchio keeps it)::

    robot = "ed7220c"
    source = "armlaws identify out/trajectory.csv"
    coulomb_speed = 0.05         # [rad/s] v_s of sat(q'/v_s)

    [joints.elbow]
    mass = 1.31                  # [kg]
    com = [0.118, 0.0, 0.0]      # [m] centre of mass in the joint frame
    inertia = [...]              # [kg m^2] Ixx, Ixy, Iyy, Ixz, Iyz, Izz about the centre of mass
    armature = 0.098             # [kg m^2] reflected rotor inertia N^2 J_m
    viscous = 0.041              # [N m s/rad]
    coulomb = 0.079              # [N m]

``applied_to(robot)`` gives a copy whose inertias and armature are the file's (eq. 10's model,
``armlaws.lab.experiment``); the friction is the controller's to compensate. Every value is
checked where it enters: a missing joint, a wrong type, NaN, a negative mass or an inertia that
is not positive definite is one line naming the file and the key.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Number, Sequence, SettingError
from armlaws.core.io.atomic import write_text
from armlaws.core.io.toml_file import read_toml, toml_value
from armlaws.ident.errors import FitDiverged

POSITIVE = Number(lo=0.0, lo_open=True)
NONNEGATIVE = Number(lo=0.0)
JOINT_KEYS = {"mass": "kg", "com": "m", "inertia": "kg m^2", "armature": "kg m^2", "viscous": "N m s/rad",
              "coulomb": "N m"}
MAX_FILE_BYTES = 10_000_000  # [B] a parameter file is a few kB


@dataclass(frozen=True)
class JointParameters:
    """The identified body and joint of one joint (module docstring for the units)."""

    mass: float
    com: tuple
    inertia: tuple  # Ixx, Ixy, Iyy, Ixz, Iyz, Izz about the centre of mass
    armature: float = 0.0
    viscous: float = 0.0
    coulomb: float = 0.0

    def pinocchio_inertia(self) -> pin.Inertia:
        ixx, ixy, iyy, ixz, iyz, izz = self.inertia
        matrix = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        return pin.Inertia(self.mass, np.array(self.com, float), matrix)


@dataclass(frozen=True)
class IdentifiedParameters:
    """A parameter file's content: per joint name, its ``JointParameters``."""

    robot: str
    joints: dict
    source: str = ""
    coulomb_speed: float = 0.05  # [rad/s]
    extra: dict | None = None  # informative tables (the fit's figures, the base parameters)

    @property
    def has_friction(self) -> bool:
        return any(p.viscous != 0 or p.coulomb != 0 for p in self.joints.values())

    def friction(self, joint_names) -> tuple:
        """(viscous [N m s/rad], Coulomb [N m]) in the order of ``joint_names``, shape (nv,) each."""
        return (np.array([self.joints[j].viscous for j in joint_names]),
                np.array([self.joints[j].coulomb for j in joint_names]))

    def applied_to(self, robot):
        """A copy of ``robot`` whose bodies and armature are the file's; ConfigError if the joints differ."""
        names = robot.joint_names
        missing = [j for j in names if j not in self.joints]
        unknown = [j for j in self.joints if j not in names]
        if missing or unknown:
            raise ConfigError(f"parameter file of {self.robot!r}: joints {', '.join(sorted(self.joints))} do not "
                              f"match the model's {', '.join(names)}")
        out = robot.copy()
        model = out.model
        armature = np.array(model.armature, float)
        for name in names:
            p = self.joints[name]
            model.inertias[model.getJointId(name)] = p.pinocchio_inertia()
            armature[model.joints[model.getJointId(name)].idx_v] = p.armature
        model.armature = armature
        return out


def from_standard(phi, joint_names, robot: str, source: str, coulomb_speed: float, extra=None):
    """IdentifiedParameters of standard parameters phi (``armlaws.ident.regressor`` order)."""
    phi = np.asarray(phi, float)
    nv = len(joint_names)
    if phi.shape != (13 * nv,) or not np.all(np.isfinite(phi)):
        raise FitDiverged(f"the standard parameters are not {13 * nv} finite values; no parameter file")
    masses = phi[np.arange(nv) * 10]
    if np.any(masses <= 0):
        j = int(np.argmin(masses))
        raise FitDiverged(f"the body of joint {joint_names[j]!r} has mass {masses[j]:.3g} kg, not positive: no "
                          "parameter file (fit with consistent = true)")
    joints = {}
    for j, name in enumerate(joint_names):
        inertia = pin.Inertia.FromDynamicParameters(phi[10 * j:10 * j + 10])
        I = inertia.inertia
        joints[name] = JointParameters(float(inertia.mass), tuple(float(x) for x in inertia.lever),
                                       tuple(float(x) for x in (I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2])),
                                       float(phi[10 * nv + j]), float(phi[11 * nv + j]), float(phi[12 * nv + j]))
    return IdentifiedParameters(robot, joints, source, coulomb_speed, extra)


def to_toml(params: IdentifiedParameters) -> str:
    """The file's text (module docstring)."""
    lines = ["# Identified parameters (armlaws identify): per joint, the body it moves, in the joint's frame.",
             "# Units: mass [kg], com [m], inertia [kg m^2] (Ixx, Ixy, Iyy, Ixz, Iyz, Izz about the centre of",
             "# mass), armature [kg m^2], viscous [N m s/rad], coulomb [N m]; coulomb_speed [rad/s].",
             f"robot = {toml_value(params.robot)}", f"source = {toml_value(params.source)}",
             f"coulomb_speed = {toml_value(params.coulomb_speed)}", ""]
    for name, p in params.joints.items():
        lines.append(f"[joints.{name}]")
        for key in JOINT_KEYS:
            lines.append(f"{key} = {toml_value(getattr(p, key))}")
        lines.append("")
    for table, content in (params.extra or {}).items():
        lines.append(f"[{table}]")
        lines += [f"{k} = {toml_value(v)}" for k, v in content.items()]
        lines.append("")
    return "\n".join(lines)


def write(params: IdentifiedParameters, path) -> Path:
    """Write the file atomically; returns its path."""
    return write_text(Path(path), to_toml(params))


def _checked(where: str, key: str, value, check):
    try:
        return check(value)
    except SettingError as exc:
        raise ConfigError(f"{where}: {key}={value!r} must be {exc.expected} [{JOINT_KEYS.get(key, '')}]") from None


def read(path) -> IdentifiedParameters:
    """The parameter file at ``path``; ConfigError in one line naming what is wrong."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"parameter file {str(path)!r} is a folder; expected a TOML file")
    if path.exists() and not path.is_file():
        raise ConfigError(f"parameter file {str(path)!r} is not a regular file")
    if path.is_file() and path.stat().st_size > MAX_FILE_BYTES:
        raise ConfigError(f"parameter file {str(path)!r} is larger than {MAX_FILE_BYTES} bytes")
    data = read_toml(path, "parameter file")
    where = str(path)
    robot = data.get("robot", "")
    if not isinstance(robot, str):
        raise ConfigError(f"{where}: robot={robot!r} must be a string")
    source = data.get("source", "")
    speed = _checked(where, "coulomb_speed", data.get("coulomb_speed", 0.05), NONNEGATIVE)
    joints_table = data.get("joints")
    if not isinstance(joints_table, dict) or not joints_table:
        raise ConfigError(f"{where}: no [joints.<name>] tables; expected one per joint with "
                          f"{', '.join(JOINT_KEYS)}")
    joints = {}
    for name, table in joints_table.items():
        at = f"{where}: [joints.{name}]"
        if not isinstance(table, dict):
            raise ConfigError(f"{at} must be a table")
        unknown = sorted(set(table) - set(JOINT_KEYS))
        if unknown:
            raise ConfigError(f"{at}: unknown key {unknown[0]!r}; expected {', '.join(JOINT_KEYS)}")
        for key in ("mass", "com", "inertia"):
            if key not in table:
                raise ConfigError(f"{at}: {key} is missing [{JOINT_KEYS[key]}]")
        p = JointParameters(
            _checked(at, "mass", table["mass"], POSITIVE),
            _checked(at, "com", table["com"], Sequence(Number(), length=3)),
            _checked(at, "inertia", table["inertia"], Sequence(Number(), length=6)),
            *(_checked(at, k, table.get(k, 0.0), NONNEGATIVE) for k in ("armature", "viscous", "coulomb")))
        ixx, ixy, iyy, ixz, iyz, izz = p.inertia
        w = np.linalg.eigvalsh(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))
        if not w[0] > 0 or w[2] > w[0] + w[1] + 1e-12 * w[2]:
            inertia = [float(x) for x in p.inertia]
            raise ConfigError(f"{at}: inertia={inertia!r} is not physically consistent (principal moments "
                              f"{', '.join(f'{x:.4g}' for x in w)} kg m^2 must be positive and satisfy the triangle "
                              "inequality)")
        joints[name] = p
    extra = {k: v for k, v in data.items() if isinstance(v, dict) and k != "joints"}
    return IdentifiedParameters(robot, joints, str(source), speed, extra)
