"""The compiled physics step (``sim/_advance.cpp``): which stepper the loop's hot path runs.

The hot path of ``armlaws.sim.loop`` (nominal plant, semi-implicit Euler, nq == nv, eq. (10)
by feedback linearization at every physics step or its torque held over the period; joint
stops or not) advances one control period per call. Written in
Python it costs six Python-level calls per physics step (two subtractions, RNEA, ABA, two
daxpy); ``armlaws.sim._advance.advance`` makes the same Pinocchio calls (its compiled RNEA and
ABA, the ones ``pinocchio.rnea``/``pinocchio.aba`` run) and the same updates in one call per
period, and rounds the Euler update as BLAS daxpy does here (``blas_fuses``): the trajectory
is the Python stepper's bit for bit (``tests/sim/test_compiled_step.py``).

The environment variable ``ARMLAWS_COMPILED_STEP`` (``armlaws.core.stepper_choice``) chooses,
read when a run starts:

- ``auto`` (default): the compiled step when it was built against the Pinocchio that runs,
  the Python stepper otherwise;
- ``off``: always the Python stepper;
- ``require``: the compiled step, or a ConfigError saying why it is not there.

``status()`` says which one runs and why (the benchmark scripts print it). The batched
rollouts (``armlaws.sim.batch``) do not use it: they step through Pinocchio's parallel calls.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pinocchio as pin  # first: it loads libpinocchio and libboost_python, which _advance links to
from scipy.linalg.blas import daxpy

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


@cache
def blas_fuses(n: int) -> bool:
    """Whether BLAS ``daxpy`` on n-vectors rounds ``y + a x`` once (a fused multiply-add, as
    OpenBLAS's kernels do on CPUs with FMA) rather than twice, probed where the two differ:
    with a = x = 1 + 2^-30 and y = -(1 + 2^-29), a x + y is 2^-60 exactly, and 0 when a x is
    rounded first."""
    a = 1.0 + 2.0**-30
    x, y = np.full(n, a), np.full(n, -(1.0 + 2.0**-29))
    daxpy(x, y, a=a)
    return bool(y[-1] != 0.0)


def status() -> str:
    """One line: which stepper the hot path runs, and why."""
    chosen = choice()
    if chosen == "off":
        return f"Python stepper ({VARIABLE}=off)"
    if _advance is None:
        return f"Python stepper: the compiled physics step is {_MISSING}"
    return f"compiled physics step (armlaws.sim._advance, Pinocchio {_advance.pinocchio_version})"
