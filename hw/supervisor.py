"""The safety supervisor: between the law and the device, on every period.

It checks what the runtime is about to act on and clips what it is about to send, so that no
command outside the limits ever reaches a device (the laws know nothing of it: safety sits
outside them). Per period:

- ``sample``: the device answered (at most ``max_missing`` periods in a row without a fresh
  reading) and reports no watchdog or fault flag;
- ``state``: the estimate is finite, every joint is at least ``limit_margin`` inside its
  position limits, no joint faster than ``velocity_scale`` times its velocity limit, and no
  position jumped more than that speed allows between two samples (estimator sanity);
- ``command``: a torque or voltage inside +-its limit (the robot's effort limits, or the
  motors' supply voltage), a position set-point inside the limits less the margin: finite
  values are clipped there (and counted), a non-finite one stops the run;
- ``grip``: the gripper's opening set-point inside its travel [0, ``gripper_travel``] m,
  clipped there (and counted), a non-finite one stops the run; it leaves in micrometres;
- ``deadline``: at most ``max_late`` periods in a row finished after their deadline, and at most
  ``miss_budget`` of all periods once ``budget_after`` periods have run.

A violation raises ``LimitViolation`` (exit status 4), ``DeviceError`` (5) or ``DeadlineBudget``
(6); the runtime then stops the device safely.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.core import exits
from armlaws.core.errors import ArmlawsError
from armlaws.core.fields import Integer, Number, Settings, setting
from armlaws.ctrl.commands.registry import kind as command_kind
from armlaws.hw import protocol
from armlaws.hw.device import Command, DeviceError


class LimitViolation(ArmlawsError, RuntimeError):
    """The supervisor stopped the run: a limit was violated (the message says which)."""

    exit_status = exits.LIMIT


class DeadlineBudget(ArmlawsError, RuntimeError):
    """The supervisor stopped the run: too many control periods missed their deadline."""

    exit_status = exits.DEADLINE


@dataclass(frozen=True)
class SupervisorSettings(Settings):
    """The supervisor's limits (module docstring)."""

    limit_margin: float = setting(0.02, unit="rad", check=Number(lo=0.0, hi=1.0), flag="--limit-margin",
                                  help="stop a joint this far inside its position limits (default 0.02)")
    velocity_scale: float = setting(1.0, unit="1", check=Number(lo=0.0, lo_open=True, hi=100.0),
                                    flag="--velocity-scale",
                                    help="stop past this factor on the URDF velocity limits (default 1)")
    max_missing: int = setting(2, unit="periods", check=Integer(lo=1, hi=1000), flag="--max-missing",
                               help="stop after this many periods in a row without a fresh reading (each asked "
                                    "twice: 2 stops within 3 periods of the last reply; default 2)")
    max_late: int = setting(10, unit="periods", check=Integer(lo=1, hi=1_000_000), flag="--max-late",
                            help="stop after this many periods in a row past their deadline (default 10)")
    miss_budget: float = setting(0.05, unit="1", check=Number(lo=0.0, hi=1.0), flag="--miss-budget",
                                 help="stop when this share of the periods missed their deadline (default 0.05)")
    budget_after: int = setting(200, unit="periods", check=Integer(lo=1),
                                help="the share counts from this many periods on")


