"""Actuator models from ``[actuators]`` blocks: an experiment file's, or the robot parameter file's.

A block::

    [actuators]
    model = "dc-motor"                 # armlaws.sim.actuators.registry.ACTUATORS
    source = "estimate: ..."           # provenance, copied into metrics.json
    [actuators.joints.shoulder]        # one table per joint: the model's settings fields
    gear_ratio = 446.0
    ...

Every moving joint of the model needs a table; a table may also name a joint the model locked
(the bundled ED7220C's file describes all five); any other name is refused, naming it. The
robot's parameter file is the TOML beside its URDF (``urdf/ed7220c.toml`` for the ED7220C).
"""

from __future__ import annotations

from pathlib import Path

from armlaws.core.errors import ConfigError, JointNotFound
from armlaws.core.fields import build, check_keys
from armlaws.core.io.toml_file import read_toml
from armlaws.sim.actuators.dc_motor import DCMotors, DCMotorSettings
from armlaws.sim.actuators.registry import ACTUATORS

BLOCK_KEYS = ("model", "source", "joints")


def parameter_file(robot) -> Path | None:
    """The robot's parameter file: the TOML beside its URDF, if there is one."""
    path = Path(robot.urdf_path).with_suffix(".toml")
    return path if path.is_file() else None


def robot_block(robot) -> tuple:
    """(the ``[actuators]`` block of the robot's parameter file, the file); ConfigError if none."""
    path = parameter_file(robot)
    block = read_toml(path, "robot parameter file").get("actuators") if path is not None else None
    if block is None:
        raise ConfigError(f"robot {robot.name} has no actuator block (an [actuators] table in "
                          f"{path or Path(robot.urdf_path).with_suffix('.toml')}); give one in the experiment")
    return block, str(path)


def _joint_tables(block, robot, source) -> list:
    check_keys(block, BLOCK_KEYS, "actuators", source)
    joints = block.get("joints")
    if not isinstance(joints, dict) or not joints:
        raise ConfigError(f"{source}: [actuators] needs one table per joint ([actuators.joints.<joint>])")
    known = list(robot.joint_names) + list(robot.locked)
    for name in joints:
        if name not in known:
            raise JointNotFound(name, known)
    missing = [j for j in robot.joint_names if j not in joints]
    if missing:
        raise ConfigError(f"{source}: [actuators] has no table for {', '.join(missing)} "
                          "(every moving joint needs one)")
    return [joints[j] for j in robot.joint_names]


def dc_motors(block, robot, dt, source) -> DCMotors:
    tables = _joint_tables(block, robot, source)
    motors = [build(DCMotorSettings, t, f"actuators.joints.{j}", source) for j, t in zip(robot.joint_names, tables,
                                                                                        strict=True)]
    return DCMotors(motors, robot.joint_names, dt)


def actuator(spec, robot, dt: float = 0.001):
    """The ``Actuator`` of an experiment's ``actuators`` setting, or None.

    Parameters
    ----------
    spec : None, "robot" or dict
        None: ideal torque sources; "robot": the robot parameter file's block; a dict: a block.
    robot : armlaws.sim.model.robot.Robot
        The model whose joints the block describes.
    dt : float
        [s] the physics step.
    """
    if spec is None:
        return None
    if spec == "robot":
        block, source = robot_block(robot)
    elif isinstance(spec, dict):
        block, source = spec, "the experiment's [actuators]"
    else:
        raise ConfigError(f"actuators={spec!r}; expected none, \"robot\" or an [actuators] table")
    model = block.get("model")
    if model is None:
        raise ConfigError(f"{source}: [actuators] needs model = one of {ACTUATORS.expected()}")
    return ACTUATORS.load(ACTUATORS.entry(model).name)(block, robot, dt, source)
