"""The robot parameter file: the TOML beside a robot's URDF (``urdf/ed7220c.toml`` for the
ED7220C), read one way for each of its tables (``[actuators]``, ``[encoders]``, ...).

``table(robot, name)`` is the table ``name`` of the robot's file (None if the file or the table
is missing); ``per_joint(table, robot, missing)`` its per-joint entries in the robot's joint
order, refusing a joint the robot does not have (``JointNotFound``) and a moving joint without one.
"""

from __future__ import annotations

from pathlib import Path

from armlaws.core.errors import ConfigError, JointNotFound
from armlaws.core.io.toml_file import read_toml


def path_of(robot) -> Path:
    """Where the robot's parameter file is (whether or not it exists): its URDF's path, ``.toml``."""
    return Path(robot.urdf_path).with_suffix(".toml")


def parameter_file(robot) -> Path | None:
    """The robot's parameter file, if there is one."""
    path = path_of(robot)
    return path if path.is_file() else None


def table(robot, name: str):
    """The ``[name]`` table of the robot's parameter file, or None (no file, or no such table)."""
    path = parameter_file(robot)
    return None if path is None else read_toml(path, "robot parameter file").get(name)


def per_joint(entries: dict, robot, missing: str) -> list:
    """``entries`` (joint name -> value) in the order of ``robot``'s moving joints; a name the robot
    does not have is ``JointNotFound``, a moving joint without an entry the ConfigError ``missing``
    (a format string: ``{joints}`` the joints without one)."""
    known = list(robot.joint_names) + list(robot.locked)
    for name in entries:
        if name not in known:
            raise JointNotFound(name, known)
    lacking = [j for j in robot.joint_names if j not in entries]
    if lacking:
        raise ConfigError(missing.format(joints=", ".join(lacking)))
    return [entries[j] for j in robot.joint_names]
