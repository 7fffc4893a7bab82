"""The plant's perturbation hooks over a batch: one hook per kind acting on (nv, N) arrays.

Each column of a batch has the hooks its single ``Plant`` would have (``armlaws.sim.perturbations``),
reset by the same seeded generator. ``batch_hooks`` gathers them by kind, in the order the single
plant applies them, into a hook whose parameters are per column: a column without that kind gets
the identity (an infinite limit, zero friction, no disturbance, no noise), which leaves its values
unchanged. The operations are the single hook's, in the same order, so each column is computed
as its single run is. Random streams are drawn ahead from each column's own generator, in the
order the single run draws them (the same numbers: ``Generator.standard_normal`` fills one large
draw as successive small ones).

A kind not in ``BATCHED`` (e.g. an actuator model) cannot be batched: ``NotBatchable`` says
which, and the caller runs those points on the single loop.
"""

from __future__ import annotations

import numpy as np

from armlaws.core.errors import ArmlawsError
from armlaws.sim.perturbations.disturbance import Disturbances
from armlaws.sim.perturbations.encoder import Encoder
from armlaws.sim.perturbations.friction import Friction
from armlaws.sim.perturbations.saturation import Saturation


class NotBatchable(ArmlawsError, ValueError):
    """A run the batch cannot step (a plant hook, law or setting it does not vectorize)."""


def columns(n: int, nv: int, fill: float = 0.0) -> np.ndarray:
    """A (nv, n) array whose columns are contiguous (what Pinocchio's batch algorithms read)."""
    return np.full((n, nv), fill).T


class BatchSaturation:
    """``clip(tau, -limit, limit)`` per column; limit [N m] infinite where a column has none."""

    def __init__(self, hooks, nv):
        self.limit = columns(len(hooks), nv, np.inf)
        for c, h in enumerate(hooks):
            if h is not None:
                self.limit[:, c] = h.limit
        self.low = -self.limit

    def torque(self, t, q, v, tau):
        return np.clip(tau, self.low, self.limit)


class BatchFriction:
    """``tau - b v - f_c sat(v / v_s)`` per column (``Friction.friction_torque``)."""

    def __init__(self, hooks, nv):
        n = len(hooks)
        self.viscous, self.coulomb = columns(n, nv), columns(n, nv)
        self.speed = np.ones((1, n))
        for c, h in enumerate(hooks):
            if h is not None:
                self.viscous[:, c], self.coulomb[:, c] = h.viscous, h.coulomb
                self.speed[0, c] = h.smoothing_speed

    def torque(self, t, q, v, tau):
        return tau + (-self.viscous * v - self.coulomb * np.clip(v / self.speed, -1.0, 1.0))


class BatchDisturbances:
    """The disturbances of every column, slot by slot (a column's j-th disturbance in slot j), added
    in the single hook's order. Noise is sampled ahead for the whole run from each column's streams."""

    STEP, PULSE, NOISE = 1, 2, 3

    def __init__(self, hooks, nv, duration):
        n = len(hooks)
        slots = max((len(h.disturbances) for h in hooks if h is not None), default=0)
        self.slots = []
        for j in range(slots):
            kind, start, end = np.zeros(n, int), np.zeros(n), np.zeros(n)
            magnitude, joints = np.zeros(n), np.zeros((nv, n))
            tables, dts = [None] * n, np.ones(n)
            for c, h in enumerate(hooks):
                if h is None or j >= len(h.disturbances):
                    continue
                d = h.disturbances[j]
                kind[c] = {"step": self.STEP, "pulse": self.PULSE, "noise": self.NOISE}[d.kind]
                start[c], end[c], magnitude[c] = d.start, d.start + d.duration, d.magnitude
                joints[h._indices[j], c] = 1.0
                if d.kind == "noise":
                    noise = h._noise[j]
                    noise(max(0.0, min(duration, end[c]) - d.start) + noise.dt)  # generate far enough
                    tables[c], dts[c] = noise._values, noise.dt
            table = None
            if any(t is not None for t in tables):
                width = max(len(t) for t in tables if t is not None)
                table = np.zeros((n, width))
                for c, t in enumerate(tables):
                    if t is not None:
                        table[c, :len(t)] = t
            self.slots.append((kind, start, end, magnitude, joints, table, dts))
        self.n = n

    def torque(self, t, q, v, tau):
        out = np.zeros_like(tau)
        for kind, start, end, magnitude, joints, table, dts in self.slots:
            on = (kind > 0) & (t >= start) & ((kind == self.STEP) | (t < end))
            value = magnitude.copy()
            noisy = np.flatnonzero(on & (kind == self.NOISE))
            if noisy.size:  # Disturbances._Noise: linear interpolation of the filtered samples
                x = (t - start[noisy]) / dts[noisy]
                i = x.astype(int)
                w = x - i
                value[noisy] = magnitude[noisy] * ((1.0 - w) * table[noisy, i] + w * table[noisy, i + 1])
            out += joints * np.where(on, value, 0.0)
        return tau + out


