"""The actuator models by name: one table (``ACTUATORS``) for experiment files and studies.

Each entry's object is a builder ``build(block, robot, dt, source)`` of an ``Actuator`` from an
``[actuators]`` block (``armlaws.sim.actuators.build``), and its ``scenarios`` the rows it adds
to ``armlaws robustness``. Adding an actuator model is one file and one line here.
"""

from __future__ import annotations

from armlaws.core.registry import Registry
from armlaws.sim.plant_effect import Scenario

ACTUATORS = Registry("actuator model")
ACTUATORS.add(
    "dc-motor", "armlaws.sim.actuators.build:dc_motors",
    help="geared DC motors behind a voltage-limited drive (armature N^2 J_m, speed-dependent torque)",
    scenarios=(Scenario("motors", "the robot's DC motor model; eq. (10) knows the armature",
                        experiment={"actuators": "robot", "armature_in_controller": True}),
               Scenario("motors-unaware", "the robot's DC motor model; eq. (10) ignores the armature",
                        experiment={"actuators": "robot", "armature_in_controller": False})))
