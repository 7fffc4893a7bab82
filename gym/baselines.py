"""The paper's laws as policies, and as the base of a residual action.

``LawPolicy(env, "mpc")`` is ``policy(obs) -> action`` for an ``ArmEnv``: the auxiliary law
(``armlaws.ctrl.laws.LAWS``: the incremental MPC of eq. (7)-(9), (11), the H-infinity law of
eq. (16), PD) reads the observation as the controller's view ``(q_meas, v_hat, q_ref)`` and
returns u_c; for an env whose action is a torque, eq. (10) turns u_c into it on the policy's
own model of the arm. The laws have memory (the MPC's sum of moves, the H-infinity states):
``reset(obs)`` starts an episode, as ``reset(q0, v0)`` starts a run of the loop.

``ResidualAction(env, policy, scale)`` makes the agent's action a correction of the policy's:
the env receives ``policy(obs) + scale * a`` with ``a`` in [-1, 1] per joint.
"""

from __future__ import annotations

import gymnasium
import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.ctrl.computed_torque import FeedbackLinearization
from armlaws.ctrl.laws import LAWS
from armlaws.ctrl.laws import make as make_law
from armlaws.sim.actuators.voltage_drive import voltage_for_torque


def split(obs, nv: int) -> tuple:
    """``(q_meas [rad], v_hat [rad/s], q_ref [rad])`` of an observation, each (nv,)."""
    obs = np.asarray(obs, dtype=float)
    if obs.shape != (3 * nv,):
        raise ConfigError(f"observation has shape {obs.shape}; expected ({3 * nv},)")
    return obs[:nv], obs[nv:2 * nv], obs[2 * nv:]


class LawPolicy:
    """An auxiliary law as ``policy(obs) -> action`` (module docstring).

    Parameters
    ----------
    env : armlaws.gym.arm_env.ArmEnv or gymnasium.Wrapper of one
        The environment the policy acts in (its settings: period, action, arm).
    law : str
        A name of ``LAWS`` (``"mpc"``, ``"hinf"``, ``"pd"``, ...).
    **params
        The law's settings (``n_p=100, n_c=20``), as for ``armlaws.ctrl.laws.make``.
    """

    def __init__(self, env, law: str = "mpc", **params):
        base = getattr(env, "unwrapped", env)
        settings = getattr(base, "settings", None)
        if settings is None or not hasattr(base, "columns"):
            raise ConfigError(f"env={env!r} must be an armlaws ArmEnv (or a wrapper of one)")
        if law not in LAWS:
            raise ConfigError(f"law={law!r}; expected one of {', '.join(LAWS.names())}")
        self.name = law
        self.control_period = settings.control_period
        self.nv = base.columns.nv
        self.law = make_law(law, settings.control_period, model=base.robot, **params)
        self._torque = self._motors = None
        if not settings.acts["linearized"]:  # eq. (10) on the policy's own model of the arm
            model = base.robot.copy()
            self._motors = base.columns.motors
            if self._motors is not None:
                model.model.armature = self._motors.armature()  # N^2 J_m on M's diagonal, as the plant
            self._torque = FeedbackLinearization(model, self.law)
        self._k = None

    def reset(self, obs) -> None:
        """Start an episode at its first observation (the arm at rest)."""
        q, _, _ = split(obs, self.nv)
        self.law.reset(q.copy(), np.zeros(self.nv))
        self._k = 0

    def __call__(self, obs) -> np.ndarray:
        """The action [rad; N m for a torque env, V for a voltage env], shape (nv,)."""
        if self._k is None:
            raise ConfigError(f"policy {self.name!r} called before reset(obs)")
        q, v, q_ref = split(obs, self.nv)
        u = np.asarray(self.law.update(self._k * self.control_period, q, v, q_ref), dtype=float)
        self._k += 1
        if self._torque is None:
            return u
        tau = self._torque.torque_for(q, v, u)  # eq. (10): tau = M (u_c - v - q) + g + V
        return tau if self._motors is None else voltage_for_torque(self._motors, tau, v)


class ResidualAction(gymnasium.Wrapper):
    """The env with the agent's action added to a base policy's (module docstring).

    Parameters
    ----------
    env : armlaws.gym.arm_env.ArmEnv
    policy : LawPolicy
        The base; reset with every episode's first observation.
    scale : float or array, shape (nv,)
        [rad, or N m] the largest correction per joint (the agent's action is in [-1, 1]).
    """

    def __init__(self, env, policy: LawPolicy, scale=0.1):
        super().__init__(env)
        nv = env.action_space.shape[0]
        scale = np.broadcast_to(np.asarray(scale, dtype=float), (nv,)).copy()
        if not np.all(np.isfinite(scale)) or np.any(scale <= 0):
            raise ConfigError(f"scale={scale.tolist()!r} must be > 0 and finite per joint")
        self.policy = policy
        self.scale = scale
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, shape=(nv,), dtype=np.float64)
        self._obs = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.policy.reset(obs)
        self._obs = obs
        return obs, info

    def step(self, action):
        residual = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        obs, reward, terminated, truncated, info = self.env.step(self.policy(self._obs) + self.scale * residual)
        self._obs = obs
        return obs, reward, terminated, truncated, info
