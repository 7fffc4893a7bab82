"""Identification of an arm from its own runs: dynamic, friction, armature and motor parameters.

The workflow, one idea per file:

- ``excitation``: a finite Fourier series per joint, optimized for the condition number of the
  stacked regressor inside the joint limits and free of collisions, saved as a reference file;
- ``filtering``: zero-phase filtering and differentiation of the logged (or encoder) q;
- ``regressor``: Pinocchio's joint torque regressor stacked over samples, with armature and
  friction columns (and, for voltage commands, the motor constants);
- ``base``: the base parameters (QR with column pivoting) as combinations of the standard ones;
- ``fit``: weighted least squares, then a physically consistent set of standard parameters;
- ``parameters_file``: the identified parameter TOML, and a copy of a robot's model that uses it.

``armlaws identify LOG --out DIR`` (``armlaws.lab.cli.identify``) runs it on a log.
"""
