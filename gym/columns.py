"""N arms with an episode each, stepped as the (nv, N) columns of the loop's physics.

``ArmColumns`` is the one implementation behind the single environment (N = 1,
``armlaws.gym.arm_env``) and the vector environment (``armlaws.gym.vector_env``). Per env step
(one control period) and column:

1. the action becomes what acts on the plant: for ``u_c``, eq. (10)
   ``tau = M (u_c - q' - q) + g + V`` on the controller's model (``FeedbackLinearization``), from
   what the controller reads (``linearize_at = "control"``: the sample's torque, held) or from
   the true state at every physics step (``"physics"``); for ``torque``, the torque held; for
   ``voltage``, the voltage held, the motors' forward model at every physics step
   (``armlaws.gym.voltage``);
2. the plant advances one control period through the loop's own stepper
   (``armlaws.sim.stepping.period_stepper``: the compiled step where it applies, else the same
   operations in Python), joint stops included (``PlantColumns``);
3. the controller's view is read: the encoder of the robot's parameter file (the plant's
   ``counts`` hook, applied to the (N, nv) rows: it is elementwise) and the backward difference
   of its positions over the control period (``armlaws.ctrl.estimators.backward_difference``'s
   estimate at the simulated clock's exact sample spacing, written for rows so that one column
   restarts alone), or the true state.

The physics of all columns is one call per period; the sensors, the rewards and the episodes are
row operations on (N, nv) arrays, each row computed alone (elementwise, or summed along its nv
entries), so column c of N is its single environment bit for bit
(``tests/gym/test_vector_env.py``).
"""

from __future__ import annotations

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.ctrl.computed_torque import FeedbackLinearization
from armlaws.ctrl.pd import PD
from armlaws.gym.settings import ArmEnvSettings
from armlaws.gym.tasks import Episodes
from armlaws.gym.voltage import VoltageInput
from armlaws.sim import plant_choice
from armlaws.sim.actuators.build import actuator
from armlaws.sim.loop import LoopSettings
from armlaws.sim.model.resolve import resolve
from armlaws.sim.perturbations.saturation import Saturation
from armlaws.sim.plant import PlantColumns
from armlaws.sim.stepping import period_stepper

# Plant hooks whose torque depends on the commanded torque alone: nothing of an episode stays in
# them, so a column restarts without resetting them.
MEMORYLESS = (Saturation, VoltageInput)


