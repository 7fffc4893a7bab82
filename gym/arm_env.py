"""One arm as a Gymnasium environment: ``ArmColumns`` with one column.

Observation, shape (3 nv,) float64: ``[q_meas, v_hat, q_ref]``, what the controller reads (the
encoder's positions [rad] and the velocity estimate [rad/s], or the true state with
``sensor="state"``) and the reference [rad]. Action, shape (nv,) float64: u_c [rad] of eq. (10)
or a torque [N m] (``ArmEnvSettings.action``), clipped to the action space's bounds. Rewards and
success: ``armlaws.gym.tasks``. ``render()`` (``render_mode="html"``) returns the episode so
far as a self-contained meshcat page (``armlaws.gym.render``).
"""

from __future__ import annotations

import gymnasium
import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.gym.columns import ArmColumns
from armlaws.gym.render import RENDER_MODES, EpisodeLog
from armlaws.gym.settings import ArmEnvSettings


def spaces(columns: ArmColumns) -> tuple:
    """``(observation_space, action_space)`` of one arm of ``columns``."""
    nv = columns.nv
    observation = gymnasium.spaces.Box(-np.inf, np.inf, shape=(3 * nv,), dtype=np.float64)
    low, high = columns.action_bounds()
    action = gymnasium.spaces.Box(low, high, shape=(nv,), dtype=np.float64)
    return observation, action


def settings_of(settings, changes) -> ArmEnvSettings:
    """``ArmEnvSettings`` from an instance (or None) and keyword changes on top of it."""
    if settings is None:
        return ArmEnvSettings(**changes)
    if not isinstance(settings, ArmEnvSettings):
        raise ConfigError(f"settings={settings!r} must be an ArmEnvSettings")
    if changes:
        fields = settings.__dataclass_fields__
        return ArmEnvSettings(**{**{k: getattr(settings, k) for k in fields}, **changes})
    return settings


class ArmEnv(gymnasium.Env):
    """A reaching or step-tracking task on one arm (module docstring).

    Parameters
    ----------
    settings : ArmEnvSettings, optional
        The whole setting; keyword arguments (``task="track"``) change fields on top of it.
    render_mode : str, optional
        ``"html"``: ``render()`` returns the meshcat page of the episode so far.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 50}

    def __init__(self, settings: ArmEnvSettings | None = None, render_mode: str | None = None, **changes):
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ConfigError(f"render_mode={render_mode!r}; expected one of {', '.join(RENDER_MODES)} or None")
        self.settings = settings_of(settings, changes)
        self.render_mode = render_mode
        self.columns = ArmColumns(self.settings, 1)
        self.observation_space, self.action_space = spaces(self.columns)
        self.robot = self.columns.robot
        self._log = EpisodeLog(self.robot, self.settings.control_period) if render_mode else None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)  # seeds self.np_random (a new generator from seed, else kept)
        info = self.columns.reset_column(0, self.np_random, options)
        if self._log is not None:
            self._log.start(self.columns.q_rows[0], self.columns.episodes.reference()[0])
        return self.columns.observations()[0], info

    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        if action.shape != self.action_space.shape:
            raise ConfigError(f"action has shape {action.shape}; expected {self.action_space.shape}")
        reward, terminated, truncated, info = self.columns.step(action[None, :])
        if self._log is not None:
            self._log.add(self.columns.q_rows[0], self.columns.episodes.reference()[0])
        return (self.columns.observations()[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]),
                {k: v[0].item() for k, v in info.items()})

    def render(self):
        if self.render_mode is None:
            return None
        return self._log.html()
