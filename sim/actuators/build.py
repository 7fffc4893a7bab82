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

from armlaws.core.errors import ConfigError
from armlaws.core.fields import build, check_keys
from armlaws.sim.actuators.dc_motor import DCMotors, DCMotorSettings
from armlaws.sim.actuators.registry import ACTUATORS
from armlaws.sim.model import parameter_file

BLOCK_KEYS = ("model", "source", "joints")


def robot_block(robot) -> tuple:
    """(the ``[actuators]`` block of the robot's parameter file, the file); ConfigError if none."""
    block = parameter_file.table(robot, "actuators")
    if block is None:
        raise ConfigError(f"robot {robot.name} has no actuator block (an [actuators] table in "
                          f"{parameter_file.path_of(robot)}); give one in the experiment")
    return block, str(parameter_file.path_of(robot))


def _joint_tables(block, robot, source) -> list:
    check_keys(block, BLOCK_KEYS, "actuators", source)
    joints = block.get("joints")
    if not isinstance(joints, dict) or not joints:
        raise ConfigError(f"{source}: [actuators] needs one table per joint ([actuators.joints.<joint>])")
    return parameter_file.per_joint(joints, robot,
                                    f"{source}: [actuators] has no table for {{joints}} (every moving joint needs one)")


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
    elif isinstance(spec, dict):  # a block read from a file carries it as .source (named in refusals)
        block, source = spec, getattr(spec, "source", None) or "the experiment's [actuators]"
    else:
        raise ConfigError(f"actuators={spec!r}; expected none, \"robot\" or an [actuators] table")
    model = block.get("model")
    if model is None:
        raise ConfigError(f"{source}: [actuators] needs model = one of {ACTUATORS.expected()}")
    return ACTUATORS.load(ACTUATORS.entry(model).name)(block, robot, dt, source)
