"""Contact: objects on a table, and the arm touching it, resolved by Pinocchio's constraint solvers.

The room holds what a scene is made of (``objects``: blocks and cylinders as free bodies;
``scene``: the table, the objects and optionally the arm in one Pinocchio model, with the points
of every body that may touch the table), how one contact problem is solved (``solver``: a
registry of Pinocchio 4's ``ADMMConstraintSolver`` and ``PGSConstraintSolver``) and the time
step that uses it (``step``: velocity-level semi-implicit Euler with point contacts and Coulomb
friction, as Pinocchio's and MuJoCo's simulators step). No contact solver is written here: the
cone-constrained problem is Pinocchio's. ``docs/guide/contact.md`` compares the scheme with
Pinocchio's and MuJoCo's and quotes what the tests measure.
"""
