"""N arms as one Gymnasium vector environment over the loop's (nv, N) columns.

``ArmVectorEnv`` steps ``ArmColumns`` with N columns: one physics call per control period for
all of them (``armlaws.sim.stepping``), each column equal to its own ``ArmEnv`` bit for bit (the
same operations; ``tests/gym/test_vector_env.py`` checks 64 columns over 1,000 steps with
resets). Seeds follow ``SyncVectorEnv``: ``reset(seed=s)`` seeds column i with ``s + i`` (a list
gives one seed per column; None keeps each column's generator). Autoreset is Gymnasium 1.x's
next-step mode (``AutoresetMode.NEXT_STEP``): the step after a column terminated or was
truncated resets it, ignoring its action, and returns its first observation with reward 0 and
neither flag set. ``reset(options={"reset_mask": mask})`` resets the masked columns only.
"""

from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from armlaws.core.errors import ConfigError
from armlaws.gym.arm_env import settings_of, spaces
from armlaws.gym.columns import ArmColumns
from armlaws.gym.settings import ArmEnvSettings


class ArmVectorEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` arms of one task stepped as columns (module docstring).

    Parameters
    ----------
    num_envs : int
        Number of arms N, >= 1.
    settings : ArmEnvSettings, optional
        As for ``ArmEnv``; keyword arguments change fields on top of it.
    threads : int
        Threads of the compiled step and Pinocchio's parallel algorithms (default 1).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, settings: ArmEnvSettings | None = None, threads: int = 1,
                 max_episode_steps: int | None = None, **changes):
        if max_episode_steps is not None:  # gymnasium.make_vec passes the spec's: the env's own truncation
            changes["episode_steps"] = max_episode_steps
        self.settings = settings_of(settings, changes)
        self.columns = ArmColumns(self.settings, num_envs, threads)
        self.num_envs = self.columns.n
        self.single_observation_space, self.single_action_space = spaces(self.columns)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self._rngs = [None] * self.num_envs
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._started = False

    def _seeds(self, seed) -> list:
        n = self.num_envs
        if seed is None:
            return [None] * n
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            return [int(seed) + i for i in range(n)]
        seeds = list(seed)
        if len(seeds) != n:
            raise ConfigError(f"seed has {len(seeds)} values; expected one per environment ({n}), an int or None")
        return seeds

    def _reset_column(self, c: int, seed, options) -> dict:
        if seed is not None or self._rngs[c] is None:
            self._rngs[c], _ = seeding.np_random(seed)  # as Env.reset(seed=...) seeds np_random
        return self.columns.reset_column(c, self._rngs[c], options)

    def reset(self, *, seed=None, options: dict | None = None):
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        seeds = self._seeds(seed)
        if mask is None:
            mask = np.ones(self.num_envs, dtype=bool)
        else:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
                raise ConfigError(f"reset_mask must be a bool array of shape ({self.num_envs},)")
            if not self._started and not mask.all():
                raise ConfigError("the first reset() must reset every environment (no reset_mask)")
        infos = {}
        for c in np.flatnonzero(mask):
            infos = self._add_info(infos, self._reset_column(int(c), seeds[c], options), int(c))
        self._autoreset[mask] = False
        self._started = True
        return self.columns.observations(), infos

    def step(self, actions):
        if not self._started:
            raise ConfigError("step() before reset(): reset the environment first")
        actions = np.asarray(actions, dtype=np.float64)
        if actions.shape != self.action_space.shape:
            raise ConfigError(f"actions have shape {actions.shape}; expected {self.action_space.shape}")
        resetting = self._autoreset.copy()
        reward, terminated, truncated, info = self.columns.step(actions, ~resetting if resetting.any() else None)
        for c in np.flatnonzero(resetting):  # next-step autoreset: this step resets the column, its action unused
            for key, value in self._reset_column(int(c), None, None).items():
                info[key][c] = value
        # every key holds a value for every column (the stepped ones' and the reset ones')
        infos = {**info, **{f"_{key}": np.ones(self.num_envs, dtype=bool) for key in info}}
        self._autoreset = terminated | truncated
        return self.columns.observations(), reward, terminated, truncated, infos
