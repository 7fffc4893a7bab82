"""An excitation trajectory: a finite Fourier series per joint, read from an excitation file.

    q_j(t) = q_start,j + sum_l  a_jl / (w l) sin(w l t) - b_jl / (w l) (cos(w l t) - 1)

with ``w = 2 pi base_frequency``, l = 1..L. The file
(``armlaws.ident.excitation`` designs and writes it) holds::

    [excitation]
    joints = ["waist", "shoulder", "elbow", "wrist_pitch"]
    base_frequency = 0.1          # [Hz]: the series repeats every 10 s
    q_start = [0.0, 0.0, 0.0, 0.0]  # [rad]
    sine = [[...], ...]           # a_jl [rad/s], one list of L per joint
    cosine = [[...], ...]         # b_jl [rad/s]

The coefficients satisfy ``sum_l a_jl = 0`` and ``sum_l l b_jl = 0``, so the series starts at
rest at ``q_start`` with zero acceleration and ends each period the same way; a run follows it
from rest there (``q_start``, as a task reference). q' and q'' are exact
(``sample_derivatives``), for feedforward.
"""

from __future__ import annotations

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Number, Sequence, SettingError, Text
from armlaws.sim.references.base import Reference

REST_TOLERANCE = 1e-9  # [rad/s] sum_l a_jl (the start velocity) allowed by round-off


class FourierExcitation(Reference):
    """The series of the module docstring.

    Parameters
    ----------
    joints : sequence of str
    base_frequency : float
        [Hz] w / 2 pi.
    q_start : array, shape (nv,)
        [rad]
    sine, cosine : array, shape (nv, L)
        [rad/s] a_jl and b_jl.
    """

    name = "excitation"

    def __init__(self, joints, base_frequency, q_start, sine, cosine):
        self.joints = list(joints)
        self.base_frequency = float(base_frequency)
        self.q_start = np.asarray(q_start, float)
        self.sine = np.atleast_2d(np.asarray(sine, float))
        self.cosine = np.atleast_2d(np.asarray(cosine, float))
        nv = len(self.joints)
        if self.q_start.shape != (nv,) or self.sine.shape[0] != nv or self.sine.shape != self.cosine.shape:
            raise ConfigError(f"excitation: q_start, sine and cosine must have one entry per joint ({nv}) and "
                              f"sine and cosine the same harmonics; got {self.q_start.shape}, {self.sine.shape}, "
                              f"{self.cosine.shape}")
        lw = 2 * np.pi * self.base_frequency * np.arange(1, self.sine.shape[1] + 1)
        if np.any(np.abs(self.sine.sum(axis=1)) > REST_TOLERANCE) or \
                np.any(np.abs(self.cosine @ lw) > REST_TOLERANCE * lw[-1]):
            raise ConfigError("excitation: the series does not start at rest (sum of the sine coefficients and "
                              "sum of l times the cosine coefficients must be 0 per joint)")

    @property
    def period(self) -> float:
        """[s] 1 / base_frequency."""
        return 1.0 / self.base_frequency

    def _terms(self, t):
        t = np.asarray(t, float).reshape(-1, 1, 1)
        lw = 2 * np.pi * self.base_frequency * np.arange(1, self.sine.shape[1] + 1)  # (L,)
        return np.sin(lw * t), np.cos(lw * t), lw

    def derivatives(self, t):
        """(q - q_start, q', q'') [rad, rad/s, rad/s^2] at times t (n,), shape (n, nv) each."""
        s, c, lw = self._terms(t)
        a, b = self.sine[None], self.cosine[None]
        q = np.sum(a / lw * s - b / lw * (c - 1.0), axis=2)
        v = np.sum(a * c + b * s, axis=2)
        acc = np.sum(lw * (b * c - a * s), axis=2)
        return q, v, acc

    def offsets(self, t):
        return self.derivatives(t)[0]

    def sample(self, t, q0=None):
        """q_ref [rad] at times t: the series from ``q_start`` (the run starts there)."""
        return self.q_start + self.offsets(t)

    def rates(self, t):
        _, v, acc = self.derivatives(t)
        return v, acc

    def sample_derivatives(self, t, q0=None):
        dq, v, acc = self.derivatives(t)
        return self.q_start + dq, v, acc

    def to_table(self) -> dict:
        """The ``[excitation]`` table of the file."""
        return {"joints": self.joints, "base_frequency": self.base_frequency, "q_start": self.q_start.tolist(),
                "sine": self.sine.tolist(), "cosine": self.cosine.tolist()}

    @classmethod
    def from_table(cls, table, source: str = "excitation file") -> FourierExcitation:
        """From the ``[excitation]`` table (module docstring); ConfigError naming a bad key."""
        if not isinstance(table, dict):
            raise ConfigError(f"{source}: no [excitation] table")

        def get(key, check):
            if key not in table:
                raise ConfigError(f"{source}: [excitation] {key} is missing")
            try:
                return check(table[key])
            except SettingError as exc:
                raise ConfigError(f"{source}: [excitation] {key}={table[key]!r} must be {exc.expected}") from None

        joints = get("joints", Sequence(Text()))
        f0 = get("base_frequency", Number(lo=0.0, lo_open=True))
        q_start = get("q_start", Sequence(Number(), length=len(joints)))
        rows = Sequence(Sequence(Number()), length=len(joints))
        sine, cosine = get("sine", rows), get("cosine", rows)
        if len({len(r) for r in (*sine, *cosine)}) != 1:
            raise ConfigError(f"{source}: [excitation] sine and cosine need the same number of harmonics per joint")
        return cls(joints, f0, q_start, sine, cosine)


def build(robot, spec) -> FourierExcitation:
    """The registered reference ``excitation``: the series of ``spec.task`` (an excitation file's
    tables, ``task = FILE``) on ``robot``'s joints."""
    if spec.task is None:
        raise ConfigError("reference 'excitation' needs an excitation file: task = FILE (armlaws identify --excite "
                          "writes one)")
    reference = FourierExcitation.from_table(spec.task.get("excitation"))
    if robot is not None and reference.joints != list(robot.joint_names):
        raise ConfigError(f"the excitation file moves joints {', '.join(reference.joints)}; the model has "
                          f"{', '.join(robot.joint_names)}")
    return reference
