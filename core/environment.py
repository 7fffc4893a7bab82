"""Every environment variable armlaws reads, checked at once.

- the size caps of ``armlaws.core.caps`` (``ARMLAWS_MAX_SAMPLES``, ``ARMLAWS_MAX_SWEEP_POINTS``,
  ``ARMLAWS_MAX_PHYSICS_STEPS``, ``ARMLAWS_MAX_INPUT_BYTES``, ``ARMLAWS_MAX_NESTING``,
  ``ARMLAWS_MAX_TOML_VALUES``, ``ARMLAWS_MAX_URDF_LINKS``): integers in the range of their ``Limits`` field;
- ``ARMLAWS_COMPILED_STEP`` (``armlaws.core.stepper_choice``): ``auto``, ``off`` or ``require``.

The command line calls ``check`` before any command starts, so a bad value is one line naming
the variable (exit status 2) instead of a failure wherever it is first read (a sweep worker,
the loop). Nothing here imports the dynamics.
"""

from __future__ import annotations

from armlaws.core import caps as limits
from armlaws.core import stepper_choice
from armlaws.core.fields import field_info


def variables() -> dict:
    """Variable name -> (default, meaning) of every variable armlaws reads."""
    out = {limits.variable(name): (default, meta["help"] + f" [{meta['unit']}]")
           for name, default, meta in field_info(limits.Limits)}
    out[stepper_choice.VARIABLE] = ("auto", "physics stepper: " + ", ".join(stepper_choice.CHOICES))
    return out


def check(environ=None) -> None:
    """ConfigError naming the first variable whose value is refused."""
    limits.read_environment(environ)
    stepper_choice.choice(environ)
