"""The plumbing every layer uses: errors, settings fields, registries, file I/O, size caps,
process hygiene, the stepper choice and the command-line text parsers.

``core`` imports no other armlaws layer (``core < urdf < sim < ctrl | viz < lab``,
``tests/contracts/test_layers.py``), and neither Pinocchio nor meshcat nor matplotlib.
"""
