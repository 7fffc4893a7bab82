"""The exception tree of armlaws.

Every error the framework raises on bad input derives from ``ArmlawsError``
and from the builtin it refines, so callers may catch either. The CLI turns an
``ArmlawsError`` into one line and exit status 2.
"""

from __future__ import annotations

import difflib

from armlaws.core import exits


class ArmlawsError(Exception):
    """Base class of every armlaws error."""


class ConfigError(ArmlawsError, ValueError):
    """A setting has a value outside what it accepts."""


class URDFError(ArmlawsError, ValueError):
    """A robot description is missing, malformed or physically invalid.

    Attributes
    ----------
    path : str
        The URDF file.
    element : str or None
        The offending element, e.g. ``"link 'forearm' inertial"``.
    """

    def __init__(self, path, element, reason):
        self.path = str(path)
        self.element = element
        self.reason = reason
        where = f"{self.path}: {element}: " if element else f"{self.path}: "
        super().__init__(where + reason)


class JointNotFound(ArmlawsError, KeyError):
    """A joint or frame name is not in the model."""

    def __init__(self, name, available, what="joint"):
        self.name = name
        self.available = list(available)
        super().__init__(f"unknown {what} {name!r}; expected one of {', '.join(self.available)}")

    def __str__(self):  # KeyError would quote the message
        return self.args[0]


class OutputError(ArmlawsError, OSError):
    """An output file or folder cannot be written (the message names it and says why)."""


class NotBatchable(ArmlawsError, ValueError):
    """Runs that cannot share one stepped batch of columns (a law or plant hook that steps one
    column at a time, or columns whose models differ); the caller runs them on their own."""


class DesignError(ArmlawsError, ValueError):
    """A controller design failed or produced an unstable closed loop."""


class SimulationDiverged(ArmlawsError, RuntimeError):
    """The closed loop left the finite, bounded region.

    Attributes
    ----------
    time : float
        Simulation time of the first bad sample [s].
    trajectory : armlaws.sim.trajectory.Trajectory
        Everything logged up to (not including) that sample.
    """

    def __init__(self, time, reason, trajectory):
        self.time = time
        self.trajectory = trajectory
        super().__init__(f"simulation diverged at t={time:.4f} s: {reason}")


class RunStopped(ArmlawsError, RuntimeError):
    """A monitor ended the run on purpose (e.g. the first collision under ``--collisions stop``).

    Not bad input: the CLI exits with ``exit_status`` (3) after writing what was logged.

    Attributes
    ----------
    time : float
        Simulation time of the sample that stopped the run [s].
    trajectory : armlaws.sim.trajectory.Trajectory or None
        Everything logged up to and including that sample.
    """

    exit_status = exits.COLLISION

    def __init__(self, time, reason, trajectory=None):
        self.time = time
        self.reason = reason
        self.trajectory = trajectory
        super().__init__(f"run stopped at t={time:.4f} s: {reason}")


class Unreachable(ArmlawsError, ValueError):
    """No joint configuration puts the tool at the requested pose.

    Attributes
    ----------
    target : str
        The requested pose, as text.
    reasons : dict of str to str
        Per branch tried (e.g. ``"elbow-up, front"``), the condition that failed.
    """

    def __init__(self, target, reasons):
        self.target = target
        self.reasons = dict(reasons)
        detail = "; ".join(f"{b}: {r}" for b, r in self.reasons.items())
        super().__init__(f"{target} is unreachable ({detail})")


class OrientationUnreachable(Unreachable):
    """A tool orientation the arm's joints cannot take (e.g. 6-D on a 5-joint arm).

    Attributes
    ----------
    closest : numpy.ndarray
        The nearest pose the arm can take, shape (4, 4).
    angle : float
        Angle [rad] between the requested and the closest tool axis.
    """

    def __init__(self, target, reason, closest, angle):
        self.closest = closest
        self.angle = float(angle)
        super().__init__(target, {"orientation": reason})


class IKNotConverged(ArmlawsError, RuntimeError):
    """Numeric inverse kinematics stopped before reaching its tolerance.

    Attributes
    ----------
    q : numpy.ndarray
        The best configuration found [rad], shape (nq,).
    residual : float
        Weighted pose error norm at ``q`` [m and rad].
    iterations : int
        Iterations done.
    """

    def __init__(self, target, q, residual, iterations, tolerance):
        self.q = q
        self.residual = float(residual)
        self.iterations = int(iterations)
        super().__init__(
            f"numeric IK to {target} did not converge: residual {self.residual:.3g} > tolerance "
            f"{tolerance:.3g} after {self.iterations} iterations"
        )


def did_you_mean(text, known, cutoff: float = 0.6) -> str:
    """``" (did you mean 'q_pos'?)"`` for the closest of ``known`` to a misspelled ``text`` (difflib's
    ratio at least ``cutoff``), else ``""``."""
    close = difflib.get_close_matches(str(text), [str(k) for k in known], n=1, cutoff=cutoff)
    return f" (did you mean {close[0]!r}?)" if close else ""
