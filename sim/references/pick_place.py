"""``reference = "pick-place"``: the tool takes a block from the table and puts it down
elsewhere, through task-space waypoints solved by the existing IK, and the gripper's opening
over time.

The waypoints (the tool's point, pointing down: approach pitch 0): above the block's start
(``clearance`` over its centre), down to its centre (the grasp), up again (the lift), across to
above the goal (the carry), down to the goal (the place), up (the retreat). Every move takes
``move_time`` and ends with a rest of ``dwell`` (``armlaws.sim.references.paths.waypoints``);
the gripper is open (``open_mm``) until ``settle`` after the tool reaches the grasp, closes to
``grip_mm`` there and opens again ``settle`` after the tool reaches the goal (``phases`` gives
the times). The arm starts at
rest above the block (``q_start``). The block's start and goal are the centre's position [m]
in the world; its start yaw should face the jaws (``block_yaw``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Number, Sequence, Settings, check_keys, setting
from armlaws.sim.contact.objects import Block
from armlaws.sim.references import paths
from armlaws.sim.references.cartesian import CartesianReference, TaskSettings

BLOCK = "block"  # the task's block's name among a scene's objects


@dataclass(frozen=True)
class PickPlaceSettings(Settings):
    """A pick-and-place task ([task] keys of ``reference = "pick-place"``)."""

    label = "pick-place"
    start: tuple = setting((0.30, -0.10, 0.015), unit="m", check=Sequence(Number(), length=3),
                           help="the block's centre at the start, world frame")
    goal: tuple = setting((0.30, 0.10, 0.015), unit="m", check=Sequence(Number(), length=3),
                          help="where the block's centre is to be put, world frame")
    clearance: float = setting(0.06, unit="m", check=Number(lo=0.0, lo_open=True),
                               help="height of the approach, lift and carry over the block's centre")
    move_time: float = setting(0.8, unit="s", check=Number(lo=0.0, lo_open=True), help="each of the six moves")
    dwell: float = setting(0.7, unit="s", check=Number(lo=0.0), help="rest after each move")
    settle: float = setting(0.35, unit="s", check=Number(lo=0.0),
                            help="how long after the tool reaches the grasp (the goal) the jaws close "
                                 "(open): the arm settles first; less than dwell")
    block_mass: float = setting(0.05, unit="kg", check=Number(lo=0.0, lo_open=True), help="the block's mass")
    block_size: tuple = setting((0.03, 0.03, 0.03), unit="m", check=Sequence(Number(lo=0.0, lo_open=True), length=3),
                                help="the block's edges: across the jaws, along them, up")
    block_friction: float = setting(0.5, unit="1", check=Number(lo=0.0),
                                    help="the block's Coulomb coefficient (on the table and the jaws: a pair "
                                         "takes the larger of its two)")
    open_mm: float = setting(50.0, unit="mm", check=Number(lo=0.0, hi=65.0),
                             help="the gripper's opening while it approaches and after it releases")
    grip_mm: float = setting(20.0, unit="mm", check=Number(lo=0.0, hi=65.0),
                             help="the opening it closes to on the block (less than the block's width: "
                                  "the jaws squeeze it)")


class PickPlace(CartesianReference):
    """The tool's waypoints of a pick-and-place task by IK, and the gripper's opening (module
    docstring).

    Parameters
    ----------
    robot : armlaws.sim.model.robot.Robot
        The model the IK is solved on (the laws' model).
    settings : PickPlaceSettings
    control_period : float
        [s] the IK's grid.
    """

    name = "pick-place"

    def __init__(self, robot, settings: PickPlaceSettings | None = None, control_period: float = 0.005):
        self.task = PickPlaceSettings() if settings is None else settings
        s = self.task
        if s.settle >= s.dwell:
            raise ConfigError(f"pick-place: settle={s.settle:g} s must be less than dwell={s.dwell:g} s (the jaws "
                              "move within the rest)")
        start, goal = np.array(s.start, dtype=float), np.array(s.goal, dtype=float)
        up = np.array([0.0, 0.0, s.clearance])
        points = [start + up, start, start + up, goal + up, goal, goal + up]
        path = paths.waypoints(points, s.move_time, s.dwell, paths.Timing("quintic"))
        super().__init__(robot, path, TaskSettings(), control_period)
        self.name = "pick-place"

    @property
    def phases(self) -> dict:
        """[s] when the tool reaches the grasp, the jaws close, the lift starts, the tool reaches
        the goal, the jaws open, the retreat starts and the task ends (the retreat's dwell)."""
        T, d, settle = self.task.move_time, self.task.dwell, self.task.settle
        return {"grasp": T, "close": T + settle, "lift": T + d, "place": 4 * T + 3 * d,
                "release": 4 * T + 3 * d + settle, "retreat": 4 * (T + d), "end": 5 * (T + d)}

    def opening_schedule(self) -> list:
        """``[(t [s], opening [mm]), ...]``: open, closed on the block after the grasp, open again
        after the place."""
        p, s = self.phases, self.task
        return [(0.0, s.open_mm), (p["close"], s.grip_mm), (p["release"], s.open_mm)]


def block(robot, reference: PickPlace) -> Block:
    """The task's block at its start, its faces turned to the jaws (``block_yaw``)."""
    s = reference.task
    return Block(name=BLOCK, mass=s.block_mass, size=tuple(s.block_size), friction=s.block_friction,
                 position=tuple(s.start), rpy=(0.0, 0.0, block_yaw(robot, reference)))


def block_yaw(robot, reference: PickPlace) -> float:
    """[rad] the yaw about the world's z that turns a block's faces to the jaws at the grasp: the
    waist's angle there (the jaws slide along the hand's x, radial at the paper's zero)."""
    t = reference.phases["grasp"]
    q = reference.sample(np.array([t]))[0]
    R = robot.frame_placement(q, "tool")[:3, :3]
    return float(np.arctan2(R[1, 0], R[0, 0]))


def build(robot, spec):
    """The registry's builder: ``spec.task`` a table of ``PickPlaceSettings`` keys (or None)."""
    table = dict(spec.task or {})
    table.pop("reference", None)
    nested = table.pop("task", None)
    if isinstance(nested, dict):
        table.update(nested)
    check_keys(table, [f for f in PickPlaceSettings.__dataclass_fields__], "task", "pick-place")
    try:
        settings = PickPlaceSettings(**table)
    except (TypeError, ValueError) as exc:  # a setting's own check names the task already
        text = str(exc)
        raise ConfigError(text if text.startswith("pick-place") else f"pick-place: {text}") from None
    return PickPlace(robot, settings, spec.control_period)
