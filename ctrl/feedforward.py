"""Reference feedforward around any error-feedback auxiliary law.

After eq. (10) every joint obeys ``q'' + q' + q = u_c``. With

    u_c = u_ff + u_fb,        u_ff = r'' + r' + r      (r = q_ref)

the reference itself is a solution, and the deviation ``d = q - r`` obeys
the same linear joint, ``d'' + d' + d = u_fb``, with set point 0. So "the
law's feedback on the error" is made exact by running the wrapped law
unchanged on that error system: it is given the state ``(q - r, q' - r')``
and the reference 0. For the paper's laws this is:

- PD: ``u_fb = kp (r - q) + kd (r' - q')`` (the derivative acts on the error,
  not on q' alone as without feedforward);
- MPC (eq. 9, 11): the same gains regulate ``d`` to 0 from its increments,
  the integrating sum of eq. (11) now accumulates ``u_fb`` only;
- H-infinity: ``u_fb = K (r - q)``, the same error as without feedforward.

With the model exact (``linearize_at="physics"``) the only error left is the
zero-order hold: ``u_ff`` changes within a period while u_c is held. Taking
``u_ff`` at the middle of the period (``offset=0.5``, the default) makes the
held value the period's mean to second order; at the sample (``offset=0``)
the error is first order in the period (README, "Task-space references").

Laws that need the true state (``needs_model``, e.g. ``mpc-qp``: torque and
joint-limit constraints evaluated at q) cannot run on the error system and
are refused.
"""

from __future__ import annotations

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.ctrl.auxiliary import AuxiliaryLaw
from armlaws.ctrl.mpc_preview import MPCPreview
from armlaws.ctrl.reference_window import ReferenceWindow


class Feedforward(AuxiliaryLaw):
    """``u_c = r'' + r' + r + law(q - r, q' - r', 0)`` (module docstring).

    Parameters
    ----------
    law : AuxiliaryLaw
        The feedback law, run on the error system.
    reference : object
        The run's reference, with ``sample_derivatives(t, q0)``.
    control_period : float
        [s].
    offset : float
        [periods] where in the period u_ff is evaluated (0.5: the middle).
    """

    def __init__(self, law: AuxiliaryLaw, reference, control_period: float, offset: float = 0.5):
        if getattr(law, "needs_model", False):
            raise ConfigError(
                f"feedforward runs the law on the error system q - q_ref; law {law.name!r} needs "
                "the true state for its constraints (use it without --feedforward)")
        self.law = law
        self.name = f"{law.name}+ff"
        self.offset = float(offset)
        self._at_sample = ReferenceWindow(reference, control_period, 0.0)
        self._ff = ReferenceWindow(reference, control_period, offset) if offset else self._at_sample
        self.event_log = getattr(law, "event_log", None)

    def reset(self, q0, v0) -> None:
        self._at_sample.reset(q0)
        self._ff.reset(q0)
        r, rd, _ = self._at_sample.get(0)
        self.law.reset(np.asarray(q0, float) - r[0], np.asarray(v0, float) - rd[0])
        self.event_log = getattr(self.law, "event_log", None)

    def update(self, t, q, v, q_ref):
        k = self._at_sample.index(t)
        r, rd, _ = (x[0] for x in self._at_sample.get(k))
        f, fd, fdd = (x[0] for x in self._ff.get(k))
        u_ff = fdd + fd + f  # the linearized joint of eq. (10) driven along the reference
        return u_ff + self.law.update(t, q - r, v - rd, np.zeros_like(r))

    def describe(self) -> dict:
        return {**self.law.describe(), "feedforward": "r'' + r' + r",
                "feedforward_offset_periods": self.offset}


def with_reference(law: AuxiliaryLaw, reference, control_period: float, feedforward: bool = False,
                   preview: bool = False) -> AuxiliaryLaw:
    """The law with its optional reference-aware parts: MPC preview, then feedforward.

    Raises
    ------
    ConfigError
        ``preview`` for a law other than the paper's MPC, or both options
        (with feedforward the MPC regulates the error to 0: nothing to preview).
    """
    if feedforward and preview:
        raise ConfigError("feedforward and preview are alternatives: with feedforward the MPC "
                          "regulates the error to 0, which has no future to preview")
    if preview:
        if law.name != "mpc":
            raise ConfigError(f"preview fills eq. (9)'s R_s of law 'mpc'; law {law.name!r} has none")
        law = MPCPreview(law.settings, reference)
    if feedforward:
        law = Feedforward(law, reference, control_period)
    return law
