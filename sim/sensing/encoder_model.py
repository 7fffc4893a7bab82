"""The encoder model: joint angles <-> whole encoder counts, one implementation for every user.

Per joint, with ``counts_per_rad`` c > 0, ``direction`` d = +1 or -1 and ``zero`` z [counts] (the
reading at q = 0)::

    counts = z + rint(d c q)          q = (counts - z) / (d c)

``rint`` rounds half to even, as numpy does. The plant's encoder (``armlaws.sim.sensing.counts``:
its noise and missed counts are the sensor's, on top of this), a device's calibration
(``armlaws.hw.calibration``), the position command's set-points in counts
(``armlaws.ctrl.commands.position``) and identification's logs in counts all use it.
"""

from __future__ import annotations

import numpy as np


class EncoderModel:
    """Counts per radian, direction and zero per joint, each (nv,) or a scalar (module docstring)."""

    def __init__(self, counts_per_rad, zero=0.0, direction=1.0):
        self.counts_per_rad = np.asarray(counts_per_rad, dtype=float)
        self.zero = np.asarray(zero, dtype=float)
        self.scale = np.asarray(direction, dtype=float) * self.counts_per_rad  # [counts/rad], signed

    def to_counts(self, q) -> np.ndarray:
        """Whole counts [counts] read at joint angles ``q`` [rad]."""
        counts = np.rint(self.scale * np.asarray(q, dtype=float))
        return counts + self.zero if np.any(self.zero) else counts  # no zero to add: -0.0 stays -0.0

    def to_q(self, counts) -> np.ndarray:
        """The joint angles [rad] that ``counts`` [counts] stand for."""
        return (np.asarray(counts, dtype=float) - self.zero) / self.scale

    def quantize(self, q) -> np.ndarray:
        """``q`` [rad] as the encoder sees it: rounded to whole counts and back."""
        return self.to_q(self.to_counts(q))

    def resolution(self) -> np.ndarray:
        """[rad] one count, per joint."""
        return 1.0 / np.abs(self.scale)


def quantize(q, counts_per_rad) -> np.ndarray:
    """``q`` [rad] rounded to whole counts of ``counts_per_rad`` [counts/rad] per joint, where it is
    above 0 (0: ``q`` unchanged): a reading or a set-point of the same encoder."""
    c = np.asarray(counts_per_rad, dtype=float)
    return np.where(c > 0, EncoderModel(np.where(c > 0, c, 1.0)).quantize(q), q)
