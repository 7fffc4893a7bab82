"""The calibration file's switch angles (``hw/calibration.py``: ``switch`` [rad]) and the mapping
after the firmware's HOME (``Calibration.homed``); the homing itself runs in the loop
(``test_firmware_loop.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from armlaws.core.errors import ConfigError
from armlaws.hw.calibration import Calibration

NAMES = ["waist", "shoulder", "elbow", "wrist_pitch"]
COUNTS = [2758.6, 2087.2, 2521.0, 1090.0]


def test_homed_counts_zero_at_each_switch_either_direction(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[joints.waist]\nswitch = -2.3\ndirection = -1\n[joints.shoulder]\nswitch = 0.4\nzero = 77\n"
                    "[joints.elbow]\nzero = -15\n")
    cal = Calibration.from_file(path, NAMES, COUNTS)
    homed = cal.homed()
    switch = np.array([-2.3, 0.4, 0.0, 0.0])
    assert homed.to_counts(switch)[:2].tolist() == [0.0, 0.0]  # the count HOME leaves at each switch
    # the file's zero is the count at q = 0: replaced where a switch is given, kept where not
    assert [r.zero for r in homed.joints] == [-round(-1 * 2758.6 * -2.3), -round(2087.2 * 0.4), -15, 0]
    q = np.array([0.1, -0.2, 0.3, 0.05])
    np.testing.assert_allclose(homed.to_q(homed.to_counts(q)), q, atol=0.5 / min(COUNTS))
    assert cal.homed().describe()["waist"]["switch"] == -2.3 and "switch" not in cal.describe()["elbow"]


@pytest.mark.parametrize("text, match", [
    ("[joints.waist]\nswitch = 'low'\n", "switch"),
    ("[joints.waist]\nswitch = 1e9\n", "switch"),
])
def test_a_bad_switch_angle_is_one_line(tmp_path, text, match):
    path = tmp_path / "c.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match) as info:
        Calibration.from_file(path, NAMES, COUNTS)
    assert "\n" not in str(info.value)


def test_a_switch_whose_zero_leaves_the_int32_is_refused_in_one_line(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[joints.waist]\nswitch = 900.0\ncounts_per_rad = 1e8\n")
    cal = Calibration.from_file(path, NAMES, COUNTS)
    with pytest.raises(ConfigError, match=r"calibration of waist: switch=900 rad .* outside the int32") as info:
        cal.homed()
    assert "\n" not in str(info.value)
