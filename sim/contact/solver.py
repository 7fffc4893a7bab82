"""One contact problem solved by one of Pinocchio 4's constraint solvers.

The problem is the one Pinocchio's solvers take: find the impulses lambda [N s] of the point
contacts, each in its Coulomb cone ||lambda_t|| <= mu lambda_n, such that the contact velocities
sigma = G lambda + g [m/s] lie in the dual cone with complementarity (the NCP, with De Saxce's
correction: ``solve_ncp``), where G = J M^-1 J^T is the Delassus matrix and g the contact
velocities without contact plus the position correction (``armlaws.sim.contact.step``).

``SOLVERS`` is the table of solvers: ``admm`` (``pinocchio.ADMMConstraintSolver``, the default:
it copes with the singular G of a block's four coplanar corners by its proximal term) and
``pgs`` (``pinocchio.PGSConstraintSolver``, projected Gauss-Seidel: converges on the objects,
not always on the arm's contacts within 1000 iterations). Their tolerances are
Pinocchio's absolute and relative feasibility and complementarity tolerances, set together.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from armlaws.core.errors import ArmlawsError
from armlaws.core.fields import Integer, Number, OneOf, Settings, setting
from armlaws.core.registry import Registry


class ContactNotSolved(ArmlawsError, RuntimeError):
    """A contact solver returned non-finite impulses.

    Attributes
    ----------
    solver : str
        Its name in ``SOLVERS``.
    iterations : int
        Iterations it ran.
    """

    def __init__(self, solver: str, iterations: int):
        self.solver, self.iterations = solver, iterations
        super().__init__(f"the {solver} contact solver returned non-finite impulses after {iterations} iterations")


SOLVERS = Registry("contact solver")
SOLVERS.add("admm", pin.ADMMConstraintSolver, help="Pinocchio's ADMM constraint solver (default)",
            settings=pin.ADMMSolverSettings, result=pin.ADMMSolverResult)
SOLVERS.add("pgs", pin.PGSConstraintSolver, help="Pinocchio's projected Gauss-Seidel constraint solver",
            settings=pin.PGSSolverSettings, result=pin.PGSSolverResult)


@dataclass(frozen=True)
class SolverSettings(Settings):
    """Which of Pinocchio's solvers, and when it stops."""

    label = "contact solver"
    solver: str = setting("admm", check=OneOf(SOLVERS), help="which constraint solver: "
                          + "; ".join(f"{e.name}: {e.help}" for e in SOLVERS.entries()))
    max_iterations: int = setting(1000, unit="1", check=Integer(lo=1),
                                  help="iterations at most per contact problem (Pinocchio's default)")
    tolerance: float = setting(1e-10, unit="m/s | N s", check=Number(lo=0.0, lo_open=True),
                               help="absolute and relative feasibility and complementarity tolerance "
                                    "(Pinocchio's default 1e-6 is 0.2 % of a 50 g block's weight "
                                    "impulse over 1 ms)")


class ContactSolver:
    """A reusable solver of the problem in the module docstring.

    Parameters
    ----------
    settings : SolverSettings
    """

    def __init__(self, settings: SolverSettings | None = None):
        self.settings = SolverSettings() if settings is None else settings
        entry = SOLVERS.entry(self.settings.solver)
        self.solver = entry.target()
        self.result = entry.data["result"]()
        s = self.options = entry.data["settings"]()
        s.max_iterations = self.settings.max_iterations
        s.absolute_feasibility_tol = s.relative_feasibility_tol = self.settings.tolerance
        s.absolute_complementarity_tol = s.relative_complementarity_tol = self.settings.tolerance
        s.solve_ncp = True
        self.iterations = 0  # of the last solve
        self.converged = True

    def solve(self, delassus, g, constraint_models, constraint_datas, guess=None) -> np.ndarray:
        """Impulses [N s], shape (3 k,), for the Delassus operator ``delassus`` (Pinocchio's: a
        ``DelassusOperatorDense`` of G (3 k, 3 k), or the ``DelassusOperatorCholeskyExpression`` of
        a ``ConstraintCholeskyDecomposition``) and the free velocities ``g`` [m/s] (3 k,) of k point
        contacts (each (t1, t2, normal) in its frame);
        ``guess`` (3 k,) [N s] starts the solver there (the previous step's impulses on the same
        contacts), None from Pinocchio's own start."""
        if guess is None:
            self.result.clearConstraintImpulseGuess()
        else:
            self.result.setConstraintImpulseGuess(np.ascontiguousarray(guess, dtype=float))
        self.converged = bool(self.solver.solve(delassus, np.ascontiguousarray(g), constraint_models, constraint_datas,
                                                self.options, self.result))
        self.iterations = int(self.result.iterations)
        impulses = np.asarray(self.result.retrieveConstraintImpulses(), dtype=float)
        if not np.isfinite(impulses).all():
            raise ContactNotSolved(self.settings.solver, self.iterations)
        return impulses
