"""The refusals of identification: what the data cannot tell, and a fit that did not converge."""

from __future__ import annotations

from armlaws.core.errors import ArmlawsError, ConfigError


class NotIdentifiable(ConfigError):
    """The log cannot identify the model: a joint that never moved, a log too short, a column
    missing or wrong, base parameters the motion does not excite. The message names which."""


class FitDiverged(ArmlawsError, RuntimeError):
    """The fit produced no usable parameters (a solver failure, non-finite values, physical
    consistency not reached); no parameter file is written."""
