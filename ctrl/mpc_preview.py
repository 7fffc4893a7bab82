"""The paper's MPC with preview: eq. (9)'s R_s filled with the future reference.

The paper sets ``R_s = [1 ... 1]^T r(k)``: the set point is assumed constant
over the horizon. When the reference is known ahead (a planned path), the
optimal sequence of eq. (9) uses the reference at the predicted instants::

    R_s = [r(k+1), r(k+2), ..., r(k+Np)]^T              (F row i predicts y(k+i))
    du(k) = L R_s - K_mpc x(k),   L = first row of (Phi^T Phi + R_bar)^-1 Phi^T

``L`` sums to the paper's ``K_y``, so for a constant reference the law is the
paper's MPC exactly. The design (F, Phi, H, K_mpc) is ``armlaws.ctrl.mpc.design``'s;
only the reference term changes. Receding horizon and eq. (11) as in
``armlaws.ctrl.mpc.MPC``.

Both forms: for the positional one (``form = "positional"``) the same ``L``
previews the reference in ``u(k) = L R_s - K_mpc x(k)`` (U instead of dU in
eq. 9, no sum), so it too equals the plain positional law for a constant
reference.
"""

from __future__ import annotations

import numpy as np

from armlaws.ctrl.mpc import MPC, MPCSettings
from armlaws.ctrl.reference_window import ReferenceWindow


class MPCPreview(MPC):
    """``armlaws.ctrl.mpc.MPC`` whose reference term previews the next Np samples.

    Parameters
    ----------
    settings : MPCSettings
    reference : object
        The run's reference, with ``sample_derivatives(t, q0)``.
    """

    name = "mpc-preview"
    columns = False  # its reference window follows one run's reference: one column at a time

    def __init__(self, settings: MPCSettings, reference):
        super().__init__(settings)
        d = self.design
        self.L = np.linalg.solve(d.H, d.Phi.T)[0].copy()  # (Np,), sums to K_y
        self._window = ReferenceWindow(reference, settings.control_period, 0.0,
                                       block=max(256, 4 * settings.n_p))

    def reset(self, q0, v0) -> None:
        super().reset(q0, v0)
        self._window.reset(q0)

    def update(self, t, q, v, q_ref):
        k = self._window.index(t)
        future = self._window.get(k + 1, self.settings.n_p)[0]  # r(k+1) .. r(k+Np), (Np, nv)
        return self.step((None, q, v), reference_term=self.L @ future)  # L R_s for K_y r

    def describe(self) -> dict:
        return {**super().describe(), "preview": True, "preview_samples": self.settings.n_p}
