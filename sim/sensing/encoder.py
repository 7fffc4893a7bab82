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
from armlaws.sim.plant_effect import Perturbation, PlantEffect, Scenario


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
    columns = True
    acts_on = "sensor"

    def __init__(self, q_noise=0.0, v_noise=0.0, q_resolution=0.0, v_resolution=0.0):
        self.q_noise = np.asarray(require("q_noise", q_noise, PerJoint(NONNEGATIVE), "rad"), dtype=float)
        self.v_noise = np.asarray(require("v_noise", v_noise, PerJoint(NONNEGATIVE), "rad/s"), dtype=float)
        self.q_resolution = np.asarray(require("q_resolution", q_resolution, NONNEGATIVE, "rad"), dtype=float)
        self.v_resolution = np.asarray(require("v_resolution", v_resolution, NONNEGATIVE, "rad/s"), dtype=float)
        self._rng = None
        self._drawn = None  # stacked: (q noise, v noise), each (samples, N, nv): the compiled call's rows

    def reset(self, rng):
        self._rng = np.random.default_rng(rng.integers(2**63))

    @classmethod
    def stack(cls, hooks, nv, samples, duration):
        """Each column's noise drawn ahead for every sample from its own stream, in the order a
        hook of its own draws it (q's draw, then v's, per sample: ``Generator.standard_normal``
        fills one large draw as successive small ones); quanta (1, N), 0 where a column has none."""
        out = cls()
        n = len(hooks)
        noise = [None, None]  # q's and v's, (samples, N, nv), allocated when a column draws it
        q_res, v_res = np.zeros((1, n)), np.zeros((1, n))
        for c, h in enumerate(hooks):
            if h is None:
                continue
            draws = [bool(np.any(h.q_noise > 0)), bool(np.any(h.v_noise > 0))]
            if any(draws):
                if h._rng is None:
                    raise ConfigError("encoder noise used before Plant.reset()")
                z = h._rng.standard_normal((samples, sum(draws), nv))
                for which, (drawn, std) in enumerate(zip(draws, (h.q_noise, h.v_noise), strict=True)):
                    if drawn:
                        if noise[which] is None:
                            noise[which] = np.zeros((samples, n, nv))
                        noise[which][:, c] = std * z[:, which if draws[0] else 0]
            q_res[0, c], v_res[0, c] = h.q_resolution, h.v_resolution
        out._drawn, out.q_resolution, out.v_resolution = tuple(noise), q_res, v_res
        return out

    def compiled_sensing(self) -> tuple | None:
        """This measurement in a compiled ``samples`` call (``armlaws.sim.compiled``): the noise
        drawn ahead as rows, ``q_noise``, ``v_noise`` (each None or (samples, N, nv)), and the
        quanta ``q_resolution`` [rad], ``v_resolution`` [rad/s] per column (N,), all flat; None
        for a hook of its own (it draws as it goes), which measures in Python."""
        if self._drawn is None:
            return None
        noise = [None if d is None else d.reshape(-1) for d in self._drawn]  # rows already: a view
        return (*noise, np.ascontiguousarray(self.q_resolution, dtype=float).reshape(-1),
                np.ascontiguousarray(self.v_resolution, dtype=float).reshape(-1))

    @staticmethod
    def _quantize(x, quantum):
        """x to the nearest multiple of quantum (elementwise; 0: x itself)."""
        if not np.any(quantum > 0):
            return x
        safe = np.where(quantum > 0, quantum, 1.0)
        return np.where(quantum > 0, safe * np.round(x / safe), x)

    def measure(self, k, t, q, v):
        if self._drawn is not None:
            if self._drawn[0] is not None:
                q = q + self._drawn[0][k].T
            if self._drawn[1] is not None:
                v = v + self._drawn[1][k].T
        else:  # a hook of its own: drawn as it goes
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
