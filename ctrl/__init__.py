"""Control laws: auxiliary laws produce u_c, feedback linearization turns it into torque.

Importing ``ctrl`` imports neither meshcat nor matplotlib.
"""

from armlaws.ctrl.auxiliary import AuxiliaryLaw
from armlaws.ctrl.computed_torque import FeedbackLinearization
from armlaws.ctrl.pd import PD

__all__ = ["AuxiliaryLaw", "FeedbackLinearization", "PD"]
