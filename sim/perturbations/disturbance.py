"""External torque disturbances on chosen joints at chosen times.

- ``step``: ``magnitude`` [N m] from ``start`` on;
- ``pulse``: ``magnitude`` [N m] over ``[start, start + duration)``;
- ``noise``: band-limited Gaussian noise of standard deviation ``magnitude``
  [N m] over ``[start, start + duration)``: white noise sampled at
  ``20 bandwidth`` through a 2nd-order Butterworth low-pass at ``bandwidth``
  [Hz] (``armlaws.sim.perturbations.butterworth``), scaled to unit variance,
  linearly interpolated in time. Generated
  lazily in 1 s blocks from the generator the plant hands over at reset, so
  the same seed gives the same noise whatever the integrator asks for.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from armlaws.core.errors import ConfigError, JointNotFound
from armlaws.core.fields import Check, Number, SettingError, Settings, field_names, setting
from armlaws.sim.compiled import DISTURBANCES
from armlaws.sim.perturbations import butterworth
from armlaws.sim.plant_effect import Perturbation, PlantEffect, Scenario

KINDS = ("step", "pulse", "noise")
NOISE_OVERSAMPLING = 20  # [1] noise samples per cut-off period
NOISE_BLOCK = 1.0  # [s] of noise generated at a time


class _JointNames(Check):
    """A joint name, or a list of them; () is every joint."""

    expected = "a joint name or a list of joint names"

    def __call__(self, value):
        if isinstance(value, str):
            return (value,)
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) and v for v in value):
            raise SettingError(self.expected)
        return tuple(value)


class _Kind(Check):
    expected = "one of " + ", ".join(KINDS)

    def __call__(self, value):
        if not isinstance(value, str) or value not in KINDS:
            raise SettingError(self.expected)
        return value


@dataclass(frozen=True)
class TorqueDisturbance(Settings):
    """One disturbance (see module docstring)."""

    label = "disturbance"
    kind: str = setting("pulse", check=_Kind(), help="step, pulse or noise")
    joints: tuple = setting((), check=_JointNames(), help="joint names; () = every joint")
    start: float = setting(1.0, unit="s", check=Number(lo=0.0), help="when it starts")
    duration: float = setting(0.1, unit="s", check=Number(lo=0.0, lo_open=True, finite=False),
                              help='pulse width / noise window (ignored by "step"; inf allowed)')
    magnitude: float = setting(1.0, unit="N m", check=Number(), help="step or pulse height, noise standard deviation")
    bandwidth: float = setting(5.0, unit="Hz", check=Number(lo=0.0, lo_open=True), help="noise cut-off")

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


@functools.lru_cache(maxsize=64)
def _low_pass(bandwidth: float) -> tuple:
    """``(b, a, gain)`` of the noise at ``bandwidth`` [Hz]: its Butterworth low-pass (read-only
    (3,) arrays) sampled at ``NOISE_OVERSAMPLING bandwidth``, and the gain [1] that gives unit
    white noise through it unit variance (1 / the 2-norm of its first 4001 impulse-response
    samples). A pure function of the bandwidth, computed once a process for each: every point
    of a sweep draws its noise through the same filter (0.5 ms a noise otherwise)."""
    dt = 1.0 / (NOISE_OVERSAMPLING * bandwidth)
    b, a = butterworth.design(2.0 * bandwidth * dt)  # cut-off / Nyquist
    impulse, _ = butterworth.run(b, a, np.r_[1.0, np.zeros(4000)], np.zeros(2))
    b.setflags(write=False)
    a.setflags(write=False)
    return b, a, 1.0 / np.sqrt(np.sum(impulse * impulse))


class _Noise:
    """Band-limited noise of unit variance, evaluated at any time t >= 0 [s]."""

    def __init__(self, bandwidth: float, rng: np.random.Generator):
        self.dt = 1.0 / (NOISE_OVERSAMPLING * bandwidth)
        self._b, self._a, self._gain = _low_pass(float(bandwidth))
        self._zi = np.zeros(2)
        self._rng = rng
        self._values = np.zeros(0)
        self._block = int(round(NOISE_BLOCK / self.dt))  # [samples] a block

    def __call__(self, t: float) -> float:
        x = t / self.dt
        i = int(x)
        while i + 1 >= self._values.size:
            white = self._rng.standard_normal(self._block)
            block, self._zi = butterworth.run(self._b, self._a, white, self._zi)
            self._values = np.concatenate([self._values, self._gain * block])
        w = x - i
        return float((1.0 - w) * self._values[i] + w * self._values[i + 1])

    def _blocks_for(self, t: float) -> int:
        """How many blocks ``__call__(t)`` would add."""
        missing = int(t / self.dt) + 2 - self._values.size  # [samples]: it needs i + 1 < size
        return max(0, -(-missing // self._block))

    @staticmethod
    def extend(noises, times) -> None:
        """Draw each noise as far as ``noise(t)`` at its time t [s] draws it, the noises of one
        block length and block count filtered together (``butterworth.run_columns``): the same
        draws from each noise's own stream, the same filter state, the same samples as
        ``__call__``'s, for a whole batch's noises without a Python loop per sample and noise."""
        furthest = {}
        for noise, t in zip(noises, times, strict=True):
            furthest[id(noise)] = (noise, max(t, furthest.get(id(noise), (None, t))[1]))
        groups = {}
        for noise, t in furthest.values():
            count = noise._blocks_for(t)
            if count:
                groups.setdefault((noise._block, count), []).append(noise)
        for (length, count), group in groups.items():
            white = np.array([np.concatenate([n._rng.standard_normal(length) for _ in range(count)]) for n in group])
            y, z = butterworth.run_columns(np.array([n._b for n in group]).T, np.array([n._a for n in group]).T,
                                           white, np.array([n._zi for n in group]).T)
            for g, n in enumerate(group):
                n._zi = z[:, g].copy()
                n._values = np.concatenate([n._values] + [n._gain * y[g, k * length:(k + 1) * length]
                                                          for k in range(count)])


class Disturbances(Perturbation):
    """Adds the torque of every disturbance to the joints it acts on.

    Parameters
    ----------
    disturbances : sequence of TorqueDisturbance
    joint_names : list of str
        The plant's joints, in the order of tau.

    The disturbances are evaluated slot by slot (a run's j-th disturbance in slot j) on (nv, N)
    columns, added in the run's order; a stacked hook (``stack``) holds the slots of every
    column (a column without a j-th disturbance: none there) and the noise sampled ahead for
    the whole run from each column's own streams.
    """

    name = "disturbances"
    columns = True
    STEP, PULSE, NOISE = 1, 2, 3

    def __init__(self, disturbances, joint_names):
        self.disturbances = tuple(disturbances)
        self.nv = len(joint_names)
        self._indices = [d.indices(joint_names) for d in self.disturbances]
        self._noise = [None] * len(self.disturbances)
        self._slots = []

    def reset(self, rng):
        # One independent stream per noise, spawned in order: the same seed
        # gives the same noise whatever else draws from the plant's generator.
        self._noise = [_Noise(d.bandwidth, np.random.default_rng(rng.integers(2**63)))
                       if d.kind == "noise" else None for d in self.disturbances]
        self._slots = _slots([self], self.nv, None)

    @classmethod
    def stack(cls, hooks, nv, samples, duration):
        out = object.__new__(cls)
        out.disturbances, out.nv, out._indices, out._noise = (), nv, [], []
        out._slots = _slots(hooks, nv, duration)
        return out

    def _columns(self, t: float) -> np.ndarray:
        """The disturbance torque [N m] of every column at time t [s], shape (nv, N)."""
        out = None
        for kind, start, end, magnitude, joints, table, dts, noises in self._slots:
            on = (kind > 0) & (t >= start) & ((kind == self.STEP) | (t < end))
            value = magnitude.copy()
            noisy = np.flatnonzero(on & (kind == self.NOISE))
            if noisy.size and table is None:  # a hook of its own: the noise extended as t grows
                for c in noisy:
                    if noises[c] is None:
                        raise ConfigError("noise disturbance used before Plant.reset()")
                    value[c] = magnitude[c] * noises[c](t - start[c])
            elif noisy.size:  # _Noise's linear interpolation, elementwise, on the samples drawn ahead
                x = (t - start[noisy]) / dts[noisy]
                i = x.astype(int)
                w = x - i
                value[noisy] = magnitude[noisy] * ((1.0 - w) * table[noisy, i] + w * table[noisy, i + 1])
            term = joints * np.where(on, value, 0.0)
            out = term if out is None else out + term
        return np.zeros((self.nv, 1)) if out is None else out

    def compiled_hook(self) -> tuple | None:
        """The slots of ``_columns`` for a compiled ``samples`` call (``armlaws.sim.compiled``):
        ``(DISTURBANCES, slots S, width L, kind (S, N), start [s], end [s], magnitude [N m], dts
        [s] (S, N), joints (S, N, nv), table (S, N, L), table_length (S,))``, flat; None for a hook
        of its own (its noise extended as t grows), which steps in Python."""
        n = self._slots[0][0].size if self._slots else 0
        if any(s[5] is None and np.any(s[0] == self.NOISE) for s in self._slots):
            return None
        width = max((s[5].shape[1] for s in self._slots if s[5] is not None), default=0)
        tables = np.zeros((len(self._slots), n, width))
        for i, s in enumerate(self._slots):
            if s[5] is not None:
                tables[i, :, :s[5].shape[1]] = s[5]

        def flat(which, dtype=float):
            return np.ascontiguousarray([s[which] for s in self._slots], dtype=dtype).reshape(-1)
        joints = np.ascontiguousarray([s[4].T for s in self._slots], dtype=float).reshape(-1)
        lengths = np.array([0 if s[5] is None else s[5].shape[1] for s in self._slots], dtype=np.int64)
        return (DISTURBANCES, len(self._slots), width, flat(0, np.int64), flat(1), flat(2), flat(3), flat(6), joints,
                tables.reshape(-1), lengths)

    def disturbance(self, t: float) -> np.ndarray:
        """The disturbance torque [N m] at time t [s] of a hook of its own, shape (nv,)."""
        return self._columns(t)[:, 0]

    def torque(self, t, q, v, tau):
        out = self._columns(t)
        return tau + (out[:, 0] if tau.ndim == 1 else out)


def _slots(hooks, nv: int, duration: float | None) -> list:
    """The slots of ``Disturbances._columns`` for the columns of ``hooks`` (None: no disturbance);
    with ``duration`` [s], each noise sampled ahead far enough for it (``_Noise``'s blocks)."""
    n = len(hooks)
    count = max((len(h.disturbances) for h in hooks if h is not None), default=0)
    slots = []
    for j in range(count):
        kind, start, end = np.zeros(n, int), np.zeros(n), np.zeros(n)
        magnitude, joints = np.zeros(n), np.zeros((nv, n))
        noises, tables, dts = [None] * n, [None] * n, np.ones(n)
        ahead = []  # (column, noise, time [s] it is drawn to)
        for c, h in enumerate(hooks):
            if h is None or j >= len(h.disturbances):
                continue
            d = h.disturbances[j]
            kind[c] = {"step": Disturbances.STEP, "pulse": Disturbances.PULSE, "noise": Disturbances.NOISE}[d.kind]
            start[c], end[c], magnitude[c] = d.start, d.start + d.duration, d.magnitude
            joints[h._indices[j], c] = 1.0
            if d.kind == "noise":
                noises[c] = noise = h._noise[j]
                if duration is not None and noise is not None:  # far enough for the run
                    ahead.append((c, noise, max(0.0, min(duration, end[c]) - d.start) + noise.dt))
        _Noise.extend([noise for _, noise, _ in ahead], [t for _, _, t in ahead])
        for c, noise, _ in ahead:
            tables[c], dts[c] = noise._values, noise.dt
        table = None
        if duration is not None and any(t is not None for t in tables):
            table = np.zeros((n, max(len(t) for t in tables if t is not None)))
            for c, t in enumerate(tables):
                if t is not None:
                    table[c, :len(t)] = t
        slots.append((kind, start, end, magnitude, joints, table, dts, noises))
    return slots


def parse(text: str) -> dict:
    """``KIND:JOINTS:START:DURATION:MAGNITUDE[:BANDWIDTH]`` (``--disturbance``), JOINTS ``all`` or
    names joined by ``+``, as the fields of a ``TorqueDisturbance``; ConfigError otherwise."""
    parts = text.split(":")
    if len(parts) not in (5, 6):
        raise ConfigError(f"{text!r}: expected KIND:JOINTS:START:DURATION:MAGNITUDE[:BANDWIDTH], "
                          "e.g. pulse:shoulder:1.0:0.1:5 or noise:all:0:8:0.2:5")
    kind, joints = parts[0], parts[1]
    try:
        numbers = [float(x) for x in parts[2:]]
    except ValueError:
        raise ConfigError(f"{text!r}: START, DURATION, MAGNITUDE and BANDWIDTH must be numbers") from None
    out = {"kind": kind, "joints": () if joints in ("", "all") else tuple(joints.split("+")),
           "start": numbers[0], "duration": numbers[1], "magnitude": numbers[2]}
    if len(numbers) == 4:
        out["bandwidth"] = numbers[3]
    return out


class _Disturbances(Check):
    """A list of disturbances: ``TorqueDisturbance`` objects or tables of their fields."""

    expected = "a list of disturbance tables ([[plant.disturbances]])"

    def __call__(self, value):
        if isinstance(value, (dict, TorqueDisturbance)):
            value = [value]
        if not isinstance(value, (list, tuple)):
            raise SettingError(self.expected)
        out = []
        for i, d in enumerate(value):
            if isinstance(d, TorqueDisturbance):
                out.append(d)
            elif isinstance(d, dict):
                out.append(build_disturbance(d, i))
            else:
                raise SettingError(self.expected)
        return tuple(out)


def build_disturbance(table: dict, index: int = 0) -> TorqueDisturbance:
    """A ``TorqueDisturbance`` from a table, unknown keys named (``disturbances[0].when``)."""
    allowed = field_names(TorqueDisturbance)
    for key in table:
        if key not in allowed:
            raise ConfigError(f"unknown key 'disturbances[{index}].{key}'; expected one of "
                              f"{', '.join(sorted(allowed))}")
    return TorqueDisturbance(**table)


@dataclass(frozen=True)
class DisturbanceSettings(Settings):
    disturbances: tuple = setting((), check=_Disturbances(), flag="--disturbance",
                                  metavar="KIND:JOINTS:START:DUR:MAG[:BW]", parse=parse, repeat=True,
                                  help="plant: torque step|pulse|noise [s, s, N m, Hz]; repeatable")


class DisturbanceEffect(PlantEffect):
    name = "disturbances"
    settings_class = DisturbanceSettings
    stage = "joint"
    scenarios = (Scenario("pulse", "2 N m on the shoulder for 0.1 s at t = 3 s",
                          {"disturbances": (TorqueDisturbance("pulse", ("shoulder",), start=3.0, duration=0.1,
                                                              magnitude=2.0),)}),)

    def active(self, s):
        return bool(s.disturbances)

    def hooks(self, robot, s):
        return [Disturbances(s.disturbances, robot.joint_names)]


EFFECT = DisturbanceEffect()
