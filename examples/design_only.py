"""Design both auxiliary laws without simulating: the MPC gains and the H-infinity gamma.

Run: python examples/design_only.py
"""

from armlaws.ctrl.hinf import HinfSettings
from armlaws.ctrl.hinf import design as design_hinf
from armlaws.ctrl.mpc import MPCSettings
from armlaws.ctrl.mpc import design as design_mpc

mpc = design_mpc(MPCSettings(n_p=100, n_c=20))
print(f"MPC (Np=100, Nc=20, r_w={mpc.settings.r_w}): K_y = {mpc.K_y:.6f}, "
      f"K_mpc = {mpc.K_mpc.round(6).tolist()}, spectral radius {mpc.spectral_radius:.6f}")
hinf = design_hinf(HinfSettings())  # eq. (17) weights
print(f"H-infinity (W_u = {hinf.settings.wu}): gamma = {hinf.gamma:.6f}, "
      f"controller order {hinf.K.nstates}, closed-loop poles {hinf.closed_loop_poles.round(4).tolist()}")
