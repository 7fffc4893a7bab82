"""The controller stack: measurement, estimator, law, computation delay, eq. (10) and command kind.

One composition for every loop (python-control's ``create_statefbk_iosystem(..., estimator=...)``,
Drake's ``Diagram``): ``simulate`` steps it between physics steps, and the real-time runtime
(``armlaws.hw.runtime``) steps it between a device's reading and its command. It wraps a
``FeedbackLinearization`` (eq. 10) and keeps its interface (``reset``, ``update``,
``torque_for``), so the loop does not change for it:

- ``estimate(t, q_meas, v_meas)``: the estimator turns the measurement and the u_c held over the
  last period into ``(q_hat, v_hat)`` (``armlaws.ctrl.estimators``); ``coast(dt)`` moves the last
  estimate on at its velocity when no measurement came (a device's lost reading);
- ``decide(t, q_hat, v_hat, q_ref)``: the law reads the estimate; its u_c enters a queue of
  ``delay`` samples (computation delay: u_c computed at sample k acts from k + delay; the queue
  starts full of q0, the u_c that holds the joints at rest there) and the u_c leaving it is
  returned and held;
- ``update`` is ``estimate`` then ``decide``;
- ``torque_for(q, v, u_c)``: eq. (10) on the state the controller knows (the estimate of the
  last sample when there is an estimator: it has no state between samples, so the torque is
  the sample's, held), then the command kind (``armlaws.ctrl.commands``) turns it into what the
  arm takes (a torque, a voltage, a set-point); ``last_torque`` keeps eq. (10)'s torque [N m].
"""

from __future__ import annotations

from collections import deque

import numpy as np


class ControllerStack:
    """Parameters: inner (``FeedbackLinearization``), estimator (an ``Estimator`` or None: the
    measurement as it is), delay [samples] (>= 0), command (a ``CommandKind`` or None: torque)."""

    def __init__(self, inner, estimator=None, delay: int = 0, command=None):
        self.inner = inner
        self.estimator = estimator
        self.delay = int(delay)
        self.command = command
        self._estimate = None
        self.last_torque = None

    @property
    def law(self):
        return self.inner.law

    @property
    def model(self):
        return self.inner.model

    @property
    def name(self) -> str:
        return self.inner.name

    def reset(self, q0, v0) -> None:
        self.inner.reset(q0, v0)
        q0 = np.array(q0, dtype=float)
        if self.estimator is not None:
            self.estimator.reset(q0)
        self._start = q0.copy()
        self._held = q0.copy()  # u_c = q0 holds the linearized joints at rest at q0
        self._queue = deque(q0.copy() for _ in range(self.delay))
        self._estimate = None
        self.last_torque = np.zeros(q0.size)

    def estimate(self, t, q, v=None) -> tuple:
        """``(q_hat, v_hat)`` [rad], [rad/s] from the measurement at time ``t`` [s]."""
        if self.estimator is not None:
            q, v = self.estimator.update(t, q, self._held, v_meas=v)
            if not self.estimator.passes_state:  # an estimate exists at the samples only: held
                self._estimate = (q, v)
        return q, v

    def coast(self, dt: float) -> tuple:
        """The last estimate moved on ``dt`` [s] at its velocity (no measurement this period)."""
        q, v = self._estimate if self._estimate is not None else (self._start, np.zeros(self._start.size))
        self._estimate = (q + dt * v, v)
        return self._estimate

    def decide(self, t, q_hat, v_hat, q_ref) -> np.ndarray:
        """u_c [rad], shape (nv,), from the estimate (module docstring)."""
        u = self.inner.update(t, q_hat, v_hat, q_ref)
        if self.delay:
            self._queue.append(np.array(u, dtype=float))
            u = self._queue.popleft()
        self._held = u
        return u

    def update(self, t, q, v, q_ref) -> np.ndarray:
        """u_c [rad], shape (nv,), from the measurement ``(q, v)`` (module docstring)."""
        q, v = self.estimate(t, q, v)
        return self.decide(t, q, v, q_ref)

    def torque_for(self, q, v, u_c) -> np.ndarray:
        """The command (a torque [N m], a voltage [V] or a set-point [rad]), shape (nv,)."""
        if self._estimate is not None:
            q, v = self._estimate
        tau = self.inner.torque_for(q, v, u_c)
        self.last_torque = tau
        return tau if self.command is None else self.command.command(q, v, u_c, tau)

    def torque(self, t, q, v, q_ref) -> np.ndarray:
        return self.torque_for(q, v, self.update(t, q, v, q_ref))
