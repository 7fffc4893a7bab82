"""Which physics stepper the loop runs: the environment variable ``ARMLAWS_COMPILED_STEP``.

Read and checked here without importing the dynamics, so that the command line refuses a bad
value in one line before any command runs (a sweep would otherwise record it as a failure of
every point that runs on the single loop); ``armlaws.sim.compiled`` acts on it.

- ``auto`` (default): the compiled step when it is built and matches the running Pinocchio;
- ``off``: the Python stepper;
- ``require``: the compiled step, or a ConfigError saying why it is missing.
"""

from __future__ import annotations

import os

from armlaws.core.errors import ConfigError

VARIABLE = "ARMLAWS_COMPILED_STEP"
CHOICES = ("auto", "off", "require")


def choice() -> str:
    """The value of ``ARMLAWS_COMPILED_STEP`` (``auto`` when unset); ConfigError for another."""
    text = os.environ.get(VARIABLE, "auto")
    if text not in CHOICES:
        raise ConfigError(f"{VARIABLE}={text!r} must be one of {', '.join(CHOICES)}")
    return text
