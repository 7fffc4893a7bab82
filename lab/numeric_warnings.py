"""numpy's floating-point warnings in a run: silenced, because the loop reports the divergence.

A run that overflows (a gain of 1e300, a disturbance of 1e300 N m) makes numpy print
``RuntimeWarning: overflow encountered in multiply`` lines before the loop's divergence check
sees the non-finite state and ends the run with one line saying when and why. ``quiet()``
ignores exactly those warnings (overflow, invalid value, divide by zero, underflow) in the whole
process, all threads included (a batch's dynamics run in threads); the command line calls it at
start and each sweep worker process when it starts. Other warnings stay visible.
"""

from __future__ import annotations

import warnings

MESSAGES = r"(overflow|invalid value|divide by zero|underflow) encountered"


def quiet() -> None:
    """Ignore numpy's floating-point RuntimeWarnings in this process (inside a
    ``warnings.catch_warnings()`` block, until it ends)."""
    warnings.filterwarnings("ignore", message=MESSAGES, category=RuntimeWarning)
