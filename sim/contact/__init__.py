"""Contact: objects on a table, the arm touching it and them, resolved by Pinocchio's constraint
solvers.

The room holds what a scene is made of (``objects``: blocks and cylinders as free bodies;
``scene``: the table, the objects and optionally the arm in one Pinocchio model, with the points
of every body that may touch the table and the pairs of bodies that may touch each other), how
one contact problem is solved (``solver``: a registry of Pinocchio 4's ``ADMMConstraintSolver``
and ``PGSConstraintSolver``), the time step that uses it (``step``: velocity-level
semi-implicit Euler with point contacts and Coulomb friction, as Pinocchio's and MuJoCo's
simulators step), the plant's use of it under ``--collisions resolve`` (``arm_contact``) and the
scene for MuJoCo (``mjcf``). No contact solver is written here: the cone-constrained problem is
Pinocchio's. ``docs/guide/contact.md`` compares the scheme with Pinocchio's and MuJoCo's and
quotes what the tests measure.
"""