class ArmColumns:
    """N arms, one episode per column (module docstring).

    Parameters
    ----------
    settings : ArmEnvSettings
    n : int
        Number of columns (arms), >= 1.
    threads : int
        Threads of Pinocchio's parallel algorithms and of the compiled step (N > 1).
    robot : armlaws.sim.model.robot.Robot, optional
        The arm, already loaded (default: ``settings.robot`` resolved).
    """

    def __init__(self, settings: ArmEnvSettings, n: int = 1, threads: int = 1, robot=None):
        if not isinstance(settings, ArmEnvSettings):
            raise ConfigError(f"settings={settings!r} must be an ArmEnvSettings")
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ConfigError(f"n={n!r} must be a whole number of arms >= 1")
        self.settings = s = settings
        self.n = n = int(n)
        self.robot = robot = resolve(s.robot).robot if robot is None else robot
        if robot.nq != robot.nv:
            raise ConfigError(f"robot {s.robot!r} has nq={robot.nq} != nv={robot.nv}; the envs need 1-DoF joints")
        self.nv = nv = robot.nv
        # collisions off: a contact is neither reported nor felt by this plant (the contact model is
        # a separate effect); the joint stops of the physical plant act after every physics step
        chosen = plant_choice.plant_settings(s.plant, collisions="off", saturation=s.saturation)
        self.motors = None  # the joints' DC motors of a voltage action (one column's, (nv,) figures)
        inputs = [None] * n
        if s.acts["motors"]:
            try:
                inputs = [VoltageInput(actuator("robot", robot, s.physics_dt)) for _ in range(n)]
            except ConfigError as exc:
                raise ConfigError(f"action='voltage' drives the robot's [actuators] motors: {exc}") from None
            self.motors = inputs[0].motors
        plants = [plant_choice.build(robot, chosen, s.physics_dt, actuator=a) for a in inputs]
        self.plant = PlantColumns(plants, threads)
        self.plant.reset(2, s.control_period)  # no hook depends on the run's length
        if self.plant.sensor_hooks or not all(isinstance(h, MEMORYLESS) for h in self.plant.torque_hooks):
            raise ConfigError(f"plant={s.plant!r} has hooks the envs do not reset per episode")
        # eq. (10) on the controller's own copy of the arm (equal to the plant: no model error);
        # the law inside is never called, the action is u_c
        model = robot.copy()
        self.controller = FeedbackLinearization.stack([FeedbackLinearization(model, PD()) for _ in range(n)],
                                                      threads)
        self.loop = LoopSettings(control_period=s.control_period, physics_dt=s.physics_dt,
                                 linearize_at=s.linearize_at)
        self.q_rows = np.zeros((n, nv))
        self.v_rows = np.zeros((n, nv))
        self.active = np.ones(n, dtype=bool)
        self._every = np.ones(n, dtype=bool)  # step(): every row
        self._none = np.zeros(n, dtype=bool)
        self._speed_bound = s.max_speed * s.max_speed  # [rad^2/s^2]
        self._advance = period_stepper(self.plant, self.controller, self.loop, self.q_rows, self.v_rows,
                                       self.active)
        self.lower = np.asarray(robot.limits.lower, float)
        self.upper = np.asarray(robot.limits.upper, float)
        self.effort = np.asarray(robot.limits.effort, float)
        self._bounds = self._action_bounds()
        if s.sensor == "counts":
            try:
                sensing = plant_choice.build(robot, plant_choice.plant_settings("paper", counts_per_rad="robot"),
                                             s.physics_dt)
            except ConfigError as exc:
                raise ConfigError(f"sensor='counts' reads the robot's [encoders] table: {exc}; or use "
                                  "sensor='state'") from None
            self.encoder = sensing.perturbations[0]  # the plant's encoder hook: noise-free, no draw
            self.encoder.reset(np.random.default_rng(0))
            self.counts_per_rad = np.asarray(self.encoder.counts_per_rad, float)  # [counts/rad], (nv,)
        else:
            self.encoder = self.counts_per_rad = None
        self.episodes = Episodes(s, n, nv)
        self.started = np.zeros(n, dtype=bool)
        self.q_meas = np.zeros((n, nv))  # what the controller read at the last sample, per row
        self.v_hat = np.zeros((n, nv))
        self._clock = 0.0  # [s] of the batch (joint-stop records only: no hook depends on time)
        self._steps = 0

    # -- spaces ----------------------------------------------------------------------------

    def action_bounds(self) -> tuple:
        """``(low, high)`` of one action, shape (nv,) each (``_action_bounds``)."""
        return self._bounds[0].copy(), self._bounds[1].copy()

    def _action_bounds(self) -> tuple:
        """``(low, high)`` of one action, shape (nv,) each: u_c [rad] within the joint limits widened
        by ``action_margin`` (finite for continuous joints too), torque [N m] within the effort
        limits, or voltage [V] within the motors' supply."""
        bound = self.settings.acts["bound"]
        if bound == "effort":
            return -self.effort, self.effort.copy()
        if bound == "supply":
            return -self.motors.V.copy(), self.motors.V.copy()
        m = self.settings.action_margin
        lower = np.where(np.isfinite(self.lower), self.lower, -np.pi)
        upper = np.where(np.isfinite(self.upper), self.upper, np.pi)
        return lower - m, upper + m

    # -- episodes --------------------------------------------------------------------------

    def reset_column(self, c: int, rng: np.random.Generator, options=None) -> dict:
        """Start column c's episode with its generator ``rng``; its info (``distance``, ``success``).

        ``options`` may hold ``"q0"`` (the start [rad], shape (nv,); default the robot's start)
        and ``"target"`` (reach: the target [rad]; track: the first one).
        """
        options = dict(options or {})
        unknown = sorted(set(options) - {"q0", "target"})
        if unknown:
            raise ConfigError(f"reset options {', '.join(map(repr, unknown))}; expected q0 or target")
        q0 = plant_choice.start(self.robot, options.get("q0"))[0]
        if self.plant.stops is not None:
            self.plant.stops.check_start(q0)
        self.episodes.draw(c, q0, self.lower, self.upper, rng, options.get("target"))
        self.q_rows[c] = q0
        self.v_rows[c] = 0.0
        only = np.zeros(self.n, dtype=bool)
        only[c] = True
        self._read(only, restart=only)
        self.started[c] = True
        return {k: v[c].item() for k, v in self.episodes.info(self.q_rows).items()}

    def observations(self) -> np.ndarray:
        """Every row's observation ``[q_meas (nv), v_hat (nv), q_ref (nv)]`` [rad, rad/s, rad], (N, 3 nv)."""
        return np.concatenate((self.q_meas, self.v_hat, self.episodes.reference()), axis=1)

    def _read(self, rows, restart=None) -> None:
        """What the controller reads at the sample, into the rows marked in ``rows`` (N,) bool
        (None: all); a row in ``restart`` starts its estimate (the arm at rest: v_hat = 0)."""
        if self.encoder is None:
            q_meas, v_hat = self.q_rows, self.v_rows
        else:
            q_meas, _ = self.encoder.measure(0, 0.0, self.q_rows, self.v_rows)  # counts / (counts/rad), (N, nv)
            v_hat = (q_meas - self.q_meas) / self.settings.control_period  # the backward difference
            if restart is not None:
                v_hat[restart] = 0.0
        if rows is None:
            self.q_meas[:], self.v_hat[:] = q_meas, v_hat
        else:
            self.q_meas[rows], self.v_hat[rows] = q_meas[rows], v_hat[rows]

    # -- one control period ----------------------------------------------------------------

    def step(self, actions, stepping=None) -> tuple:
        """Advance the rows marked in ``stepping`` (N,) bool (default all) by one control period
        under ``actions`` (N, nv), each clipped to the action bounds.

        Returns ``(reward (N,), terminated (N,), truncated (N,), info)``, ``info`` a dict of (N,)
        arrays (``distance``, ``success``, ``diverged``); rows not stepped keep their state and
        get zeros there.
        """
        n, nv = self.n, self.nv
        actions = np.asarray(actions, dtype=float)
        if actions.shape != (n, nv):
            raise ConfigError(f"actions have shape {actions.shape}; expected ({n}, {nv})")
        every = stepping is None
        stepping = self._every if every else np.asarray(stepping, dtype=bool)
        if not self.started[stepping].all():
            raise ConfigError("step() before reset(): reset the environment first")
        low, high = self._bounds
        held = np.minimum(np.maximum(actions, low), high)  # the action space's bounds: what the plant takes
        self.active[:] = stepping
        if self.settings.acts["linearized"]:
            u = held.T
            tau = self.controller.torque_for(self.q_meas.T, self.v_hat.T, u)  # eq. (10) from what it reads
        else:
            u = tau = held.T
        saved_q, saved_v = self.q_rows.copy(), self.v_rows.copy()
        self._advance(self._clock, np.ascontiguousarray(tau), np.ascontiguousarray(u))
        self.active[:] = True
        self._steps += 1
        self._clock = self._steps * self.settings.control_period
        if not every:  # a Python stepper moves the rows it does not step from their state: put them back
            self.q_rows[~stepping], self.v_rows[~stepping] = saved_q[~stepping], saved_v[~stepping]
        # a screen, as the loop's: |v|^2 summed over every row bounds each joint's speed, and only
        # past it (or at a NaN, which fails the comparison) is the exact check made
        flat = self.v_rows.reshape(-1)
        if flat.dot(flat) <= self._speed_bound:
            diverged = self._none
        else:
            diverged = stepping & ~(np.abs(self.v_rows).max(axis=1) <= self.settings.max_speed)  # NaN fails too
            self.q_rows[diverged], self.v_rows[diverged] = saved_q[diverged], saved_v[diverged]  # the last finite
        reward, terminated = self.episodes.advance(stepping, self.q_rows, self.v_rows)
        if diverged is not self._none:
            reward[diverged] = -self.settings.success_bonus
            terminated |= diverged
        truncated = stepping & ~terminated & (self.episodes.k >= self.settings.episode_steps)
        self._read(None if every else stepping)
        info = self.episodes.info(self.q_rows)
        info["diverged"] = diverged.copy()
        return reward, terminated, truncated, info
