"""The registered environments: one table, ``ENVS``, each entry's settings on top of the defaults.

``gymnasium.make(id)`` builds ``ArmEnv`` with them, ``gymnasium.make_vec(id, num_envs=N)`` the
vector env over N columns (``armlaws.gym.vector_env``), both with the entry's
``max_episode_steps`` left to the env itself (it truncates at ``episode_steps``).
"""

from __future__ import annotations

import gymnasium

from armlaws.core.registry import Registry

ENVS = Registry("environment")
ENVS.add("armlaws/ED7220C-Reach-v0", None, changes={},
         help="ED7220C, reach a random target; action u_c (eq. 10); encoder counts; physical plant")
ENVS.add("armlaws/ED7220C-Track-v0", None, changes={"task": "track", "episode_steps": 800},
         help="ED7220C, follow a step every second for 4 s; action u_c; encoder counts; physical plant")
ENVS.add("armlaws/ED7220C-ReachTorque-v0", None, changes={"action": "torque"},
         help="ED7220C, reach with joint torques as the action; encoder counts; physical plant")
ENVS.add("armlaws/ED7220C-ReachVoltage-v0", None, changes={"action": "voltage"},
         help="ED7220C, reach with the motors' voltages as the action; encoder counts; physical plant")
ENVS.add("armlaws/Panda-Reach-v0", None, changes={"robot": "panda", "sensor": "state", "reach": 0.5},
         help="Franka Panda (example-robot-data), reach; action u_c; the true state; physical plant")


def register_all() -> None:
    """Register every entry of ``ENVS`` with Gymnasium (again: replaces it)."""
    for entry in ENVS.entries():
        changes = entry.data["changes"]
        gymnasium.register(id=entry.name, entry_point="armlaws.gym.arm_env:ArmEnv",
                           vector_entry_point="armlaws.gym.vector_env:ArmVectorEnv",
                           kwargs=dict(changes))
