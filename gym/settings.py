"""The settings of an arm environment: which arm, task, action, sensor and plant, and the rewards.

One frozen dataclass, ``ArmEnvSettings``; every field has its unit, default and checks
(``armlaws.core.fields``), so a bad value raises ``ConfigError`` naming it when the settings are
made, before any model is loaded.
"""

from __future__ import annotations

from dataclasses import dataclass

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Boolean, Integer, Number, OneOf, Settings, Text, setting
from armlaws.core.registry import Registry
from armlaws.sim.loop import LINEARIZE_AT, steps_per_period
from armlaws.sim.plant_choice import PLANTS

# What the agent's action is. Each kind's data says what acts on the plant and how the action
# space is bounded (``armlaws.gym.columns``): ``linearized``, the env applies eq. (10) to it;
# ``motors``, it drives the robot's DC motors; ``bound``, what bounds it: the joint range (widened
# by ``action_margin``), the effort limits or the motors' supply.
ACTIONS = Registry("action")
ACTIONS.add("u_c", None, unit="rad", linearized=True, motors=False, bound="joint",
            help="the auxiliary input u_c of eq. (10): the env applies feedback "
            "linearization, tau = M (u_c - q' - q) + g + V, so each joint obeys q'' + q' + q = u_c")
ACTIONS.add("torque", None, unit="N m", linearized=False, motors=False, bound="effort",
            help="the joint torque itself, held over the control period and "
            "clipped to the URDF effort limits")
ACTIONS.add("voltage", None, unit="V", linearized=False, motors=True, bound="supply",
            help="the motors' terminal voltage (the robot parameter file's "
            "[actuators]), held over the control period within the supply; the motors' reflected inertia "
            "is in the plant")

# What the controller reads. ``counts``: the encoder of the robot's parameter file ([encoders]) and a
# velocity estimate; ``state``: the true q and v (an ideal sensor).
SENSORS = Registry("sensor")
SENSORS.add("counts", None, help="encoder counts per joint (the robot parameter file's [encoders]) as q_meas "
            "[rad], and the backward-difference velocity estimate")
SENSORS.add("state", None, help="the true joint positions and velocities (an ideal sensor)")

TASKS = Registry("task")
TASKS.add("reach", None, help="move to a target drawn at reset and stay there: success ends the episode")
TASKS.add("track", None, help="follow a sequence of steps, a new target every step_every seconds")


@dataclass(frozen=True)
class ArmEnvSettings(Settings):
    """One arm environment (``armlaws.gym.arm_env.ArmEnv``; the vector env shares them)."""

    robot: str = setting("ed7220c", check=Text(),
                         help="a bundled arm or URDF (armlaws robots); default the paper's ED7220C")
    task: str = setting("reach", check=OneOf(TASKS), help="reach or track (TASKS)")
    action: str = setting("u_c", check=OneOf(ACTIONS), help="what the action is (ACTIONS)")
    sensor: str = setting("counts", check=OneOf(SENSORS), help="what the observation holds (SENSORS)")
    plant: str = setting("physical", check=OneOf(PLANTS),
                         help="physical (joint stops enforced, default) or paper (joints pass their limits)")
    saturation: bool = setting(False, check=Boolean(),
                               help="the plant clips the torque at the URDF effort limits (the actuators' rating)")
    control_period: float = setting(0.005, unit="s", check=Number(lo=0.0, lo_open=True),
                                    help="one env step (default 0.005, the paper's section IV)")
    physics_dt: float = setting(0.001, unit="s", check=Number(lo=0.0, lo_open=True),
                                help="physics step, dividing the control period (default 0.001)")
    linearize_at: str = setting("control", check=OneOf(LINEARIZE_AT),
                                help="where eq. (10) is evaluated: at the sample, from what the controller "
                                     "reads, and held (control, default), or at every physics step from the "
                                     "true state (physics: sensor state only)")
    episode_steps: int = setting(600, unit="steps", check=Integer(lo=1),
                                 help="truncation after this many steps (default 600: 3 s)")
    reach: float = setting(0.8, unit="rad", check=Number(lo=0.0, lo_open=True),
                           help="targets are drawn within this much of the start, per joint (default 0.8)")
    margin: float = setting(0.1, unit="rad", check=Number(lo=0.0),
                            help="targets stay this far inside the joint limits (default 0.1)")
    step_every: float = setting(1.0, unit="s", check=Number(lo=0.0, lo_open=True),
                                help="track: a new target every this many seconds (default 1)")
    position_tolerance: float = setting(0.02, unit="rad", check=Number(lo=0.0, lo_open=True),
                                        help="reach: success needs every joint this close (default 0.02)")
    velocity_tolerance: float = setting(0.05, unit="rad/s", check=Number(lo=0.0, lo_open=True),
                                        help="reach: and every joint this slow (default 0.05)")
    velocity_weight: float = setting(0.01, unit="s^2", check=Number(lo=0.0),
                                     help="reward: weight of |v|^2 against |q - q_ref|^2 (default 0.01)")
    success_bonus: float = setting(10.0, unit="1", check=Number(lo=0.0),
                                   help="reward added on the step that reaches the target (default 10)")
    action_margin: float = setting(40.0, unit="rad", check=Number(lo=0.0),
                                   help="u_c action: bounds are the joint limits widened by this (default 40: "
                                        "the paper's MPC, whose u_c peaks at 12 rad on the reach targets, "
                                        "is never clipped)")
    max_speed: float = setting(100.0, unit="rad/s", check=Number(lo=0.0, lo_open=True),
                               help="a faster joint ends the episode as diverged (default 100)")

    @property
    def acts(self) -> dict:
        """The action kind's data (``ACTIONS``): linearized, motors, bound, unit."""
        return ACTIONS.entry(self.action).data

    def validate(self):
        steps_per_period(self.control_period, self.physics_dt)
        if self.linearize_at == "physics" and self.sensor != "state":
            raise ConfigError(f"linearize_at='physics' with sensor={self.sensor!r}: eq. (10) between the samples "
                              "needs the true state; use sensor='state' or linearize_at='control'")
        if self.acts["motors"] and self.saturation:
            raise ConfigError("saturation=True with action='voltage': the motors' own envelope limits the "
                              "torque; leave saturation False")
        if self.linearize_at == "physics" and not self.acts["linearized"]:
            raise ConfigError(f"linearize_at='physics' with action={self.action!r}: only a u_c action goes "
                              "through eq. (10); use linearize_at='control'")