class BatchEncoder:
    """Noise and quantization of the measured q and v per column, the noise drawn ahead for every
    sample from each column's encoder stream (q's draw, then v's, as ``Encoder.measure``)."""

    def __init__(self, hooks, nv, samples):
        n = len(hooks)
        self.q_noise = np.zeros((samples, nv, n))
        self.v_noise = np.zeros((samples, nv, n))
        self.q_res, self.v_res = np.zeros((1, n)), np.zeros((1, n))
        for c, h in enumerate(hooks):
            if h is None:
                continue
            draw_q, draw_v = bool(np.any(h.q_noise > 0)), bool(np.any(h.v_noise > 0))
            if draw_q or draw_v:
                z = h._rng.standard_normal((samples, draw_q + draw_v, nv))
                if draw_q:
                    self.q_noise[:, :, c] = h.q_noise * z[:, 0]
                if draw_v:
                    self.v_noise[:, :, c] = h.v_noise * z[:, int(draw_q)]
            self.q_res[0, c], self.v_res[0, c] = h.q_resolution, h.v_resolution

    @staticmethod
    def _quantize(x, quantum):
        if not np.any(quantum > 0):
            return x
        safe = np.where(quantum > 0, quantum, 1.0)
        return np.where(quantum > 0, safe * np.round(x / safe), x)

    def measure(self, k, q, v):
        return (self._quantize(q + self.q_noise[k], self.q_res),
                self._quantize(v + self.v_noise[k], self.v_res))


# The single plant's hook classes and their batched forms, in the order a plant applies them (stage,
# then registry order); the encoder acts on the measurement, the others on the torque.
BATCHED = {Saturation: BatchSaturation, Friction: BatchFriction, Disturbances: BatchDisturbances,
           Encoder: BatchEncoder}


def batch_hooks(hook_lists, nv: int, duration: float, samples: int):
    """(torque hooks, measure hooks) of a batch from each column's hooks (their single plants',
    already reset), in the order the single plant applies them.

    Raises
    ------
    NotBatchable
        A hook kind not in ``BATCHED``, or one twice in a column, or columns ordering them differently.
    """
    order = list(BATCHED)  # the single plant's order: actuator, joint (registry order), sensor
    for hooks in hook_lists:
        kinds = [type(h) for h in hooks]
        for kind in kinds:
            if kind not in BATCHED:
                raise NotBatchable(f"the plant hook {kind.__name__} has no batched form")
        positions = [order.index(k) for k in kinds]
        if positions != sorted(set(positions)):
            raise NotBatchable("a run applies its plant hooks in another order than the batch, or one twice")
    torque, measure = [], []
    for kind in order:
        if not any(type(h) is kind for hooks in hook_lists for h in hooks):
            continue
        per_column = [next((h for h in hooks if type(h) is kind), None) for hooks in hook_lists]
        if kind is Encoder:
            measure.append(BatchEncoder(per_column, nv, samples))
        elif kind is Disturbances:
            torque.append(BatchDisturbances(per_column, nv, duration))
        else:
            torque.append(BATCHED[kind](per_column, nv))
    return torque, measure
