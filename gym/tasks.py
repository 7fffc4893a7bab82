"""The tasks: what one episode asks of the arm, and how it is rewarded.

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
"""

from __future__ import annotations

import numpy as np

from armlaws.core.errors import ConfigError


class Episode:
    """One column's episode: its targets, its step counter, its reward and success."""

    def __init__(self, settings, targets, steps_per_target: int):
        self.settings = settings
        self.targets = targets  # (n_targets, nv) [rad]
        self.steps_per_target = steps_per_target
        self.k = 0  # control samples since the start

    @classmethod
    def draw(cls, settings, q0, lower, upper, rng, target=None) -> Episode:
        """The targets of a new episode from ``rng`` (module docstring); ``target`` [rad], shape
        (nv,), replaces the first draw."""
        s = settings
        lo = np.maximum(lower + s.margin, q0 - s.reach)
        hi = np.minimum(upper - s.margin, q0 + s.reach)
        if np.any(lo > hi):
            j = int(np.flatnonzero(lo > hi)[0])
            raise ConfigError(f"margin={s.margin} rad leaves no target within reach={s.reach} rad of the start "
                              f"on joint {j}")
        if s.task == "reach":
            steps_per_target, count = s.episode_steps + 1, 1
        else:
            steps_per_target = max(1, round(s.step_every / s.control_period))
            count = s.episode_steps // steps_per_target + 1
        targets = lo + (hi - lo) * rng.random((count, q0.shape[0]))
        if target is not None:
            first = np.asarray(target, dtype=float)
            if first.shape != q0.shape or not np.all(np.isfinite(first)):
                raise ConfigError(f"target={np.asarray(target).tolist()!r} must be {q0.shape[0]} finite joint "
                                  "positions [rad]")
            targets[0] = first
        return cls(s, targets, steps_per_target)

    @property
    def time(self) -> float:
        """[s] since the start of the episode."""
        return self.k * self.settings.control_period

    def reference(self) -> np.ndarray:
        """The reference at the current sample [rad], shape (nv,)."""
        return self.targets[min(self.k // self.steps_per_target, len(self.targets) - 1)]

    def success(self, q, v) -> bool:
        """Reach's criterion: every joint within ``position_tolerance`` and below ``velocity_tolerance``."""
        s = self.settings
        return bool(np.all(np.abs(q - self.targets[0]) < s.position_tolerance)
                    and np.all(np.abs(v) < s.velocity_tolerance))

    def advance(self, q, v) -> tuple:
        """After one step to state (q, v): ``(reward, terminated, info)``."""
        s = self.settings
        r = self.reference()
        self.k += 1
        e = q - r
        reward = -(float(e @ e) + s.velocity_weight * float(v @ v))
        done = s.task == "reach" and self.success(q, v)
        if done:
            reward += s.success_bonus
        return reward, done, self.info(q, v)

    def info(self, q, v) -> dict:
        """``distance`` [rad] (largest joint error to the current reference) and ``success``."""
        r = self.reference()
        ok = self.settings.task == "reach" and self.success(q, v)
        return {"distance": float(np.abs(q - r).max()), "success": ok}
