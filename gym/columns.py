"""N arms with an episode each, stepped as the (nv, N) columns of the loop's physics.

``ArmColumns`` is the one implementation behind the single environment (N = 1,
``armlaws.gym.arm_env``) and the vector environment (``armlaws.gym.vector_env``). Per env step
(one control period) and column:

1. the action becomes what acts on the plant: for ``u_c``, eq. (10)
   ``tau = M (u_c - q' - q) + g + V`` on the controller's model (``FeedbackLinearization``), from
   what the controller reads (``linearize_at = "control"``: the sample's torque, held) or from
   the true state at every physics step (``"physics"``); for ``torque``, the torque held;
2. the plant advances one control period through the loop's own stepper
   (``armlaws.sim.stepping.period_stepper``: the compiled step where it applies, else the same
   operations in Python), joint stops included (``PlantColumns``);
3. the controller's view is read: the encoder of the robot's parameter file (the plant's
   ``counts`` hook) and a backward-difference velocity estimate (``armlaws.ctrl.estimators``),
   or the true state.

The physics of all columns is one call per period. The encoder and the estimator are one
instance per column (their episode clocks differ, and the encoder hook has no column form),
each stepping its own (nv,) column with the operations of its single run, so column c of N is
its single environment bit for bit (``tests/gym/test_vector_env.py``).
"""

from __future__ import annotations

import copy

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.ctrl.computed_torque import FeedbackLinearization
from armlaws.ctrl.estimators.registry import make as make_estimator
from armlaws.ctrl.pd import PD
from armlaws.gym.settings import ArmEnvSettings
from armlaws.gym.tasks import Episode
from armlaws.sim import plant_choice
from armlaws.sim.loop import LoopSettings
from armlaws.sim.model.resolve import resolve
from armlaws.sim.plant import PlantColumns
from armlaws.sim.stepping import period_stepper

