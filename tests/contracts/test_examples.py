"""The example scripts run as a user would run them, without a display."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.mark.parametrize(("script", "expect", "image"), [
    ("mpc_step.py", "'overshoot_pct': 7.8", "mpc_step.png"),
    ("hinf_sine.py", "shoulder: RMS error", "hinf_sine.png"),
    ("design_only.py", "gamma = 0.950000", None),
])
def test_example_runs(forked, tmp_path, script, expect, image):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    env.pop("DISPLAY", None)
    # python SCRIPT in a process of its own, forked from the suite's interpreter that has the heavy
    # libraries imported (matplotlib on Agg there too)
    proc = forked.run_path(EXAMPLES / script, [tmp_path], tmp_path, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    assert expect in proc.stdout
    if image:
        assert (tmp_path / image).stat().st_size > 10_000
