"""The position route's law: the reference itself, sent as set-points to the device's own servo.

A device that takes position set-points only (the ED-MK4) closes its position loop inside;
the runtime's part is the outer one. Until the sensing issue's outer laws land, the outer law
is the identity: ``u_c = q_ref`` [rad], which the supervisor clips into the limits and the
calibration turns into counts.
"""

from __future__ import annotations

import numpy as np


class ReferenceSetpoints:
    """``update(t, q, v, q_ref) -> q_ref``: the set-point [rad], shape (nv,)."""

    name = "setpoint"

    def reset(self, q0, v0) -> None:
        pass  # memoryless

    def update(self, t, q, v, q_ref) -> np.ndarray:
        return np.array(q_ref, dtype=float)

    def describe(self) -> dict:
        return {"outer_law": "identity: the reference as the set-point"}
