"""The compiled physics step (``sim/_advance.cpp``): which stepper the loop's hot path runs.

The loop's stepper (``armlaws.sim.stepping``; a plant whose torque hooks have compiled forms,
semi-implicit Euler, nq == nv, eq. (10) by feedback linearization at every physics step or its torque held over the
period; joint stops or not) advances one control period of N columns per call. Written in
Python it costs about six Python-level calls per physics step and column;
``armlaws.sim._advance.advance`` runs the same Pinocchio algorithms (RNEA and ABA compiled into it
from Pinocchio's headers, inlined: the operations ``pinocchio.rnea``/``pinocchio.aba`` perform, in
their order), the same elementwise updates and the same joint
stops in one call per period, built with ``-ffp-contract=off`` (no fused multiply-add, as numpy
computes): the trajectory is the Python stepper's bit for bit on any machine
(``tests/sim/test_compiled_step.py``).

The environment variable ``ARMLAWS_COMPILED_STEP`` (``armlaws.core.stepper_choice``) chooses,
read when a run starts:

- ``auto`` (default): the compiled step when it was built against the Pinocchio that runs,
  the Python stepper otherwise;
- ``off``: always the Python stepper;
- ``require``: the compiled step, or a ConfigError saying why it is not there.

``status()`` says which one runs and why (the benchmark scripts print it).

The plant's torque hooks that have a compiled form (``compiled_hook()``: ``SATURATION``,
``DISTURBANCES``, the jitter-free ``DELAY`` and the stacked DC ``MOTORS``, each the written-out
twin of its Python hook, applied in the plant's order) run inside both calls; a plant with any
other torque hook steps in Python. For a column law that is a linear system
(``armlaws.ctrl.linear_law``) and a plant whose torque and sensor hooks all have a compiled form
(those, and the stacked encoder noise),
``armlaws.sim._advance.samples`` runs whole samples, many per call: the measurement, the law's
update, eq. (10) at the sample, the log rows, the period and the divergence test
(``armlaws.sim.stepping.sample_stepper``), by the Python loop's operations in its order.

``armlaws.sim._advance.frame_positions`` makes a finished run's tool positions
(``armlaws.sim.kinematics.tool.positions``): the same forward kinematics per sample, one call.
"""

from __future__ import annotations

import pinocchio as pin  # first: it loads libpinocchio and libboost_python, which _advance links to

from armlaws.core.errors import ConfigError
from armlaws.core.stepper_choice import VARIABLE, choice

try:
    from armlaws.sim import _advance
except ImportError as exc:  # not built (no C++ compiler at install time) or not loadable
    _advance, _MISSING = None, f"not built or not loadable ({exc})"
else:
    _MISSING = None
    if _advance.pinocchio_version != pin.__version__:
        _advance, _MISSING = None, (f"built against Pinocchio {_advance.pinocchio_version}, but "
                                    f"Pinocchio {pin.__version__} runs (reinstall armlaws where the "
                                    "two match)")


SATURATION, DISTURBANCES, DELAY, MOTORS = 0, 1, 2, 3  # the torque hooks' codes in a compiled call (_advance.cpp)


def delay_state(columns: int):
    """A new, empty state of the compiled actuation delay for ``columns`` columns (each column's
    commands and due times, kept in the extension between calls: ``_advance.delay_state``), or
    None without the extension."""
    return None if _advance is None else _advance.delay_state(columns)


def advance_function():
    """``armlaws.sim._advance.advance`` (its docstring gives the arguments) when the hot path is
    to run compiled, else None; ConfigError for a bad ``ARMLAWS_COMPILED_STEP`` or, under
    ``require``, a missing extension."""
    chosen = choice()
    if chosen == "off":
        return None
    if _advance is None and chosen == "require":
        raise ConfigError(f"{VARIABLE}=require, but the compiled physics step is {_MISSING}")
    return None if _advance is None else _advance.advance


def samples_function():
    """``armlaws.sim._advance.samples`` when the hot path is to run compiled, else None (the
    same choice as ``advance_function``)."""
    return None if advance_function() is None else _advance.samples


def frame_positions_function():
    """``armlaws.sim._advance.frame_positions`` (a frame's positions along a trajectory, by the
    Pinocchio calls of ``armlaws.sim.kinematics.tool.positions``) when the hot path is to run
    compiled, else None (the same choice as ``advance_function``)."""
    return None if advance_function() is None else _advance.frame_positions


def status() -> str:
    """One line: which stepper the hot path runs, and why."""
    chosen = choice()
    if chosen == "off":
        return f"Python stepper ({VARIABLE}=off)"
    if _advance is None:
        return f"Python stepper: the compiled physics step is {_MISSING}"
    return f"compiled physics step (armlaws.sim._advance, Pinocchio {_advance.pinocchio_version})"
