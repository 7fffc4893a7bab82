"""External torque disturbances on chosen joints at chosen times.

- ``step``: ``magnitude`` [N m] from ``start`` on;
- ``pulse``: ``magnitude`` [N m] over ``[start, start + duration)``;
- ``noise``: band-limited Gaussian noise of standard deviation ``magnitude``
  [N m] over ``[start, start + duration)``: white noise sampled at
  ``20 bandwidth`` through a 2nd-order Butterworth low-pass at ``bandwidth``
  [Hz], scaled to unit variance, linearly interpolated in time. Generated
  lazily in 1 s blocks from the generator the plant hands over at reset, so
  the same seed gives the same noise whatever the integrator asks for.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from armlaws.sim.errors import ConfigError, JointNotFound
from armlaws.sim.plant import Perturbation

KINDS = ("step", "pulse", "noise")
NOISE_OVERSAMPLING = 20  # [1] noise samples per cut-off period
NOISE_BLOCK = 1.0  # [s] of noise generated at a time


@dataclass(frozen=True)
class TorqueDisturbance:
    """One disturbance (see module docstring)."""

    kind: str = "pulse"  # "step", "pulse" or "noise"
    joints: tuple = ()  # joint names; () = every joint
    start: float = 1.0  # [s]
    duration: float = 0.1  # [s] pulse width / noise window (ignored by "step"; inf allowed)
    magnitude: float = 1.0  # [N m] step or pulse height, noise standard deviation
    bandwidth: float = 5.0  # [Hz] noise cut-off

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ConfigError(f"disturbance kind={self.kind!r}; expected one of {', '.join(KINDS)}")
        if isinstance(self.joints, str):
            object.__setattr__(self, "joints", (self.joints,))
        object.__setattr__(self, "joints", tuple(self.joints))
        if not (np.isfinite(self.start) and self.start >= 0):
            raise ConfigError(f"disturbance start={self.start!r} must be >= 0 [s]")
        if not (self.duration > 0):
            raise ConfigError(f"disturbance duration={self.duration!r} must be positive [s]")
        if not np.isfinite(self.magnitude):
            raise ConfigError(f"disturbance magnitude={self.magnitude!r} must be finite [N m]")
        if self.kind == "noise" and not (np.isfinite(self.bandwidth) and self.bandwidth > 0):
            raise ConfigError(f"noise bandwidth={self.bandwidth!r} must be positive [Hz]")

    def indices(self, joint_names) -> list:
        """Indices of the disturbed joints in ``joint_names``; JointNotFound for a stranger."""
        names = list(joint_names)
        if not self.joints:
            return list(range(len(names)))
        out = []
        for name in self.joints:
            if name not in names:
                raise JointNotFound(name, names)
            out.append(names.index(name))
        return out


class _Noise:
    """Band-limited noise of unit variance, evaluated at any time t >= 0 [s]."""

    def __init__(self, bandwidth: float, rng: np.random.Generator):
        from scipy import signal

        self.dt = 1.0 / (NOISE_OVERSAMPLING * bandwidth)
        self._b, self._a = signal.butter(2, 2.0 * bandwidth * self.dt)  # cut-off / Nyquist
        impulse = signal.lfilter(self._b, self._a, np.r_[1.0, np.zeros(4000)])
        self._gain = 1.0 / np.sqrt(np.sum(impulse * impulse))
        self._zi = np.zeros(2)
        self._rng = rng
        self._values = np.zeros(0)

    def __call__(self, t: float) -> float:
        x = t / self.dt
        i = int(x)
        while i + 1 >= self._values.size:
            from scipy import signal

            white = self._rng.standard_normal(int(round(NOISE_BLOCK / self.dt)))
            block, self._zi = signal.lfilter(self._b, self._a, white, zi=self._zi)
            self._values = np.concatenate([self._values, self._gain * block])
        w = x - i
        return float((1.0 - w) * self._values[i] + w * self._values[i + 1])


class Disturbances(Perturbation):
    """Adds the torque of every disturbance to the joints it acts on.

    Parameters
    ----------
    disturbances : sequence of TorqueDisturbance
    joint_names : list of str
        The plant's joints, in the order of tau.
    """

    name = "disturbances"

    def __init__(self, disturbances, joint_names):
        self.disturbances = tuple(disturbances)
        self.nv = len(joint_names)
        self._indices = [d.indices(joint_names) for d in self.disturbances]
        self._noise = [None] * len(self.disturbances)

    def reset(self, rng):
        # One independent stream per noise, spawned in order: the same seed
        # gives the same noise whatever else draws from the plant's generator.
        self._noise = [_Noise(d.bandwidth, np.random.default_rng(rng.integers(2**63)))
                       if d.kind == "noise" else None for d in self.disturbances]

    def disturbance(self, t: float) -> np.ndarray:
        """The disturbance torque [N m] at time t [s], shape (nv,)."""
        out = np.zeros(self.nv)
        for d, idx, noise in zip(self.disturbances, self._indices, self._noise, strict=True):
            if t < d.start:
                continue
            if d.kind == "step":
                out[idx] += d.magnitude
            elif t < d.start + d.duration:
                if d.kind == "pulse":
                    out[idx] += d.magnitude
                else:
                    if noise is None:
                        raise ConfigError("noise disturbance used before Plant.reset()")
                    out[idx] += d.magnitude * noise(t - d.start)
        return out

    def torque(self, t, q, v, tau):
        return tau + self.disturbance(t)
