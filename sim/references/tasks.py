"""Task descriptions: the tables that define a task-space reference, and the reference they build.

A description is a dict (an experiment file's ``[task]`` table with ``[task.line]`` etc., or
the same keys at its top level): settings keys (``TASK_KEYS``: timing, approach pitch, IK
branch, ...) and one table per path kind, each overriding ``DEFAULTS``. Reading the file is
the application's business (``armlaws.lab.experiment``); this module only checks and uses the
tables. The README shows the format.
"""

from __future__ import annotations

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Number, Optional, check_keys, require
from armlaws.sim.references import paths
from armlaws.sim.references.base import Reference
from armlaws.sim.references.cartesian import CartesianReference, TaskSettings
from armlaws.sim.references.joint import JointQuintic

KINDS = ("line", "circle", "waypoints", "quintic")

# Defaults that fit the ED7220C's workspace (tool pointing down, elbow up);
# every key can be overridden in a task file.
DEFAULTS = {
    "line": {"start": [0.30, -0.10, 0.20], "end": [0.30, 0.10, 0.20], "duration": 2.0},
    "circle": {"center": [0.30, 0.0, 0.20], "radius": 0.10, "normal": [0.0, 0.0, 1.0],
               "duration": 4.0, "start_angle_deg": 0.0, "sweep_deg": 360.0},
    "waypoints": {"points": [[0.30, -0.15, 0.25], [0.30, -0.15, 0.15], [0.30, -0.15, 0.25],
                             [0.30, 0.15, 0.25], [0.30, 0.15, 0.15], [0.30, 0.15, 0.25]],
                  "segment_duration": 1.0, "dwell": 0.25},
    "quintic": {"displacement": 0.5, "move_time": 2.0, "t_start": 0.0},
}
TASK_KEYS = {"reference", "timing", "accel_fraction", "pitch_deg", "roll_deg", "elbow", "reach",
             "solver", "orientation", "q_seed", "frame", "check_velocity"}


def load_task(source) -> dict:
    """A task description, flattened: ``TASK_KEYS`` settings and one table per path kind.

    Parameters
    ----------
    source : None or dict
        None: the defaults. A dict: settings keys and ``line`` / ``circle`` / ``waypoints`` /
        ``quintic`` tables (overriding ``DEFAULTS``), the settings possibly in a nested
        ``task`` table.

    Raises
    ------
    ConfigError
        An unknown key (named, with those expected), a table that is not one.
    """
    if source is None:
        return {}
    if not isinstance(source, dict):
        raise ConfigError(f"a task description must be a table of task settings, not {source!r}")
    return _flatten(source, "task")


def _flatten(task: dict, source: str) -> dict:
    flat = {k: v for k, v in task.items() if k != "task"}
    nested = task.get("task", {})
    if not isinstance(nested, dict):
        raise ConfigError(f"{source}: 'task' must be a table of task settings")
    flat.update(nested)
    check_keys(flat, TASK_KEYS | set(KINDS), "task", source)
    return flat


def _table(task: dict, name: str) -> dict:
    table = task.get(name, {})
    if not isinstance(table, dict):
        raise ConfigError(f"task: {name!r} must be a table ([task.{name}])")
    check_keys(table, DEFAULTS[name], f"task.{name}", "task")
    return {**DEFAULTS[name], **table}


def task_settings(task: dict) -> tuple:
    """(TaskSettings, Timing) from a flattened task description (``load_task``)."""
    t = task
    timing = paths.Timing(t.get("timing", "quintic"), t.get("accel_fraction", 0.25))
    roll = require("roll_deg", t.get("roll_deg"), Optional(Number()), "deg")
    settings = TaskSettings(
        pitch=float(np.radians(require("pitch_deg", t.get("pitch_deg", 0.0), Number(), "deg"))),
        roll=None if roll is None else float(np.radians(roll)),
        elbow=t.get("elbow", "up"), reach=t.get("reach", "front"), solver=t.get("solver", "auto"),
        orientation=t.get("orientation", "hold"), q_seed=t.get("q_seed"),
        frame=t.get("frame"), check_velocity=t.get("check_velocity", True),
    )
    return settings, timing


def build_path(kind: str, task: dict, timing: paths.Timing) -> paths.ToolPath:
    """The tool path of kind "line", "circle" or "waypoints" from a flattened task description."""
    if kind not in DEFAULTS or kind == "quintic":
        raise ConfigError(f"path kind {kind!r}; expected line, circle or waypoints")
    spec = _table(task, kind)
    if kind == "line":
        return paths.line(spec["start"], spec["end"], spec["duration"], timing)
    if kind == "circle":
        angles = [np.radians(require(k, spec[k], Number(), "deg")) for k in ("start_angle_deg", "sweep_deg")]
        return paths.circle(spec["center"], spec["radius"], spec["normal"], spec["duration"], timing, *angles)
    return paths.waypoints(spec["points"], spec["segment_duration"], spec["dwell"], timing)


def make(name: str, robot, task=None, control_period: float = 0.005) -> Reference:
    """A task-space (or joint quintic) reference by name.

    Parameters
    ----------
    name : {"line", "circle", "waypoints", "quintic"}
    robot : armlaws.sim.model.robot.Robot
    task : None, dict or path
        Task description (``load_task``); None uses ``DEFAULTS``.
    control_period : float
        [s], the grid the IK is solved on.
    """
    if name not in KINDS:
        raise ConfigError(f"reference={name!r} is not a task reference; expected one of {', '.join(KINDS)}")
    task = load_task(task)
    declared = task.get("reference")
    if declared is not None and declared != name:
        raise ConfigError(f"the task file describes reference={declared!r} but {name!r} was asked for")
    if name == "quintic":
        spec = _table(task, "quintic")
        return JointQuintic(spec["displacement"], spec["move_time"], spec["t_start"])
    settings, timing = task_settings(task)
    return CartesianReference(robot, build_path(name, task, timing), settings, control_period)

