"""``true``: today's behaviour, the measured q and v as they are (no estimation)."""

from __future__ import annotations

from dataclasses import dataclass

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Settings
from armlaws.ctrl.estimators.estimator import Estimator


@dataclass(frozen=True)
class TrueStateSettings(Settings):
    """No settings: the measurement is the estimate."""


class TrueState(Estimator):
    """``(q_meas, v_meas)`` unchanged; needs a sensor that measures v."""

    name = "true"
    settings_class = TrueStateSettings
    passes_state = True

    def reset(self, q0) -> None:
        pass

    def update(self, t, q_meas, u_prev, v_meas=None):
        if v_meas is None:
            raise ConfigError("estimator 'true' reads the measured velocity, and the sensor gives none")
        return q_meas, v_meas
