"""The controller as it runs on an arm: an estimator before the law, a computation delay after
it, and a command interface after eq. (10).

``SensedController`` wraps a ``FeedbackLinearization`` (eq. 10) and keeps its interface
(``reset``, ``update``, ``torque_for``), so the loop does not change for it:

- ``update(t, q_meas, v_meas, q_ref)``: the estimator turns the measurement and the u_c held
  over the last period into ``(q_hat, v_hat)`` (``armlaws.ctrl.estimators``); the law reads the
  estimate; its u_c enters a queue of ``delay`` samples (computation delay: u_c computed at
  sample k acts from k + delay; the queue starts full of q0, the u_c that holds the joints at
  rest there) and the u_c leaving it is returned and held.
- ``torque_for(q, v, u_c)``: eq. (10) on the state the controller knows (the estimate of the
  last sample when there is an estimator: it has no state between samples, so the torque is
  the sample's, held), then the command interface (``armlaws.ctrl.commands``) turns it into
  what the arm takes (a torque, a voltage, a set-point).
"""

from __future__ import annotations

from collections import deque

import numpy as np


class SensedController:
    """Parameters: inner (``FeedbackLinearization``), estimator (an ``Estimator`` or None: the
    measurement as it is), delay [samples] (>= 0), command (a ``Command`` or None: torque)."""

    def __init__(self, inner, estimator=None, delay: int = 0, command=None):
        self.inner = inner
        self.estimator = estimator
        self.delay = int(delay)
        self.command = command
        self._estimate = None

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
        self._held = q0.copy()  # u_c = q0 holds the linearized joints at rest at q0
        self._queue = deque(q0.copy() for _ in range(self.delay))
        self._estimate = None

    def update(self, t, q, v, q_ref) -> np.ndarray:
        """u_c [rad], shape (nv,), from the measurement ``(q, v)`` (module docstring)."""
        if self.estimator is not None:
            q, v = self.estimator.update(t, q, self._held, v_meas=v)
            if not self.estimator.passes_state:  # an estimate exists at the samples only: held
                self._estimate = (q, v)
        u = self.inner.update(t, q, v, q_ref)
        if self.delay:
            self._queue.append(np.array(u, dtype=float))
            u = self._queue.popleft()
        self._held = u
        return u

    def torque_for(self, q, v, u_c) -> np.ndarray:
        """The command (a torque [N m], a voltage [V] or a set-point [rad]), shape (nv,)."""
        if self._estimate is not None:
            q, v = self._estimate
        tau = self.inner.torque_for(q, v, u_c)
        return tau if self.command is None else self.command.command(q, v, u_c, tau)

    def torque(self, t, q, v, q_ref) -> np.ndarray:
        return self.torque_for(q, v, self.update(t, q, v, q_ref))
