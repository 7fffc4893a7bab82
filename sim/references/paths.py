"""Tool paths in the base frame with smooth timing: lines, circles, pick-and-place waypoints.

A path is a chain of segments, each a geometric curve ``p(s)``, s in [0, 1],
run through by a rest-to-rest timing law ``s(t)``:

- ``quintic``: ``s = 10 u^3 - 15 u^4 + 6 u^5``, ``u = t / T`` (zero velocity
  and acceleration at both ends; peak speed 1.875 / T);
- ``trapezoid``: constant acceleration for ``accel_fraction T``, cruise,
  constant deceleration (velocity continuous, acceleration piecewise
  constant; peak speed ``1 / ((1 - f) T)``).

Velocity and acceleration follow by the chain rule,
``p' = p_s s'`` and ``p'' = p_ss s'^2 + p_s s''``. Every segment starts and
ends at rest, so a chain is continuous in position and velocity; before the
first segment the path rests at its start, after the last at its end.
Positions [m], times [s]; evaluated arrays have shape (n, 3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.core.fields import POSITIVE, Number, OneOf, Sequence, Settings, require, setting

TIMINGS = ("quintic", "trapezoid")


@dataclass(frozen=True)
class Timing(Settings):
    """A rest-to-rest timing law s(t) from 0 to 1."""

    kind: str = setting("quintic", help="quintic or trapezoid")
    accel_fraction: float = setting(0.25, unit="1", check=Number(lo=0.0, hi=0.5, lo_open=True),
                                    help="trapezoid: share of the move spent accelerating")

    def validate(self):
        require("timing", self.kind, OneOf(TIMINGS))  # the task file's key is "timing"

    def profile(self, t, duration: float):
        """(s, s' [1/s], s'' [1/s^2]) at times t [s] (shape (n,)) of a move lasting ``duration``."""
        T = float(duration)
        u = np.clip(np.asarray(t, dtype=float) / T, 0.0, 1.0)
        if self.kind == "quintic":
            s = u**3 * (10.0 - 15.0 * u + 6.0 * u * u)
            sd = 30.0 * u * u * (1.0 - u) ** 2 / T
            sdd = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (T * T)
        else:
            f = self.accel_fraction
            v = 1.0 / (1.0 - f)  # peak ds/du
            a = v / f  # d2s/du2 while accelerating
            s = np.where(u < f, 0.5 * a * u * u,
                         np.where(u <= 1.0 - f, v * (u - 0.5 * f), 1.0 - 0.5 * a * (1.0 - u) ** 2))
            sd = np.where(u < f, a * u, np.where(u <= 1.0 - f, v, a * (1.0 - u))) / T
            sdd = np.where(u < f, a, np.where(u <= 1.0 - f, 0.0, -a)) / (T * T)
        inside = (np.asarray(t) > 0.0) & (np.asarray(t) < T)  # at rest outside the move
        return s, np.where(inside, sd, 0.0), np.where(inside, sdd, 0.0)


POINT = Sequence(Number(), length=3)


def _point(value, name) -> np.ndarray:
    return np.array(require(name, value, POINT, "m"))


def _positive(value, name) -> float:
    name, _, unit = name.partition(" [")
    return require(name, value, POSITIVE, unit.rstrip("]"))


@dataclass(frozen=True)
class LineShape:
    """Straight segment from ``start`` to ``end`` [m]."""

    start: np.ndarray  # [m] (3,)
    end: np.ndarray  # [m] (3,)

    def at(self, s):
        """(p, dp/ds, d2p/ds2) [m], each (n, 3)."""
        s = np.asarray(s, dtype=float)[:, None]
        d = self.end - self.start
        return self.start + s * d, np.broadcast_to(d, (s.shape[0], 3)), np.zeros((s.shape[0], 3))


@dataclass(frozen=True)
class ArcShape:
    """Arc ``c + r (cos phi u + sin phi w)``, ``phi = phi0 + s sweep``."""

    center: np.ndarray  # [m] (3,)
    radius: float  # [m]
    u: np.ndarray  # (3,) unit vector in the plane
    w: np.ndarray  # (3,) unit vector in the plane, normal x u
    start_angle: float  # [rad] phi0
    sweep: float  # [rad]

    def at(self, s):
        """(p, dp/ds, d2p/ds2) [m], each (n, 3)."""
        phi = self.start_angle + np.asarray(s, dtype=float) * self.sweep
        c, sn = np.cos(phi)[:, None], np.sin(phi)[:, None]
        radial = c * self.u + sn * self.w
        tangent = -sn * self.u + c * self.w
        r, k = self.radius, self.sweep
        return self.center + r * radial, r * k * tangent, -r * k * k * radial


@dataclass(frozen=True)
class Segment:
    """A shape run through by a timing law from ``t0`` [s] for ``duration`` [s]."""

    shape: object  # LineShape or ArcShape
    t0: float  # [s]
    duration: float  # [s]
    timing: Timing


class ToolPath:
    """A chain of segments (module docstring); see ``line``, ``circle``, ``waypoints``.

    Parameters
    ----------
    segments : sequence of Segment
        In time order, not overlapping.
    kind : str
        What the path is ("line", "circle", "waypoints").
    """

    def __init__(self, segments, kind: str = "path"):
        if not segments:
            raise ConfigError("a tool path needs at least one segment")
        self.segments = tuple(segments)
        self.kind = kind
        self.start = self.segments[0].shape.at(np.zeros(1))[0][0]
        self.end = self.segments[-1].shape.at(np.ones(1))[0][0]

    @property
    def duration(self) -> float:
        """Time [s] at which the last segment ends."""
        last = self.segments[-1]
        return last.t0 + last.duration

    def evaluate(self, t):
        """Position [m], velocity [m/s] and acceleration [m/s^2] at times t, each (n, 3)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        p = np.broadcast_to(self.start, (t.shape[0], 3)).copy()
        v, a = np.zeros_like(p), np.zeros_like(p)
        for seg in self.segments:
            mask = t >= seg.t0  # later segments overwrite; each starts where the last ended
            if not np.any(mask):
                continue
            s, sd, sdd = seg.timing.profile(t[mask] - seg.t0, seg.duration)
            ps, dps, ddps = seg.shape.at(s)
            p[mask] = ps
            v[mask] = dps * sd[:, None]
            a[mask] = ddps * (sd * sd)[:, None] + dps * sdd[:, None]
        return p, v, a


def line(start, end, duration: float = 2.0, timing: Timing = Timing()) -> ToolPath:
    """Straight line from ``start`` to ``end`` [m] in ``duration`` [s]."""
    a, b = _point(start, "start"), _point(end, "end")
    if np.allclose(a, b):
        raise ConfigError(f"line start {start} and end {end} coincide")
    return ToolPath([Segment(LineShape(a, b), 0.0, _positive(duration, "duration [s]"), timing)], "line")


def circle(center, radius: float, normal=(0.0, 0.0, 1.0), duration: float = 4.0,
           timing: Timing = Timing(), start_angle: float = 0.0, sweep: float = 2 * np.pi) -> ToolPath:
    """Circle (or arc) of ``radius`` [m] about ``center`` [m] in the plane normal to ``normal``.

    The angle ``start_angle`` [rad] is measured from ``u``, the base x axis
    projected onto the plane (the y axis if x is normal to it), towards
    ``w = n x u``; ``sweep`` [rad] is positive counter-clockwise about n.
    """
    c = _point(center, "center")
    n = _point(normal, "normal")
    if np.linalg.norm(n) == 0:
        raise ConfigError("circle normal must not be zero")
    n = n / np.linalg.norm(n)
    ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = ref - (ref @ n) * n
    u /= np.linalg.norm(u)
    w = np.cross(n, u)
    if require("sweep", sweep, Number(), "rad") == 0:
        raise ConfigError(f"sweep={sweep!r} must be finite and non-zero [rad]")
    start = require("start_angle", start_angle, Number(), "rad")
    shape = ArcShape(c, _positive(radius, "radius [m]"), u, w, start, float(sweep))
    return ToolPath([Segment(shape, 0.0, _positive(duration, "duration [s]"), timing)], "circle")


def waypoints(points, segment_duration=1.0, dwell: float = 0.0, timing: Timing = Timing()) -> ToolPath:
    """Straight moves through ``points`` [m], shape (k, 3), k >= 2, resting at each one.

    Parameters
    ----------
    segment_duration : float or sequence of float
        [s] per move, one value or k - 1 values.
    dwell : float
        [s] rest at every intermediate waypoint (pick, place).
    """
    pts = np.array(require("points", points, Sequence(POINT, min_length=2), "m"))
    durations = segment_duration if isinstance(segment_duration, (list, tuple)) else [segment_duration]
    durations = [require("segment_duration", d, POSITIVE, "s") for d in durations]
    if len(durations) not in (1, pts.shape[0] - 1):
        raise ConfigError(f"segment_duration={segment_duration!r} must be one value or {pts.shape[0] - 1} "
                          "values (one per move) [s]")
    durations = np.broadcast_to(np.asarray(durations), (pts.shape[0] - 1,))
    dwell = require("dwell", dwell, Number(lo=0.0), "s")
    segments, t = [], 0.0
    for i, T in enumerate(durations):
        if np.allclose(pts[i], pts[i + 1]):
            raise ConfigError(f"waypoints {i} and {i + 1} coincide at {pts[i].tolist()}")
        segments.append(Segment(LineShape(pts[i], pts[i + 1]), t, _positive(T, "segment_duration [s]"),
                                timing))
        t += T + dwell
    return ToolPath(segments, "waypoints")