ESTIMATOR = "backward-difference"  # the velocity estimate of the counts sensor (ESTIMATORS)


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
        chosen = plant_choice.plant_settings(s.plant, collisions="off")
        plants = [plant_choice.build(robot, chosen, s.physics_dt) for _ in range(n)]
        self.plant = PlantColumns(plants, threads)
        self.plant.reset(2, s.control_period)  # no hook depends on the run's length
        if self.plant.torque_hooks or self.plant.sensor_hooks:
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
        self._advance = period_stepper(self.plant, self.controller, self.loop, self.q_rows, self.v_rows,
                                       self.active)
        self.lower = np.asarray(robot.limits.lower, float)
        self.upper = np.asarray(robot.limits.upper, float)
        self.effort = np.asarray(robot.limits.effort, float)
        if s.sensor == "counts":
            sensing = plant_choice.build(robot, plant_choice.plant_settings("paper", counts_per_rad="robot"),
                                         s.physics_dt)
            template = sensing.perturbations[0]  # the plant's encoder hook (counts_per_rad [counts/rad])
            self.counts_per_rad = np.asarray(template.counts_per_rad, float)
            self.encoders = [copy.deepcopy(template) for _ in range(n)]
            quantum = 1.0 / self.counts_per_rad
            self.estimators = [make_estimator(ESTIMATOR, s.control_period, quantum) for _ in range(n)]
        else:
            self.counts_per_rad = None
            self.encoders = self.estimators = None
        self.episodes = [None] * n
        self.q_meas = np.zeros((n, nv))  # what the controller read at the last sample, per column
        self.v_hat = np.zeros((n, nv))
        self.held = np.zeros((n, nv))  # the action held over the last period (the estimator's u_prev)
        self._clock = 0.0  # [s] of the batch (joint-stop records only: no hook depends on time)
        self._steps = 0

    # -- spaces ----------------------------------------------------------------------------

    def action_bounds(self) -> tuple:
        """``(low, high)`` of one action, shape (nv,) each: u_c [rad] within the joint limits widened
        by ``action_margin`` (finite for continuous joints too), or torque [N m] within the effort
        limits."""
        if self.settings.action == "torque":
            return -self.effort, self.effort.copy()
        m = self.settings.action_margin
        span = np.where(np.isfinite(self.lower), self.lower, -np.pi), np.where(np.isfinite(self.upper),
                                                                               self.upper, np.pi)
        return span[0] - m, span[1] + m

    # -- episodes --------------------------------------------------------------------------

    def reset_column(self, c: int, rng: np.random.Generator, options=None) -> tuple:
        """Start column c's episode with its generator ``rng``: ``(observation (3 nv,), info)``.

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
        episode = Episode.draw(self.settings, q0, self.lower, self.upper, rng, options.get("target"))
        self.episodes[c] = episode
        self.q_rows[c] = q0
        self.v_rows[c] = 0.0
        self.held[c] = q0 if self.settings.action == "u_c" else 0.0  # u_c = q0 holds a joint at rest at q0
        if self.encoders is not None:
            self.encoders[c].reset(rng)  # a noise-free counter: no draw is used
            self.estimators[c].reset(q0)
        self._read(c, 0.0, self.held[c])
        return self.observation(c), episode.info(self.q_rows[c], self.v_rows[c])

    def observation(self, c: int) -> np.ndarray:
        """Column c's observation: ``[q_meas (nv), v_hat (nv), q_ref (nv)]`` [rad, rad/s, rad]."""
        return np.concatenate((self.q_meas[c], self.v_hat[c], self.episodes[c].reference()))

    def _read(self, c: int, t: float, held) -> None:
        """What the controller reads of column c at its sample time t [s]."""
        q, v = self.q_rows[c], self.v_rows[c]
        if self.encoders is None:
            self.q_meas[c], self.v_hat[c] = q, v
            return
        q_meas, _ = self.encoders[c].measure(0, t, q.copy(), v.copy())  # counts / (counts/rad): no velocity
        q_hat, v_hat = self.estimators[c].update(t, q_meas, held)
        self.q_meas[c], self.v_hat[c] = q_hat, v_hat

    # -- one control period ----------------------------------------------------------------

    def step(self, actions, stepping=None) -> tuple:
        """Advance the columns marked in ``stepping`` (N,) bool (default all) by one control period
        under ``actions`` (N, nv), each clipped to the action bounds.

        Returns ``(reward (N,), terminated (N,), truncated (N,), infos)``; ``infos`` is one dict per
        column (None for a column not stepped). The other columns keep their state.
        """
        n, nv = self.n, self.nv
        actions = np.asarray(actions, dtype=float)
        if actions.shape != (n, nv):
            raise ConfigError(f"actions have shape {actions.shape}; expected ({n}, {nv})")
        stepping = np.ones(n, dtype=bool) if stepping is None else np.asarray(stepping, dtype=bool)
        low, high = self.action_bounds()
        held = np.clip(actions, low, high)  # the action space's bounds: what the plant takes
        self.active[:] = stepping
        if self.settings.action == "u_c":
            u = held.T
            tau = self.controller.torque_for(self.q_meas.T, self.v_hat.T, u)  # eq. (10) from what it reads
        else:
            u = tau = held.T
        t = self._clock
        saved_q, saved_v = self.q_rows.copy(), self.v_rows.copy()
        self._advance(t, np.ascontiguousarray(tau), np.ascontiguousarray(u))
        self.active[:] = True
        self._steps += 1
        self._clock = self._steps * self.settings.control_period
        reward = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        infos = [None] * n
        bound = self.settings.max_speed
        for c in np.flatnonzero(stepping):
            episode = self.episodes[c]
            fastest = np.abs(self.v_rows[c]).max()
            if not fastest <= bound:  # NaN fails the comparison too
                self.q_rows[c], self.v_rows[c] = saved_q[c], saved_v[c]  # the last finite state
                reward[c], terminated[c] = -episode.settings.success_bonus, True
                infos[c] = {**episode.info(self.q_rows[c], self.v_rows[c]), "diverged": True}
                continue
            r, done, info = episode.advance(self.q_rows[c], self.v_rows[c])
            self.held[c] = held[c]
            self._read(c, episode.time, held[c])
            reward[c], terminated[c] = r, done
            truncated[c] = not done and episode.k >= self.settings.episode_steps
            infos[c] = info
        self.q_rows[~stepping] = saved_q[~stepping]  # a Python stepper moves them from their state
        self.v_rows[~stepping] = saved_v[~stepping]
        return reward, terminated, truncated, infos
