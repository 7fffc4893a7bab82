"""References q_ref(t): joint ones (step, ramp, sine, quintic) and task-space ones (a tool path
solved by IK), named in ``registry.REFERENCES``."""

from armlaws.sim.references.base import Reference
from armlaws.sim.references.joint import JointQuintic, Ramp, Sine, Step

__all__ = ["JointQuintic", "Ramp", "Reference", "Sine", "Step"]
