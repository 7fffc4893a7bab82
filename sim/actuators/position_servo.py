"""An inner position servo: the arm's own controller tracking position set-points with a PID.

As the ED-MK4 does, the servo reads each joint's encoder (counts, ``counts_per_rad``) at its own
period and drives its motor to the last set-point received [rad] (the command the plant is
given, ``torque(t, q, v, setpoint)``)::

    e = setpoint - q_counts,   tau = k_p e + k_i sum(e) T_s - k_d q'_counts     (held over T_s)

with ``q'_counts`` the backward difference of the counts over T_s. The gains per joint come from
a bandwidth w_s [rad/s] and damping zeta on the joint's own inertia at the start (``inertia``,
the diagonal of M(q0) with the motors' armature): ``k_p = J w_s^2``, ``k_d = 2 zeta J w_s``,
``k_i = k_p w_i`` (an estimate of how such a servo is tuned; the MK4's gains are not published).
The torque then goes through the joints' motors when there are any (their envelope).
"""

from __future__ import annotations

import numpy as np

from armlaws.sim.actuators.actuator import Actuator
from armlaws.sim.sensing.encoder_model import quantize

TIME_TOLERANCE = 1e-9  # [s]


class PositionServo(Actuator):
    """PID position servo per joint (module docstring).

    Parameters
    ----------
    inertia : array, shape (nv,)
        [kg m^2] each joint's inertia the gains are scaled by.
    bandwidth, damping, integral : float
        w_s [rad/s], zeta [1], w_i [1/s].
    period : float
        [s] T_s, the servo's sample period (a multiple of the physics step).
    counts_per_rad : array, shape (nv,)
        [counts/rad] the servo's encoder; 0: it reads the true q.
    motors : Actuator, optional
        The joints' motors the servo's torque goes through.
    """

    name = "position-servo"

    def __init__(self, inertia, bandwidth, damping, integral, period, counts_per_rad, motors=None):
        J = np.asarray(inertia, dtype=float)
        self.kp = J * bandwidth**2
        self.kd = 2.0 * damping * J * bandwidth
        self.ki = self.kp * integral
        self.period = float(period)
        self.counts_per_rad = np.asarray(counts_per_rad, dtype=float)
        self.motors = motors
        self.limits_torque = motors is not None  # without motors the servo's torque is unbounded
        self.reset(None)

    def reset(self, rng) -> None:
        self._next = None
        self._sum = None
        self._q_prev = None
        self._tau = None
        if self.motors is not None:
            self.motors.reset(rng)

    def armature(self) -> np.ndarray:
        return self.motors.armature() if self.motors is not None else np.zeros_like(self.kp)

    def next_sample(self):
        """[s] when it next reads its encoders and sets its torque (None before its first reading). It
        reads at the first physics step that starts at or after it: a plant stepped at uneven instants
        (the twin on the wall clock, ``armlaws.emu.twin``) ends a step there, as a simulation's steps,
        a whole number per servo period, do by construction."""
        return self._next

    def read(self, q) -> np.ndarray:
        """The servo's position reading [rad]: q rounded to its counts (the encoder model's)."""
        return quantize(q, self.counts_per_rad)

    def torque(self, t, q, v, setpoint):
        if self._next is None or t + TIME_TOLERANCE >= self._next:
            q_read = self.read(q)
            if self._next is None:
                self._sum, self._q_prev, self._next = np.zeros_like(q_read), q_read, t
            e = setpoint - q_read
            self._sum = self._sum + e * self.period
            speed = (q_read - self._q_prev) / self.period
            self._tau = self.kp * e + self.ki * self._sum - self.kd * speed
            self._q_prev = q_read
            self._next = self._next + self.period
        tau = self._tau
        return self.motors.torque(t, q, v, tau) if self.motors is not None else tau

    def summary(self) -> dict:
        out = self.motors.summary() if self.motors is not None else {}
        return {**out, "command": "position", "servo": {"kp_Nm_rad": self.kp.tolist(), "kd_Nms_rad": self.kd.tolist(),
                                                        "ki_Nm_rad_s": self.ki.tolist(), "period_s": self.period}}

    def first_event_line(self):
        return self.motors.first_event_line() if self.motors is not None else None
