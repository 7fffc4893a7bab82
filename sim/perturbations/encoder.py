"""Encoder noise and quantization on the measured q and v.

The controller sees ``quantize(q + n_q)`` and ``quantize(v + n_v)``, with
``n_q``, ``n_v`` Gaussian of standard deviations ``q_noise`` [rad] and
``v_noise`` [rad/s] and quantization to the nearest multiple of the
resolution (0: none). The plant's true state is not changed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.core.fields import NONNEGATIVE, Number, PerJoint, Settings, per_joint, require, setting
from armlaws.sim.perturbations.perturbation import Perturbation, PlantEffect, Scenario


class Encoder(Perturbation):
    """Noisy, quantized measurement.

    Parameters
    ----------
    q_noise : float or array (nv,)
        [rad] standard deviation of the position noise.
    v_noise : float or array (nv,)
        [rad/s] standard deviation of the velocity noise.
    q_resolution : float
        [rad] position quantum (e.g. 2 pi / counts per turn); 0 for none.
    v_resolution : float
        [rad/s] velocity quantum; 0 for none.
    """

    name = "encoder"

    def __init__(self, q_noise=0.0, v_noise=0.0, q_resolution=0.0, v_resolution=0.0):
        self.q_noise = np.asarray(require("q_noise", q_noise, PerJoint(NONNEGATIVE), "rad"), dtype=float)
        self.v_noise = np.asarray(require("v_noise", v_noise, PerJoint(NONNEGATIVE), "rad/s"), dtype=float)
        self.q_resolution = require("q_resolution", q_resolution, NONNEGATIVE, "rad")
        self.v_resolution = require("v_resolution", v_resolution, NONNEGATIVE, "rad/s")
        self._rng = None

    def reset(self, rng):
        self._rng = np.random.default_rng(rng.integers(2**63))

    @staticmethod
    def _quantize(x, quantum):
        return quantum * np.round(x / quantum) if quantum > 0 else x

    def measure(self, t, q, v):
        if self._rng is None:
            raise ConfigError("encoder noise used before Plant.reset()")
        if np.any(self.q_noise > 0):
            q = q + self.q_noise * self._rng.standard_normal(q.shape)
        if np.any(self.v_noise > 0):
            v = v + self.v_noise * self._rng.standard_normal(v.shape)
        return self._quantize(q, self.q_resolution), self._quantize(v, self.v_resolution)


@dataclass(frozen=True)
class EncoderSettings(Settings):
    q_noise: object = setting(0.0, unit="rad", check=PerJoint(Number(lo=0.0)), flag="--q-noise", metavar="RAD",
                              help="encoder position noise (std), one or per joint")
    v_noise: object = setting(0.0, unit="rad/s", check=PerJoint(Number(lo=0.0)), flag="--v-noise",
                              metavar="RAD_S", help="velocity noise (std), one or per joint")
    q_resolution: float = setting(0.0, unit="rad", check=Number(lo=0.0), flag="--q-resolution", metavar="RAD",
                                  help="encoder quantum (default 0: none)")
    v_resolution: float = setting(0.0, unit="rad/s", check=Number(lo=0.0), flag="--v-resolution",
                                  metavar="RAD_S", help="velocity quantum (default 0: none)")


class EncoderEffect(PlantEffect):
    name = "encoder"
    settings_class = EncoderSettings
    stage = "sensor"
    # estimate: 13-bit encoder (2 pi / 8192 rad), 0.5 mrad and 5 mrad/s white noise
    scenarios = (Scenario("encoder", "noise 5e-4 rad / 5e-3 rad/s, quantum 2 pi / 8192 rad",
                          {"q_noise": 5e-4, "v_noise": 5e-3, "q_resolution": 2 * np.pi / 8192}),)

    def active(self, s):
        return bool(np.any(np.asarray(s.q_noise, float) > 0) or np.any(np.asarray(s.v_noise, float) > 0)
                    or s.q_resolution > 0 or s.v_resolution > 0)

    def hooks(self, robot, s):
        nv = robot.nv
        return [Encoder(per_joint(s.q_noise, nv, "q_noise", "rad"), per_joint(s.v_noise, nv, "v_noise", "rad/s"),
                        s.q_resolution, s.v_resolution)]


EFFECT = EncoderEffect()
