"""The tasks: what an episode asks of the arm, and how it is rewarded, for N columns at once.

Both tasks start at rest at the robot's start (``Robot.start``; the ED7220C at q = 0, the
paper's zero) unless ``reset(options={"q0": ...})`` says otherwise, and draw their targets from
the episode's generator: per joint uniformly in ``[q0 - reach, q0 + reach]`` intersected with
the joint limits moved ``margin`` inwards.

Reward of the step from sample k to k + 1, on the true state after it (the simulator's, not the
controller's view), with ``r_k`` the reference observed at sample k::

    reward = -( |q(k+1) - r_k|^2 + velocity_weight |q'(k+1)|^2 )      [rad^2]
             + success_bonus, on the step that reaches the target (reach)

- **reach**: one target; the episode ends (``terminated``) when every joint is within
  ``position_tolerance`` of it and slower than ``velocity_tolerance``: the success criterion.
- **track**: a new target every ``step_every`` seconds (a staircase of steps, the paper's step
  response repeated); the episode never terminates, it is truncated after ``episode_steps``.

A joint faster than ``max_speed`` ends the episode (``terminated``, ``info["diverged"]``) with
reward ``-success_bonus``.

``Episodes`` keeps every column's targets and step counter in (N, ...) arrays; its row
operations act on each row alone (sums along a row of nv), so a row of N is computed as its
single episode (N = 1) is.
"""

from __future__ import annotations

import numpy as np

from armlaws.core.errors import ConfigError


class Episodes:
    """The episodes of N columns: targets (N, n_targets, nv) [rad] and step counters (N,)."""

    def __init__(self, settings, n: int, nv: int):
        s = self.settings = settings
        if s.task == "reach":
            self.steps_per_target, count = s.episode_steps + 1, 1
        else:
            self.steps_per_target = max(1, round(s.step_every / s.control_period))
            count = s.episode_steps // self.steps_per_target + 1
        self.targets = np.zeros((n, count, nv))
        self.k = np.zeros(n, dtype=np.int64)  # control samples since the column's start
        self._rows = np.arange(n)
        self._reference = self.targets[:, 0].copy()  # at the current samples, kept as k moves
        self._success = np.zeros(n, dtype=bool)  # at the last step
    def draw(self, c: int, q0, lower, upper, rng, target=None) -> None:
        """Column c's new episode from its generator ``rng`` (module docstring); ``target``
        [rad], shape (nv,), replaces the first draw."""
        s = self.settings
        lo = np.maximum(lower + s.margin, q0 - s.reach)
        hi = np.minimum(upper - s.margin, q0 + s.reach)
        if np.any(lo > hi):
            j = int(np.flatnonzero(lo > hi)[0])
            raise ConfigError(f"margin={s.margin} rad leaves no target within reach={s.reach} rad of the start "
                              f"on joint {j}")
        targets = lo + (hi - lo) * rng.random(self.targets.shape[1:])
        if target is not None:
            first = np.asarray(target, dtype=float)
            if first.shape != q0.shape or not np.all(np.isfinite(first)):
                raise ConfigError(f"target={np.asarray(target).tolist()!r} must be {q0.shape[0]} finite joint "
                                  "positions [rad]")
            targets[0] = first
        self.targets[c] = targets
        self.k[c] = 0
        self._reference[c] = targets[0]
        self._success[c] = False

    def reference(self) -> np.ndarray:
        """Every column's reference at its current sample [rad], (N, nv) (do not change it)."""
        return self._reference

    def success(self, q, v) -> np.ndarray:
        """Reach's criterion per row of q, v (N, nv): every joint within ``position_tolerance``
        of the target and below ``velocity_tolerance``; always False for track."""
        s = self.settings
        if s.task != "reach":
            return np.zeros(q.shape[0], dtype=bool)
        near = (np.abs(q - self.targets[:, 0]) < s.position_tolerance).all(axis=1)
        return near & (np.abs(v) < s.velocity_tolerance).all(axis=1)

    def advance(self, stepping, q, v) -> tuple:
        """After one step of the columns in ``stepping`` (N,) bool to states q, v (N, nv):
        ``(reward (N,), terminated (N,))``, zero and False elsewhere."""
        s = self.settings
        e = q - self._reference
        reward = -((e * e).sum(axis=1) + s.velocity_weight * (v * v).sum(axis=1))
        self.k += stepping
        if self.targets.shape[1] > 1:  # track: the staircase moves on
            index = np.minimum(self.k // self.steps_per_target, self.targets.shape[1] - 1)
            self._reference = self.targets[self._rows, index]
        self._success = self.success(q, v) & stepping
        reward = np.where(self._success, reward + s.success_bonus, reward)
        return np.where(stepping, reward, 0.0), self._success.copy()

    def info(self, q) -> dict:
        """``distance`` [rad] (largest joint error to the current reference, at q (N, nv)) and
        ``success`` (of the last step), each (N,)."""
        return {"distance": np.abs(q - self._reference).max(axis=1), "success": self._success.copy()}