class Supervisor:
    """The checks of one run (module docstring); arrays of shape (nv,).

    Parameters
    ----------
    robot : armlaws.sim.model.robot.Robot
        Its position, velocity and effort limits.
    kind : str
        The command kind the run sends.
    period : float
        [s] the control period.
    settings : SupervisorSettings
    command_limit : array, shape (nv,), optional
        |command| bound for torque or voltage; default: the robot's effort limits [N m].
    calibration : armlaws.hw.calibration.Calibration, optional
        Needed for position set-points (sent in counts).
    gripper_travel : float, optional
        [m] the gripper's widest opening (its jaws' travel); None: the run drives no gripper.
    """

    def __init__(self, robot, kind: str, period: float, settings: SupervisorSettings = SupervisorSettings(),
                 command_limit=None, calibration=None, gripper_travel: float | None = None):
        self.settings, self.kind, self.period = settings, kind, float(period)
        self.gripper_travel = None if gripper_travel is None else float(gripper_travel)
        self._kind = command_kind(kind)
        self.names = list(robot.joint_names)
        lim = robot.limits
        margin = settings.limit_margin
        self.lower = np.asarray(lim.lower, float) + margin
        self.upper = np.asarray(lim.upper, float) - margin
        self.v_max = settings.velocity_scale * np.asarray(lim.velocity, float)
        self.limit = np.asarray(lim.effort if command_limit is None else command_limit, float)
        self.calibration = calibration
        self.low, self.high = self._kind.bounds(self.lower, self.upper, self.limit)
        self.reset()

    def reset(self) -> None:
        self.missing = 0
        self.late = 0
        self.misses = 0
        self.periods = 0
        self.clipped = 0  # commands with a value clipped
        self.grips_clipped = 0  # gripper set-points clipped into its travel
        self._q = None

    def sample(self, t: float, sample) -> None:
        """The reading of the period at ``t`` [s]: DeviceError if the device stopped answering or flagged."""
        if sample.fresh:
            self.missing = 0
        else:
            self.missing += 1
            if self.missing >= self.settings.max_missing:
                raise DeviceError(f"no reading from the device for {self.missing} periods in a row at t={t:.3f} s")
        if sample.status & (protocol.WATCHDOG | protocol.FAULT | protocol.KIND_REFUSED):
            raise DeviceError(f"the device reports {protocol.status_text(sample.status)} at t={t:.3f} s")

    def state(self, t: float, q, v) -> None:
        """LimitViolation unless ``q`` [rad], ``v`` [rad/s] are sane and inside the limits."""
        q, v = np.asarray(q, float), np.asarray(v, float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise LimitViolation(f"estimator: non-finite state at t={t:.3f} s")
        out = np.flatnonzero((q < self.lower) | (q > self.upper))
        if out.size:
            j, margin = int(out[0]), self.settings.limit_margin
            raise LimitViolation(f"{self.names[j]} at {q[j]:.4g} rad at t={t:.3f} s, within {margin:g} rad of its "
                                 f"range [{self.lower[j] - margin:.4g}, {self.upper[j] + margin:.4g}] rad")
        fast = np.flatnonzero(np.abs(v) > self.v_max)
        if fast.size:
            j = int(fast[0])
            raise LimitViolation(f"{self.names[j]} at {v[j]:.3g} rad/s at t={t:.3f} s, past its limit "
                                 f"{self.v_max[j]:.3g} rad/s")
        if self._q is not None:
            jump = np.abs(q - self._q)
            bad = np.flatnonzero(jump > 2.0 * self.v_max * self.period + 1e-9)
            if bad.size:
                j = int(bad[0])
                raise LimitViolation(f"estimator: {self.names[j]} jumped {jump[j]:.3g} rad in one period at "
                                     f"t={t:.3f} s (more than twice its velocity limit allows)")
        self._q = q

    def command(self, t: float, values) -> Command:
        """The command to send: ``values`` (torque [N m] / voltage [V] / set-point [rad]) clipped into
        the limits; LimitViolation if one is not finite. Set-points leave in counts."""
        values = np.asarray(values, float)
        if not np.all(np.isfinite(values)):
            raise LimitViolation(f"the law produced a non-finite {self.kind} command at t={t:.3f} s")
        out = np.minimum(np.maximum(values, self.low), self.high)
        if np.any(out != values):
            self.clipped += 1
        return Command(self.kind, self._kind.to_wire(out, self.calibration))

    def grip(self, t: float, opening: float) -> int:
        """The gripper's set-point to send [um]: ``opening`` [m] clipped into [0, gripper_travel];
        LimitViolation if it is not finite or the run drives no gripper."""
        if self.gripper_travel is None:
            raise LimitViolation(f"a gripper command at t={t:.3f} s, and this run drives no gripper")
        opening = float(opening)
        if not np.isfinite(opening):
            raise LimitViolation(f"the gripper's opening {opening} m at t={t:.3f} s is not finite")
        out = min(max(opening, 0.0), self.gripper_travel)
        if out != opening:
            self.grips_clipped += 1
        return int(round(out * 1e6))

    def deadline(self, t: float, missed: bool) -> None:
        """After a period: DeadlineBudget past the budget (module docstring)."""
        s = self.settings
        self.periods += 1
        if missed:
            self.misses += 1
            self.late += 1
            if self.late >= s.max_late:
                raise DeadlineBudget(f"{self.late} control periods in a row missed their deadline at t={t:.3f} s")
        else:
            self.late = 0
        if self.periods >= s.budget_after and self.misses > s.miss_budget * self.periods:
            raise DeadlineBudget(f"{self.misses} of {self.periods} control periods missed their deadline "
                                 f"({100.0 * self.misses / self.periods:.2g} %, budget {100.0 * s.miss_budget:g} %)")

    def summary(self) -> dict:
        s = self.settings
        out = {"limit_margin_rad": s.limit_margin, "commands_clipped": self.clipped,
               "velocity_limit_rad_s": self.v_max.tolist(), "command_limit": self.limit.tolist(),
               "max_missing_periods": s.max_missing, "max_late_periods": s.max_late, "miss_budget": s.miss_budget,
               "budget_after_periods": s.budget_after}
        if self.gripper_travel is not None:
            out.update(gripper_travel_m=self.gripper_travel, grips_clipped=self.grips_clipped)
        return out
