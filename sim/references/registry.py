"""The references a run can follow, by name: one table (``REFERENCES``) for the CLI, files and errors.

Each entry's object is a builder ``build(robot, spec) -> Reference``; its ``kind`` is
``"joint"`` (offsets from the start, from ``amplitude``, ``slope``, ``frequency``) or
``"task"`` (from a task description, ``armlaws.sim.references.tasks``). Adding a reference is
one file with its class and builder, and one line here.
"""

from __future__ import annotations

from dataclasses import dataclass

from armlaws.core.registry import Registry

REFERENCES = Registry("reference")
REFERENCES.add("step", "armlaws.sim.references.builders:step", kind="joint",
               help="step of --amplitude [rad] at t = 0 (Table III, Fig. 3)")
REFERENCES.add("ramp", "armlaws.sim.references.builders:ramp", kind="joint",
               help="ramp of --slope [rad/s] from t = 0 (Figs. 2, 4)")
REFERENCES.add("sine", "armlaws.sim.references.builders:sine", kind="joint",
               help="--amplitude sin(2 pi --frequency t) (Fig. 5)")
REFERENCES.add("line", "armlaws.sim.references.builders:task", kind="task",
               help="the tool along a straight line, by IK (task [line])")
REFERENCES.add("circle", "armlaws.sim.references.builders:task", kind="task",
               help="the tool around a circle, by IK (task [circle])")
REFERENCES.add("waypoints", "armlaws.sim.references.builders:task", kind="task",
               help="the tool through waypoints, by IK (task [waypoints])")
REFERENCES.add("excitation", "armlaws.sim.references.excitation:build", kind="task",
               help="a finite Fourier series per joint from an excitation file (task = FILE), for identification")
REFERENCES.add("quintic", "armlaws.sim.references.builders:task", kind="task",
               help="joint point-to-point quintic move (task [quintic])")
REFERENCES.add("pick-place", "armlaws.sim.references.pick_place:build", kind="task", contact=True,
               help="the tool takes a block from its start to its goal through six waypoints by IK, the "
                    "gripper closing on it and opening (task: start, goal [m], ...)")


@dataclass(frozen=True)
class ReferenceSpec:
    """What a reference may be built from (each builder reads its part)."""

    name: str
    amplitude: object = 1.0  # [rad] step height / sine amplitude, scalar or per joint
    slope: object = 0.2  # [rad/s] ramp slope, scalar or per joint
    frequency: float = 0.1  # [Hz] sine frequency
    task: dict | None = None  # task description (armlaws.sim.references.tasks)
    control_period: float = 0.005  # [s] grid a task reference's IK is solved on


def task_references() -> tuple:
    """Names of the references built from a task description."""
    return tuple(e.name for e in REFERENCES.entries() if e.data.get("kind") == "task")


def make(spec: ReferenceSpec, robot=None):
    """The reference ``spec.name`` (``robot``: the model task references solve their IK on)."""
    return REFERENCES.load(spec.name)(robot, spec)
