"""The example scripts run as a user would run them, without a display."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.mark.parametrize(("script", "expect", "image"), [
    ("mpc_step.py", "'overshoot_pct': 7.8", "mpc_step.png"),
    ("hinf_sine.py", "shoulder: RMS error", "hinf_sine.png"),
    ("design_only.py", "gamma = 0.950000", None),
])
def test_example_runs(tmp_path, script, expect, image):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    env.pop("DISPLAY", None)
    proc = subprocess.run([sys.executable, str(EXAMPLES / script), str(tmp_path)], capture_output=True,
                          text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert expect in proc.stdout
    if image:
        assert (tmp_path / image).stat().st_size > 10_000
